"""Checking a scenario's AD gradient against central differences of its surrogate.

derivations/smooth_run_cost.md section 10: on the shipped example's training set one
scenario's straight-through gradient grew to 1e9-1e10 (its linearised loop unstable
while the arm rests at the path's end) at a surrogate cost of 5; its first 25 s
reproduce the growth (1e4-1e5 per unit of K against central differences of a few).
"""

import numpy as np
import pytest

from cobot_design.tuning import Requirements, Scenario
from cobot_design.tuning.config import EXAMPLE_CONFIG, load_config
from cobot_design.tuning.scenario_gradient import (
    CHECK_RATIO,
    gradient_check,
    gradient_task,
    scenario_gradient,
)
from cobot_design.tuning.smooth_cost import SmoothCost

# train[operator=human=noisy-leader,reference=path,pace=0.75]#4 of the shipped example
BLOWUP = {
    "name": "blowup",
    "path": "generated:stretch:6605",
    "human": "noisy-leader",
    "human_params": {"pace": 0.75, "push_force": 0.0},
    "sensing": {"counts_per_rev": 2000, "cutoff_hz": 30.0},
    "reference": "path",
    "params": {
        "b1": 0.0009060692015324943,
        "b2": 0.0010413930191311247,
        "m1": 0.6434001860191582,
        "m2": 0.4150130853007849,
    },
    "seed": 103,
    "t_f": 25.0,
}


@pytest.fixture(scope="module")
def example():
    problem = load_config(EXAMPLE_CONFIG).to_problem()
    gains, _ = problem.expand(problem.x0[None, :])
    return problem, gains[0]


def test_a_blown_up_straight_through_gradient_is_flagged_uninformative(example):
    problem, gains = example
    scen = Scenario.from_dict(BLOWUP)
    cost = SmoothCost(problem.requirements)
    args = (scen, problem.controller, gains, problem.variables, problem.x0, cost)
    r = scenario_gradient(*args)
    assert r["n_done"] == r["n"] == 25001
    assert np.abs(r["dcost"]).max() > 1e4  # per unit of K, at a surrogate cost of ~5
    chk = gradient_check(*args, r["dcost"])
    fd = np.asarray(chk["check_fd_slopes"])
    assert np.isfinite(fd).all() and np.abs(fd).max() < 100
    assert chk["check_ad_slope"] > 1e3 * np.abs(fd).max()
    assert chk["informative"] is False


def test_a_smooth_runs_gradient_passes_and_matches_its_differences():
    scen = Scenario("c", "circle", human="leader", sensing="ideal", t_f=0.5)
    from cobot_design.control.registry import get_controller
    from cobot_design.tuning import DesignVariable

    ctrl = get_controller("velocity-ratio")
    g0 = np.asarray(ctrl.gain_vector(None), dtype=float)
    variables = [
        DesignVariable(n, v / 10, v * 10, v) for n, v in zip(ctrl.gain_names, g0, strict=True)
    ]
    cost = SmoothCost(Requirements())
    task = {
        "scenario": scen.to_dict(),
        "controller": "velocity-ratio",
        "gains": g0.tolist(),
        "variables": [v.to_dict() for v in variables],
        "x": g0.tolist(),
        "requirements": Requirements().to_dict(),
        "surrogate": {},
        "mode": "forward",
        "check": True,
    }
    r = gradient_task(task)
    assert r["informative"] is True
    # a smooth run: the differences along the gradient are its slope (truncation only)
    np.testing.assert_allclose(r["check_fd_slopes"], r["check_ad_slope"], rtol=1e-3)
    assert "informative" not in gradient_task({**task, "check": False})
    rev = gradient_task({**task, "mode": "reverse"})  # the values from the reverse runs
    np.testing.assert_allclose(rev["check_fd_slopes"], r["check_fd_slopes"], rtol=1e-9)
    args = (scen, "velocity-ratio", g0, variables, g0, cost, r["dcost"])
    # a ratio below 1 would flag every gradient; steps must fit the unit cube
    with pytest.raises(ValueError, match="ratio must be > 1"):
        gradient_check(*args, ratio=0.5)
    with pytest.raises(ValueError, match="steps must lie in"):
        gradient_check(*args, steps=(0.7,))
    assert CHECK_RATIO > 1
