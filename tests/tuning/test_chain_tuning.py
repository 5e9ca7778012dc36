"""Tuning a three-link chain: scenarios that carry a chain, a problem and a short tune.

The tune is short (2 scenarios of 2 s, a budget of 50 runs) and starts from gains ten
times the chain controller's defaults: the check is that the tuning tools run end to
end on a chain and improve on the start (strictly), not a figure of merit.
"""

import numpy as np
import pytest

from cobot_design.params import ChainParams
from cobot_design.tuning import (
    Requirements,
    Scenario,
    ScenarioSet,
    TuningProblem,
    gain_variables,
    tune,
)
from cobot_design.tuning.problem import run_scenario

CHAIN_GAINS = ("K11", "K12", "K13", "K21", "K22", "K23")


def test_a_scenario_carries_a_chain():
    s = Scenario("c", "ellipse", links=3, t_f=2.0)
    robot = s.robot()
    assert isinstance(robot, ChainParams) and robot.n_links == 3
    assert s.to_dict()["links"] == 3 and Scenario.from_dict(s.to_dict()) == s
    assert "links" not in Scenario("p", "ellipse").to_dict()  # N = 2 dicts unchanged
    assert s.with_("links", 2).robot().n_links == 2
    with pytest.raises(ValueError, match="takes none"):
        Scenario("c", "ellipse", links=3, params={"m1": 0.5})
    with pytest.raises(ValueError, match="links must be >= 2"):
        Scenario("c", "ellipse", links=1)
    with pytest.raises(ValueError, match="is a chain of 3 links"):
        s.value_of("m1")
    assert ScenarioSet.grid(s, seed=[0, 1]).links == {3}


def test_problem_takes_the_chain_layout_and_refuses_mixed_sets():
    chain = ScenarioSet([Scenario("c", "ellipse", links=3, t_f=1.0)])
    k11 = gain_variables(("K11",), [0.08], [(1e-3, 1.0)])
    p = TuningProblem("velocity-ratio", gain_variables(("K13",), [0.08], [(1e-3, 1.0)]), chain)
    assert p.gain_names == CHAIN_GAINS
    assert np.array_equal(p.expand([[0.5]])[0], [[0.08, 0.08, 0.5, 0.005, 0.005, 0.005]])
    with pytest.raises(ValueError, match="K13"):  # not a gain of the 2-link layout
        TuningProblem(
            "velocity-ratio",
            k11,
            ScenarioSet([Scenario("p", "ellipse", t_f=1.0)]),
            fixed_gains={"K13": 0.1},
        )
    two = ScenarioSet([Scenario("p", "ellipse", t_f=1.0, seed=3)])
    with pytest.raises(ValueError, match=r"mix robots of \[2, 3\] links"):
        TuningProblem("velocity-ratio", k11, chain, held_out=two)
    from cobot_design.tuning import DesignVariable

    with pytest.raises(ValueError, match="chains of 3 links"):
        TuningProblem(
            "velocity-ratio", (DesignVariable("m1", 0.1, 1.0, 0.5, kind="param"),), chain
        )


def test_run_scenario_simulates_the_chain():
    s = Scenario("c", "ellipse", links=3, t_f=1.0, sensing="ideal")
    g = [0.08, 0.08, 0.08, 0.005, 0.005, 0.005]
    out = run_scenario(
        {"scenario": s.to_dict(), "controller": "velocity-ratio", "gains": [g], "log_every": 100}
    )
    assert out[0]["status"] == "ok" and out[0]["max_gear_residual"] < 1e-8
    with pytest.raises(ValueError, match="no robot parameter overrides"):
        run_scenario(
            {
                "scenario": s.to_dict(),
                "controller": "velocity-ratio",
                "gains": [g],
                "params": [{"m1": 0.5}],
                "log_every": 100,
            }
        )


def test_tuning_a_chain_runs_end_to_end_and_improves_on_its_start():
    train = ScenarioSet.grid(
        Scenario("t", "ellipse", links=3, human="noisy-leader", t_f=2.0), seed=[0, 1]
    )
    start = [0.8, 0.8, 0.8, 0.05, 0.05, 0.05]  # ten times the chain's defaults
    bounds = [(1e-3, 5.0)] * 3 + [(1e-4, 1.0)] * 3
    req = Requirements(w_uncovered=0.0, w_incomplete=0.0)  # 2 s cannot finish the path
    problem = TuningProblem(
        "velocity-ratio", gain_variables(CHAIN_GAINS, start, bounds), train, requirements=req
    )
    res = tune(problem, "coordinate", budget=50, seed=0, options={"n_grid": 3})
    assert res.n_simulations <= 50
    assert res.fun0 == problem.evaluate(problem.x0).objective[0]
    assert np.isfinite(res.fun) and res.fun < res.fun0, (res.fun0, res.fun)
    assert res.fun == problem.evaluate(res.x).objective[0]


def test_a_tuning_file_takes_a_chain():
    from cobot_design.tuning.config import parse_config

    cfg = parse_config(
        {
            "controller": "velocity-ratio",
            "budget": 10,
            "variables": {"K13": {"lower": 1e-3, "upper": 20.0, "start": 0.08}},
            "train": {"base": {"path": "ellipse", "t_f": 1.0, "links": 3, "seed": 1}},
            # held out: another path (the noise-free leader's seed alone would not be)
            "held_out": {"base": {"path": "circle", "t_f": 1.0, "links": 3, "seed": 2}},
        }
    )
    problem = cfg.to_problem()
    assert problem.gain_names == CHAIN_GAINS and problem.train.links == {3}
