r"""Gradient-based tuning with exact derivatives through the rollout (issue 10, method 1).

The method minimises the smooth surrogate of the requirements
(:mod:`~cobot_design.tuning.smooth_cost`) over the unit cube of the design variables
with SciPy's SLSQP, and reports the *true* objective (the one every method is compared
on, :meth:`TuningProblem.evaluate`) at each iterate.

Derivatives. For each training scenario, one compiled call
(:mod:`~cobot_design.tuning._sensitivity`) runs the whole rollout and returns the
surrogate's components and their exact derivatives (CasADi algorithmic differentiation
of the sampled-data step, accumulated over every sample) with respect to the design
entries of the constants vector: gains (its ``gains`` block) and robot parameters (its
``p`` block). Forward mode propagates ``n`` tangents; reverse mode stores the run and
sweeps two adjoints back (a run's cost and its constraint), whatever ``n``. The rollout
is the full run (no shortened horizon). The chain rule to the unit cube:
``dx/du = x ln(upper/lower)`` on a log scale, ``upper - lower`` on a linear one
(derivations/smooth_run_cost.md, section 7).

Encoders. The rounding ``floor`` has a zero derivative, which cuts the feedback through
the measured angles out of the derivative (measured on a 30 s circle run with 16384
counts: the plain AD gradient is ~100 times smaller than with exact angles and
unrelated to the cost's trend). The derivatives are therefore those of the
*straight-through* quantiser: the tangents (or adjoints) of the step with exact angles
(``resolution = 0``), taken along the quantised run, whose values are untouched
(derivations/smooth_run_cost.md, section 6).

Speed, measured for a 30 s run (benchmarks/bench_gradient.py, two runs, in units of one
compiled simulation measured in the same run; this shared 2-core machine at a load
average of 5-9, so single figures scatter by ~30%). The derivative libraries are C,
compiled once (2.5-16 s, "cold") and then found in the verified disk cache by any later
process in 0.07-0.27 s (generation of the source that names them, SHA-256 check,
``dlopen``; no compilation). Per gradient of one scenario, with the straight-through
quantiser the method uses: forward mode 2.7-3.1 (4 variables) and 11-14 (12); reverse
mode 2.1-4.0 (4) and 3.1-3.4 (12); one-sided finite differences through the compiled
loop (``n + 1`` runs) 5.0-5.1 (4) and 10-16 (12), central ones 8-9 and 23-34. CasADi's
virtual machine takes 280-440 (4) and 140-220 (12), with 250 and 50 MB more resident
memory, for the same two reverse-mode gradients; CasADi's ``jit`` of that Function
11-26 per call after a 9-27 s compile that no process reuses. All agree with the
compiled gradient to 1.4e-13 relative. Ten interleaved repeats (medians,
straight-through): forward 2.1 (1 variable), 2.5 (2), 3.6 (4), 4.8 (6); reverse 3.2.

The rule (``mode="auto"``, :func:`auto_mode`): the compiled AD gradient, never finite
differences, since it costs 0.2-0.8 of one-sided differences at 4 and 12 variables
(and at 1 variable ties with them, 2.1 against 2 runs, while its straight-through
derivative through the encoders is not what differences of the rounded run give);
forward mode up to :data:`FORWARD_MAX_VARIABLES` = 5 variables, reverse mode beyond
(forward is cheaper at 1-2 variables and far dearer at 12; at 4 the two modes were
within the measurements' scatter, faster one way in two runs and the other in two).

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

Refused, with a ValueError: robot parameters that move the kinematics (``L1``, ``L2``:
the joint reference and the initial pose are computed numerically outside the
rollout, so their derivative would be incomplete), unknown options; without a C
compiler the method raises RuntimeError.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import unknown_keys
from ..simulation import prepare
from ._epigraph import Epigraph, cvar_k
from ._resume import point_matrix, record_list, state_number, value_vector, verified_value
from ._sensitivity import BUILD_LOCK, initial_accumulators, sensitivity
from .engines import Engine, get_engine
from .method_registry import register_method
from .methods import TuningResult, fingerprint
from .problem import TuningProblem
from .requirements import Requirements
from .scenarios import Scenario
from .smooth_cost import SmoothCost, components
from .variables import DesignVariable, from_unit, to_unit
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

#: ``mode="auto"`` uses forward mode up to this many design variables, reverse beyond
#: (measured: cheaper at 1-2, a tie at 4, far dearer at 12; see the module notes).
FORWARD_MAX_VARIABLES = 5


def auto_mode(n_variables: int) -> str:
    """The derivative mode ``mode="auto"`` takes for ``n_variables`` design variables.

    The measured rule of the module notes: compiled AD, forward mode up to
    :data:`FORWARD_MAX_VARIABLES`, reverse mode beyond (finite differences through the
    compiled loop were slower at 4 and 12 variables, so they are never chosen).

    Parameters
    ----------
    n_variables : int
        Number of design variables (>= 1).

    Returns
    -------
    str
        ``"forward"`` or ``"reverse"``.

    Raises
    ------
    ValueError
        ``n_variables < 1``.
    """
    if n_variables < 1:
        raise ValueError(f"n_variables must be >= 1, got {n_variables}")
    return "forward" if n_variables <= FORWARD_MAX_VARIABLES else "reverse"


#: Robot parameters refused as design variables (they move the kinematics).
KINEMATIC_PARAMS = ("L1", "L2")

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
}


def check_param_variables(variables: Sequence[DesignVariable]) -> None:
    """Refuse design variables whose derivative the rollout cannot give (module notes).

    Parameters
    ----------
    variables : sequence of DesignVariable

    Raises
    ------
    ValueError
        For a robot parameter in :data:`KINEMATIC_PARAMS`.
    """
    for v in variables:
        if v.kind == "param" and v.name in KINEMATIC_PARAMS:
            raise ValueError(
                f"design variable {v.name!r}: the gradient method cannot tune link "
                f"lengths {list(KINEMATIC_PARAMS)} (the joint reference and the initial "
                f"pose depend on them outside the differentiated rollout); use method "
                f"'cma' or 'coordinate'"
            )


def unit_jacobian(variables: Sequence[DesignVariable], x: np.ndarray) -> np.ndarray:
    """``dx_i / du_i`` of :func:`~cobot_design.tuning.variables.from_unit` at ``x``.

    Parameters
    ----------
    variables : sequence of DesignVariable
    x : numpy.ndarray, (n,)
        Design values.

    Returns
    -------
    numpy.ndarray, (n,)
        ``x ln(upper / lower)`` (log scale) or ``upper - lower`` (linear).
    """
    return np.array(
        [
            xi * math.log(v.upper / v.lower) if v.scale == "log" else v.upper - v.lower
            for v, xi in zip(variables, x, strict=True)
        ]
    )


# -- one scenario ---------------------------------------------------------------------
_PREPARED: OrderedDict[str, tuple] = OrderedDict()
_PREP_LOCK = threading.Lock()
_PREP_SIZE = 128


def _prepared(scenario: Scenario, controller: str) -> tuple:
    """The run's structure and numeric vectors (base gains and parameters), cached."""
    key = json.dumps([scenario.to_dict(), controller], sort_keys=True)
    with _PREP_LOCK:
        if key in _PREPARED:
            _PREPARED.move_to_end(key)
            return _PREPARED[key]
    kw = scenario.simulate_kwargs()
    human = kw.pop("human")
    path = kw.pop("path")
    with BUILD_LOCK:  # building a step is CasADi symbolics: not thread-safe
        prep = prepare(path, controller, **kw)
        z0, c, seq = prep.initial_vectors(None, human)
    value = (prep, z0, c, seq)
    with _PREP_LOCK:
        _PREPARED[key] = value
        if len(_PREPARED) > _PREP_SIZE:
            _PREPARED.popitem(last=False)
    return value


class ScenarioGradient(dict):
    """Surrogate components of one run and their derivatives (a plain dict).

    Keys: ``values`` (the :data:`~cobot_design.tuning.smooth_cost.COMPONENTS`),
    ``jacobian`` (``(6, n)`` w.r.t. the design values, forward mode) or ``cost`` /
    ``constraint`` and their gradients ``dcost``, ``dconstraint`` (reverse mode, and
    also filled in forward mode), ``w_max`` (the motor limit, rad/s), ``n_done`` and
    ``n`` (samples good / run: a diverged run has ``n_done < n``), ``mode``.
    """


def scenario_gradient(
    scenario: Scenario,
    controller: str,
    gains: Sequence[float],
    variables: Sequence[DesignVariable],
    x: Sequence[float],
    cost: SmoothCost,
    mode: str = "forward",
) -> ScenarioGradient:
    """Surrogate cost, constraint and their exact gradients for one scenario.

    Parameters
    ----------
    scenario : Scenario
    controller : str
        Registered controller name.
    gains : sequence of float
        Every gain of the controller (the design ones are overwritten by ``x``).
    variables : sequence of DesignVariable
    x : sequence of float
        Design values (gains and robot parameters), SI.
    cost : SmoothCost
    mode : {"forward", "reverse"}

    Returns
    -------
    ScenarioGradient
        Gradients with respect to the design values ``x`` (not the unit cube).
    """
    check_param_variables(variables)
    prep, z0, c0, seq = _prepared(scenario, controller)
    sim = prep.sim
    c = c0.copy()
    gnames = list(prep.controller.gain_names)
    pnames = list(prep.model.param_names)
    c[sim.c["gains"]] = np.asarray(gains, dtype=float)
    idx = []
    for v, xv in zip(variables, x, strict=True):
        if v.kind == "gain":
            i = sim.c["gains"].start + gnames.index(v.name)
        else:
            i = sim.c["p"].start + pnames.index(v.name)
        c[i] = float(xv)
        idx.append(i)
    n = prep.n_samples
    za0 = np.r_[z0, initial_accumulators()]
    h = cost.temperatures
    curve = prep.curve
    w_max = float(c[sim.c["w_max"].start])
    max_speed = prep.settings["max_joint_speed"]
    kw = dict(
        nz=sim.z.size,
        s_h=sim.z["s_h"].start,
        e_motor=sim.z["E"].start + 1,
        n=n,
        n_motors=prep.model.n_gears,
        s0=curve.s0,
        span=curve.s1 - curve.s0,
        tau_e=cost.tau_e_mm,
        tau_r=cost.tau_r,
    )
    out = ScenarioGradient(w_max=w_max, n=n, mode=mode)
    # straight-through quantiser: the tangents are those of the step with exact angles,
    # taken along the quantised run (module notes)
    res_i = sim.c["resolution"].start
    c_d = c
    if c[res_i] != 0.0:
        c_d = c.copy()
        c_d[res_i] = 0.0
    if mode == "forward":
        F = sensitivity(sim, "forward", tuple(idx), 0)
        za, dza, done = F(za0, c, seq, h, n, max_speed, c_deriv=c_d)
        out["n_done"], out["progress"] = done, (za[kw["s_h"]] - curve.s0) / kw["span"]
        if done < n:
            return out
        vals, G = components(za, **kw)
        J = G @ dza
        out["values"], out["jacobian"] = vals, J
        cv, dc = cost.run_cost(vals, w_max)
        gv, dg = cost.constraint(vals, w_max)
        out.update(cost=cv, dcost=dc @ J, constraint=gv, dconstraint=dg @ J)
    elif mode == "reverse":
        R = sensitivity(sim, "reverse", (), 2)
        za, done, tape = R.record(za0, c, seq, h, n, max_speed)
        out["n_done"], out["progress"] = done, (za[kw["s_h"]] - curve.s0) / kw["span"]
        if done < n:
            return out
        vals, G = components(za, **kw)
        cv, dc = cost.run_cost(vals, w_max)
        gv, dg = cost.constraint(vals, w_max)
        adj_c = R.backward(tape, np.column_stack([G.T @ dc, G.T @ dg]), c_deriv=c_d)
        out["values"] = vals
        out.update(cost=cv, dcost=adj_c[idx, 0], constraint=gv, dconstraint=adj_c[idx, 1])
    else:
        raise ValueError(f"mode must be 'forward' or 'reverse', got {mode!r}")
    return out


def gradient_task(task: Mapping[str, Any]) -> dict[str, Any]:
    """One scenario's surrogate and gradients from plain data (an engine worker's job).

    Parameters
    ----------
    task : mapping
        ``scenario`` (:meth:`Scenario.to_dict`), ``controller``, ``gains`` (every gain),
        ``variables`` (:meth:`DesignVariable.to_dict` each), ``x`` (design values),
        ``requirements`` (:meth:`Requirements.to_dict`), ``surrogate`` (the
        :class:`SmoothCost` settings), ``mode``.

    Returns
    -------
    dict
        ``cost``, ``dcost``, ``constraint``, ``dconstraint`` (lists), ``values``,
        ``n_done``, ``n``, ``w_max``; a diverged run has no cost (``n_done < n``).
    """
    variables = [DesignVariable.from_dict(v) for v in task["variables"]]
    cost = SmoothCost(Requirements.from_dict(task["requirements"]), **task["surrogate"])
    r = scenario_gradient(
        Scenario.from_dict(task["scenario"]),
        task["controller"],
        task["gains"],
        variables,
        task["x"],
        cost,
        task["mode"],
    )
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()}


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
    return _Options(mode, solver, surrogate, step0, maxiter, ftol)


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
        self.per_grad = self.n_train * (1 + self.nv)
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
        for i, r in enumerate(res):
            name = self.scen_dicts[i].get("name", "?")
            check_gradient_result(r, nv, f"scenario {name!r} from {self.eng!r}")
            if r["n_done"] < r["n"]:  # diverged: the requirements' finite penalty, flat
                prog = min(max(float(r["progress"]), 0.0), 1.0)
                c[i] = req.divergence_penalty + req.w_uncovered * (1.0 - prog)
                g[i] = 1.0
                continue
            c[i], g[i] = r["cost"], r["constraint"]
            dc[i], dg[i] = np.asarray(r["dcost"]) * dxdu, np.asarray(r["dconstraint"]) * dxdu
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
        the unit cube's max-norm, default 0.02).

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
