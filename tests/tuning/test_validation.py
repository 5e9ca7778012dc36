import json

import numpy as np
import pytest

from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO as PAPER
from cobot_design.tuning import Scenario, ScenarioSet, TuningProblem, gain_variables, validate

NAMES = ("K11", "K12", "K21", "K22")
BOUNDS = [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2


def test_validate_reports_both_sets_per_candidate():
    train = ScenarioSet.grid(Scenario("t", "circle", human="noisy-leader", t_f=1.0), seed=[0, 1])
    held = ScenarioSet([Scenario("h", "ellipse", human="noisy-leader", seed=9, t_f=1.0)])
    p = TuningProblem(
        "velocity-ratio", gain_variables(NAMES, PAPER["circle"], BOUNDS), train, held
    )
    other = dict(zip(NAMES, [0.3, 0.3, 0.02, 0.02], strict=True))
    cands = {"paper": PAPER["circle"], "other": other}
    rep = validate(p, cands)
    d = json.loads(json.dumps(rep.to_dict(), allow_nan=False))
    assert set(d["sets"]) == {"paper", "other"}
    for label in cands:
        assert set(d["sets"][label]) == {"train", "held_out"}
        tr = d["sets"][label]["train"]
        assert tr["n_scenarios"] == 2 and len(tr["scenarios"]) == 2
        assert 0.0 <= tr["completion_rate"] <= 1.0
        assert set(d["sets"][label]["held_out"]["completion_rate_by_path"]) == {"ellipse"}
    ev = p.evaluate(np.array([PAPER["circle"], [0.3, 0.3, 0.02, 0.02]]), p.held_out)
    assert d["sets"]["other"]["held_out"]["aggregate"] == ev.aggregate[1]
    assert d["sets"]["paper"]["held_out"]["scenarios"][0]["cost"] == ev.costs[0, 0]
    assert "paper" in rep.table()
    with pytest.raises(ValueError, match="'bad'.*3 values"):
        validate(p, {"bad": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match=r"missing \['K22'\]"):
        validate(p, {"bad": dict(zip(NAMES[:3], [1.0, 2.0, 3.0], strict=True))})
