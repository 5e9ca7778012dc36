import json

import numpy as np

from cobot_design.analysis import LinearisedLoop, StabilityMap, TimingSweep
from cobot_design.cli import main

FAST = [
    "--t-f",
    "0.6",
    "--t",
    "0.2",
    "--window",
    "0.2",
    "--points",
    "3",
    "--backend",
    "vm",
    "--dpi",
    "30",
]


def test_stability_writes_results_and_a_map(tmp_path, capsys):
    out = tmp_path / "st"
    args = [
        "stability",
        "--controller",  # the paper's law and sensing: the growing K12 of test_linear.py
        "velocity-ratio",
        "--sensing",
        "ideal",
        "--gains",
        "K12",
        "K22",
        "--set",
        "K11=1000",
        "K21=0.001",
        "K22=0.001",
        "--range",
        "10",
        "1000",
        "0.001",
        "0.001",
        "--grid",
        "2",
        "--out",
        str(out),
        *FAST,
    ]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    for name in summary["files"]:
        assert (out / name).is_file(), name
    smap = StabilityMap.load(out / "stability_map")
    np.testing.assert_allclose(smap.x, [10.0, 1000.0])
    assert smap.stable[0].tolist() == [True, False]  # K12 = 1000 grows (test_linear.py)
    assert LinearisedLoop.load(out / "linearised").t.size == 3
    assert TimingSweep.load(out / "sweep_motor_tau").parameter == "motor_tau"
    assert "wrote" in capsys.readouterr().out


def test_stability_bad_input(tmp_path, capsys):
    base = ["stability", "--out", str(tmp_path / "x"), *FAST, "--no-sweeps"]
    assert main([*base, "--controller", "no-such"]) == 2
    assert "no-such" in capsys.readouterr().err
    assert main([*base, "--set", "K11=nan"]) == 2
    assert "K11=nan" in capsys.readouterr().err
    assert main([*base, "--gains", "K11", "K99"]) == 2
    assert "K99" in capsys.readouterr().err
    assert main([*base, "--t", "9"]) == 2
    assert "within the run" in capsys.readouterr().err


def test_help_shows_every_default():
    """Issue 11: the README's eigenvalue range came from another --points than the default."""
    import argparse
    import re

    from cobot_design.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    stability = sub.choices["stability"]
    for action in stability._actions:
        if action.default in (None, False, [], argparse.SUPPRESS) or action.help is None:
            continue
        text = action.help % {"default": action.default}
        assert "default" in text, (action.option_strings, text)
    assert "(default: 61)" in re.sub(r"\s+", " ", stability.format_help())


def test_stability_of_a_three_link_chain(tmp_path, capsys):
    """``--links 3``: the chain's six velocity-ratio gains, a map of two of them."""
    out = tmp_path / "chain"
    args = [
        "stability",
        "--links",
        "3",
        "--gains",
        "K13",
        "K23",
        "--grid",
        "2",
        "--range",
        "0.008",
        "0.8",
        "0.0005",
        "0.05",
        "--out",
        str(out),
        "--no-sweeps",
        *FAST,
    ]
    assert main(args) == 0
    smap = StabilityMap.load(out / "stability_map")
    assert smap.gain_names == ("K11", "K12", "K13", "K21", "K22", "K23")
    assert smap.names == ("K13", "K23") and smap.stable.shape == (2, 2)
    lin = LinearisedLoop.load(out / "linearised")
    assert lin.t.size == 3 and np.all(np.isfinite(lin.growth_rate))
    assert "wrote" in capsys.readouterr().out
    assert main([*args[:1], "--links", "1", *args[3:]]) == 2  # (--links 1)
    assert "argument --links: must be 2 to 8 links" in capsys.readouterr().err


def test_stability_from_a_settings_file_equals_its_preset(tmp_path, capsys):
    """``--settings FILE`` runs the analysis of the settings it holds: here the prototype
    preset saved as TOML gives the numbers of ``--sensing prototype``."""
    from cobot_design.simulation.settings import preset, save_settings

    toml = save_settings(preset("prototype"), tmp_path / "proto.toml")
    base = ["stability", *FAST, "--no-sweeps", "--grid", "1"]
    assert main([*base, "--sensing", "prototype", "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--settings", str(toml), "--out", str(tmp_path / "b")]) == 0
    a = LinearisedLoop.load(tmp_path / "a" / "linearised")
    b = LinearisedLoop.load(tmp_path / "b" / "linearised")
    np.testing.assert_array_equal(a.eigenvalues, b.eigenvalues)
    default = tmp_path / "d"
    assert main([*base, "--out", str(default)]) == 0  # the default is the prototype
    d = LinearisedLoop.load(default / "linearised")
    np.testing.assert_array_equal(a.eigenvalues, d.eigenvalues)
    assert json.loads((default / "summary.json").read_text())["sensing"] == "prototype"
    ideal = tmp_path / "c"
    assert main([*base, "--sensing", "ideal", "--out", str(ideal)]) == 0  # another loop
    c = LinearisedLoop.load(ideal / "linearised")
    assert not np.array_equal(a.eigenvalues, c.eigenvalues)
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["settings"] == str(toml)
    capsys.readouterr()
    assert main([*base, "--sensing", "ideal", "--settings", "ideal", "--out", str(ideal)]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[timing]\nTs = 1e-3\n")
    assert main([*base, "--settings", str(bad), "--out", str(tmp_path / "d")]) == 2
    assert "unknown key 'Ts' in [timing]" in capsys.readouterr().err


def test_stability_of_controllers_without_K11_K21(tmp_path, capsys):
    # the map's default gains were K11 K21 for every controller: `--controller cartesian`
    # (one gain, k_R) failed with "unknown gain 'K11'" though no gain was named
    out = tmp_path / "cart"
    base = ["stability", *FAST, "--no-sweeps", "--grid", "1"]
    assert main([*base, "--controller", "cartesian", "--out", str(out)]) == 0
    assert "no map (cartesian has fewer than two gains)" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stability_map"] is None and not (out / "stability_map.npz").exists()
    assert LinearisedLoop.load(out / "linearised").t.size == 3


def test_stability_map_defaults_to_the_controllers_first_two_gains(tmp_path):
    out = tmp_path / "classical"
    base = ["stability", *FAST, "--no-sweeps", "--grid", "1"]
    assert main([*base, "--controller", "classical", "--out", str(out)]) == 0
    assert StabilityMap.load(out / "stability_map").names == ("G_V1", "G_V2")
