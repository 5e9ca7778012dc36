"""``cobot-design export-c --controller NAME --onboard``: the whole on-board step in C."""

import re
import subprocess

import numpy as np
import pytest

from cobot_design.cli import main
from tests.codegen._clib import CC, CFLAGS, needs_cc


def _header_text(path):
    return " ".join(line.lstrip(" *") for line in path.read_text().splitlines())


@needs_cc
def test_onboard_export_names_robot_path_and_command_and_compiles(tmp_path, capsys):
    from cobot_design.params import example_chain, save_params

    toml = save_params(example_chain(3), tmp_path / "chain3.toml")
    out = tmp_path / "ob"
    args = ["export-c", "--controller", "velocity-ratio", "--onboard", "--path", "ellipse"]
    args += ["--reference", "path", "--params", str(toml), "--out", str(out)]
    assert main(args) == 0
    names = {"velocity_ratio.c", "velocity_ratio.h", "main.c", "Makefile"}
    assert {p.name for p in out.iterdir()} == names
    text = capsys.readouterr().out
    assert re.search(r"velocity_ratio_step: state\[\d+\], constants\[\d+\]", text)
    header = _header_text(out / "velocity_ratio.h")
    assert "3-link chain 'example_chain3'" in header
    assert "Path 'ellipse'" in header and "path-indexed reference" in header
    assert f"--params {toml}" in header and "--onboard" in header
    assert "--debug" not in header  # a store-true option not given is no option of the files
    r = subprocess.run(
        [CC, *CFLAGS, "-c", "-o", str(tmp_path / "o.o"), str(out / "velocity_ratio.c")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]


def test_regenerating_command_writes_the_same_files(tmp_path, capsys):
    out = tmp_path / "a"
    base = ["export-c", "--controller", "hold-ratio", "--onboard", "--no-example"]
    assert main([*base, "--out", str(out)]) == 0
    cmd = re.search(
        r"regenerate with\): (cobot-design export-c .*?)\n \*\n",
        (out / "hold_ratio.h").read_text(),
        re.S,
    )
    assert cmd
    words = " ".join(w.lstrip("*") for w in cmd.group(1).split()).split()[1:]
    again = tmp_path / "b"
    i = words.index("--out")
    words[i + 1] = str(again)
    assert main(words) == 0
    a, b = (out / "hold_ratio.h").read_text(), (again / "hold_ratio.h").read_text()
    assert a.replace(str(out), "X") == b.replace(str(again), "X")
    assert (out / "hold_ratio.c").read_bytes() == (again / "hold_ratio.c").read_bytes()
    assert not (again / "main.c").exists()  # --no-example


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--path", "ellipse"], "--path applies to --onboard"),
        (["--reference", "path"], "--reference applies to --onboard"),
        (["--t-f", "5"], "--t-f applies to --onboard"),
        (["--duration", "5"], "--duration applies to --onboard"),
    ],
)
def test_onboard_options_without_onboard_are_refused(tmp_path, capsys, extra, message):
    args = ["export-c", "--controller", "velocity-ratio", *extra, "--out", str(tmp_path / "x")]
    assert main(args) != 0
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [["--onboard"], ["--path", "ellipse"], ["--gains", "1", "2"], ["--no-estimator"]],
)
def test_controller_options_without_a_controller_are_refused_not_ignored(argv, tmp_path, capsys):
    # `export-c --onboard` without --controller wrote the model functions, exit 0
    out = tmp_path / "o"
    assert main(["export-c", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"cobot-design export-c: error: {argv[0]} applies to --controller NAME, which is not given"
    )
    assert not out.exists()


def test_the_traversal_time_is_t_f_and_duration_a_deprecated_alias(tmp_path, capsys):
    """``--t-f`` as in every other command; ``--duration`` warns in one line, same files."""
    X = 0.38 + 0.08 * np.cos(np.linspace(0, np.pi, 9))
    Y = -0.20 - 0.08 * np.sin(np.linspace(0, np.pi, 9))
    csv = tmp_path / "arc.csv"
    csv.write_text("\n".join(f"{x},{y}" for x, y in zip(X, Y, strict=True)) + "\n")
    base = ["export-c", "--controller", "hold-ratio", "--onboard", "--no-example"]
    base += ["--path", str(csv)]
    new, old = tmp_path / "new", tmp_path / "old"
    assert main([*base, "--t-f", "4", "--out", str(new)]) == 0
    assert capsys.readouterr().err == ""
    assert main([*base, "--duration", "4", "--out", str(old)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "--duration is deprecated; use --t-f" in err[0] and "--t-f" in err[0]
    a, b = (new / "hold_ratio.h").read_text(), (old / "hold_ratio.h").read_text()
    assert "t_f = 4.0 s" in a and "--t-f 4" in a and "--duration" not in b
    assert a.replace(str(new), "X") == b.replace(str(old), "X")
    assert (new / "hold_ratio.c").read_bytes() == (old / "hold_ratio.c").read_bytes()


@pytest.mark.parametrize("path", ["circle", "generated:segment:7"])
@pytest.mark.parametrize("option", ["--t-f", "--duration"])
def test_a_traversal_time_for_a_path_that_has_its_own_is_refused(tmp_path, capsys, path, option):
    # `--onboard --path circle --t-f 5` wrote the circle's 30 s reference, exit 0: the
    # traversal time sets a waypoint file's only
    out = tmp_path / "o"
    args = ["export-c", "--controller", "hold-ratio", "--onboard", "--path", path]
    assert main([*args, option, "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"cobot-design export-c: error: {option} ")
    assert repr(path) in err and "waypoint file" in err
    assert not out.exists()


def test_a_missing_path_file_is_named_as_the_option_as_simulate_does(tmp_path, capsys):
    # it was refused as "path must be one of ['circle', 'ellipse'], ... or a Curve", the
    # Python argument's words
    args = ["export-c", "--controller", "hold-ratio", "--onboard", "--path", "nofile.csv"]
    assert main([*args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("cobot-design export-c: error: --path must be one of circle, ellipse")
    assert "'nofile.csv' is neither (no such file)" in err and "Curve" not in err


@pytest.mark.parametrize(
    ("robot", "reference", "what"),
    [
        ([], "time", "a 2-link robot with --reference time"),
        (["--links", "3"], "path", "a 3-link robot with --reference path"),
    ],
)
def test_a_chain_ik_table_that_cannot_apply_is_refused(tmp_path, capsys, robot, reference, what):
    """`--chain-ik table` on 2 links (closed-form inverse kinematics) was accepted, ignored."""
    out = tmp_path / "o"
    args = ["export-c", "--controller", "velocity-ratio", "--onboard", *robot]
    args += ["--reference", reference, "--chain-ik", "table", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "cobot-design export-c: error: --chain-ik table applies to the time-indexed "
        f"reference of a chain of N > 2 links; this is {what}"
    )
    assert not out.exists()


def test_export_c_takes_links_as_the_other_commands_do(tmp_path, capsys):
    """export-c had no --links: an N-link robot needed a parameter file."""
    out = tmp_path / "c"
    args = ["export-c", "--links", "3", "--controller", "velocity-ratio", "--no-example"]
    assert main([*args, "--out", str(out)]) == 0
    header = (out / "velocity_ratio.h").read_text()
    assert "Model of the 3-link chain 'example_chain3'" in header
    assert "--links 3" in header  # the regenerating command names it
    capsys.readouterr()
    assert main(["export-c", "--links", "3", "--params", "x.toml"]) == 2
    assert "--params: not allowed with argument --links" in capsys.readouterr().err
