"""Resume states read back from a checkpoint: checked fields, re-simulated incumbents,
replayed points compared to a tolerance (another BLAS kernel)."""

import copy
import json
import math

import numpy as np
import pytest

from cobot_design.tuning import (
    Requirements,
    ResumeStateWarning,
    Scenario,
    ScenarioSet,
    TuningProblem,
    gain_variables,
    tune,
)
from cobot_design.tuning._resume import POINT_RTOL, same_points, value_vector

NAMES = ("K11", "K21")
BOUNDS = [(1e-3, 20.0), (1e-4, 2.0)]
START = [0.0752, 0.005]


@pytest.fixture(scope="module")
def problem():
    train = ScenarioSet.grid(Scenario("t", "circle", human="noisy-leader", t_f=1.0), seed=[0, 1])
    req = Requirements(w_uncovered=0.0, w_incomplete=0.0)
    return TuningProblem(
        "velocity-ratio", gain_variables(NAMES, START, BOUNDS), train, requirements=req
    )


METHODS = [("cma", {"popsize": 4}, 30), ("coordinate", {"n_grid": 3}, 30), ("racing", {}, 40)]


@pytest.fixture(scope="module")
def runs(problem):
    """Each method's uninterrupted result and its resume state (as a checkpoint holds it)."""
    out = {}
    for method, options, budget in METHODS:
        state: dict = {}
        res = tune(problem, method, budget=budget, seed=3, options=options, state=state)
        out[method] = (res, json.loads(json.dumps(state)))
    return out


def _again(problem, method, state):
    options, budget = next((o, b) for m, o, b in METHODS if m == method)
    return tune(problem, method, budget=budget, seed=3, options=options, state=state)


@pytest.mark.parametrize("method", ["cma", "coordinate"])
def test_a_forged_middle_value_is_replaced_by_its_resimulation(problem, runs, method):
    """A recorded f set to -1e6 was the result's objective (or made the replay diverge)."""
    full, state = runs[method]
    forged = copy.deepcopy(state)
    mid = forged["iterations"][len(forged["iterations"]) // 2]
    mid["f"][0] = -1e6
    with pytest.warns(ResumeStateWarning, match="-1e\\+06 but re-simulates to"):
        res = _again(problem, method, forged)
    assert res.fun == full.fun and np.array_equal(res.x, full.x)
    assert [h["best_fun"] for h in res.history] == [h["best_fun"] for h in full.history]
    assert min(h["best_fun"] for h in res.history) > 0
    assert forged["iterations"] == state["iterations"]  # the record holds the true value


def test_a_forged_racing_cost_is_replaced_by_its_resimulation(problem, runs):
    full, state = runs["racing"]
    forged = copy.deepcopy(state)
    gens = forged["iterations"]
    # a generation that improved the incumbent: its batches hold the winner's full set;
    # every recorded cost of the winner zeroed (one zero alone leaves a CVaR of the
    # worst scenario unchanged when it was not the worst)
    improved = [
        i
        for i in range(1, len(full.history))
        if full.history[i]["best_fun"] < full.history[i - 1]["best_fun"]
    ]
    i = improved[0]
    for call in gens[i]["calls"]:
        if full.history[i]["best_x"] in call["X"]:
            call["c"][call["X"].index(full.history[i]["best_x"])] = [0.0] * len(call["s"])
    with pytest.warns(ResumeStateWarning, match="re-simulates to"):
        res = _again(problem, "racing", forged)
    assert res.fun == full.fun and np.array_equal(res.x, full.x)
    assert forged["iterations"] == state["iterations"]


def test_a_forged_gradient_best_is_re_simulated(problem):
    pytest.importorskip("casadi")
    state: dict = {}
    tune(problem, "gradient", budget=12, state=state, options={"maxiter": 2})
    forged = json.loads(json.dumps(state))
    forged["best_fun"] = -1e6
    with pytest.warns(ResumeStateWarning, match="the best point"):
        res = tune(problem, "gradient", budget=18, state=forged, options={"maxiter": 2})
    assert res.fun == problem.evaluate(res.x).objective[0] > 0


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda s: s.update(iterations="abc"), "iterations must be a list"),
        (lambda s: s["iterations"].__setitem__(1, 5), r"iterations\[1\] must be an object"),
        (lambda s: s["iterations"][1].pop("X"), r"iterations\[1\]\.X must be a non-empty"),
        (lambda s: s["iterations"][1]["X"][0].__setitem__(1, "a"), r"iterations\[1\]\.X\[0\]"),
        (lambda s: s["iterations"][1]["f"].pop(), r"iterations\[1\]\.f must be a list of"),
        (lambda s: s["iterations"][1]["f"].__setitem__(0, "x"), r"iterations\[1\]\.f\[0\]"),
        (lambda s: s.update(elapsed_s="soon"), "elapsed_s must be a finite number"),
    ],
)
def test_malformed_fields_are_refused_naming_them(problem, runs, edit, field):
    """Before: TypeError, KeyError or IndexError tracebacks from inside the replay."""
    state = copy.deepcopy(runs["cma"][1])
    edit(state)
    with pytest.raises(ValueError, match=f"^resume state: {field}"):
        _again(problem, "cma", state)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda c: c.update(s=[99]), r"calls\[0\]\.s must be a non-empty list of scenario"),
        (lambda c: c.update(c=[[-1.0] * len(c["s"])] * len(c["X"])), r"calls\[0\]\.c\[0\]\[0\]"),
    ],
)
def test_malformed_racing_fields_are_refused_naming_them(problem, runs, edit, field):
    state = copy.deepcopy(runs["racing"][1])
    edit(state["iterations"][0]["calls"][0])
    with pytest.raises(ValueError, match=f"^resume state: iterations\\[0\\]\\.{field}"):
        _again(problem, "racing", state)


@pytest.mark.parametrize("method", ["cma", "racing"])
def test_points_that_differ_in_their_last_bits_are_replayed(problem, runs, method):
    """A checkpoint written under OPENBLAS_CORETYPE=Prescott was refused under the
    default kernel ("resume state does not match iteration 3"): CMA-ES asked points
    5e-18 of the range away. A point further than POINT_RTOL is still refused."""
    full, state = runs[method]

    def points(s):
        if method == "cma":
            return [it["X"] for it in s["iterations"]]
        return [c["X"] for g in s["iterations"] for c in g["calls"]]

    near = copy.deepcopy(state)
    for X in points(near)[1:]:
        for row in X:
            row[0] *= 1 + 1e-15
    res = _again(problem, method, near)
    assert np.allclose(res.x, full.x, rtol=1e-12) and res.fun == pytest.approx(full.fun, rel=1e-12)
    far = copy.deepcopy(state)
    row = points(far)[1][0]
    row[0] += 10 * POINT_RTOL * (BOUNDS[0][1] - BOUNDS[0][0])
    with pytest.raises(ValueError, match="does not match"):
        _again(problem, method, far)


def test_helpers():
    b = [(0.0, 1.0), (0.0, 10.0)]
    a = np.array([[0.5, 5.0]])
    assert same_points(a, a + [[1e-8, 1e-7]], b)
    assert not same_points(a, a + [[1e-6, 0.0]], b)
    assert not same_points(a, np.vstack([a, a]), b)
    assert value_vector("f", [1.0, None], 2).tolist() == [1.0, math.inf]
    with pytest.raises(ValueError, match=r"f\[0\] must be one of 1 non-negative"):
        value_vector("f", [-1.0], 1, nonnegative=True)
    with pytest.raises(ValueError, match=r"f\[0\]"):
        value_vector("f", [True], 1)


def test_a_state_that_is_not_a_dict_is_refused(problem):
    with pytest.raises(ValueError, match="state must be a dict"):
        tune(problem, "cma", budget=30, state=[1, 2])
