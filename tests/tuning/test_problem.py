import json

import numpy as np
import pytest

from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO as PAPER
from cobot_design.simulation import simulate
from cobot_design.tuning import (
    DesignVariable,
    Requirements,
    Scenario,
    ScenarioSet,
    TuningProblem,
    gain_variables,
)

NAMES = ("K11", "K12", "K21", "K22")
BOUNDS = [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2


def _problem(**kw):
    train = ScenarioSet(
        [
            Scenario("c", "circle", human="noisy-leader", seed=1, t_f=1.0),
            Scenario(
                "e",
                "ellipse",
                human="noisy-pusher",
                seed=2,
                reference="path",
                t_f=1.0,
                sensing={"counts_per_rev": 2000, "cutoff_hz": 30.0},
                params={"m1": 0.7},
            ),
        ]
    )
    held = ScenarioSet([Scenario("h", "circle", human="noisy-leader", seed=3, t_f=1.0)])
    return TuningProblem(
        "velocity-ratio", gain_variables(NAMES, PAPER["circle"], BOUNDS), train, held, **kw
    )


def test_evaluate_two_scenarios_two_gain_vectors_matches_direct_runs():
    p = _problem()
    X = np.array([PAPER["circle"], [0.3, 0.3, 0.02, 0.02]])
    ev = p.evaluate(X)
    assert ev.costs.shape == ev.constraints.shape == ev.task_completed.shape == (2, 2)
    assert ev.aggregate.shape == ev.objective.shape == (2,)
    assert ev.scenarios == ("c", "e") and ev.n_simulations == 4
    assert np.all(np.isfinite(ev.costs))
    json.dumps(ev.metrics, allow_nan=False)  # plain metrics, no logs
    req = p.requirements
    for i, x in enumerate(X):
        for j, s in enumerate(p.train):
            r = simulate(controller="velocity-ratio", gains=x, **s.simulate_kwargs())
            assert ev.costs[i, j] == req.run_cost(r)
            assert ev.constraints[i, j] == req.constraint(r)
            assert ev.metrics[i][j]["rms_path_error_mm"] == r.metrics["rms_path_error_mm"]
    assert ev.costs[0, 0] != ev.costs[1, 0]  # the gains reach the runs
    np.testing.assert_allclose(ev.aggregate, ev.costs.max(axis=1))  # CVaR 0.2 of 2: the worst


def test_fixed_gains_and_param_variables_reach_the_runs():
    p = _problem()
    vs = (
        DesignVariable("K11", 1e-3, 20.0, 0.0752),
        DesignVariable("K12", 1e-3, 20.0, 0.0862),
        DesignVariable("r_r", 0.02, 0.04, 0.0305, scale="linear", kind="param"),
    )
    q = TuningProblem("velocity-ratio", vs, p.train[:1], fixed_gains={"K21": 0.01})
    G, params = q.expand([[0.1, 0.2, 0.03]])
    assert G.tolist() == [[0.1, 0.2, 0.01, 0.005]] and params == [{"r_r": 0.03}]
    ev = q.evaluate([[0.1, 0.2, 0.03], [0.1, 0.2, 0.025]])
    from cobot_design.params import CobotParams

    kw = q.train[0].simulate_kwargs()
    kw["params"] = CobotParams(r_r=0.025)
    r = simulate(controller="velocity-ratio", gains=[0.1, 0.2, 0.01, 0.005], **kw)
    assert ev.metrics[1][0]["rms_path_error_mm"] == r.metrics["rms_path_error_mm"]
    assert ev.costs[0, 0] != ev.costs[1, 0]


def test_bad_problems_name_the_problem():
    p = _problem()
    with pytest.raises(ValueError, match="'nope'"):
        TuningProblem("nope", p.variables, p.train)
    with pytest.raises(ValueError, match="'G_V1'"):
        TuningProblem("velocity-ratio", (DesignVariable("G_V1", 0.1, 1, 0.5),), p.train)
    with pytest.raises(ValueError, match="empty"):
        TuningProblem("velocity-ratio", p.variables, ScenarioSet())
    with pytest.raises(ValueError, match=r"share noise seed\(s\) \[1\]"):
        TuningProblem("velocity-ratio", p.variables, p.train, p.train[:1])
    with pytest.raises(ValueError, match="shape"):
        p.evaluate([[1.0, 2.0]])
    with pytest.raises(ValueError, match="finite"):
        p.evaluate([[np.nan, 1, 1, 1]])
    with pytest.raises(ValueError, match="fixed gain 'K99'"):
        TuningProblem("velocity-ratio", p.variables, p.train, fixed_gains={"K99": 1.0})


def test_problem_dict_round_trip():
    p = _problem(requirements=Requirements(aggregate="worst"))
    q = TuningProblem.from_dict(json.loads(json.dumps(p.to_dict())))
    assert q.to_dict() == p.to_dict()
    with pytest.raises(ValueError, match="'method'"):
        TuningProblem.from_dict({**p.to_dict(), "method": "cma"})


def test_a_generation_on_one_scenario_keeps_every_worker_busy():
    # one scenario, three design vectors, two workers: two tasks (2 + 1 gain vectors),
    # and the same evaluation as one task on one worker
    from cobot_design.tuning import ThreadEngine

    p = _problem()
    one = ScenarioSet([p.train[0]])
    X = np.array([PAPER["circle"], [0.3, 0.3, 0.02, 0.02], [0.1, 0.1, 0.01, 0.01]])
    seen = []

    class Recording(ThreadEngine):
        def map(self, fn, items):
            seen.append([len(t["gains"]) for t in items])
            return super().map(fn, items)

    both = p.evaluate(X, one, Recording(workers=2))
    alone = p.evaluate(X, one, Recording(workers=1))
    assert seen == [[2, 1], [3]]
    assert both.metrics == alone.metrics
    np.testing.assert_array_equal(both.costs, alone.costs)
    # as many scenarios as workers: one task each, as before
    p.evaluate(X[:1], p.train, Recording(workers=2))
    assert seen[-1] == [1, 1]
