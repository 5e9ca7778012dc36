"""``cobot-design tune`` and the ``--gains-file`` option of the other commands."""

import json
import math

import pytest

from cobot_design.cli import main
from tests._tiny_tune import TINY, finished_tiny_run, tiny_tune

VR = {"K11": 1.25, "K12": 1.43, "K21": 0.003, "K22": 0.054}


@pytest.fixture
def gains_file(tmp_path):
    path = tmp_path / "gains.json"
    path.write_text(json.dumps({"controller": "velocity-ratio", "gains": VR, "cost": 0.3}))
    return path


def test_simulate_runs_the_gains_file_controller_with_its_gains(gains_file, tmp_path, capsys):
    out = tmp_path / "sim"
    rc = main(
        [
            "simulate",
            "--gains-file",
            str(gains_file),
            "--gain",
            "K11=2.0",
            "--t-f",
            "0.2",
            "--no-plots",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    meta = json.loads((out / "result.json").read_text())["metadata"]
    assert meta["controller"] == "velocity-ratio"
    assert meta["gain_names"] == ["K11", "K12", "K21", "K22"]
    assert meta["gains"] == pytest.approx([2.0, 1.43, 0.003, 0.054])  # --gain overrides


def test_export_c_takes_the_gains_file(gains_file, tmp_path, capsys):
    rc = main(
        [
            "export-c",
            "--gains-file",
            str(gains_file),
            "--out",
            str(tmp_path / "c"),
            "--no-example",
            "--no-estimator",
        ]
    )
    assert rc == 0
    assert "K11=1.25, K12=1.43, K21=0.003, K22=0.054" in capsys.readouterr().out


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "--t-f", "0.2", "--no-plots"],
        ["export-c", "--no-example"],
        ["stability", "--no-sweeps"],
    ],
)
def test_a_different_controller_is_refused_naming_both(command, gains_file, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(
        [*command, "--gains-file", str(gains_file), "--controller", "cartesian", "--out", str(out)]
    )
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
    rc = main(
        [
            "export-c",
            "--gains-file",
            str(gains_file),
            "--gains",
            "paper:circle",
            "--out",
            str(tmp_path / "c"),
        ]
    )
    assert rc == 2 and "not both" in capsys.readouterr().err


def test_reproduce_refuses_a_controller_it_does_not_compare(tmp_path, capsys):
    f = tmp_path / "g.json"
    f.write_text(json.dumps({"controller": "hold-ratio", "gains": {}}))
    rc = main(["reproduce", "--gains-file", str(f), "--out", str(tmp_path / "r")])
    assert rc == 2 and "not compared in reproduce" in capsys.readouterr().err


# -- cobot-design tune ----------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    return finished_tiny_run(tmp_path_factory.mktemp("tune"))


def test_the_progress_lines_name_the_set_the_choice_is_made_on(tmp_path, capsys):
    # TINY has no [validation]: the log said "choosing on the validation set", then
    # the selection "chosen on training (no validation set)"
    config, out = tmp_path / "tune.toml", tmp_path / "out"
    config.write_text(tiny_tune(budget=7, t_f=0.3))
    assert main(["tune", "--config", str(config), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "choosing on the training set (no validation set)" in err
    assert "choosing on the validation set" not in err


def test_a_replay_stopped_by_a_mismatch_leaves_the_checkpoint_whole(tmp_path, capsys, monkeypatch):
    # the replay's checkpoints rewrote the file with the iterations replayed so far,
    # so the mismatch at iteration 3 had cut a finished run's record down to 2
    import cobot_design.tuning.methods as methods

    config, out = finished_tiny_run(tmp_path)
    before = (out / "checkpoint.json").read_bytes()
    real, calls = methods.same_points, []

    def diverging(a, b, bounds):
        calls.append(1)
        return len(calls) < 3 and real(a, b, bounds)

    monkeypatch.setattr(methods, "same_points", diverging)
    args = ["tune", "--config", str(config), "--out", str(out), "--no-progress", "--resume"]
    assert main(args) == 2
    assert "does not match iteration 3" in capsys.readouterr().err
    assert (out / "checkpoint.json").read_bytes() == before


def test_resume_refuses_another_budget_for_a_method_that_plans_by_it(tmp_path, capsys):
    config, out = tmp_path / "tune.toml", tmp_path / "out"
    config.write_text(tiny_tune(budget=13, t_f=0.3))
    args = ["tune", "--config", str(config), "--out", str(out), "--no-progress"]
    assert main([*args, "--method", "coordinate", "--budget", "24"]) == 0
    capsys.readouterr()
    before = (out / "checkpoint.json").read_bytes()
    assert main([*args, "--method", "coordinate", "--budget", "36", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "'coordinate' plans its search from its budget" in err and "--budget 24" in err
    assert (out / "checkpoint.json").read_bytes() == before


def test_tune_writes_every_output(tiny_run, tmp_path, capsys):
    from cobot_design.cli._tune import OUTPUTS
    from cobot_design.tuning.gains_file import load_gains_file

    config, out = tiny_run
    for name in (*OUTPUTS, "checkpoint.json"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob(".*.tmp"))
    ctrl, gains = load_gains_file(out / "gains.json")
    data = json.loads((out / "gains.json").read_text())
    assert ctrl == "velocity-ratio" and set(gains) == {"K11", "K21"}
    assert data["method"] == "cma" and data["cost"] <= data["cost0"]
    assert data["n_simulations"] <= 13
    hist = json.loads((out / "history.json").read_text())["result"]["history"]
    val = json.loads((out / "validation.json").read_text())
    assert set(val["sets"]) == {"tuned", "start", "paper", "retuned"}
    # every row says which gains it runs (the start design's were unnamed)
    assert set(val["sources"]) == set(val["sets"])
    # (every gain the row runs: K12 and K22 are the law's defaults, not tuned in TINY)
    from cobot_design.control.registry import get_controller

    k12, k22 = (get_controller("velocity-ratio").gain_vector(None)[i] for i in (1, 3))
    rest = f"K12={k12:.4g}, K21=0.005, K22={k22:.4g}"
    assert val["sources"]["start"] == (
        "the search's start design (the [variables] start values), law velocity-ratio: "
        f"K11=0.0752, {rest}"
    )
    assert val["sources"]["paper"] == (
        f"the paper's K11, K21 of velocity-ratio for the circle (Sect. 3.1.1): K11=0.0752, {rest}"
    )
    assert val["sources"]["tuned"].startswith(
        "the chosen design (best of the cma search), law velocity-ratio: K11="
    )
    for label, sets in val["sets"].items():
        assert set(sets) == {"train", "test"}, label  # no [validation] in TINY
        assert [r["scenario"] for r in sets["test"]["scenarios"]] == ["held_out"]
    assert val["sets"]["start"]["train"]["objective"] == pytest.approx(data["cost0"])
    # without a validation set the choice is made on training: the search's best
    sel = val["selection"]
    assert sel["set"] == "train" and sel["label"] == "best" and sel["start_beaten"]
    assert hist and hist[-1]["best_fun"] == pytest.approx(data["cost"])
    assert data["test_cost"] == val["sets"]["tuned"]["test"]["aggregate"]
    assert val["fragility"]["n_scenarios"] == 1
    assert len(val["fragility"]["perturbations"]) == 2 * 4  # two gains, +-1 %, +-5 %
    assert val["sensitivity"]["gradient_kind"] in ("ad", "fd")
    assert (out / "convergence.png").read_bytes()[:4] == b"\x89PNG"
    # the tuned gains run through simulate --gains-file
    rc = main(
        [
            "simulate",
            "--gains-file",
            str(out / "gains.json"),
            "--t-f",
            "0.2",
            "--no-plots",
            "--out",
            str(tmp_path / "sim"),
        ]
    )
    assert rc == 0


def test_a_law_the_paper_lacks_gets_no_paper_row_but_the_papers_gains_named(tmp_path):
    # the report had a "paper" row for velocity-ratio-no-omega-startup, a law the paper
    # does not have, without saying which gains it ran
    from cobot_design.cli._tune_rows import reference_candidates as _reference_candidates
    from cobot_design.tuning.config import load_config

    config = tmp_path / "tune.toml"
    config.write_text(TINY.replace('"velocity-ratio"', '"velocity-ratio-no-omega-startup"', 1))
    refs = _reference_candidates(load_config(config))
    assert "paper" not in refs and "paper-gains" in refs
    x, what = refs["paper-gains"]
    assert x == [0.0752, 0.005]
    assert what == (
        "the paper's K11, K21 of velocity-ratio for the circle (Sect. 3.1.1), run with "
        "velocity-ratio-no-omega-startup (a law the paper does not have)"
    )
    config.write_text(TINY.replace('"velocity-ratio"', '"velocity-ratio-as-printed"', 1))
    assert "paper" in _reference_candidates(load_config(config))  # Eq. 10 as printed


def test_the_report_table_says_what_each_row_is():
    from cobot_design.tuning.validation import ValidationReport

    row = {"aggregate": 1.0, "objective": 1.0, "task_completed_rate": 1.0}
    row["task_completed_rate_by_path"] = {"circle": 1.0}
    rep = ValidationReport(
        names=("K11",),
        candidates={"start": [1.0], "other": [2.0]},
        sets={"start": {"test": row}, "other": {"test": row}},
        sources={"start": "the search's start design: K11=1"},
    )
    lines = rep.table().splitlines()
    assert len(lines) == 3 and lines[2] == "       start: the search's start design: K11=1"
    assert rep.to_dict()["sources"] == {"start": "the search's start design: K11=1"}


def test_tune_refuses_an_output_folder_that_holds_a_run(tiny_run, capsys):
    config, out = tiny_run
    before = (out / "gains.json").read_bytes()
    assert main(["tune", "--config", str(config), "--out", str(out)]) == 2
    assert "already holds a tuning run" in capsys.readouterr().err
    assert (out / "gains.json").read_bytes() == before


def test_interrupt_leaves_a_checkpoint_and_resume_ends_where_a_full_run_does(
    tiny_run, tmp_path, monkeypatch, capsys
):
    from cobot_design.tuning.problem import TuningProblem

    config, full = tiny_run
    real = TuningProblem.evaluate
    calls = []

    def interrupted(self, *a, **k):
        calls.append(1)
        if len(calls) == 2:  # during the second iteration
            raise KeyboardInterrupt
        return real(self, *a, **k)

    out = tmp_path / "out"
    monkeypatch.setattr(TuningProblem, "evaluate", interrupted)
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 130
    assert "--resume" in capsys.readouterr().err
    ck = json.loads((out / "checkpoint.json").read_text())
    assert ck["iteration"] == 1 and len(ck["states"]["velocity-ratio"]["iterations"]) == 1
    assert not (out / "gains.json").exists()
    monkeypatch.setattr(TuningProblem, "evaluate", real)
    rc = main(["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"])
    assert rc == 0
    assert "1 recorded iterations are replayed" in capsys.readouterr().err
    resumed = json.loads((out / "gains.json").read_text())
    assert resumed["gains"] == json.loads((full / "gains.json").read_text())["gains"]


def test_resume_refuses_a_changed_config_or_a_missing_checkpoint(tiny_run, tmp_path, capsys):
    config, out = tiny_run
    changed = tmp_path / "changed.toml"
    changed.write_text(TINY.replace("start = 0.0752", "start = 0.08"))
    before = (out / "checkpoint.json").read_bytes()
    assert main(["tune", "--config", str(changed), "--out", str(out), "--resume"]) == 2
    assert "differs from the one of" in capsys.readouterr().err
    assert (out / "checkpoint.json").read_bytes() == before
    assert (
        main(
            [
                "tune",
                "--config",
                str(config),
                "--out",
                str(out),
                "--resume",
                "--method",
                "coordinate",
            ]
        )
        == 2
    )
    capsys.readouterr()
    assert main(["tune", "--config", str(config), "--out", str(tmp_path / "new"), "--resume"]) == 2
    assert "no checkpoint" in capsys.readouterr().err


VALIDATION = """
[validation]
base = { path = "circle", t_f = 1.0, human = "noisy-leader", seed = 3 }
"""
STRUCTURES = 'structures = ["velocity-ratio", "velocity-ratio-no-omega"]\n'


def test_resume_refuses_other_validation_scenarios_or_structures(tmp_path, capsys):
    config = tmp_path / "tune.toml"
    config.write_text(TINY + VALIDATION)
    out = tmp_path / "out"
    args = ["--out", str(out), "--budget", "2", "--no-progress"]
    assert main(["tune", "--config", str(config), *args]) == 0
    capsys.readouterr()
    for text in (
        TINY + VALIDATION.replace("seed = 3", "seed = 4"),
        STRUCTURES + TINY + VALIDATION,
    ):
        config.write_text(text)
        assert main(["tune", "--config", str(config), *args, "--resume"]) == 2
        assert "differs from the one of" in capsys.readouterr().err


def test_the_start_is_written_with_one_line_when_the_search_cannot_beat_it(tmp_path, capsys):
    """A budget of one evaluation: the search's best is the start, which is written."""
    config = tmp_path / "tune.toml"
    config.write_text(TINY + VALIDATION)
    out = tmp_path / "out"
    args = ["--config", str(config), "--out", str(out), "--budget", "1", "--no-progress"]
    assert main(["tune", *args]) == 0
    stdout = capsys.readouterr().out
    lines = [x for x in stdout.splitlines() if "did not beat the start" in x]
    assert len(lines) == 1
    assert lines[0].startswith("the search did not beat the start design on validation")
    val = json.loads((out / "validation.json").read_text())
    sel = val["selection"]
    assert sel["set"] == "validation" and sel["label"] == "start"
    assert sel["start_beaten"] is False and sel["message"] == lines[0]
    data = json.loads((out / "gains.json").read_text())
    assert data["gains"] == {"K11": 0.0752, "K21": 0.005} and data["start_beaten"] is False
    for label, sets in val["sets"].items():
        assert set(sets) == {"train", "validation", "test"}, label
    assert "fragility on the test set" in stdout
    assert set(val["fragility"]["worst"]) == {"1%", "5%"}


def test_structures_are_tuned_on_budget_shares_and_chosen_on_validation_only(tmp_path, capsys):
    runs = {}
    for test_seed in (2, 5):  # another test set: the same choice (the test set chooses nothing)
        config = tmp_path / f"tune{test_seed}.toml"
        text = STRUCTURES + TINY.replace("budget = 13", "budget = 16") + VALIDATION
        config.write_text(
            text.replace('reference = "path", seed = 2', f'reference = "path", seed = {test_seed}')
        )
        out = tmp_path / f"out{test_seed}"
        assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
        stdout = capsys.readouterr().out
        runs[test_seed] = (
            json.loads((out / "gains.json").read_text()),
            json.loads((out / "validation.json").read_text()),
            stdout,
        )
    (gains, val, stdout), (gains5, val5, _) = runs[2], runs[5]
    assert val["budget"]["per_structure"] == {"velocity-ratio": 8, "velocity-ratio-no-omega": 8}
    assert all(n <= 8 for n in val["budget"]["n_simulations"].values())
    assert "split in equal shares over 2 structures" in stdout
    sel = val["selection"]
    cands = sel["candidates"]
    assert {c["structure"] for c in cands} == {"velocity-ratio", "velocity-ratio-no-omega"}
    best = min(cands, key=lambda c: c["objective"])
    assert (sel["structure"], sel["x"]) == (best["structure"], best["x"])
    assert gains["controller"] == sel["structure"]
    assert sel["structure_message"] in stdout and f"structure {sel['structure']} chosen" in stdout
    start = next(c for c in cands if c["structure"] == "velocity-ratio" and c["start"])
    assert best["objective"] <= start["objective"]
    assert val5["selection"] == sel and gains5["gains"] == gains["gains"]
    assert val5["sets"]["tuned"]["test"] != val["sets"]["tuned"]["test"]  # the test did change


def test_resume_with_structures_ends_where_a_full_run_does(tmp_path, monkeypatch, capsys):
    from cobot_design.tuning.problem import TuningProblem

    config = tmp_path / "tune.toml"
    config.write_text(STRUCTURES + TINY.replace("budget = 13", "budget = 16") + VALIDATION)
    full, out = tmp_path / "full", tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(full), "--no-progress"]) == 0
    real = TuningProblem.evaluate
    seen = []

    def interrupted(self, *a, **k):
        seen.append(self.controller)
        if self.controller == "velocity-ratio-no-omega":  # the second structure's search
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(TuningProblem, "evaluate", interrupted)
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 130
    ck = json.loads((out / "checkpoint.json").read_text())
    # the first structure's search is done; the second's first iteration never finished
    assert set(ck["states"]) == {"velocity-ratio"} and ck["structure"] == "velocity-ratio"
    assert len(ck["states"]["velocity-ratio"]["iterations"]) == 2
    monkeypatch.setattr(TuningProblem, "evaluate", real)
    capsys.readouterr()
    rc = main(["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"])
    assert rc == 0
    assert "resuming velocity-ratio:" in capsys.readouterr().err
    a = json.loads((out / "validation.json").read_text())["selection"]
    b = json.loads((full / "validation.json").read_text())["selection"]
    assert a == b
    assert (out / "gains.json").read_text().replace(str(out), "") == (
        full / "gains.json"
    ).read_text().replace(str(full), "")


def test_a_design_of_robot_parameters_only_reports_no_fragility(tmp_path, capsys):
    config = tmp_path / "tune.toml"
    text = TINY.replace(
        "[variables.K11]\nlower = 1e-3\nupper = 20.0\nstart = 0.0752\n"
        "[variables.K21]\nlower = 1e-4\nupper = 2.0\nstart = 0.005\n",
        '[variables.r_s]\nlower = 0.006\nupper = 0.009\nstart = 0.0075\nscale = "linear"\n'
        'kind = "param"\n',
    )
    assert "r_s" in text and "K11" not in text
    config.write_text(text)
    out = tmp_path / "out"
    args = ["--config", str(config), "--out", str(out), "--budget", "1", "--no-progress"]
    assert main(["tune", *args]) == 0
    assert "fragility: no gains among the design variables" in capsys.readouterr().out
    assert json.loads((out / "validation.json").read_text())["fragility"] is None


def test_the_test_set_is_simulated_only_after_the_choice(tmp_path, monkeypatch, capsys):
    import cobot_design.tuning.selection as selection
    from cobot_design.tuning.problem import TuningProblem

    config = tmp_path / "tune.toml"
    config.write_text(STRUCTURES + TINY.replace("budget = 13", "budget = 16") + VALIDATION)
    events = []
    real_eval, real_select = TuningProblem.evaluate, selection.select

    def spy(self, X, scenarios=None, engine=None):
        events.append({s.name for s in (self.train if scenarios is None else scenarios)})
        return real_eval(self, X, scenarios, engine=engine)

    def spy_select(*a, **k):
        out = real_select(*a, **k)
        events.append("chosen")
        return out

    monkeypatch.setattr(TuningProblem, "evaluate", spy)
    monkeypatch.setattr(selection, "select", spy_select)
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    chosen = events.index("chosen")
    assert all(e != {"held_out"} for e in events[:chosen])  # TINY's test scenario
    assert {"validation"} in events[:chosen] and {"held_out"} in events[chosen:]


def test_a_budget_too_small_for_every_structure_exits_2_before_any_search(tmp_path, capsys):
    config = tmp_path / "tune.toml"
    config.write_text(STRUCTURES + TINY + VALIDATION)
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--budget", "1"]) == 2
    err = capsys.readouterr().err
    assert "split over 2 structures leaves 0 runs" in err and "at least 2" in err
    assert not out.exists()


def test_print_example_round_trips_through_load_config(tmp_path, capsys):
    from cobot_design.tuning.config import EXAMPLE_CONFIG, load_config

    assert main(["tune", "--print-example"]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "tune.toml"
    path.write_text(text)
    assert load_config(path).digest() == load_config(EXAMPLE_CONFIG).digest()


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: "colour = 'red'\n" + t, "unknown key(s) ['colour']"),
        (lambda t: t.replace("seed = 1 }", "seed = 1 }\nscenarios = []"), "non-empty array"),
        (lambda t: t.replace("start = 0.0752", "start = 30.0"), "outside its bounds"),
    ],
)
def test_bad_configs_exit_2_and_write_nothing(tmp_path, capsys, edit, match):
    config = tmp_path / "bad.toml"
    config.write_text(edit(TINY))
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
    assert not out.exists()


def test_unreachable_scheduler_exits_2_and_writes_nothing(tmp_path, capsys):
    config = tmp_path / "tune.toml"
    config.write_text(TINY)
    out = tmp_path / "out"
    rc = main(
        ["tune", "--config", str(config), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9"]
    )
    assert rc == 2
    assert "'tcp://127.0.0.1:9' cannot be reached" in capsys.readouterr().err
    assert not out.exists()


def test_tune_needs_config_and_out(capsys):
    assert main(["tune"]) == 2
    assert "--config TOML and --out DIR are required" in capsys.readouterr().err


def test_a_budget_below_one_evaluation_exits_2_and_writes_nothing(tmp_path, capsys):
    config = tmp_path / "tune.toml"
    config.write_text(TINY.replace("[held_out]", "[train.grid]\nseed = [1, 3]\n[held_out]"))
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--budget", "1"]) == 2
    assert "below one evaluation" in capsys.readouterr().err
    assert not out.exists()


def test_interrupts_before_a_checkpoint_or_during_validation_exit_130(
    tmp_path, monkeypatch, capsys
):
    import cobot_design.tuning as tuning
    from cobot_design.tuning.problem import TuningProblem

    config = tmp_path / "tune.toml"
    config.write_text(TINY)
    real = TuningProblem.evaluate

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(TuningProblem, "evaluate", interrupt)  # before any iteration
    first = tmp_path / "first"
    args = ["--config", str(config), "--budget", "1", "--no-progress"]
    assert main(["tune", *args, "--out", str(first)]) == 130
    assert "checkpoint: none (no iteration finished)" in capsys.readouterr().err
    assert not (first / "checkpoint.json").exists()
    monkeypatch.setattr(TuningProblem, "evaluate", real)
    monkeypatch.setattr(tuning, "validate", interrupt)  # after the search
    later = tmp_path / "later"
    assert main(["tune", *args, "--out", str(later)]) == 130
    assert "interrupted after the search" in capsys.readouterr().err
    assert (later / "checkpoint.json").is_file() and not (later / "gains.json").exists()


def test_a_runtime_error_of_the_method_exits_2_naming_it(tmp_path, monkeypatch, capsys):
    import cobot_design.tuning as tuning

    def no_compiler(*a, **k):
        raise RuntimeError("no C compiler found")

    monkeypatch.setattr(tuning, "tune", no_compiler)
    config = tmp_path / "tune.toml"
    config.write_text(TINY)
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 2
    assert "method 'cma': no C compiler found" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())  # nothing written


def test_gains_file_holds_the_fixed_gains_and_the_tuned_robot_parameters(tmp_path, capsys):
    config = tmp_path / "tune.toml"
    config.write_text(
        TINY.replace(
            "[train]",
            "[variables.r_s]\nlower = 0.006\nupper = 0.009\nstart = 0.0075\n"
            'scale = "linear"\nkind = "param"\n[fixed_gains]\nK12 = 1.5\n[train]',
        )
    )
    out = tmp_path / "out"
    args = ["--config", str(config), "--out", str(out), "--budget", "1", "--no-progress"]
    assert main(["tune", *args]) == 0
    data = json.loads((out / "gains.json").read_text())
    assert data["gains"]["K12"] == 1.5 and set(data["gains"]) == {"K11", "K21", "K12"}
    assert "r_s" not in data["gains"] and data["params"] == {"r_s": 0.0075}
    assert data["robot"]["kind"] == "cobot" and data["robot"]["params"]["r_s"] == 0.0075
    assert data["provenance"]["scenarios"]["train"]["names"] == ["train"]


def test_reproduce_gains_files_apply_to_both_experiments_or_per_experiment(tmp_path):
    from cobot_design.cli._reproduce import _gains_files

    plain = tmp_path / "vr.json"
    plain.write_text(json.dumps({"controller": "velocity-ratio", "gains": VR}))
    per = tmp_path / "cart.json"
    per.write_text(
        json.dumps(
            {
                "controller": "cartesian",
                "gains": {"k_R": 30.0},
                "experiments": {"ellipse": {"k_R": 40.0}},
            }
        )
    )
    out = _gains_files([str(plain), str(per)], ("circle", "ellipse"))
    assert out["circle"] == {"velocity-ratio": VR, "cartesian": {"k_R": 30.0}}
    assert out["ellipse"] == {"velocity-ratio": VR, "cartesian": {"k_R": 40.0}}
    again = tmp_path / "vr2.json"
    again.write_text(plain.read_text())
    with pytest.raises(ValueError, match="both hold gains of 'velocity-ratio'"):
        _gains_files([str(plain), str(again)], ("circle",))


def test_resume_of_a_finished_gradient_run_keeps_its_history(tmp_path, capsys):
    """A finished gradient run resumed with no budget left returned an empty history:
    the convergence plot then failed after gains/history/validation were rewritten."""
    config = tmp_path / "tune.toml"
    config.write_text(TINY.replace('method = "cma"', 'method = "gradient"'))
    out = tmp_path / "out"
    args = ["tune", "--config", str(config), "--out", str(out), "--no-progress"]
    assert main(args) == 0
    first = json.loads((out / "history.json").read_text())["result"]
    assert first["history"]
    assert main([*args, "--resume"]) == 0, capsys.readouterr().err
    again = json.loads((out / "history.json").read_text())["result"]
    assert [h["best_x"] for h in again["history"]] == [h["best_x"] for h in first["history"]]
    assert again["x"] == first["x"] and again["n_simulations"] == first["n_simulations"]


def test_outputs_are_untouched_when_the_figures_cannot_be_drawn(
    tiny_run, tmp_path, monkeypatch, capsys
):
    import shutil

    from cobot_design.tuning import convergence

    config, full = tiny_run
    out = tmp_path / "out"
    shutil.copytree(full, out)
    outputs = ("gains.json", "history.json", "validation.json", "convergence.png")
    before = {f: (out / f).read_bytes() for f in outputs}

    def broken(*a, **k):
        raise ValueError("history 'cma' is empty")

    monkeypatch.setattr(convergence, "plot_convergence", broken)
    rc = main(["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"])
    assert rc == 2 and "is empty" in capsys.readouterr().err
    assert {f: (out / f).read_bytes() for f in outputs} == before  # the checkpoint moves on


@pytest.mark.parametrize("fail", [KeyboardInterrupt, OSError(28, "No space left on device")])
def test_an_interrupt_or_a_full_disk_while_writing_keeps_the_previous_set(
    tiny_run, tmp_path, monkeypatch, capsys, fail
):
    """Before, gains.json and validation.json were replaced and then the figures failed:
    a mixed set of two runs, or a partial one."""
    import shutil

    import cobot_design.cli._tune as tune_cli

    config, full = tiny_run
    out = tmp_path / "out"
    shutil.copytree(full, out)
    outputs = ("gains.json", "history.json", "validation.json", "convergence.png")
    before = {f: (out / f).read_bytes() for f in outputs}
    real = tune_cli._save_png

    def save_png(fig, path):
        if path.name == "sensitivity.png":  # the last file: every other one is written
            raise fail
        return real(fig, path)

    monkeypatch.setattr(tune_cli, "_save_png", save_png)
    args = ["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"]
    rc = main([*args, "--budget", "8"])
    assert rc == (130 if fail is KeyboardInterrupt else 2)
    assert {f: (out / f).read_bytes() for f in outputs} == before
    assert not [p for p in out.iterdir() if p.name.startswith(("INCOMPLETE", ".cobot"))]


def test_a_second_tune_into_a_folder_in_use_is_refused(tiny_run, tmp_path, capsys):
    import os

    from cobot_design.cli._output import LOCK

    config, _ = tiny_run
    out = tmp_path / "busy"
    out.mkdir()
    (out / LOCK).write_text(f"{os.getppid()} tune\n")  # a running process's
    rc = main(["tune", "--config", str(config), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and f"in use by cobot-design tune (process {os.getppid()})" in err
    assert sorted(p.name for p in out.iterdir()) == [LOCK]


def _rewrite_checkpoint(path, edit):
    """Edit a checkpoint as a forger who can read the key (the same user) would: signed
    again, the checksum recomputed; what is left to catch it is the replay's checks."""
    from cobot_design.cli._checkpoint import load_key, sign
    from cobot_design.cli._tune import _checksum

    ck = json.loads(path.read_text())
    edit(ck)
    ck = sign(ck, load_key())
    ck["checksum"] = _checksum(ck)
    path.write_text(json.dumps(ck))


def test_a_forged_checkpoint_value_does_not_reach_the_gains_file(tiny_run, tmp_path, capsys):
    """A recorded f set to -1e6 ended as "cost": -1000000.0 in gains.json, exit 0; a
    middle record forged (checksum recomputed) is re-simulated and replaced, the run
    ends as the honest one."""
    import shutil

    config, full = tiny_run
    out = tmp_path / "out"
    shutil.copytree(full, out)
    honest = json.loads((full / "gains.json").read_text())

    def forge(ck):
        for state in ck["states"].values():
            middle = state["iterations"][len(state["iterations"]) // 2]
            middle["f"][0] = -1e6

    _rewrite_checkpoint(out / "checkpoint.json", forge)
    args = ["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "warning:" in err and "-1e+06 but re-simulates to" in err and "checkpoint.json" in err
    data = json.loads((out / "gains.json").read_text())
    assert data["cost"] == honest["cost"] and data["gains"] == honest["gains"]
    hist = json.loads((out / "history.json").read_text())["result"]["history"]
    assert min(h["best_fun"] for h in hist) > 0
    assert math.isfinite(honest["cost"]) and honest["cost"] > 0


def test_an_edited_or_old_checkpoint_is_refused_naming_it(tiny_run, tmp_path, capsys):
    import shutil

    config, full = tiny_run
    args = ["tune", "--config", str(config), "--resume", "--no-progress", "--out"]
    out = tmp_path / "edited"
    shutil.copytree(full, out)
    ck = out / "checkpoint.json"
    ck.write_text(ck.read_text().replace('"f": [', '"f": [-1000000.0, ', 1))
    before = (out / "gains.json").read_bytes()
    assert main([*args, str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{ck} does not match its checksum" in err and len(err.strip().splitlines()) == 1
    assert (out / "gains.json").read_bytes() == before
    data = json.loads(ck.read_text())
    data["version"] = 2
    del data["checksum"]
    ck.write_text(json.dumps(data))
    assert main([*args, str(out)]) == 2
    assert "written by another version" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda st: st.update(iterations={"a": 1}), "iterations must be a list"),
        (lambda st: st["iterations"][0].update(X="[[1, 2]]"), "iterations[0].X must be"),
        (lambda st: st["iterations"][1]["X"].append([1.0]), "iterations[1].X[6] must be a list"),
        (lambda st: st["iterations"][1].update(f=[1.0]), "iterations[1].f must be a list of 6"),
        (lambda st: st["iterations"][0]["f"].__setitem__(0, True), "iterations[0].f[0] must"),
        (lambda st: st.update(elapsed_s=-5), "elapsed_s must be a finite number >= 0"),
    ],
)
def test_malformed_checkpoint_fields_are_one_line_naming_the_field(
    tiny_run, tmp_path, capsys, edit, field
):
    """Before: TypeError, KeyError and IndexError tracebacks (6 cases)."""
    import shutil

    config, full = tiny_run
    out = tmp_path / "out"
    shutil.copytree(full, out)

    def apply(ck):
        for state in ck["states"].values():
            edit(state)

    _rewrite_checkpoint(out / "checkpoint.json", apply)
    args = ["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and err.count("error:") == 1, err
    line = err.splitlines()[-1]
    assert f"--resume: {out / 'checkpoint.json'} ('velocity-ratio'): resume state: {field}" in line


CHAIN = """
controller = "velocity-ratio"
method = "cma"
budget = 4
[variables.K13]
lower = 1e-3
upper = 20.0
start = 0.08
[train]
base = { path = "PATH", t_f = 1.0, links = 3, sensing = "ideal" }
[held_out]
base = { path = "PATH", t_f = 1.0, links = 3, human = "pusher", sensing = "ideal" }
"""


@pytest.mark.parametrize("path", ["ellipse", "waypoints"])
def test_a_three_link_tune_runs_from_the_command_line_to_its_gains_file(path, tmp_path, capsys):
    """Before: a preset path failed after the search in the reference candidates
    (KeyError 'K13'); a waypoint path lost the search's result when saving the gains."""
    from cobot_design.params import example_chain
    from cobot_design.tuning.gains_file import read_gains_file, robot_hash

    if path == "waypoints":
        wp = tmp_path / "wp.csv"
        wp.write_text("0.30,0.10\n0.35,0.15\n0.40,0.10\n0.35,0.05\n")
        path = str(wp)
    config = tmp_path / "tune.toml"
    config.write_text(CHAIN.replace("PATH", path))
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 0
    gf = read_gains_file(out / "gains.json")
    assert gf.n_links == 3 and set(gf.gains) == {"K13"} and gf.robot == example_chain(3)
    data = json.loads((out / "gains.json").read_text())
    assert data["robot"]["hash"] == robot_hash(example_chain(3))
    prov = data["provenance"]
    assert prov["links"] == 3 and prov["sensing"] == ["ideal"] and prov["version"]
    assert prov["scenarios"]["test"]["scenarios"][0]["human"] == "pusher"
    val = json.loads((out / "validation.json").read_text())
    assert set(val["sets"]) == {"tuned", "start"}  # no 2-link reference gains
    held = val["sets"]["tuned"]["test"]
    assert prov["figures"]["test"] == {
        "cost": held["aggregate"],
        "task_completed_rate": held["task_completed_rate"],
    }
    sim = tmp_path / "sim"  # the file's robot, a 3-link chain, runs
    args = ["simulate", "--gains-file", str(out / "gains.json"), "--path", path]
    assert main([*args, "--t-f", "0.1", "--no-plots", "--out", str(sim)]) == 0
    meta = json.loads((sim / "result.json").read_text())["metadata"]
    assert len(meta["gain_names"]) == 6 and meta["gains"][2] == gf.gains["K13"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--tls-ca", "ca.pem"], "--tls-cert FILE is required"),
        (["--tls-ca", "nope.pem", "--tls-cert", "nope.pem"], "--tls-ca 'nope.pem': not a file"),
        (["--tls-ca", "CERT", "--tls-cert", "CERT"], "TLS settings apply to a Dask scheduler"),
        (["--scheduler", "tls://127.0.0.1:9"], "a tls:// address needs TLS settings"),
    ],
)
def test_tls_options_are_checked_before_any_work(tiny_run, tmp_path, capsys, extra, message):
    pytest.importorskip("distributed", reason="distributed is not installed")
    config, _ = tiny_run
    cert = tmp_path / "cert.pem"
    cert.write_text("not checked before the scheduler is named\n")
    extra = [str(cert) if a == "CERT" else a for a in extra]
    out = tmp_path / "out"
    rc = main(["tune", "--config", str(config), "--out", str(out), "--no-progress", *extra])
    assert rc == 2 and message in capsys.readouterr().err
    assert not out.exists()


def test_a_config_file_cannot_name_a_tls_scheduler(tmp_path, capsys):
    config = tmp_path / "tune.toml"
    config.write_text(TINY.replace('method = "cma"', 'method = "cma"\nscheduler = "tls://h:1"'))
    rc = main(["tune", "--config", str(config), "--out", str(tmp_path / "o"), "--no-progress"])
    assert rc == 2 and "cannot name a remote scheduler" in capsys.readouterr().err


def test_a_budget_refused_by_the_method_is_one_line_without_a_progress_bar(tmp_path, capsys):
    # the progress bar was drawn (twice) before the method refused the budget
    cfg = tmp_path / "small.toml"
    cfg.write_text(
        'controller = "velocity-ratio-no-omega-startup"\nmethod = "coordinate"\n'
        'budget = 3\nscheduler = "threads:1"\n'
        "[variables.K11]\nlower = 0.1\nupper = 10.0\nstart = 1.0\n"
        '[[train.scenarios]]\nname = "c"\npath = "circle"\nt_f = 0.05\n'
        '[[validation.scenarios]]\nname = "v"\npath = "ellipse"\nt_f = 0.05\n'
        '[[test.scenarios]]\nname = "t"\npath = "circle"\nhuman = "pusher"\nt_f = 0.05\n'
    )
    assert main(["tune", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    # what a terminal shows: each line's text after its last carriage return
    shown = [ln.rsplit("\r", 1)[-1].strip() for ln in err.split("\n")]
    shown = [ln for ln in shown if ln]
    assert len(shown) == 1, repr(err)
    assert shown[0].startswith(
        "cobot-design tune: error: budget 3 is too small for the coordinate"
    )


def test_the_progress_bar_leaves_no_thread_running_into_interpreter_exit():
    # tqdm started its daemon TMonitor for every bar (disabled ones too, --no-progress),
    # still alive when the interpreter finalized: the suspect of the soak's one abort
    # ("PyThreadState_Get ... finalizing", -6 at exit)
    import threading

    from cobot_design.cli._tune import _bar

    before = set(threading.enumerate())
    for enabled in (False, True):
        bar = _bar(10, 0, enabled)
        bar.update(1)
        bar.close()
    assert [t.name for t in set(threading.enumerate()) - before] == []


def test_a_planted_marker_link_is_refused_before_any_run(tmp_path, capsys):
    # OutputDir's checks ran only when the outputs were written, after the whole search
    config = tmp_path / "tune.toml"
    config.write_text(TINY)
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("mine")
    (out / "INCOMPLETE").symlink_to(victim)
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-progress"]) == 2
    assert "INCOMPLETE' is a symbolic link" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["INCOMPLETE"]  # no checkpoint
    assert victim.read_text() == "mine"


def test_an_empty_out_is_refused(tmp_path, capsys, monkeypatch):
    # it was "." and the five outputs and the checkpoint went into the current folder
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tune.toml").write_text(TINY)
    assert main(["tune", "--config", "tune.toml", "--out", "", "--no-progress"]) == 2
    assert capsys.readouterr().err == "cobot-design tune: error: --out must not be empty\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tune.toml"]


def test_a_checkpoint_state_of_another_problem_is_refused_naming_the_file(
    tiny_run, tmp_path, capsys
):
    # "the resume state belongs to a different problem ..." named no file (the attack's
    # fingerprint = 2.5 with a recomputed checksum)
    import shutil

    config, out = tiny_run
    mine = tmp_path / "out"
    shutil.copytree(out, mine)
    for name in ("gains.json", "history.json", "validation.json"):
        (mine / name).unlink()

    def edit(ck):
        next(iter(ck["states"].values()))["fingerprint"] = "0" * 64

    _rewrite_checkpoint(mine / "checkpoint.json", edit)
    args = ["tune", "--config", str(config), "--out", str(mine), "--resume", "--no-progress"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"--resume: {mine / 'checkpoint.json'}" in err
    assert "the resume state belongs to a different problem" in err
