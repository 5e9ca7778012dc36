"""``cobot-design export-c --controller``: the controller's C for a board."""

import re

import pytest

from cobot_design.cli import main
from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO
from cobot_design.deploy import export_controller_c
from cobot_design.experiments.gains import RETUNED_GAINS


def test_controller_export_writes_the_board_files(tmp_path, capsys):
    out = tmp_path / "vr"
    assert main(["export-c", "--controller", "velocity-ratio", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == {
        "velocity_ratio.c",
        "velocity_ratio.h",
        "main.c",
        "Makefile",
        "README.md",
    }
    text = capsys.readouterr().out
    assert "velocity_ratio_controller: arg[9]" in text
    assert "velocity_ratio_estimator: arg[2]" in text
    assert "gains (compiled in): K11=0.0752, K12=0.0862, K21=0.005, K22=0.005" in text


@pytest.mark.parametrize(
    ("preset", "want"),
    [
        ("paper:ellipse", PAPER_GAINS_VELOCITY_RATIO["ellipse"]),
        ("retuned:circle", RETUNED_GAINS["circle"]["velocity-ratio"]),
    ],
)
def test_gain_presets(tmp_path, capsys, preset, want):
    args = [
        "export-c",
        "--controller",
        "velocity-ratio",
        "--gains",
        preset,
        "--out",
        str(tmp_path),
    ]
    assert main(args) == 0
    hdr = (tmp_path / "velocity_ratio.h").read_text()
    names = ("K11", "K12", "K21", "K22")
    assert (
        "gains compiled in: "
        + ", ".join(f"{k}={float(v)!r}" for k, v in zip(names, want, strict=True))
        in hdr
    )


def test_gains_as_input_name_and_sensing_options(tmp_path, capsys):
    args = [
        "export-c",
        "--controller",
        "classical",
        "--gains-as-input",
        "--name",
        "cls",
        "--cutoff-hz",
        "0",
        "--sample-period",
        "0.002",
        "--no-example",
        "--out",
        str(tmp_path),
    ]
    assert main(args) == 0
    assert {p.name for p in tmp_path.iterdir()} == {"cls.c", "cls.h"}
    hdr = (tmp_path / "cls.h").read_text()
    assert (
        "cls_controller: in q[2], dq[2], w_s[1], q_d[2], dq_d[2], X_d[2], dX_d[2], t[1], gains[4]"
        in hdr
    )
    assert "T_s = 0.002 s" in hdr and "none: raw difference" in hdr
    assert (
        main(
            [
                "export-c",
                "--controller",
                "cartesian",
                "--no-estimator",
                "--out",
                str(tmp_path / "n"),
            ]
        )
        == 0
    )
    hdr = (tmp_path / "n" / "cartesian.h").read_text()
    assert "int cartesian_estimator(" not in hdr and "measured on the board" in hdr


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--controller", "nope"], "unknown controller 'nope'"),
        (["--controller", "classical", "--gains", "1", "2"], "must have 4 entries"),
        (["--controller", "classical", "--gains", "x"], "--gains must be numbers"),
        (["--controller", "cartesian", "--gains", "paper:circle"], "the paper gives no gains"),
        (["--controller", "classical", "--gains", "paper:square"], "unknown gain preset"),
        (["--controller", "classical", "--functions", "mass_matrix"], "apply to the model"),
        # issue 9 item 12: these used to export without a filter, silently
        (
            ["--controller", "classical", "--cutoff-hz", "nan"],
            "argument --cutoff-hz: must be zero",
        ),
        (["--controller", "classical", "--cutoff-hz", "-5"], "argument --cutoff-hz: must be zero"),
    ],
)
def test_bad_controller_arguments(tmp_path, capsys, extra, message):
    assert main(["export-c", "--out", str(tmp_path), *extra]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "kwargs",
    [
        {"gains_as_input": True},
        {"gains": [0.1, 0.2, 0.01, 0.02], "name": "vr"},
        {"sensors": None},
        {"T_s": 2e-3},
    ],
)
def test_readme_command_regenerates_the_same_files(tmp_path, capsys, kwargs):
    """The command the README names writes byte-identical files (export is deterministic)."""
    api = export_controller_c("velocity-ratio", tmp_path / "api", **kwargs)
    export_controller_c("velocity-ratio", tmp_path / "again", **kwargs)
    cmd = re.search(r"`cobot-design (export-c [^`]*)`", (api.out_dir / "README.md").read_text())
    assert cmd, "README names no command"
    assert main([*cmd.group(1).split(), "--out", str(tmp_path / "cli")]) == 0
    for f in api.files:
        assert f.read_bytes() == (tmp_path / "again" / f.name).read_bytes(), f.name
        assert f.read_bytes() == (tmp_path / "cli" / f.name).read_bytes(), f.name


@pytest.mark.parametrize("robot", ["custom", "chain"])
def test_the_controller_export_compiles_in_the_given_robot_and_names_it(robot, tmp_path, capsys):
    """Before, --params was refused with --controller (only Table 1 could be compiled in),
    and the header of any 2-link model said "the paper's robot (Table 1)"."""
    from cobot_design.params import CobotParams, example_chain, save_params

    params = CobotParams(m1=0.8) if robot == "custom" else example_chain(3)
    toml = save_params(params, tmp_path / "robot.toml")
    out = tmp_path / "c"
    args = ["export-c", "--controller", "velocity-ratio", "--params", str(toml)]
    assert main([*args, "--no-estimator", "--out", str(out)]) == 0
    header = " ".join(
        line.lstrip(" *") for line in (out / "velocity_ratio.h").read_text().splitlines()
    )
    if robot == "custom":
        assert "the paper's robot (Table 1)" not in header
        assert "Model of a 2-link robot of its own parameters (not Table 1)" in header
        assert "m1=0.8," in header
    else:
        assert "3-link chain 'example_chain3'" in header and "w_s_cmd[2]" in header
    assert f"--params {toml}" in header and f"--out {out}" in header  # regenerated by
    readme = (out / "README.md").read_text()
    assert f"cobot-design export-c --out {out} --params {toml}" in readme
