"""Tuning methods behind one call, :func:`tune`, with a common result and resume state.

Methods (each minimises the training objective of a :class:`TuningProblem`: the
aggregate of the penalised run costs, :attr:`Evaluation.objective`):

``"racing"`` (the default)
    ``cobot_design.tuning.racing.racing_method``: CMA-ES with restarts after a
    space-filling start, every candidate raced over the training scenarios (simulated
    on a few first, on the whole set only while the costs seen still allow it to beat
    the best design found); each generation is one iteration. Options: ``popsize``,
    ``sigma0``, ``n_init``, ``race`` (that module's notes). ``nfev`` counts the
    candidates simulated on at least one scenario.
``"coordinate"``
    The deterministic baseline, :func:`~cobot_design.tuning.search.coordinate_search`
    (batched coordinate sweeps narrowing each round, log-spaced grids for positive
    bounds); each grid batch is one :meth:`TuningProblem.evaluate` call and one
    iteration. Options: ``n_grid`` (7), ``width`` (1.5), ``shrink`` (0.5); rounds go on
    until the budget is spent (at least one whole round must fit), the last one's grids
    thinned to what is left.
``"cma"``
    CMA-ES of the ``cma`` package, ask-tell, in the unit cube of the design variables
    (:func:`~cobot_design.tuning.variables.to_unit`, bounds ``[0, 1]``); each generation
    is one :meth:`TuningProblem.evaluate` call and one iteration. The motor constraint
    enters as the requirements' penalty. Options: ``popsize`` (cma's default,
    ``4 + 3 ln n``), ``sigma0`` (0.2 of the unit range). The samples come from a
    ``numpy.random.default_rng(seed)`` generator private to the run.
``"gradient"``
    ``cobot_design.tuning.gradient.gradient_method(problem, budget, engine=...,
    seed=..., callback=..., state=..., **options)``, exact derivatives through the
    rollout.

``budget`` counts simulated runs: a design vector evaluated on the ``n`` training
scenarios costs ``n`` (one on ``m`` of them, in a race, ``m``). ``nfev`` counts design
vectors (objective evaluations, SciPy's meaning), the start included; a method never
exceeds ``budget`` runs.

Resume. ``state`` is a dict that :func:`tune` fills after every iteration with
JSON-serialisable progress: the design vectors of every iteration and their objective
values (plus, for CMA-ES, the mean, step size and covariance matrix reached, for
inspection; for the racing, every raced batch's scenarios and run costs). Passing a
dict that holds a previous run's progress (the same problem, method, seed, options)
resumes it: the recorded iterations are replayed without
simulating (the coordinate search is deterministic; CMA-ES is re-created with the same
seed and told the recorded values, after checking that it asks the recorded points, to
``1e-7`` of each variable's range: another BLAS kernel changes their last bits), so a
resumed run ends where an uninterrupted one would. What is read back is checked first
(:mod:`._resume`: a malformed field is refused naming it), and a recorded value that
would become the incumbent is re-simulated before it is believed (a forged one is
replaced by the true value, with a warning), so a result never reports a value that was
not simulated.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .._validate import positive, positive_int
from ._resume import (
    point_matrix,
    record_list,
    same_points,
    state_number,
    value_vector,
    verified_value,
)
from .engines import Engine, get_engine
from .method_registry import METHODS, get_method, register_method
from .problem import TuningProblem
from .search import coordinate_search
from .variables import from_unit, to_unit

__all__ = ["tune", "TuningResult", "METHODS", "cma_in_unit_cube"]


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune` (SciPy's ``OptimizeResult`` vocabulary).

    Attributes
    ----------
    x : numpy.ndarray
        Best design vector found.
    fun : float
        Training objective at ``x``.
    x0 : numpy.ndarray
        Starting design vector; ``fun0`` its objective.
    fun0 : float
    nfev : int
        Design vectors evaluated (objective evaluations), the start included.
    nit : int
        Iterations (coordinate grid batches, CMA-ES generations, solver iterations).
    success : bool
        Whether the method ran to its end and found a finite objective.
    message : str
    names : tuple of str
        Design variable names.
    method : str
    history : list of dict
        Per iteration: ``iteration``, ``nfev``, ``n_simulations``, ``best_fun``,
        ``best_x``, ``batch_best``, ``elapsed_s``.
    wall_time_s : float
        Wall time, s (over every resumed part).
    n_simulations : int
        Simulated runs used (the budget's unit).
    """

    x: np.ndarray
    fun: float
    x0: np.ndarray
    fun0: float
    nfev: int
    nit: int
    success: bool
    message: str
    names: tuple[str, ...]
    method: str
    history: list[dict[str, Any]] = field(default_factory=list)
    wall_time_s: float = 0.0
    n_simulations: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (arrays as lists).

        Returns
        -------
        dict
        """
        d = asdict(self)
        d["x"], d["x0"] = self.x.tolist(), self.x0.tolist()
        d["names"] = list(self.names)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TuningResult:
        """Build from :meth:`to_dict`'s form.

        Parameters
        ----------
        data : mapping

        Returns
        -------
        TuningResult
        """
        d = dict(data)
        d["x"], d["x0"] = np.asarray(d["x"], dtype=float), np.asarray(d["x0"], dtype=float)
        d["names"] = tuple(d["names"])
        return cls(**d)


def fingerprint(problem: TuningProblem, method: str, seed: int, options: Mapping) -> str:
    """SHA-256 of what a run depends on (a resumed state must match it)."""
    text = json.dumps(
        [problem.to_dict(), method, seed, dict(options)], sort_keys=True, default=str
    )
    return hashlib.sha256(text.encode()).hexdigest()


class _Run:
    """Bookkeeping shared by the methods: evaluation, budget, best, history, state."""

    def __init__(self, problem, method, budget, engine, seed, callback, state, options):
        self.problem = problem
        self.n_train = len(problem.train)
        self.budget = budget
        self.engine = engine
        self.callback = callback
        self.state = state if state is not None else {}
        fp = fingerprint(problem, method, seed, options)
        if self.state.get("fingerprint") not in (None, fp):
            raise ValueError(
                "the resume state belongs to a different problem, method, seed "
                "or options; start afresh (empty state)"
            )
        # every field read back is checked (one line naming it), the points and values
        # of every record before any is replayed
        self.replay: list[dict] = list(record_list(self.state, "iterations"))
        d = len(problem.variables)
        for i, rec in enumerate(self.replay):
            X = point_matrix(f"iterations[{i}].X", rec.get("X"), d)
            value_vector(f"iterations[{i}].f", rec.get("f"), X.shape[0])
        elapsed0 = state_number(self.state, "elapsed_s", 0.0)
        self.state.update(fingerprint=fp, method=method, version=1)
        self.state.setdefault("iterations", [])
        self.state.setdefault("elapsed_s", 0.0)
        self.elapsed0 = elapsed0 if self.replay else 0.0
        if not self.replay:
            self.state["iterations"] = []
        self.t0 = time.perf_counter()
        self.nfev = 0
        self.best_fun = math.inf
        self.best_x: np.ndarray | None = None
        self.history: list[dict[str, Any]] = []
        self.fun0 = math.nan

    @property
    def left(self) -> int:
        """Design vectors the budget still allows."""
        return self.budget // self.n_train - self.nfev

    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def evaluate(self, X: np.ndarray, extra: Mapping[str, Any] | None = None) -> np.ndarray:
        """Objective values of a batch (replayed if recorded); one iteration."""
        X = np.array(X, dtype=float, ndmin=2)
        if X.shape[0] > self.left:
            raise RuntimeError("internal: batch exceeds the budget")
        it = len(self.history)
        if it < len(self.replay):
            rec = self.replay[it]
            recorded = np.array(rec["X"], dtype=float)
            if not same_points(recorded, X, self.problem.bounds):
                raise ValueError(
                    f"resume state does not match iteration {it + 1}: the method "
                    f"asked other points than recorded; start afresh"
                )
            X = recorded  # the points the recorded values belong to
            f = self._verified(it, X, rec)
        else:
            f = self.problem.evaluate(X, engine=self.engine).objective
            self.state["iterations"].append({"X": X.tolist(), "f": [float(v) for v in f]})
        self.nfev += X.shape[0]
        j = int(np.argmin(f))
        if it == 0:
            self.fun0 = float(f[0])
        if f[j] < self.best_fun:
            self.best_fun, self.best_x = float(f[j]), X[j].copy()
        info = {
            "iteration": it + 1,
            "nfev": self.nfev,
            "n_simulations": self.nfev * self.n_train,
            "best_fun": self.best_fun,
            "best_x": None if self.best_x is None else self.best_x.tolist(),
            "batch_best": float(f[j]),
            "elapsed_s": self.elapsed(),
        }
        self.history.append(info)
        self.state["elapsed_s"] = info["elapsed_s"]
        if extra:
            self.state.update(extra)
        if self.callback is not None:
            self.callback({**info, "state": self.state, "budget": self.budget})
        return f

    def _verified(self, it: int, X: np.ndarray, rec: dict[str, Any]) -> np.ndarray:
        """A replayed record's values, every one that would become the incumbent re-simulated.

        A recorded value below the best so far is simulated again (``n_train`` runs,
        outside the budget) before it is believed; one that differs is replaced, in the
        values and in the record (so the next checkpoint holds the true one), with a
        :class:`~cobot_design.tuning._resume.ResumeStateWarning`. A forged ``f = -1e6``
        thus never becomes the result: the replay goes on with the true value, as the
        run that wrote the record did.
        """
        f = value_vector(f"iterations[{it}].f", rec["f"], X.shape[0])
        checked: set[int] = set()
        while True:
            j = int(np.argmin(f))
            if j in checked or not f[j] < self.best_fun:
                return f
            true = float(self.problem.evaluate(X[j : j + 1], engine=self.engine).objective[0])
            f[j] = verified_value(float(f[j]), true, f"iteration {it + 1}, point {j + 1}")
            rec["f"][j] = f[j] if math.isfinite(f[j]) else None
            checked.add(j)

    def result(self, method: str, success: bool, message: str) -> TuningResult:
        p = self.problem
        return TuningResult(
            x=self.best_x if self.best_x is not None else p.x0,
            fun=self.best_fun,
            x0=p.x0,
            fun0=self.fun0,
            nfev=self.nfev,
            nit=len(self.history),
            success=bool(success and math.isfinite(self.best_fun)),
            message=message,
            names=p.names,
            method=method,
            history=self.history,
            wall_time_s=self.elapsed(),
            n_simulations=self.nfev * self.n_train,
        )


def _coordinate(run: _Run, options: Mapping[str, Any]) -> TuningResult:
    p = run.problem
    n = len(p.variables)
    n_grid = int(options.get("n_grid", 7))
    per_round = n * (n_grid + 1)
    evals = run.budget // run.n_train
    n_rounds = (evals - 1) // per_round
    if n_rounds < 1:
        raise ValueError(
            f"budget {run.budget} is too small for the coordinate search: one "
            f"round of {n} variables x {n_grid + 1} values on {run.n_train} "
            f"scenarios needs {(1 + per_round) * run.n_train} simulations"
        )

    def cost(X: np.ndarray) -> np.ndarray:
        return run.evaluate(X)

    res = coordinate_search(
        cost,
        p.x0,
        p.bounds,
        names=p.names,
        n_rounds=1,
        n_grid=n_grid,
        width=float(options.get("width", 1.5)),
        shrink=float(options.get("shrink", 0.5)),
        max_evals=evals,
    )
    return run.result(
        "coordinate", res.success, f"coordinate search, {res.nit} rounds: " + res.message
    )


def _cma(run: _Run, seed: int, options: Mapping[str, Any]) -> TuningResult:
    p = run.problem
    variables = p.variables
    rng = np.random.default_rng(seed)
    u0 = to_unit(variables, p.x0)
    # refused, not passed on: sigma0 = -1 'succeeded', popsize = 2.5 ran 2, 0 failed in cma
    sigma0 = positive("cma option sigma0", options.get("sigma0", 0.2))
    popsize = None
    if "popsize" in options:
        popsize = positive_int("cma option popsize", options["popsize"])
        if popsize < 2:
            raise ValueError(f"cma option popsize must be >= 2, got {options['popsize']!r}")
    es = cma_in_unit_cube(u0.tolist(), sigma0, rng, popsize)
    lam = es.popsize
    run.evaluate(p.x0[None, :])  # the start, for fun0 and a best that is never worse
    message = "budget used"
    while run.left >= lam:
        U = np.array(es.ask())
        X = from_unit(variables, U)
        f = run.evaluate(X, extra={"cma": _cma_snapshot(es)})
        es.tell(list(U), f.tolist())
        run.state["cma"] = _cma_snapshot(es)
        if es.stop():
            message = f"cma stopped: {dict(es.stop())}"
            break
    return run.result("cma", True, f"CMA-ES, population {lam}: {message}")


def cma_in_unit_cube(
    u0: Any, sigma0: float, rng: np.random.Generator, popsize: int | None = None
) -> Any:
    """A ``cma`` CMA-ES strategy in the unit cube, drawing its samples from ``rng``.

    The one construction behind the ``cma`` and ``racing`` methods: bounds ``[0, 1]``,
    no stopping rule but the caller's budget (``tolfun = 0``, ``tolx = 1e-12``), silent,
    and every normal sample from the run's private ``rng`` so that a seed fixes the run.

    Parameters
    ----------
    u0 : sequence of float
        Start in the unit cube.
    sigma0 : float
        Initial step, in units of the cube.
    rng : numpy.random.Generator
        Source of the samples.
    popsize : int, optional
        Population; ``cma``'s default ``4 + 3 ln n`` otherwise.

    Returns
    -------
    cma.CMAEvolutionStrategy
    """
    import cma

    def randn(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape)

    opts: dict[str, Any] = {
        "bounds": [0.0, 1.0],
        "seed": np.nan,
        "randn": randn,
        "verbose": -9,
        "verb_disp": 0,
        "verb_log": 0,
        "tolfun": 0.0,
        "tolx": 1e-12,
        "tolflatfitness": 10**6,
        "maxiter": 10**9,
    }
    if popsize is not None:
        opts["popsize"] = int(popsize)
    return cma.CMAEvolutionStrategy(list(u0), sigma0, opts)


def _cma_snapshot(es: Any) -> dict[str, Any]:
    return {
        "mean": np.asarray(es.mean).tolist(),
        "sigma": float(es.sigma),
        "C": np.asarray(es.C).tolist(),
        "countiter": int(es.countiter),
    }


def tune(
    problem: TuningProblem,
    method: str = "racing",
    *,
    budget: int,
    engine: Engine | str | None = None,
    seed: int = 0,
    callback: Callable[[dict[str, Any]], None] | None = None,
    state: dict[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
) -> TuningResult:
    """Tune the design variables of ``problem`` by one method (module notes).

    Parameters
    ----------
    problem : TuningProblem
    method : str
        A registered method (:data:`~cobot_design.tuning.method_registry.METHODS`:
        ``"racing"``, ``"cma"``, ``"coordinate"``, ``"gradient"`` and any added with
        :func:`~cobot_design.tuning.method_registry.register_method`).
    budget : int
        Simulated runs allowed (a design vector on ``n`` training scenarios costs ``n``).
    engine : Engine or str, optional
        Where the runs go (default threads; a spec string starts an engine that is closed
        at the end).
    seed : int
        Seed of the method's randomness (CMA-ES samples, the racing's scenario order).
    callback : callable, optional
        Called after every iteration with a dict: ``iteration``, ``nfev``,
        ``n_simulations``, ``best_fun``, ``best_x`` (list), ``batch_best``,
        ``elapsed_s``, ``budget`` and ``state`` (the resume state, to checkpoint).
    state : dict, optional
        Resume state, filled in place after every iteration; a dict holding a previous
        run's progress resumes it (module notes).
    options : mapping, optional
        Method settings (module notes).

    Returns
    -------
    TuningResult

    Raises
    ------
    ValueError
        Unknown method, bad budget or options, a resume state of another run.
    """
    entry = get_method(method)
    if not isinstance(problem, TuningProblem):
        raise ValueError(f"problem must be a TuningProblem, got {problem!r}")
    if isinstance(budget, bool) or not float(budget).is_integer() or budget < 1:
        raise ValueError(f"budget must be a positive integer (simulations), got {budget!r}")
    budget = int(budget)
    if isinstance(seed, bool) or not float(seed).is_integer() or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    if state is not None and not isinstance(state, dict):
        raise ValueError(f"state must be a dict (a resume state), got {type(state).__name__}")
    options = dict(options or {})
    entry.check_options(options)
    if budget < len(problem.train):
        raise ValueError(
            f"budget {budget} is below one evaluation on the "
            f"{len(problem.train)} training scenarios"
        )
    return entry.run(
        problem, budget, engine=engine, seed=seed, callback=callback, state=state, **options
    )


def _on_own_run(method: str, solve: Callable[..., TuningResult]) -> Callable[..., TuningResult]:
    """A registered method around ``solve(run, seed, options)`` on a :class:`_Run`."""

    def run_method(
        problem: TuningProblem,
        budget: int,
        *,
        engine: Engine | str | None = None,
        seed: int = 0,
        callback: Callable[[dict[str, Any]], None] | None = None,
        state: dict[str, Any] | None = None,
        **options: Any,
    ) -> TuningResult:
        own = engine is None or isinstance(engine, str)
        eng = get_engine(engine)
        try:
            run = _Run(problem, method, budget, eng, seed, callback, state, options)
            return solve(run, seed, options)
        finally:
            if own:
                eng.close()

    return run_method


register_method(
    "coordinate",
    _on_own_run("coordinate", lambda run, seed, options: _coordinate(run, options)),
    options=("n_grid", "width", "shrink"),
    summary="deterministic batched coordinate sweeps (baseline)",
    plans_by_budget=True,
)
register_method(
    "cma",
    _on_own_run("cma", _cma),
    options=("popsize", "sigma0"),
    summary="CMA-ES in the unit cube of the design variables",
)
