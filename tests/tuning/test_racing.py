import copy
import json
import math
import re

import numpy as np
import pytest

from cobot_design.tuning import (
    Requirements,
    Scenario,
    ScenarioSet,
    ThreadEngine,
    TuningProblem,
    gain_variables,
    tune,
)
from cobot_design.tuning.racing import deciding, lower_bound
from cobot_design.tuning.variables import to_unit

NAMES = ("K11", "K12", "K21", "K22")
BOUNDS = [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2
START = [0.0752, 0.0862, 0.0050, 0.0050]  # the paper's circle gains


class Counting:
    """A thread engine that counts the runs it simulates (gain vectors x scenarios)."""

    def __init__(self, workers=1):
        self.inner = ThreadEngine(workers)
        self.workers = workers
        self.runs = 0

    def map(self, fn, items):
        self.runs += sum(len(t["gains"]) for t in items)
        return self.inner.map(fn, items)

    def close(self):
        self.inner.close()


@pytest.fixture(scope="module")
def problem():
    base = Scenario("t", "circle", human="noisy-leader", t_f=1.5)
    train = ScenarioSet.grid(base, seed=[0, 1, 2, 3])
    # short runs cannot finish the path: judge the path error and effort; CVaR of the
    # worst half, so that a few scenarios already bound the objective
    req = Requirements(w_uncovered=0.0, w_incomplete=0.0, aggregate="cvar", cvar_alpha=0.5)
    return TuningProblem(
        "velocity-ratio", gain_variables(NAMES, START, BOUNDS), train, requirements=req
    )


@pytest.mark.parametrize("budget", [4, 9, 45])
def test_budget_is_never_exceeded_and_every_run_is_counted(problem, budget):
    eng = Counting()
    res = tune(problem, "racing", budget=budget, engine=eng, seed=0)
    assert eng.runs == res.n_simulations <= budget
    assert res.n_simulations > budget - len(problem.train)  # it stops only when it must
    assert res.history[-1]["n_simulations"] == res.n_simulations


def test_result_is_scored_on_the_full_set_and_never_worse_than_the_start(problem):
    infos = []
    res = tune(problem, budget=60, seed=1, callback=infos.append)  # the default method
    assert res.method == "racing"
    full = problem.evaluate(np.vstack([res.x, problem.x0]))
    assert res.fun == full.objective[0] and res.fun0 == full.objective[1]
    assert res.fun < res.fun0  # this budget improves on the paper's gains
    assert res.nfev > res.n_simulations / len(problem.train)  # raced: more candidates
    assert all(lo <= v <= hi for v, (lo, hi) in zip(res.x, BOUNDS, strict=True))
    assert [i["best_fun"] for i in infos] == sorted((i["best_fun"] for i in infos), reverse=True)
    assert {"nfev", "n_simulations", "best_fun", "best_x", "state", "budget"} <= set(infos[0])


def test_a_start_worse_than_everything_is_still_the_floor(problem):
    res = tune(problem, "racing", budget=4, seed=0)  # only the start fits
    assert np.array_equal(res.x, problem.x0) and res.fun == res.fun0 and res.nit == 1


def test_determinism_per_seed(problem):
    a = tune(problem, "racing", budget=40, seed=3)
    b = tune(problem, "racing", budget=40, seed=3)
    c = tune(problem, "racing", budget=40, seed=4)
    strip = [{k: v for k, v in h.items() if k != "elapsed_s"} for h in a.history]
    assert np.array_equal(a.x, b.x) and a.fun == b.fun
    assert strip == [{k: v for k, v in h.items() if k != "elapsed_s"} for h in b.history]
    assert c.history[1]["nfev"] != a.history[1]["nfev"] or not np.array_equal(c.x, a.x)


def test_two_worker_threads_give_the_one_worker_result(problem):
    one = tune(problem, "racing", budget=40, seed=2, engine=ThreadEngine(1))
    eng = Counting(workers=2)
    two = tune(problem, "racing", budget=40, seed=2, engine=eng)
    assert np.array_equal(one.x, two.x) and one.fun == two.fun
    assert eng.runs == two.n_simulations == one.n_simulations


def test_resume_equals_an_uninterrupted_run(problem):
    full = tune(problem, "racing", budget=120, seed=5)

    class Stop(Exception):
        pass

    state: dict = {}

    def interrupt(info):
        if info["iteration"] == 3:
            raise Stop

    with pytest.raises(Stop):
        tune(problem, "racing", budget=120, seed=5, state=state, callback=interrupt)
    saved = json.loads(json.dumps(state))  # what a checkpoint file holds
    assert len(saved["iterations"]) == 3
    replayed = sum(len(c["X"]) * len(c["s"]) for g in saved["iterations"] for c in g["calls"])
    eng = Counting()
    resumed = tune(problem, "racing", budget=120, seed=5, state=saved, engine=eng)
    assert np.array_equal(resumed.x, full.x) and resumed.fun == full.fun
    assert resumed.nfev == full.nfev and resumed.n_simulations == full.n_simulations
    assert [h["best_fun"] for h in resumed.history] == [h["best_fun"] for h in full.history]
    # the replay re-simulates (on the whole set) each recorded candidate that became the
    # incumbent, then simulates what follows the checkpoint
    best = [h["best_fun"] for h in full.history[:3]]
    verified = sum(b < a for a, b in zip([np.inf, *best], best, strict=False))
    assert eng.runs == verified * len(problem.train) + full.n_simulations - replayed
    assert full.n_simulations > replayed
    with pytest.raises(ValueError, match="different problem, method, seed"):
        tune(problem, "racing", budget=120, seed=6, state=copy.deepcopy(saved))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"popsize": -1}, "popsize must be an integer >= 2, got -1"),
        ({"popsize": 2.5}, "popsize must be an integer >= 2, got 2.5"),
        ({"popsize": math.nan}, "popsize must be an integer >= 2, got nan"),
        ({"n_init": -3}, "n_init must be an integer >= 0, got -3"),
        ({"n_init": 1.5}, "n_init must be an integer >= 0, got 1.5"),
        ({"n_init": True}, "n_init must be an integer >= 0, got True"),
        ({"sigma0": math.nan}, r"sigma0 must lie in \(0, 1\], got nan"),
        ({"sigma0": 0.0}, r"sigma0 must lie in \(0, 1\], got 0.0"),
        ({"race": "yes"}, "race must be true or false, got 'yes'"),
        ({"paired": 1}, "paired must be true or false, got 1"),
        ({"elitist": "no"}, "elitist must be true or false, got 'no'"),
        ({"pop": 3}, r"unknown option\(s\) \['pop'\] for method 'racing'"),
    ],
)
def test_bad_options_are_refused_naming_them(problem, options, message):
    with pytest.raises(ValueError, match=message) as info:
        tune(problem, "racing", budget=8, options=options)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("aggregate", ["mean", "worst", "cvar"])
def test_lower_bound_holds_and_is_exact_on_the_full_set(aggregate):
    req = Requirements(aggregate=aggregate, cvar_alpha=0.25)
    c = np.random.default_rng(0).exponential(5.0, size=(50, 12))
    full = req.aggregate_costs(c)
    for s in range(1, 13):
        assert np.all(lower_bound(req, c[:, :s], 12) <= full + 1e-12)
    np.testing.assert_array_equal(lower_bound(req, c, 12), full)


def test_the_message_counts_the_candidates_and_cma_runs(problem):
    res = tune(problem, "racing", budget=60, seed=0)
    m = re.fullmatch(
        r"racing: (\d+) candidates, (\d+) CMA-ES run\(s\) .*, budget used", res.message
    )
    assert m and int(m[1]) == res.nfev and int(m[2]) >= 1, res.message


def test_deciding_counts_the_costs_the_aggregate_takes():
    assert deciding(Requirements(aggregate="cvar", cvar_alpha=0.25), 36) == 9
    assert deciding(Requirements(aggregate="cvar", cvar_alpha=0.25), 12) == 3
    assert deciding(Requirements(aggregate="worst"), 12) == 1
    assert deciding(Requirements(aggregate="mean"), 12) == 12


@pytest.mark.parametrize("paired", [True, False])
def test_the_paired_test_keeps_the_budget_and_the_floor(problem, paired):
    eng = Counting()
    res = tune(problem, "racing", budget=45, engine=eng, seed=0, options={"paired": paired})
    assert eng.runs == res.n_simulations <= 45
    assert res.fun <= res.fun0
    # the result is a candidate simulated on the whole set: its objective is the true one
    again = problem.evaluate(res.x).objective[0]
    assert again == pytest.approx(res.fun, rel=1e-12)


def test_the_first_cma_step_is_a_quarter_of_the_range(problem):
    # the default step (module notes: 0.1 left CMA-ES in local optima on the path-diverse
    # stand-in): the first CMA-ES generation is the one of sigma0 = 0.25, wider than 0.1's
    def first_cma_generation(options):
        state: dict = {}
        tune(problem, "racing", budget=60, seed=2, state=state, options=options)
        # iterations: the start, the space-filling candidates, then CMA-ES
        return to_unit(problem.variables, np.array(state["iterations"][2]["calls"][0]["X"]))

    default = first_cma_generation(None)
    assert np.allclose(default, first_cma_generation({"sigma0": 0.25}), rtol=0, atol=1e-12)
    narrow = first_cma_generation({"sigma0": 0.1})
    assert default.std(axis=0).mean() > 1.5 * narrow.std(axis=0).mean()


def test_a_start_better_than_the_space_filling_candidates_gets_the_local_step(
    problem, near_optimal
):
    # when no space-filling candidate beats the start, CMA-ES begins around it with the
    # local restarts' step, sigma0 / 4 (module notes); otherwise with sigma0
    def first_cma(prob):
        state: dict = {}
        hist: list = []
        tune(prob, "racing", budget=60, seed=2, state=state, callback=hist.append)
        X = to_unit(prob.variables, np.array(state["iterations"][2]["calls"][0]["X"]))
        return [h["best_fun"] for h in hist[:2]], X

    best, X_wide = first_cma(problem)
    assert best[1] < best[0]  # a space-filling candidate beats the paper's gains
    best, X_local = first_cma(near_optimal)  # a start none of them beats
    assert best[1] == best[0]
    # the same seed draws the same normal samples, so the spread follows the step
    ratio = X_local.std(axis=0).mean() / X_wide.std(axis=0).mean()
    assert ratio < 0.4, ratio


@pytest.fixture(scope="module")
def near_optimal(problem):
    """The test problem started at a design none of the space-filling candidates beats."""
    good = tune(problem, "racing", budget=120, seed=4).x
    return TuningProblem(
        "velocity-ratio",
        gain_variables(NAMES, good.tolist(), BOUNDS),
        problem.train,
        requirements=problem.requirements,
    )


@pytest.mark.parametrize(
    ("start", "elitist", "rows"),
    [
        ("near_optimal", True, 5),  # a local run: the incumbent is in every generation
        ("near_optimal", False, 6),
        ("problem", True, 6),  # a sample beat the start: the global run samples them all
    ],
)
def test_a_local_run_holds_the_incumbent_without_simulating_it(request, start, elitist, rows):
    # elitism (module notes): in a local run the incumbent is injected into every CMA-ES
    # generation and told its known full-set objective, so a generation simulates
    # popsize - 1 new design vectors, none of them the incumbent
    prob = request.getfixturevalue(start)
    state: dict = {}
    hist: list = []
    eng = Counting()
    res = tune(
        prob,
        "racing",
        budget=120,
        seed=3,
        engine=eng,
        state=state,
        options={"popsize": 6, "elitist": elitist},
        callback=hist.append,
    )
    assert eng.runs == res.n_simulations <= 120 and res.fun <= res.fun0
    assert (hist[1]["best_fun"] == hist[0]["best_fun"]) == (start == "near_optimal")
    cma_generations = state["iterations"][2:]  # after the start and the space-filling ones
    assert len(cma_generations) >= 3
    for g, before in zip(cma_generations[:3], hist[1:4], strict=True):
        X = np.array(g["calls"][0]["X"])
        assert X.shape[0] == rows
        incumbent = np.array(before["best_x"])
        assert not np.any(np.all(np.isclose(X, incumbent, rtol=1e-12, atol=0), axis=1))
