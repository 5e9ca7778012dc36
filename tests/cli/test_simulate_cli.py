import json

from cobot_design.cli import main
from cobot_design.simulation import SimulationResult
from tests.codegen._clib import needs_cc


def test_simulate_defaults_write_result_and_plots(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--out", str(out), "--t-f", "2"]) == 0
    text = capsys.readouterr().out
    # the recommended law by default; 2 s of the circle: a task not done, and said so
    assert "velocity-ratio-no-omega-startup on circle with leader: ok, task NOT completed" in text
    for name in ("result.npz", "result.json", "path.png", "motor.png", "residual.png"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "result.json").read_text())
    assert meta["metadata"]["controller"] == "velocity-ratio-no-omega-startup"
    assert SimulationResult.load(out / "result").t[-1] == 2.0


def test_simulate_options(tmp_path, capsys):
    out = tmp_path / "e"
    assert (
        main(
            [
                "simulate",
                "--path",
                "ellipse",
                "--controller",
                "proportional-ratio",
                "--human",
                "pusher",
                "--sensors",
                "encoder",
                "--counts",
                "4096",
                "--gain",
                "k_p=3",
                "--t-f",
                "1",
                "--no-plots",
                "--out",
                str(out),
            ]
        )
        == 0
    )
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


def test_simulate_settings_file_round_trip(tmp_path, capsys):
    import numpy as np

    from cobot_design.simulation.settings import load_settings, preset, settings_of

    a, b = tmp_path / "a", tmp_path / "b"
    assert (
        main(
            [
                "simulate",
                "--settings",
                "prototype",
                "--human",
                "pusher",
                "--seed",
                "3",
                "--t-f",
                "0.5",
                "--no-plots",
                "--save-settings",
                "--out",
                str(a),
            ]
        )
        == 0
    )
    saved = load_settings(a / "settings.toml")
    ra = SimulationResult.load(a / "result")
    assert saved == settings_of(ra)
    assert saved.sensing == preset("prototype").sensing and saved.human.seed == 3
    assert saved.human.name == "pusher" and saved.timing.t_f == 0.5
    # the saved settings rerun the same run; an option overrides the file
    assert (
        main(["simulate", "--settings", str(a / "settings.toml"), "--no-plots", "--out", str(b)])
        == 0
    )
    rb = SimulationResult.load(b / "result")
    assert np.array_equal(ra.q, rb.q) and np.array_equal(ra.F, rb.F)
    assert not (b / "settings.toml").exists()
    assert (
        main(
            [
                "simulate",
                "--settings",
                str(a / "settings.toml"),
                "--T-s",
                "2e-3",
                "--no-plots",
                "--out",
                str(b),
            ]
        )
        == 0
    )
    rb = SimulationResult.load(b / "result")
    assert rb.metadata["T_s"] == 2e-3 and rb.metadata["sensors"]["counts_per_rev"] == 16384


def test_simulate_bad_settings_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[timing]\nTs = 1e-3\n")
    assert main(["simulate", "--settings", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'Ts' in [timing]" in err and len(err.strip().splitlines()) == 1
    assert (
        main(["simulate", "--settings", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")])
        == 2
    )
    assert "settings file" in capsys.readouterr().err


def test_simulate_three_links_end_to_end(tmp_path, capsys):
    out = tmp_path / "three"
    assert (
        main(
            [
                "simulate",
                "--links",
                "3",
                "--path",
                "ellipse",
                "--controller",
                "velocity-ratio",
                "--redundancy",
                "manipulability",
                "--t-f",
                "3",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "velocity-ratio on ellipse with leader" in capsys.readouterr().out
    for name in (
        "result.npz",
        "result.json",
        "path.png",
        "joints.png",
        "motor.png",
        "residual.png",
        "overview.png",
    ):
        assert (out / name).is_file(), name
    r = SimulationResult.load(out / "result")
    assert r.q.shape[1] == 3 and r.w_s.shape[1] == 2 and len(r.metadata["gains"]) == 6
    assert r.metadata["params"]["type"] == "ChainParams"
    assert r.metadata["redundancy"] == "manipulability"
    assert r.metrics["max_gear_residual"] < 1e-8


def test_simulate_chain_from_a_parameter_file(tmp_path, capsys):
    from cobot_design.params import example_chain, save_params

    toml = save_params(example_chain(4), tmp_path / "chain4.toml")
    out = tmp_path / "four"
    assert (
        main(
            [
                "simulate",
                "--params",
                str(toml),
                "--path",
                "ellipse",
                "--controller",
                "cartesian",
                "--t-f",
                "1",
                "--no-plots",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    r = SimulationResult.load(out / "result")
    assert r.q.shape[1] == 4 and r.w_s.shape[1] == 3 and r.metadata["redundancy"] == "nominal"


def test_simulate_chain_bad_input(tmp_path, capsys):
    assert main(["simulate", "--links", "1", "--out", str(tmp_path / "a")]) == 2
    assert "argument --links: must be 2 to 8 links" in capsys.readouterr().err
    # 99 links was refused only when derived, with an estimate of 3.9e34 s
    assert main(["simulate", "--links", "99", "--out", str(tmp_path / "a")]) == 2
    assert "--links: must be 2 to 8 links" in capsys.readouterr().err
    assert (
        main(["simulate", "--redundancy", "nominal", "--t-f", "0.1", "--out", str(tmp_path / "b")])
        == 2
    )
    assert capsys.readouterr().err == (  # it named the library's field, not the option
        "cobot-design simulate: error: --redundancy nominal applies to chains of N > 2 links "
        "(--links N or a [chain] --params file); this robot has N = 2\n"
    )
    assert (
        main(["simulate", "--links", "3", "--params", "x.toml", "--out", str(tmp_path / "c")]) == 2
    )
    assert "not allowed with argument" in capsys.readouterr().err


def test_encoder_options_apply_to_the_settings_encoders(tmp_path, capsys):
    # --counts and --filter-hz were read only with --sensors encoder: with the prototype
    # preset's encoders (or ideal sensing) they were silently ignored
    out = tmp_path / "p"
    base = ["simulate", "--t-f", "0.05", "--no-plots", "--settings", "prototype"]
    assert main([*base, "--counts", "100", "--filter-hz", "5", "--out", str(out)]) == 0
    sensors = SimulationResult.load(out / "result").metadata["sensors"]
    assert sensors["counts_per_rev"] == 100 and sensors["velocity"] == "difference"
    assert sensors["filter"] == 5.0
    capsys.readouterr()
    for extra in (["--settings", "ideal"], ["--settings", "prototype", "--sensors", "ideal"]):
        args = ["simulate", "--t-f", "0.05", "--no-plots", "--out", str(tmp_path / "i")]
        assert main([*args, *extra, "--counts", "100"]) == 2
        err = capsys.readouterr().err
        assert "--counts 100 applies to encoder sensing" in err and len(err.splitlines()) == 1


def test_unknown_settings_preset_names_the_presets(tmp_path, capsys):
    # a mistyped preset said only "settings file 'protoype' does not exist"
    args = ["simulate", "--settings", "protoype", "--out", str(tmp_path / "o")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--settings must be a preset ['prototype', 'ideal'] or a settings file" in err
    assert "'protoype' is neither" in err


def test_a_start_off_the_path_is_pointed_out(tmp_path, capsys):
    """--start paper on the ellipse starts 80 mm off the path (Table 3 vs Eq. 12)."""
    args = ["simulate", "--path", "ellipse", "--t-f", "0.05", "--no-plots"]
    assert main([*args, "--start", "paper", "--out", str(tmp_path / "a")]) == 0
    assert "note: the initial pose is 80.0 mm from the path's start" in capsys.readouterr().out
    assert main([*args, "--start", "path", "--out", str(tmp_path / "b")]) == 0
    assert "note:" not in capsys.readouterr().out


@needs_cc
def test_simulate_sil_runs_the_exported_c_step(tmp_path, capsys):
    """--sil: the result of the C controller in the loop, equal to the plain run."""
    import numpy as np

    args = ["simulate", "--settings", "prototype", "--t-f", "0.5", "--no-plots"]
    assert main([*args, "--sil", "--out", str(tmp_path / "sil")]) == 0
    said = "  software in the loop: the controller was the exported C step, compiled"
    assert said in capsys.readouterr().out.splitlines()  # the output said nothing of it
    assert main([*args, "--out", str(tmp_path / "sim")]) == 0
    assert "software in the loop" not in capsys.readouterr().out
    sil = SimulationResult.load(tmp_path / "sil" / "result")
    sim = SimulationResult.load(tmp_path / "sim" / "result")
    assert sil.metadata["backend"] == "sil" and sim.metadata["backend"] != "sil"
    assert np.max(np.abs(sil.q - sim.q)) <= 1e-9


def test_simulate_a_generated_path_as_shipped_does_the_task(tmp_path, capsys):
    # issue 23: the defaults (ideal sensing, the path's nominal time) were not those the
    # default gains were tuned for; now the prototype's encoders and the tuner's duration
    from cobot_design.paths.generate import traversal_duration
    from cobot_design.simulation.human import HUMANS

    out = tmp_path / "g"
    args = ["simulate", "--path", "generated:segment:7", "--human", "pusher", "--no-plots"]
    assert main([*args, "--out", str(out)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == "velocity-ratio-no-omega-startup on generated:segment:7 with pusher: ok"
    meta = json.loads((out / "result.json").read_text())
    assert meta["task_completed"] is True and meta["status"] == "ok"
    assert meta["metadata"]["sensors"] == {
        "counts_per_rev": 16384,
        "velocity": "difference",
        "filter": 30.0,
    }
    want = traversal_duration("generated:segment:7", HUMANS["pusher"])
    assert abs(meta["metadata"]["t_f"] - want) < 1e-12
