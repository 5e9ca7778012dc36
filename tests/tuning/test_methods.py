import copy
import json

import numpy as np
import pytest

from cobot_design.tuning import (
    Requirements,
    Scenario,
    ScenarioSet,
    TuningProblem,
    TuningResult,
    gain_variables,
    tune,
)
from cobot_design.tuning.problem import TuningProblem as _TP

NAMES = ("K11", "K12", "K21", "K22")
BOUNDS = [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2
START = [0.0752, 0.0862, 0.0050, 0.0050]  # the paper's circle gains


@pytest.fixture(scope="module")
def problem():
    train = ScenarioSet.grid(Scenario("t", "circle", human="noisy-leader", t_f=1.5), seed=[0, 1])
    # short runs cannot finish the path: judge the path error and effort only
    req = Requirements(w_uncovered=0.0, w_incomplete=0.0)
    return TuningProblem(
        "velocity-ratio", gain_variables(NAMES, START, BOUNDS), train, requirements=req
    )


@pytest.mark.parametrize(
    ("method", "options"), [("cma", {"popsize": 4}), ("coordinate", {"n_grid": 3})]
)
def test_methods_improve_on_the_start_within_budget(problem, method, options):
    infos = []
    res = tune(problem, method, budget=40, seed=0, options=options, callback=infos.append)
    assert isinstance(res, TuningResult) and res.method == method
    assert res.n_simulations <= 40 and res.n_simulations == 2 * res.nfev
    assert res.fun0 == problem.evaluate(problem.x0).objective[0]
    assert res.fun < res.fun0, (res.fun0, res.fun)
    assert res.fun == pytest.approx(problem.evaluate(res.x).objective[0], rel=0, abs=0)
    assert res.nit == len(res.history) == len(infos) >= 2
    assert [i["nfev"] for i in infos] == sorted(i["nfev"] for i in infos)
    assert {"nfev", "best_fun", "best_x", "iteration", "elapsed_s", "state"} <= set(infos[0])
    assert all(lo <= v <= hi for v, (lo, hi) in zip(res.x, BOUNDS, strict=True))
    back = TuningResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert np.array_equal(back.x, res.x) and back.history == res.history


@pytest.mark.parametrize(
    ("method", "options"), [("cma", {"popsize": 4}), ("coordinate", {"n_grid": 3})]
)
def test_resume_after_an_interruption_ends_where_an_uninterrupted_run_does(
    problem, method, options, monkeypatch
):
    full = tune(problem, method, budget=40, seed=5, options=options)

    class Stop(Exception):
        pass

    state: dict = {}

    def interrupt(info):
        if info["iteration"] == 3:
            raise Stop

    with pytest.raises(Stop):
        tune(problem, method, budget=40, seed=5, options=options, state=state, callback=interrupt)
    saved = json.loads(json.dumps(state))  # what a checkpoint file holds
    assert len(saved["iterations"]) == 3
    calls = []
    real = _TP.evaluate
    monkeypatch.setattr(
        _TP, "evaluate", lambda self, X, *a, **k: (calls.append(len(X)), real(self, X, *a, **k))[1]
    )
    resumed = tune(problem, method, budget=40, seed=5, options=options, state=saved)
    assert np.array_equal(resumed.x, full.x) and resumed.fun == full.fun
    assert resumed.nfev == full.nfev and resumed.nit == full.nit
    assert [h["best_fun"] for h in resumed.history] == [h["best_fun"] for h in full.history]
    # the replay simulates only each recorded point that became the incumbent (checked,
    # one point each), then the iterations after the checkpoint
    best = [h["best_fun"] for h in full.history[:3]]
    verified = sum(b < a for a, b in zip([np.inf, *best], best, strict=False))
    assert calls[:verified] == [1] * verified
    assert sum(calls) == verified + full.nfev - sum(len(it["X"]) for it in state["iterations"][:3])
    if method == "cma":
        assert set(saved["cma"]) >= {"mean", "sigma", "C"}
    with pytest.raises(ValueError, match="different problem, method, seed"):
        tune(problem, method, budget=40, seed=6, options=options, state=copy.deepcopy(saved))


def test_bad_calls(problem):
    with pytest.raises(ValueError, match="method"):
        tune(problem, "nelder-mead", budget=10)
    with pytest.raises(ValueError, match="budget"):
        tune(problem, "cma", budget=0)
    with pytest.raises(ValueError, match="below one evaluation"):
        tune(problem, "cma", budget=1)
    with pytest.raises(ValueError, match="too small for the coordinate"):
        tune(problem, "coordinate", budget=10)
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['pop'\]"):
        tune(problem, "cma", budget=10, options={"pop": 3})


def test_coordinate_search_spends_its_whole_budget(problem):
    # 4 variables x 3 values a round: the rounds used to be whole ones only (17 of the
    # 20 design vectors 40 runs allow); the last round is now thinned to what is left
    res = tune(problem, "coordinate", budget=40, options={"n_grid": 3})
    assert res.n_simulations == 40 and res.nfev == 20
    assert res.fun == problem.evaluate(res.x).objective[0] <= res.fun0


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"sigma0": -1}, "sigma0 must be"),
        ({"sigma0": float("nan")}, "sigma0 must be"),
        ({"popsize": 0}, "popsize must be a positive integer"),
        ({"popsize": 1}, "popsize must be >= 2"),
        ({"popsize": 2.5}, "popsize must be a positive integer"),
    ],
)
def test_cma_options_that_make_no_sense_are_refused(options, match):
    """sigma0 = -1 'succeeded', popsize = 2.5 ran 2 and 0 failed inside cma."""
    from cobot_design.tuning import DesignVariable, Scenario, ScenarioSet, TuningProblem, tune

    p = TuningProblem(
        "velocity-ratio",
        (DesignVariable("K11", 1e-3, 20.0, 0.0752),),
        ScenarioSet([Scenario("a", "circle", t_f=0.2)]),
    )
    with pytest.raises(ValueError, match=match):
        tune(p, "cma", budget=10, options=options)
