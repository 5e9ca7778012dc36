r"""Surrogate cost and its exact derivatives for one scenario (the gradient method's core).

The gradient tuning method (:mod:`~cobot_design.tuning.gradient`) asks this module, per
training scenario, for the smooth surrogate's components and their derivatives with
respect to the design values; engine workers run :func:`gradient_task`.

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
Along some quantised runs that linearisation is unstable (the step with exact angles
differentiated against the previous *rounded* angle sees a phantom velocity; measured:
one scenario of the shipped example's 36 reached 5e9 at a surrogate cost of 5):
:func:`gradient_check` compares a gradient with central differences of the surrogate
along it and calls it uninformative when it is ten times larger than every one
(derivations/smooth_run_cost.md, section 10); ``gradient_task`` runs it on request.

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
"""

from __future__ import annotations

import json
import math
import threading
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..simulation import prepare
from ._sensitivity import BUILD_LOCK, initial_accumulators, sensitivity
from .requirements import Requirements
from .scenarios import Scenario
from .smooth_cost import SmoothCost, components
from .variables import DesignVariable, from_unit, to_unit

__all__ = [
    "gradient_task",
    "ScenarioGradient",
    "scenario_gradient",
    "check_param_variables",
    "unit_jacobian",
    "FORWARD_MAX_VARIABLES",
    "auto_mode",
    "KINEMATIC_PARAMS",
    "CHECK_STEPS",
    "CHECK_RATIO",
    "gradient_check",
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
    x: Sequence[float] | np.ndarray,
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
        :class:`SmoothCost` settings), ``mode``; optional ``check`` (true: add the keys
        of :func:`gradient_check` for a run that did not diverge).

    Returns
    -------
    dict
        ``cost``, ``dcost``, ``constraint``, ``dconstraint`` (lists), ``values``,
        ``n_done``, ``n``, ``w_max``; a diverged run has no cost (``n_done < n``).
    """
    variables = [DesignVariable.from_dict(v) for v in task["variables"]]
    cost = SmoothCost(Requirements.from_dict(task["requirements"]), **task["surrogate"])
    scenario = Scenario.from_dict(task["scenario"])
    at = (scenario, task["controller"], task["gains"], variables, task["x"], cost)
    r = scenario_gradient(*at, task["mode"])
    if task.get("check") and r["n_done"] == r["n"]:
        r.update(gradient_check(*at, r["dcost"], mode=task["mode"]))
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()}


#: Steps, in unit-cube coordinates, of the central differences of :func:`gradient_check`
#: (0.008-0.04 in ``ln K`` for the shipped example's gains).
CHECK_STEPS = (0.001, 0.004)

#: :func:`gradient_check` calls a scenario's gradient uninformative when its slope along
#: its own direction exceeds this many times every central difference's.
CHECK_RATIO = 10.0


def gradient_check(
    scenario: Scenario,
    controller: str,
    gains: Sequence[float],
    variables: Sequence[DesignVariable],
    x: Sequence[float],
    cost: SmoothCost,
    dcost: Sequence[float],
    steps: Sequence[float] = CHECK_STEPS,
    ratio: float = CHECK_RATIO,
    mode: str = "forward",
) -> dict[str, Any]:
    r"""Whether one scenario's AD gradient of the surrogate is informative (derivation s. 10).

    The straight-through derivative of a run with encoders is not the derivative of the
    quantised run, and along some runs its linearised loop is unstable: the tangents
    grow exponentially while the run's cost does not move
    (derivations/smooth_run_cost.md, section 10). This compares the AD slope along the
    gradient's own direction ``d = g_u / |g_u|`` in the unit cube (``g_u`` the gradient
    with respect to the unit coordinates), ``|g_u|``, with central differences of the
    surrogate cost along ``d``, ``(c(u + h d) - c(u - h d)) / (2 h)`` for each step
    ``h`` (clipped into the cube, the difference divided by the distance covered), and
    calls the gradient uninformative when ``|g_u| > ratio * max_h |difference_h|``.
    Two runs per step. A step whose run diverges, or that the bounds leave no room
    for, is not counted; with none counted, or ``g_u = 0``, the gradient is informative.

    Parameters
    ----------
    scenario, controller, gains, variables, x, cost
        As :func:`scenario_gradient`.
    dcost : sequence of float
        The surrogate cost's gradient with respect to the design values ``x``.
    steps : sequence of float
        Steps ``h`` in unit coordinates, each in ``(0, 0.5)``.
    ratio : float
        Threshold (> 1).
    mode : {"forward", "reverse"}
        The derivative library whose runs give the surrogate's values (the one the
        gradient used: no other is built).

    Returns
    -------
    dict
        ``check_ad_slope`` (``|g_u|``, cost per unit of the unit cube),
        ``check_fd_slopes`` (per step; NaN where not counted), ``informative`` (bool).
    """
    if not all(0 < h < 0.5 for h in steps) or not steps:
        raise ValueError(f"steps must lie in (0, 0.5), got {list(steps)!r}")
    if not ratio > 1:
        raise ValueError(f"ratio must be > 1, got {ratio!r}")
    xv = np.asarray(x, dtype=float)
    g_u = np.asarray(dcost, dtype=float) * unit_jacobian(variables, xv)
    ad = float(np.linalg.norm(g_u))
    fd = np.full(len(steps), np.nan)
    if ad > 0 and np.isfinite(ad):
        u, d = to_unit(variables, xv), g_u / ad
        for j, h in enumerate(steps):
            up, um = np.clip(u + h * d, 0, 1), np.clip(u - h * d, 0, 1)
            t = float((up - um) @ d)
            if t <= 0:
                continue
            c = [
                scenario_gradient(
                    scenario, controller, gains, variables, from_unit(variables, v), cost, mode
                )
                for v in (up, um)
            ]
            if all(r["n_done"] == r["n"] for r in c):
                fd[j] = (c[0]["cost"] - c[1]["cost"]) / t
    counted = fd[np.isfinite(fd)]
    informative = counted.size == 0 or not ad > ratio * float(np.abs(counted).max())
    return {"check_ad_slope": ad, "check_fd_slopes": fd.tolist(), "informative": bool(informative)}
