import json

import numpy as np
import pytest

from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO as PAPER
from cobot_design.tuning import (
    DesignVariable,
    Scenario,
    ScenarioSet,
    TuningProblem,
    gain_variables,
    validate,
)
from cobot_design.tuning.validation import fragility

NAMES = ("K11", "K12", "K21", "K22")
BOUNDS = [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2


def test_validate_reports_the_three_sets_per_candidate():
    train = ScenarioSet.grid(Scenario("t", "circle", human="noisy-leader", t_f=1.0), seed=[0, 1])
    held = ScenarioSet([Scenario("h", "ellipse", human="noisy-leader", seed=9, t_f=1.0)])
    val = ScenarioSet([Scenario("v", "circle", human="noisy-pusher", seed=7, t_f=1.0)])
    p = TuningProblem(
        "velocity-ratio",
        gain_variables(NAMES, PAPER["circle"], BOUNDS),
        train,
        held,
        validation=val,
    )
    other = dict(zip(NAMES, [0.3, 0.3, 0.02, 0.02], strict=True))
    cands = {"paper": PAPER["circle"], "other": other}
    rep = validate(p, cands)
    d = json.loads(json.dumps(rep.to_dict(), allow_nan=False))
    assert set(d["sets"]) == {"paper", "other"}
    for label in cands:
        assert set(d["sets"][label]) == {"train", "validation", "test"}
        tr = d["sets"][label]["train"]
        assert tr["n_scenarios"] == 2 and len(tr["scenarios"]) == 2
        assert 0.0 <= tr["task_completed_rate"] <= 1.0
        assert set(d["sets"][label]["test"]["task_completed_rate_by_path"]) == {"ellipse"}
        assert [r["scenario"] for r in d["sets"][label]["validation"]["scenarios"]] == ["v"]
    ev = p.evaluate(np.array([PAPER["circle"], [0.3, 0.3, 0.02, 0.02]]), p.held_out)
    assert d["sets"]["other"]["test"]["aggregate"] == ev.aggregate[1]
    assert d["sets"]["paper"]["test"]["scenarios"][0]["cost"] == ev.costs[0, 0]
    row = d["sets"]["paper"]["test"]["scenarios"][0]
    # one word per meaning (issue 23): every row read 'completed': None next to task_completed
    assert "completed" not in row and isinstance(row["end_reached"], bool)
    assert row["task_completed"] == bool(ev.task_completed[0, 0])
    assert "paper" in rep.table()
    with pytest.raises(ValueError, match="'bad'.*3 values"):
        validate(p, {"bad": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match=r"missing \['K22'\]"):
        validate(p, {"bad": dict(zip(NAMES[:3], [1.0, 2.0, 3.0], strict=True))})


def test_fragility_scales_one_gain_at_a_time_both_signs():
    train = ScenarioSet([Scenario("t", "circle", human="noisy-leader", seed=1, t_f=1.0)])
    test = ScenarioSet.grid(Scenario("te", "circle", human="noisy-leader", t_f=1.0), seed=[2, 3])
    variables = (
        DesignVariable("K11", 1e-3, 20.0, 0.5),
        DesignVariable("K21", 1e-4, 2.0, 0.02),
        DesignVariable("r_s", 0.006, 0.009, 0.0075, scale="linear", kind="param"),
    )
    p = TuningProblem("velocity-ratio", variables, train, test)
    x = np.array([0.5, 0.02, 0.0075])
    f = fragility(p, x, steps=(0.01, 0.05))
    assert f["n_scenarios"] == 2 and f["steps"] == [0.01, 0.05]
    pert = f["perturbations"]
    assert [(q["variable"], q["relative"]) for q in pert] == [
        (n, r) for n in ("K11", "K21") for r in (0.01, -0.01, 0.05, -0.05)
    ]  # the robot parameter is not a gain
    ev = p.evaluate(np.array([x, [0.5 * 0.95, 0.02, 0.0075]]), test)
    assert f["base"]["aggregate"] == ev.aggregate[0]
    k = [(q["variable"], q["relative"]) for q in pert].index(("K11", -0.05))
    assert pert[k]["value"] == pytest.approx(0.475)
    assert pert[k]["aggregate"] == ev.aggregate[1]
    assert pert[k]["d_aggregate"] == pytest.approx(ev.aggregate[1] - ev.aggregate[0])
    assert (
        pert[k]["d_task_completed_rate"] == ev.task_completed_rate[1] - ev.task_completed_rate[0]
    )
    worst = f["worst"]["5%"]
    five = [q for q in pert if abs(q["relative"]) == 0.05]
    assert worst["d_aggregate"] == max(q["d_aggregate"] for q in five)
    assert worst["d_task_completed_rate"] == min(q["d_task_completed_rate"] for q in five)
    with pytest.raises(ValueError, match="steps"):
        fragility(p, x, steps=(1.5,))
