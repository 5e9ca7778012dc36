"""``cobot-design tune`` and the ``--gains-file`` option of the other commands."""

import json

import pytest

from cobot_design.cli import main

VR = {"K11": 1.25, "K12": 1.43, "K21": 0.003, "K22": 0.054}


@pytest.fixture
def gains_file(tmp_path):
    path = tmp_path / "gains.json"
    path.write_text(json.dumps({"controller": "velocity-ratio", "gains": VR, "cost": 0.3}))
    return path


def test_simulate_runs_the_gains_file_controller_with_its_gains(gains_file, tmp_path, capsys):
    out = tmp_path / "sim"
    rc = main(["simulate", "--gains-file", str(gains_file), "--gain", "K11=2.0", "--t-f", "0.2",
               "--no-plots", "--out", str(out)])  # fmt: skip
    assert rc == 0
    meta = json.loads((out / "result.json").read_text())["metadata"]
    assert meta["controller"] == "velocity-ratio"
    assert meta["gain_names"] == ["K11", "K12", "K21", "K22"]
    assert meta["gains"] == pytest.approx([2.0, 1.43, 0.003, 0.054])  # --gain overrides


def test_export_c_takes_the_gains_file(gains_file, tmp_path, capsys):
    rc = main(["export-c", "--gains-file", str(gains_file), "--out", str(tmp_path / "c"),
               "--no-example", "--no-estimator"])  # fmt: skip
    assert rc == 0
    assert "K11=1.25, K12=1.43, K21=0.003, K22=0.054" in capsys.readouterr().out


@pytest.mark.parametrize("command", [
    ["simulate", "--t-f", "0.2", "--no-plots"],
    ["export-c", "--no-example"],
    ["stability", "--no-sweeps"],
])  # fmt: skip
def test_a_different_controller_is_refused_naming_both(command, gains_file, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main([*command, "--gains-file", str(gains_file), "--controller", "cartesian",
               "--out", str(out)])  # fmt: skip
    assert rc == 2
    err = capsys.readouterr().err
    assert "'velocity-ratio'" in err and "'cartesian'" in err
    assert not out.exists()


@pytest.mark.parametrize("command", [["simulate", "--no-plots"], ["export-c"]])
def test_unknown_gain_names_are_refused_naming_them(command, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"controller": "velocity-ratio", "gains": {"K11": 1, "Kx": 2}}))
    rc = main([*command, "--gains-file", str(bad), "--out", str(tmp_path / "out")])
    assert rc == 2
    assert "['Kx']" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_export_c_refuses_gains_and_gains_file_together(gains_file, tmp_path, capsys):
    rc = main(["export-c", "--gains-file", str(gains_file), "--gains", "paper:circle",
               "--out", str(tmp_path / "c")])  # fmt: skip
    assert rc == 2 and "not both" in capsys.readouterr().err


def test_reproduce_refuses_a_controller_it_does_not_compare(tmp_path, capsys):
    f = tmp_path / "g.json"
    f.write_text(json.dumps({"controller": "hold-ratio", "gains": {}}))
    rc = main(["reproduce", "--gains-file", str(f), "--out", str(tmp_path / "r")])
    assert rc == 2 and "not compared in reproduce" in capsys.readouterr().err
