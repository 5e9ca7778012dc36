r"""Gradient-based tuning with exact derivatives through the rollout (issue 10, method 1).

The method minimises the smooth surrogate of the requirements
(:mod:`~cobot_design.tuning.smooth_cost`) over the unit cube of the design variables
with SciPy's SLSQP, and reports the *true* objective (the one every method is compared
on, :meth:`TuningProblem.evaluate`) at each iterate.

Derivatives, encoders, speed and the ``mode="auto"`` rule: see
:mod:`~cobot_design.tuning.scenario_gradient`, which computes one scenario's surrogate and
its exact gradient.

Aggregates (:attr:`Requirements.aggregate`), all exact smooth reformulations for SLSQP:

- ``"mean"``: minimise the mean surrogate cost;
- ``"worst"``: the epigraph ``min t`` s.t. ``c_i(u) <= t`` for every scenario;
- ``"cvar"``: Rockafellar-Uryasev, ``min eta + (1/k) sum s_i`` s.t. ``s_i >= c_i(u) -
  eta``, ``s_i >= 0``, with ``k = ceil(alpha n)`` (the mean of the ``k`` largest costs,
  as :meth:`Requirements.aggregate_costs`).

The motor constraint is one inequality per training scenario, ``g_i(u) <= 0`` (the
smooth upper bound of :meth:`Requirements.constraint`), not a penalty. The costs are
divided by ``10 |grad mean c(u0)|_inf`` for the solver: SLSQP's first step is the
gradient itself (identity Hessian), which unscaled (mm per unit range) jumps to the
bounds.

Budget. A simulation of one scenario counts 1; a surrogate value-and-gradient
evaluation of one scenario counts ``1 + n`` (what a one-sided finite-difference
gradient costs; the measured cost is 2.1-3.6 simulations in either mode with 4
variables and 3.1-3.4 in reverse mode with 12 (Speed, above), so the count errs on the
expensive side). Every iterate is then simulated on every training scenario for the
true objective (``n_train`` more). The method stops before an evaluation that would
exceed ``budget``. ``nfev`` counts design vectors evaluated either way (surrogate or
true).

Why SLSQP: the problem is small and dense (4-12 variables plus the epigraph variables,
one constraint per scenario), has bounds and inequality constraints, and every
evaluation is expensive and gives the gradient: SLSQP uses each gradient once per
iteration and handles the constraints directly; L-BFGS-B has no general constraints,
and IPOPT (``nlpsol``) would need the same black-box callbacks with no gain at this size.

Solver ``"descent"`` (option ``solver``): a monotone projected steepest descent on the
aggregate of the *penalised* surrogate costs (``c_i + constraint_penalty max(0, g_i)``,
the aggregate of the requirements, its gradient that of the scenarios that define it):
a step of length ``step`` (max-norm in the unit cube) along the normalised gradient is
accepted only if the aggregate decreases, then doubled (at most 0.2); a rejected one is
divided by 3, down to 1e-4. It uses the gradient's direction only, not its size, so it
survives costs whose exact gradient is dominated by near-discontinuous scenarios,
where SLSQP's quadratic model fails (Limits, below); the motor constraint is then a
penalty.

Resume. ``state`` (JSON-serialisable) holds the best design vector, the iteration and
simulation counts, the best true objective and the starting one, and the iterations'
records (the result's ``history`` continues them); a call with such a state restarts
SLSQP from the best design vector with the remaining budget. SLSQP's
quasi-Newton (BFGS) matrix and its multipliers are not restored, so a resumed run may
take a different path than an uninterrupted one.

Limits, measured (benchmarks/bench_gradient_tuning.py: 4 gains, 64 training
scenarios of full length, circle and ellipse, noisy leader and pusher, 16384/4096/2000
counts, masses and frictions +-10%). The method is sound where the cost is smooth in
the gains (the tests: ideal sensing, fine encoders, runs below the limits). On this
robust set it is not: the costs of several scenarios are close to discontinuous in the
gains (coarse encoders, pushers far off the path), their exact sensitivities reach
3e3-4e4 mm per unit of the range against 5-570 for the others, and they dominate the
mean gradient; along the steepest-descent direction the mean surrogate changed by
0.15 mm where the gradient predicted 1.8 mm (step 0.001), and by +0.5 mm where it
predicted -53 (step 0.03). SLSQP then made no progress: 43.11 at the start and at the
end, 3 iterations and 3712 simulations in 121 s (its steps raised the surrogate to 48
and 85). The ``"descent"`` solver, on the same budget (4000): 43.11 -> 39.02 in 5
iterations, 3840 simulations, 117 s, training completion 30% -> 36%; but on the 16
held-out scenarios the objective rose from 45.30 to 49.72 (completion 44% -> 25%): no
robust improvement. Each iteration costs 12-40 s: 5.4 s per surrogate-and-gradient
evaluation of the 64 scenarios (one or more per iteration; 12.6 s for the first, which
prepares the scenarios) and 2.8-3.2 s to score the iterate (measured at a load average
of 8.6 on the 2 cores).

Check (option ``check``). On runs with encoders a scenario's straight-through gradient
can grow exponentially while its cost does not move (derivations/smooth_run_cost.md
section 10: 3 of the example's 36 scenarios at its start design, one at 5e9 per unit of
a gain); with ``check=True`` each scenario's gradient is compared with central
differences of its surrogate and a refused one is taken as flat (zero), as a diverged
run's, and counted in each iteration's record (``uninformative``).

Refused, with a ValueError: robot parameters that move the kinematics (``L1``, ``L2``:
the joint reference and the initial pose are computed numerically outside the
rollout, so their derivative would be incomplete), unknown options; without a C
compiler the method raises RuntimeError.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import unknown_keys
from ._epigraph import Epigraph, cvar_k
from ._resume import point_matrix, record_list, state_number, value_vector, verified_value
from .engines import Engine, get_engine
from .method_registry import register_method
from .methods import TuningResult, fingerprint
from .problem import TuningProblem
from .requirements import Requirements
from .scenario_gradient import (
    CHECK_STEPS,
    FORWARD_MAX_VARIABLES,
    KINEMATIC_PARAMS,
    ScenarioGradient,
    auto_mode,
    check_param_variables,
    gradient_task,
    scenario_gradient,
    unit_jacobian,
)
from .smooth_cost import SmoothCost
from .variables import from_unit, to_unit
from .worker_results import check_gradient_result

__all__ = [
    "gradient_method",
    "gradient_task",
    "ScenarioGradient",
    "scenario_gradient",
    "check_param_variables",
    "unit_jacobian",
    "FORWARD_MAX_VARIABLES",
    "auto_mode",
    "KINEMATIC_PARAMS",
]

_OPTIONS = {
    "mode",
    "solver",
    "tau_e_mm",
    "tau_r",
    "delta_p",
    "delta_e_mm",
    "maxiter",
    "ftol",
    "step",
    "check",
}


# -- the method: options --------------------------------------------------------------
@dataclass(frozen=True)
class _Options:
    """The validated options of one gradient run (:func:`gradient_method`)."""

    mode: str  # "forward" or "reverse" ("auto" resolved)
    solver: str  # "slsqp" or "descent"
    surrogate: dict[str, float]  # the SmoothCost settings given
    step: float  # first step of "descent"
    maxiter: int
    ftol: float
    check: bool = False  # check each scenario's gradient (scenario_gradient.gradient_check)


def _parse_options(problem: TuningProblem, options: Mapping[str, Any]) -> _Options:
    """Check ``options`` (and the design variables) and resolve their defaults."""
    unknown = unknown_keys(options, _OPTIONS)
    if unknown:
        raise ValueError(
            f"unknown option(s) {unknown} for method 'gradient'; allowed: {sorted(_OPTIONS)}"
        )
    check_param_variables(problem.variables)
    mode = options.get("mode", "auto")
    if mode not in ("auto", "forward", "reverse"):
        raise ValueError(f"option mode must be 'auto', 'forward' or 'reverse', got {mode!r}")
    if mode == "auto":
        mode = auto_mode(len(problem.variables))
    surrogate = {
        k: float(options[k])
        for k in ("tau_e_mm", "tau_r", "delta_p", "delta_e_mm")
        if k in options
    }
    SmoothCost(problem.requirements, **surrogate)  # validates here, not in a worker
    solver = options.get("solver", "slsqp")
    if solver not in ("slsqp", "descent"):
        raise ValueError(f"option solver must be 'slsqp' or 'descent', got {solver!r}")
    step0 = float(options.get("step", 0.02))
    if not 0 < step0 <= 1:
        raise ValueError(f"option step must lie in (0, 1], got {step0!r}")
    maxiter = int(options.get("maxiter", 100))
    ftol = float(options.get("ftol", 1e-6))
    if maxiter < 1:
        raise ValueError(f"option maxiter must be >= 1, got {maxiter}")
    check = options.get("check", False)
    if not isinstance(check, bool):
        raise ValueError(f"option check must be true or false, got {check!r}")
    return _Options(mode, solver, surrogate, step0, maxiter, ftol, check)


def _check_state(state: Mapping[str, Any], fp: str) -> None:
    """Refuse a resume state written by another problem, method, seed or options."""
    if state.get("fingerprint") not in (None, fp):
        raise ValueError(
            "the resume state belongs to a different problem, method, seed or "
            "options; start afresh (empty state)"
        )


# -- the method: one run's state --------------------------------------------------------
@dataclass
class _Book:
    """Counters and the best point of one gradient run (saved in its resumable state)."""

    n_simulations: int
    nfev: int
    iteration: int
    best_fun: float
    best_x: np.ndarray
    fun0: float

    @classmethod
    def from_state(cls, state: dict[str, Any], x0: np.ndarray) -> _Book:
        """The counters of a resume state (zero and ``x0`` for an empty one).

        Every field is checked (:mod:`._resume`: one line naming a malformed one).
        """
        d = x0.size
        best_x = point_matrix("x", [state["x"]], d)[0] if "x" in state else x0.copy()

        def value(key: str, default: float) -> float:  # JSON null: a non-finite value
            v = state.get(key)
            return default if v is None else float(value_vector(key, [v], 1)[0])

        return cls(
            n_simulations=int(state_number(state, "n_simulations", 0, integer=True)),
            nfev=int(state_number(state, "nfev", 0, integer=True)),
            iteration=int(state_number(state, "iteration", 0, integer=True)),
            best_fun=value("best_fun", math.inf),
            best_x=best_x,
            fun0=value("fun0", math.nan),
        )


class _Stop(Exception):
    """The budget does not allow the next evaluation."""


#: The float fields of an iteration's record that may be non-finite (NaN surrogate of
#: the starting point, an infinite objective).
_FLOAT_FIELDS = ("best_fun", "batch_best", "surrogate")


def _to_json(record: Mapping[str, Any]) -> dict[str, Any]:
    """An iteration's record for the JSON resume state (non-finite floats as ``None``)."""
    out = dict(record)
    for k in _FLOAT_FIELDS:
        if k in out and not math.isfinite(out[k]):
            out[k] = None
    return out


def _from_json(record: Mapping[str, Any]) -> dict[str, Any]:
    """An iteration's record read back from the resume state (:func:`_to_json`)."""
    out = dict(record)
    for k in _FLOAT_FIELDS:
        if k in out and out[k] is None:
            out[k] = math.nan
    return out


class _GradientRun:
    """One run of :func:`gradient_method`: budget book, surrogate cache, engine, history.

    :meth:`surrogate` and :meth:`true_objective` spend the budget (raising
    :class:`_Stop` before an evaluation that would exceed it), :meth:`iterate` scores
    a solver's iterate and :meth:`record` files it (history, resume state, callback).
    """

    def __init__(
        self,
        problem: TuningProblem,
        budget: int,
        opts: _Options,
        engine: Engine | str | None,
        callback: Callable[[dict[str, Any]], None] | None,
        state: dict[str, Any],
        fp: str,
    ) -> None:
        self.problem = problem
        self.variables = problem.variables
        self.req = problem.requirements
        self.nv = len(self.variables)
        self.n_train = len(problem.train)
        # a gradient counts 1 + n per scenario, and its check 2 runs per step
        self.per_grad = self.n_train * (1 + self.nv + 2 * len(CHECK_STEPS) * opts.check)
        # per surrogate point, the scenarios whose gradient the check refused there; the
        # count at the last iterate scored (None before one)
        self.uninformative: dict[bytes, int] = {}
        self.last_uninformative: int | None = None
        self.refused = 0  # set by _assemble
        self.budget = budget
        self.opts = opts
        self.callback = callback
        self.state = state
        self.fp = fp
        self.resumed = "x" in state
        self.book = _Book.from_state(state, problem.x0)
        self.elapsed0 = state_number(state, "elapsed_s", 0.0)
        self.t0 = time.perf_counter()
        # a resumed run continues the history it resumes (its iterations' records)
        self.history: list[dict[str, Any]] = [_from_json(h) for h in record_list(state, "history")]
        self.own = engine is None or isinstance(engine, str)
        self.eng = get_engine(engine)
        if self.resumed and math.isfinite(self.book.best_fun):
            # the recorded best is believed only once re-simulated (outside the budget):
            # a forged best_fun = -1e6 would otherwise be the result
            true = float(problem.evaluate(self.book.best_x[None, :], engine=self.eng).objective[0])
            self.book.best_fun = verified_value(self.book.best_fun, true, "the best point")
        self.var_dicts = [v.to_dict() for v in self.variables]
        self.scen_dicts = [s.to_dict() for s in problem.train]
        self.cache: dict[bytes, tuple] = {}
        self.last_surrogate = math.nan
        self.scored: list[bytes] = []  # the unit-cube points iterate() scored

    def elapsed(self) -> float:
        """Seconds of this run, those of the runs it resumes included."""
        return self.elapsed0 + time.perf_counter() - self.t0

    def true_objective(self, x: np.ndarray) -> float:
        """The problem's objective at design values ``x`` (``n_train`` simulations)."""
        book = self.book
        if book.n_simulations + self.n_train > self.budget:
            raise _Stop
        ev = self.problem.evaluate(x[None, :], engine=self.eng)
        book.n_simulations += self.n_train
        book.nfev += 1
        f = float(ev.objective[0])
        if f < book.best_fun:
            book.best_fun, book.best_x = f, x.copy()
        return f

    def surrogate(self, u: np.ndarray) -> tuple:
        """``(c, dc, g, dg)`` at ``u``: costs, constraints, their ``u``-gradients (cached)."""
        key = np.asarray(u, dtype=float).tobytes()
        if key in self.cache:
            return self.cache[key]
        if self.book.n_simulations + self.per_grad + self.n_train > self.budget:
            raise _Stop  # keep room to score the iterate
        x = from_unit(self.variables, np.clip(u, 0.0, 1.0))
        res = self.eng.map(gradient_task, self._tasks(x))
        self.book.n_simulations += self.per_grad
        self.book.nfev += 1
        out = self._assemble(res, x)
        if len(self.cache) > 64:
            self.cache.clear()
            self.uninformative.clear()
        self.uninformative[key] = self.refused
        self.cache[key] = out
        return out

    def _tasks(self, x: np.ndarray) -> list[dict[str, Any]]:
        """The :func:`gradient_task` of every training scenario at design values ``x``."""
        G, _ = self.problem.expand(x[None, :])
        return [
            {
                "scenario": s,
                "controller": self.problem.controller,
                "gains": G[0].tolist(),
                "variables": self.var_dicts,
                "x": x.tolist(),
                "requirements": self.req.to_dict(),
                "surrogate": self.opts.surrogate,
                "mode": self.opts.mode,
                "check": self.opts.check,
            }
            for s in self.scen_dicts
        ]

    def _assemble(self, res: Sequence[Mapping[str, Any]], x: np.ndarray) -> tuple:
        """The tasks' answers as ``(c, dc, g, dg)``, the gradients w.r.t. the unit cube."""
        req, n_train, nv = self.req, self.n_train, self.nv
        dxdu = unit_jacobian(self.variables, x)
        c = np.empty(n_train)
        g = np.empty(n_train)
        dc = np.zeros((n_train, nv))
        dg = np.zeros((n_train, nv))
        if type(res) is not list or len(res) != n_train:
            got = len(res) if type(res) is list else type(res).__name__
            raise ValueError(f"engine {self.eng!r} returned {got} results for {n_train} tasks")
        refused = 0
        for i, r in enumerate(res):
            name = self.scen_dicts[i].get("name", "?")
            check_gradient_result(r, nv, f"scenario {name!r} from {self.eng!r}")
            if r["n_done"] < r["n"]:  # diverged: the requirements' finite penalty, flat
                prog = min(max(float(r["progress"]), 0.0), 1.0)
                c[i] = req.divergence_penalty + req.w_uncovered * (1.0 - prog)
                g[i] = 1.0
                continue
            c[i], g[i] = r["cost"], r["constraint"]
            if r.get("informative", True) is False:  # flat, as a diverged run's
                refused += 1
                continue
            dc[i], dg[i] = np.asarray(r["dcost"]) * dxdu, np.asarray(r["dconstraint"]) * dxdu
        self.refused = refused
        return (c, dc, g, dg)

    def record(self, x: np.ndarray, f: float) -> None:
        """File one iteration (true objective ``f`` at ``x``): history, state, callback."""
        book = self.book
        book.iteration += 1
        info = {
            "iteration": book.iteration,
            "nfev": book.nfev,
            "n_simulations": book.n_simulations,
            "best_fun": book.best_fun,
            "best_x": np.asarray(book.best_x).tolist(),
            "batch_best": f,
            "surrogate": self.last_surrogate,
            "elapsed_s": self.elapsed(),
        }
        if self.opts.check:
            info["uninformative"] = self.last_uninformative
        self.history.append(info)
        self.state.update(
            fingerprint=self.fp,
            method="gradient",
            version=1,
            x=info["best_x"],
            iteration=info["iteration"],
            n_simulations=info["n_simulations"],
            nfev=info["nfev"],
            best_fun=info["best_fun"],
            fun0=book.fun0,
            elapsed_s=info["elapsed_s"],
            history=[_to_json(h) for h in self.history],
        )
        if self.callback is not None:
            self.callback({**info, "state": self.state, "budget": self.budget})

    def iterate(self, v: np.ndarray) -> None:
        """Score a solver's iterate ``v`` (its first ``n`` entries, clipped to the cube)."""
        u = np.clip(v[: self.nv], 0.0, 1.0)
        self.scored.append(u.tobytes())
        c, _, _, _ = self.surrogate(u)
        self.last_surrogate = float(self.req.aggregate_costs(c))
        self.last_uninformative = self.uninformative.get(u.tobytes())
        x = from_unit(self.variables, u)
        self.record(x, self.true_objective(x))

    def start(self) -> np.ndarray:
        """Score the starting point (not when resuming); the start in the unit cube."""
        x_start = self.book.best_x
        if not self.resumed:
            f0 = self.true_objective(x_start)
            self.book.fun0 = f0
            self.record(x_start, f0)
        return np.clip(to_unit(self.variables, x_start), 0.0, 1.0)

    def close(self) -> None:
        """Close the engine if the run started it."""
        if self.own:
            self.eng.close()

    def result(self, message: str) -> TuningResult:
        """The run's :class:`TuningResult`, ending with ``message``."""
        book = self.book
        success = True
        if not self.history and not self.resumed:
            success = False
            message = message or "no evaluation fitted in the budget"
        return TuningResult(
            x=np.asarray(book.best_x, dtype=float),
            fun=book.best_fun,
            x0=self.problem.x0,
            fun0=book.fun0,
            nfev=book.nfev,
            nit=book.iteration,
            success=bool(success and math.isfinite(book.best_fun)),
            message=message,
            names=self.problem.names,
            method="gradient",
            history=self.history,
            wall_time_s=self.elapsed(),
            n_simulations=book.n_simulations,
        )


# -- the method: solvers ----------------------------------------------------------------
def _slsqp(run: _GradientRun, u0: np.ndarray) -> str:
    """SLSQP on the epigraph form of the aggregate (:mod:`._epigraph`) from ``u0``."""
    from scipy.optimize import minimize

    nv = run.nv
    epi = Epigraph(run.req.aggregate, run.req.cvar_alpha, nv, run.n_train, run.surrogate)
    v0, bounds = epi.start(u0)
    res = minimize(
        epi.objective,
        v0,
        jac=True,
        method="SLSQP",
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": epi.constraints, "jac": epi.jacobian}],
        callback=run.iterate,
        options={"maxiter": run.opts.maxiter, "ftol": run.opts.ftol},
    )
    message = f"SLSQP ({run.opts.mode} mode): {res.message}"
    u_end = np.clip(res.x[:nv], 0.0, 1.0)
    if u_end.tobytes() not in run.scored and not np.array_equal(u_end, u0):
        run.iterate(res.x)  # SLSQP's answer when it was not reported as an iterate
    return message


def _penalised_aggregate(
    surrogate: Callable[[np.ndarray], tuple], req: Requirements, u: np.ndarray
) -> tuple[float, np.ndarray]:
    """The aggregate of ``c_i + constraint_penalty max(0, g_i)`` at ``u``, its gradient."""
    c, dc, g, dg = surrogate(u)
    viol = g > 0
    pen = c + req.constraint_penalty * np.maximum(g, 0.0)
    dpen = dc + req.constraint_penalty * viol[:, None] * dg
    if req.aggregate == "mean":
        return float(pen.mean()), dpen.mean(axis=0)
    k = 1 if req.aggregate == "worst" else cvar_k(req.cvar_alpha, pen.size)
    top = np.argsort(pen)[-k:]
    return float(pen[top].mean()), dpen[top].mean(axis=0)


def _descent(
    u0: np.ndarray,
    surrogate_eval: Callable,
    iterate: Callable,
    req: Requirements,
    step0: float,
    maxiter: int,
) -> str:
    """Monotone projected steepest descent on the penalised surrogate aggregate.

    The step, in the max-norm of the unit cube, doubles after an accepted step (at most
    0.2) and is divided by 3 after a rejected one; a step is accepted when the
    aggregate decreases. Stops below a step of 1e-4 or after ``maxiter`` accepted steps.
    """
    u = u0.copy()
    f, grad = _penalised_aggregate(surrogate_eval, req, u)
    t = step0
    accepted = 0
    while accepted < maxiter:
        norm = float(np.abs(grad).max())
        if norm == 0.0:
            return "descent: zero gradient"
        u_new = np.clip(u - t * grad / norm, 0.0, 1.0)
        if np.array_equal(u_new, u):
            return "descent: the gradient points out of the bounds"
        f_new, g_new = _penalised_aggregate(surrogate_eval, req, u_new)
        if f_new < f:
            u, f, grad = u_new, f_new, g_new
            accepted += 1
            iterate(u)
            t = min(2.0 * t, 0.2)
        else:
            t /= 3.0
            if t < 1e-4:
                return f"descent: no decrease for steps down to 1e-4 ({accepted} steps)"
    return f"descent: {maxiter} steps"


# -- the method -------------------------------------------------------------------------
def gradient_method(
    problem: TuningProblem,
    budget: int,
    *,
    engine: Engine | str | None = None,
    seed: int = 0,
    callback: Callable[[dict[str, Any]], None] | None = None,
    state: dict[str, Any] | None = None,
    **options: Any,
) -> TuningResult:
    """Tune ``problem`` with SLSQP on the smooth surrogate and exact gradients (module notes).

    Parameters
    ----------
    problem : TuningProblem
    budget : int
        Simulations allowed (module notes for how gradients count).
    engine : Engine or str, optional
        Where the scenario evaluations go (default: threads).
    seed : int
        Unused (the method is deterministic); part of the resume fingerprint.
    callback : callable, optional
        Called after each iteration with ``iteration``, ``nfev``, ``n_simulations``,
        ``best_fun``, ``best_x``, ``batch_best``, ``surrogate``, ``elapsed_s``,
        ``budget``, ``state``.
    state : dict, optional
        Resume state, filled in place after each iteration (module notes).
    **options
        ``mode`` (``"auto"``, ``"forward"``, ``"reverse"``), ``tau_e_mm``, ``tau_r``,
        ``delta_p``, ``delta_e_mm`` (:class:`SmoothCost`), ``solver`` (``"slsqp"``,
        the default, or ``"descent"``, module notes), ``maxiter`` (iterations, default
        100), ``ftol`` (SLSQP, default 1e-6), ``step`` (first step of ``"descent"`` in
        the unit cube's max-norm, default 0.02), ``check`` (default false: check each
        scenario's gradient against central differences of its surrogate,
        :func:`~cobot_design.tuning.scenario_gradient.gradient_check`, and take a refused
        one as flat; ``2 * len(CHECK_STEPS)`` more runs per scenario and gradient, counted
        in the budget; each iteration's record then gives ``uninformative``, the count at
        its iterate).

    Returns
    -------
    TuningResult
        ``fun`` is the true training objective at ``x``.

    Raises
    ------
    ValueError
        Unknown options, kinematic robot parameters as variables, a resume state of
        another run.
    """
    opts = _parse_options(problem, options)
    state = state if state is not None else {}
    fp = fingerprint(problem, "gradient", seed, options)
    _check_state(state, fp)
    run = _GradientRun(problem, budget, opts, engine, callback, state, fp)
    message = ""
    try:
        try:
            u0 = run.start()
            if opts.solver == "descent":
                message = _descent(
                    u0, run.surrogate, run.iterate, problem.requirements, opts.step, opts.maxiter
                )
            else:
                message = _slsqp(run, u0)
        except _Stop:
            message = f"{opts.solver}: budget of {budget} simulations used ({opts.mode} mode)"
    finally:
        run.close()
    return run.result(message)


register_method(
    "gradient",
    gradient_method,
    summary="SLSQP on the smooth surrogate with exact gradients through the rollout",
)
