r"""Racing over the training scenarios: CMA-ES candidates that pay only for what informs.

The tuning objective of a design vector is an aggregate of its ``n`` run costs (the
penalised costs of :meth:`~cobot_design.tuning.requirements.Requirements.penalised`,
aggregated by :meth:`~cobot_design.tuning.requirements.Requirements.aggregate_costs`).
Every run cost is ``>= 0`` and the aggregates (mean, worst, CVaR) do not decrease when
one cost grows, so the costs seen on a subset ``S`` of the scenarios bound the full
objective from below: the aggregate of the seen costs with the unseen ones set to zero,

.. math::

    f(x) \ge \underline f_S(x) = A\big(c_S(x), 0, \dots, 0\big)

(``sum(c_S) / n`` for the mean, ``max(c_S)`` for the worst case, the sum of the
``min(m, |S|)`` largest seen costs over ``m = ceil(alpha n)`` for CVaR; derivation:
``derivations/racing_bound.md``). A candidate whose bound reaches the best full
objective found (the incumbent) cannot win, and is not simulated further.

The method (``tune(problem, "racing", ...)``):

1. the start on the full set (so the result is never worse than the start);
2. ``n_init`` space-filling candidates (a Latin hypercube of the unit cube of the
   design variables, :func:`~cobot_design.tuning.variables.to_unit`) raced;
3. CMA-ES (the ``cma`` package, ask-tell, bounds ``[0, 1]``) from the incumbent, every
   generation raced; a raced-out candidate is told its lower bound (it is worse than
   the incumbent, which is what the ranking needs). In a local run (the first one when
   no space-filling candidate beat the start, below, and the local restarts) the
   incumbent is in every generation (elitism): injected (``cma``'s ``inject``, forced)
   and told its full-set objective, which is known, so it costs no simulation and a
   generation simulates ``popsize - 1`` new candidates. A raced-out candidate leaves the
   race as soon as its bound or paired value reaches the incumbent's objective, so near
   a good incumbent nearly every candidate is told a value just above it: the ranking
   is nearly flat and CMA-ES's mean wandered off the incumbent (the shipped example at
   3000 runs, seed 2: no improvement in the last 1130 runs, the mean's K12 between 1.6
   and 8.2); with the incumbent ranked, the mean stays by the best design (training
   objective 18.55 against 18.65 at 3000 runs, 5 seeds). Runs with the step ``sigma0``
   sample all ``popsize``: elitism in them too cost the path-diverse stand-in 3.23
   against 2.76 at 1000 runs (``docs/tuning.md``, ``derivations/racing_bound.md``
   section 6). The first step is ``sigma0``, or
   ``sigma0 / 4`` (the local restarts' step) when no space-filling candidate beat the
   start: the sample of the whole cube found nothing better, so the search begins in
   the start's neighbourhood (on the shipped example, whose start is within 2 % of
   nearly every design any method finds, the quarter-range step gave 18.88 at 1000
   runs, its quarter 18.73, NGOpt's COBYLA steps from the start 18.76, 5 seeds; on the
   path-diverse stand-in, whose start every space-filling sample beats, nothing
   changes; ``docs/tuning.md``). A restart follows when the step
   size falls below ``1e-3`` of the unit range or the incumbent did not improve for
   ``10 + 30 d / lambda`` generations: a uniformly drawn mean with the population
   doubled (IPOP) while the budget left is at least twice what the first CMA-ES run
   spent, otherwise a local one (from the incumbent, step ``sigma0 / 4``, the first
   population): a doubled population from a random start could not converge in what is
   left, a refinement of the incumbent can still pay.

A race simulates the surviving candidates on the next chunk of scenarios, all
candidates on the same scenarios in the same order (common random numbers): one
scenario at a time up to the ``m`` scenarios that decide the aggregate
(:func:`deciding`: ``ceil(alpha n)`` for CVaR), then chunks doubling from 2. A
candidate leaves the race when its lower bound reaches the incumbent's objective (it
cannot win) or, with ``paired`` and from ``m`` scenarios on, when the aggregate of its
seen costs, with the incumbent's costs standing in for the unseen ones, does (it is
not better than the incumbent on the scenarios seen so far, which are the incumbent's
most costly: a paired test, not a bound; the candidate is told the larger of the
two). The result is still only ever a candidate simulated on the whole set. The
order is a permutation drawn from the seed, re-sorted after each
generation so that the incumbent's most costly scenarios come first (the ones that
decide a CVaR or a worst case; ties keep the seeded order). A candidate reaching the
last scenario has its full-set objective, the only value a result is taken from.

Budget. Every simulation counts (``n_simulations``); a race keeps no more survivors
than the budget can complete, and the method stops when it cannot complete one more
candidate. ``nfev`` counts the candidates simulated on at least one scenario.

Options: ``popsize`` (CMA-ES population, default ``4 + floor(3 ln d)``), ``sigma0``
(initial step, fraction of the unit range, default 0.25, the step the benchmark's
libraries start with: with the recommended law's forward start the path-diverse
stand-in's optimum lies far from the start and from the space-filling candidates, and
a step of 0.1 left CMA-ES in local optima, training objective 3.60 at 1000 runs and
3.37 at 3000 against 2.76 and 2.57 with 0.25, 5 seeds, ``docs/tuning.md``; a quarter
of it when the start beat the space-filling candidates, above),
``n_init`` (space-filling candidates, default ``min(10 d, budget // (2 n))``: at most
half the budget in full evaluations; a floor of ``2 popsize`` spent all of 300 runs on
36 scenarios before CMA-ES began), ``race`` (default ``True``; ``False`` simulates
every candidate on the full set, for comparison), ``paired`` (default ``True``;
``False`` races on the lower bound alone), ``elitist`` (default ``True``; ``False``
samples every candidate of a local run's generations too, the method before elitism).

Resume: the resume state records every simulated batch (design vectors, scenario
indices, penalised costs) per generation; a resumed run replays them without simulating
(checking every field first, and that the method asks the recorded batches, to ``1e-7``
of each variable's range), then continues. A replayed candidate that would become the
incumbent is re-simulated on the whole set before its recorded costs are believed (a
forged cost is replaced by the true one, with a warning).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .._validate import unknown_keys
from ._resume import (
    VALUE_RTOL,
    point_matrix,
    record_list,
    same_points,
    state_number,
    value_vector,
    verified_value,
)
from .engines import Engine, get_engine
from .method_registry import register_method
from .methods import TuningResult, cma_in_unit_cube, fingerprint
from .problem import TuningProblem
from .scenarios import ScenarioSet
from .variables import from_unit, to_unit

__all__ = ["racing_method", "lower_bound", "deciding", "RACING_OPTIONS"]

#: Options of :func:`racing_method` (module notes).
RACING_OPTIONS = ("popsize", "sigma0", "n_init", "race", "paired", "elitist")


def lower_bound(requirements: Any, seen: np.ndarray, n: int) -> np.ndarray:
    """Lower bound of the full-set objective from the costs seen so far (module notes).

    Parameters
    ----------
    requirements : Requirements
        Its aggregate is used.
    seen : numpy.ndarray, (k, s)
        Penalised run costs (``>= 0``) of ``k`` design vectors on ``s <= n`` scenarios.
    n : int
        Number of scenarios of the full set.

    Returns
    -------
    numpy.ndarray, (k,)
        The aggregate with the ``n - s`` unseen costs set to zero.

    Examples
    --------
    >>> from cobot_design.tuning import Requirements
    >>> r = Requirements(aggregate="cvar", cvar_alpha=0.25)
    >>> lower_bound(r, np.array([[8.0, 1.0]]), 12).tolist()  # top 3 of 12: (8 + 1 + 0) / 3
    [3.0]
    """
    seen = np.asarray(seen, dtype=float)
    k, s = seen.shape
    full = np.zeros((k, n))
    full[:, :s] = seen
    return np.atleast_1d(requirements.aggregate_costs(full))


def deciding(requirements: Any, n: int) -> int:
    """How many of ``n`` run costs the aggregate takes: the scenarios a race checks one by one.

    Parameters
    ----------
    requirements : Requirements
        Its aggregate (``mean``: all ``n``; ``worst``: 1; ``cvar``: ``ceil(alpha n)``,
        as :meth:`~cobot_design.tuning.requirements.Requirements.aggregate_costs`).
    n : int
        Number of scenarios of the full set.

    Returns
    -------
    int

    Examples
    --------
    >>> from cobot_design.tuning import Requirements
    >>> deciding(Requirements(aggregate="cvar", cvar_alpha=0.25), 36)
    9
    """
    if requirements.aggregate == "worst":
        return 1
    if requirements.aggregate == "cvar":
        return max(1, math.ceil(requirements.cvar_alpha * n - 1e-9))
    return n


def _count(name: str, value: Any, minimum: int) -> int:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    if not ok or not math.isfinite(float(value)) or not float(value).is_integer():
        raise ValueError(f"racing option {name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"racing option {name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _options(options: Mapping[str, Any], d: int, n: int, budget: int) -> dict[str, Any]:
    """The validated options with their defaults (module notes)."""
    unknown = unknown_keys(options, RACING_OPTIONS)
    if unknown:
        raise ValueError(
            f"unknown option(s) {unknown} for method 'racing'; allowed: {sorted(RACING_OPTIONS)}"
        )
    popsize = _count("popsize", options.get("popsize", 4 + int(3 * math.log(d))), 2)
    sigma0 = options.get("sigma0", 0.25)
    ok = isinstance(sigma0, (int, float, np.integer, np.floating)) and not isinstance(
        sigma0, (bool, np.bool_)
    )
    if not ok or not math.isfinite(float(sigma0)) or not 0 < float(sigma0) <= 1:
        raise ValueError(f"racing option sigma0 must lie in (0, 1], got {sigma0!r}")
    default_init = min(10 * d, budget // (2 * n))
    n_init = _count("n_init", options.get("n_init", default_init), 0)
    flags = {}
    for name in ("race", "paired", "elitist"):
        flags[name] = options.get(name, True)
        if not isinstance(flags[name], bool):
            raise ValueError(f"racing option {name} must be true or false, got {flags[name]!r}")
    return {"popsize": popsize, "sigma0": float(sigma0), "n_init": n_init, **flags}


class _Race:
    """Budget, incumbent, scenario order, history and resume state of one racing run."""

    def __init__(
        self,
        problem: TuningProblem,
        budget: int,
        engine: Engine,
        seed: int,
        callback: Callable[[dict[str, Any]], None] | None,
        state: dict[str, Any],
        fp: str,
        race: bool,
        paired: bool = True,
    ) -> None:
        self.problem = problem
        self.req = problem.requirements
        self.n = len(problem.train)
        self.budget = budget
        self.engine = engine
        self.callback = callback
        self.race = race
        self.paired = paired
        if state.get("fingerprint") not in (None, fp):
            raise ValueError(
                "the resume state belongs to a different problem, method, seed "
                "or options; start afresh (empty state)"
            )
        recorded = list(record_list(state, "iterations")) if state.get("fingerprint") else []
        self.replay = []
        d, n = len(problem.variables), self.n
        for i, g in enumerate(recorded):  # every field checked before any is replayed
            for k, c in enumerate(record_list(g, "calls")):
                where = f"iterations[{i}].calls[{k}]"
                X = point_matrix(f"{where}.X", c.get("X"), d)
                s = c.get("s")
                if (
                    not isinstance(s, list)
                    or not s
                    or not all(isinstance(v, int) and not isinstance(v, bool) for v in s)
                    or not all(0 <= v < n for v in s)
                ):
                    raise ValueError(
                        f"resume state: {where}.s must be a non-empty list of scenario "
                        f"indices in [0, {n}), got {s!r}"[:160]
                    )
                rows = c.get("c")
                if not isinstance(rows, list) or len(rows) != X.shape[0]:
                    raise ValueError(
                        f"resume state: {where}.c must hold {X.shape[0]} rows of costs"
                    )
                for r, row in enumerate(rows):
                    value_vector(f"{where}.c[{r}]", row, len(s), nonnegative=True)
                self.replay.append(c)
        self.n_recorded = len(recorded)
        self.state = state
        elapsed0 = state_number(state, "elapsed_s", 0.0)
        state.update(fingerprint=fp, method="racing", version=1, iterations=recorded)
        self.elapsed0 = elapsed0 if recorded else 0.0
        self._replayed: list[tuple[dict[str, Any], np.ndarray]] = []  # this generation's
        self.t0 = time.perf_counter()
        self.calls: list[dict[str, Any]] = []  # this generation's batches
        self._pos = 0  # batches asked so far (the replay's position)
        self.n_sims = 0
        self.nfev = 0
        self.best_fun = math.inf
        self.best_x: np.ndarray | None = None
        self.best_costs: np.ndarray | None = None
        self.fun0 = math.nan
        self.history: list[dict[str, Any]] = []
        self.base_order = np.random.default_rng(seed).permutation(self.n)
        self.order = self.base_order.copy()

    @property
    def left(self) -> int:
        """Simulations the budget still allows."""
        return self.budget - self.n_sims

    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def costs(self, X: np.ndarray, idx: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Penalised run costs of ``X`` on training scenarios ``idx`` (replayed if recorded).

        ``rows`` are the candidates' indices in their generation (for the re-simulation
        of a replayed incumbent, :meth:`_verify`).
        """
        if X.shape[0] * idx.size > self.left:
            raise RuntimeError("internal: batch exceeds the budget")
        pos = self._pos
        if pos < len(self.replay):
            rec = self.replay[pos]
            recorded = np.array(rec["X"], dtype=float)
            if rec["s"] != idx.tolist() or not same_points(recorded, X, self.problem.bounds):
                raise ValueError(
                    f"resume state does not match batch {pos + 1}: the method asked "
                    f"other points than recorded; start afresh"
                )
            X = recorded  # the points the recorded costs belong to
            C = np.array(
                [[math.inf if v is None else v for v in row] for row in rec["c"]], dtype=float
            ).reshape(X.shape[0], idx.size)
            self._replayed.append((rec, rows.copy()))
        else:
            train = self.problem.train
            ev = self.problem.evaluate(
                X, scenarios=ScenarioSet([train[int(i)] for i in idx]), engine=self.engine
            )
            C = np.asarray(self.req.penalised(ev.costs, ev.constraints), dtype=float)
        self._pos += 1
        self.calls.append({"X": X.tolist(), "s": idx.tolist(), "c": C.tolist()})
        self.n_sims += C.size
        return C

    def generation(self, X: np.ndarray) -> np.ndarray:
        """Race design vectors ``X`` (k, d); their full objective, or a lower bound of it.

        Candidates the budget could not start get ``inf``.
        """
        k, n = X.shape[0], self.n
        order = self.order
        C = np.full((k, n), np.nan)
        value = np.full(k, math.inf)
        alive = np.arange(k)
        s, chunk = 0, 1
        m = deciding(self.req, n)
        touched = np.zeros(k, dtype=bool)
        while alive.size and s < n:
            keep = self.left // (n - s)  # survivors the budget can still complete
            if keep < alive.size:
                # the most promising first (lowest bound, then the asking order)
                alive = alive[np.argsort(value[alive], kind="stable")][:keep]
                alive.sort()
            if alive.size == 0:
                break
            idx = order[s : s + (chunk if self.race else n)]
            C[np.ix_(alive, idx)] = self.costs(X[alive], idx, alive)
            touched[alive] = True
            s += idx.size
            if s >= m:  # one scenario at a time while each can decide the aggregate
                chunk *= 2
            seen = C[np.ix_(alive, order[:s])]
            if s == n:
                value[alive] = np.atleast_1d(self.req.aggregate_costs(C[alive]))
                break
            lb = lower_bound(self.req, seen, n)
            value[alive] = lb
            if self.paired and s >= m and self.best_costs is not None:
                # paired with the incumbent: its costs stand in for the unseen ones
                est = np.tile(self.best_costs, (alive.size, 1))
                est[:, order[:s]] = seen
                value[alive] = np.maximum(lb, self.req.aggregate_costs(est))
            if np.all(seen >= 0):  # the bound needs non-negative costs
                alive = alive[value[alive] < self.best_fun]
        self.nfev += int(touched.sum())
        done = np.flatnonzero(np.all(np.isfinite(C), axis=1))
        if done.size and self._replayed:
            self._verify(X, C, value, done)
        if done.size:
            j = done[int(np.argmin(value[done]))]
            if value[j] < self.best_fun or self.best_x is None:
                self.best_fun, self.best_x = float(value[j]), X[j].copy()
                self.best_costs = C[j].copy()
                # the incumbent's most costly scenarios first (stable: seeded order on ties)
                self.order = self.base_order[
                    np.argsort(-self.best_costs[self.base_order], kind="stable")
                ]
        if not self.history:
            self.fun0 = float(value[0])
        self._record(value, int(done.size))
        return value

    def _verify(self, X: np.ndarray, C: np.ndarray, value: np.ndarray, done: np.ndarray) -> None:
        """Re-simulate a replayed generation's candidate that would become the incumbent.

        Its recorded costs (every scenario) are believed only if its re-simulation gives
        them (outside the budget); otherwise they are replaced, in ``C``, ``value``, the
        resume state's records, with a
        :class:`~cobot_design.tuning._resume.ResumeStateWarning`, and the next best is
        checked the same way. The generation then goes on as the run that wrote the
        records did on the true values.
        """
        checked: set[int] = set()
        it = len(self.history) + 1
        while True:
            j = int(done[int(np.argmin(value[done]))])
            if j in checked or not (value[j] < self.best_fun or self.best_x is None):
                break
            checked.add(j)
            ev = self.problem.evaluate(X[j : j + 1], engine=self.engine)
            true = np.asarray(self.req.penalised(ev.costs, ev.constraints), dtype=float)[0]
            f_true = float(np.atleast_1d(self.req.aggregate_costs(true[None, :]))[0])
            if np.allclose(true, C[j], rtol=VALUE_RTOL, atol=0.0):
                continue
            verified_value(float(value[j]), f_true, f"generation {it}, candidate {j + 1}")
            C[j], value[j] = true, f_true
            for rec, rows in self._replayed:  # the records the next checkpoint holds
                hit = np.flatnonzero(rows == j)
                if hit.size:
                    row = [float(v) if math.isfinite(v) else None for v in true[rec["s"]]]
                    rec["c"][int(hit[0])] = row
        self._replayed = []

    def _record(self, value: np.ndarray, n_full: int) -> None:
        it = len(self.history)
        if it >= self.n_recorded:
            self.state["iterations"].append({"calls": self.calls})
        self.calls, self._replayed = [], []
        finite = value[np.isfinite(value)]
        info = {
            "iteration": it + 1,
            "nfev": self.nfev,
            "n_simulations": self.n_sims,
            "best_fun": self.best_fun,
            "best_x": None if self.best_x is None else self.best_x.tolist(),
            "batch_best": float(finite.min()) if finite.size else self.best_fun,
            "n_full": n_full,
            "elapsed_s": self.elapsed(),
        }
        self.history.append(info)
        self.state["elapsed_s"] = info["elapsed_s"]
        if self.callback is not None:
            self.callback({**info, "state": self.state, "budget": self.budget})

    def result(self, message: str) -> TuningResult:
        p = self.problem
        return TuningResult(
            x=self.best_x if self.best_x is not None else p.x0,
            fun=self.best_fun,
            x0=p.x0,
            fun0=self.fun0,
            nfev=self.nfev,
            nit=len(self.history),
            success=bool(math.isfinite(self.best_fun)),
            message=message,
            names=p.names,
            method="racing",
            history=self.history,
            wall_time_s=self.elapsed(),
            n_simulations=self.n_sims,
        )


def _latin(rng: np.random.Generator, k: int, d: int) -> np.ndarray:
    """``k`` points of a Latin hypercube of the unit cube ``[0, 1]^d``."""
    return (np.argsort(rng.random((k, d)), axis=0) + rng.random((k, d))) / k


def _cma_generation(es: Any, run: _Race, elitist: bool) -> None:
    """Ask, race and tell one CMA-ES generation; with ``elitist`` the incumbent is in it.

    ``elitist`` holds in the local runs only. The incumbent is injected (``cma``'s
    ``inject``, ``force``: its genotype, the inverse of the bound transform) and told its
    full-set objective, which is known: it is not simulated again (module notes).
    """
    variables = run.problem.variables
    u_best = None
    if elitist and run.best_x is not None:
        u_best = np.clip(to_unit(variables, run.best_x), 0.0, 1.0)
        es.inject([es.boundary_handler.inverse(u_best)], force=True)
    U = np.array(es.ask())
    if u_best is not None and np.allclose(U[0], u_best, rtol=0.0, atol=1e-9):
        f = np.concatenate([[run.best_fun], run.generation(from_unit(variables, U[1:]))])
    else:
        f = run.generation(from_unit(variables, U))
    es.tell(list(U), [v if math.isfinite(v) else 1e300 for v in f])


def racing_method(
    problem: TuningProblem,
    budget: int,
    *,
    engine: Engine | str | None = None,
    seed: int = 0,
    callback: Callable[[dict[str, Any]], None] | None = None,
    state: dict[str, Any] | None = None,
    **options: Any,
) -> TuningResult:
    """Minimise the training objective by raced CMA-ES with restarts (module notes).

    Parameters
    ----------
    problem : TuningProblem
    budget : int
        Simulated runs allowed (at least one evaluation on the training set).
    engine : Engine or str, optional
        Where the runs go (a spec string starts an engine closed at the end).
    seed : int
        Seed of the scenario order, the space-filling start and the CMA-ES samples.
    callback : callable, optional
        Called after every generation (as :func:`~cobot_design.tuning.methods.tune`'s).
    state : dict, optional
        Resume state, filled in place after every generation (module notes).
    **options
        ``popsize``, ``sigma0``, ``n_init``, ``race``, ``paired``, ``elitist`` (module
        notes).

    Returns
    -------
    TuningResult
        ``fun`` is the full-training-set objective of ``x``; ``n_simulations`` every run
        simulated.

    Raises
    ------
    ValueError
        A bad option (naming it and its value), a budget below one full evaluation, a
        resume state of another run.
    """
    n, d = len(problem.train), len(problem.variables)
    if isinstance(budget, bool) or not float(budget).is_integer() or budget < n:
        raise ValueError(
            f"budget must be an integer >= {n} (one evaluation on the training set), "
            f"got {budget!r}"
        )
    budget = int(budget)
    opts = _options(options, d, n, budget)
    state = state if state is not None else {}
    fp = fingerprint(problem, "racing", seed, options)
    own = engine is None or isinstance(engine, str)
    eng = get_engine(engine)
    try:
        run = _Race(problem, budget, eng, seed, callback, state, fp, opts["race"], opts["paired"])
        rng = np.random.default_rng([seed, 1])
        variables = problem.variables
        run.generation(problem.x0[None, :])
        fun_start = run.best_fun
        if opts["n_init"] and run.left >= n:
            run.generation(from_unit(variables, _latin(rng, opts["n_init"], d)))
        lam, n_es, n_local, local = opts["popsize"], 0, 0, False
        u_start, sigma = np.clip(to_unit(variables, run.best_x), 0.0, 1.0), opts["sigma0"]
        if opts["n_init"] and not run.best_fun < fun_start:
            # the start beat every space-filling candidate: search its neighbourhood
            # first, with the local restarts' step (module notes)
            sigma, local = opts["sigma0"] / 4, True
        spent = 0  # simulations of the first CMA-ES run
        while run.left >= n:
            es = cma_in_unit_cube(u_start.tolist(), sigma, rng, lam)
            n_es, n_local = n_es + 1, n_local + (local and n_es > 0)
            elitist = opts["elitist"] and local  # a local run keeps the incumbent in
            patience = 10 + math.ceil(30 * d / lam)
            best, stale, sims0 = run.best_fun, 0, run.n_sims
            while run.left >= n:
                _cma_generation(es, run, elitist)
                stale = 0 if run.best_fun < best else stale + 1
                best = min(best, run.best_fun)
                if es.sigma * float(np.max(np.sqrt(np.diag(es.C)))) < 1e-3 or stale >= patience:
                    break
            spent = spent or run.n_sims - sims0
            local = run.left < 2 * spent
            if local:
                # too little left for a doubled population to converge from a random
                # start: refine around the incumbent instead
                u_start = np.clip(to_unit(variables, run.best_x), 0.0, 1.0)
                lam, sigma = opts["popsize"], opts["sigma0"] / 4
            else:
                lam *= 2
                u_start, sigma = rng.random(d), opts["sigma0"]
        return run.result(
            f"racing: {run.nfev} candidates, {n_es} CMA-ES run(s) (restarts with "
            f"doubled populations, {n_local} local), budget used"
        )
    finally:
        if own:
            eng.close()


register_method(
    "racing",
    racing_method,
    summary="CMA-ES with restarts, candidates raced over the training scenarios (default)",
    plans_by_budget=True,
)
