import json

from cobot_design.cli import main
from cobot_design.simulation import SimulationResult


def test_simulate_defaults_write_result_and_plots(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--out", str(out), "--t-f", "2"]) == 0
    text = capsys.readouterr().out
    assert "hold-ratio on circle with leader" in text
    for name in ("result.npz", "result.json", "path.png", "motor.png", "residual.png"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "result.json").read_text())
    assert meta["metadata"]["controller"] == "hold-ratio"
    assert SimulationResult.load(out / "result").t[-1] == 2.0


def test_simulate_options(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["simulate", "--path", "ellipse", "--controller", "proportional-ratio",
                 "--human", "pusher", "--sensors", "encoder", "--counts", "4096",
                 "--gain", "k_p=3", "--t-f", "1", "--no-plots", "--out", str(out)]) == 0
    r = SimulationResult.load(out / "result")
    assert r.metadata["gains"] == [3.0] and r.metadata["sensors"]["counts_per_rev"] == 4096
    assert not (out / "path.png").exists()


def test_simulate_bad_input(tmp_path, capsys):
    assert main(["simulate", "--human", "robot", "--out", str(tmp_path)]) == 2
    assert "unknown human model 'robot'" in capsys.readouterr().err
    assert main(["simulate", "--T-s", "0", "--out", str(tmp_path)]) == 2
    assert "argument --T-s: must be positive" in capsys.readouterr().err
    assert main(["simulate", "--gain", "k_p", "--out", str(tmp_path)]) == 2
    assert "--gain must be NAME=VALUE" in capsys.readouterr().err
