"""Cost profiles: the training objective along each design variable around a design.

:func:`cost_profiles` sweeps each design variable in turn over a window around ``x``
(the others held at ``x``), in the unit coordinates of
:func:`~cobot_design.tuning.variables.to_unit` (so a log-scaled gain is swept by equal
factors), and gives the slope of the objective at ``x`` along each variable: the exact
derivative of the smooth surrogate from :mod:`cobot_design.tuning.gradient` when that
module offers one (``gradient="ad"``), else central finite differences of the objective
itself with step ``fd_step`` in unit coordinates (``gradient="fd"``); the result says
which (:attr:`CostProfiles.gradient_kind`; with ``"auto"``, a design where the AD
derivative of a run is not finite gets the sweep's own central differences,
:func:`profile_slope`, and ``"fd"``). The AD slope is that of the surrogate the
gradient method minimises (log-sum-exp for the maximum, its own smooth completion term,
derivations/smooth_run_cost.md section 4), not of the objective itself, whose
completion ramps (section 9) have kinks and whose runs can change abruptly with a gain
(coarse encoders, a pusher leaving the path); there the two slopes differ. A scenario
whose AD gradient fails
:func:`~cobot_design.tuning.scenario_gradient.gradient_check` (ten times every central
difference of its surrogate along it: a blown-up straight-through derivative,
derivations/smooth_run_cost.md section 10) is left out of the AD slopes, and the figure
says how many (:attr:`CostProfiles.ad_excluded`). All runs of a profile are one batched
evaluation per variable.

Slopes are reported per unit of the variable's *plot coordinate*: ``d f / d ln x`` for a
log-scaled variable, ``d f / d x`` for a linear one, so that a tangent drawn on the
profile's axes (log axis for log variables) is a straight line.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .engines import Engine, get_engine
from .problem import TuningProblem
from .scenario_gradient import CHECK_RATIO, CHECK_STEPS
from .variables import from_unit, to_unit
from .worker_results import check_gradient_result

__all__ = ["CostProfiles", "cost_profiles", "plot_cost_profiles", "profile_slope"]


@dataclass(frozen=True)
class CostProfiles:
    """Outcome of :func:`cost_profiles`.

    Attributes
    ----------
    names : tuple of str
        Design variable names.
    scales : tuple of str
        ``"log"`` or ``"linear"`` per variable.
    x : numpy.ndarray, (n,)
        The design the profiles pass through.
    fun : float
        Objective at ``x``.
    values : list of numpy.ndarray
        Per variable, the values swept (sorted, ``x_i`` included).
    costs : list of numpy.ndarray
        Per variable, the objective at each value.
    slopes : numpy.ndarray, (n,)
        Slope of the objective at ``x`` per plot coordinate (module notes); NaN where
        unavailable.
    gradient_kind : str
        ``"ad"`` (algorithmic differentiation of the smooth surrogate) or ``"fd"``
        (central finite differences of the objective).
    n_simulations : int
        Runs simulated for the profiles and the slopes.
    ad_excluded : int
        Training scenarios whose AD gradient failed
        :func:`~cobot_design.tuning.scenario_gradient.gradient_check` (its slope more
        than ``CHECK_RATIO`` times every central difference of the surrogate's) and was left out of
        the AD slopes (0 for finite differences).
    ad_scenarios : int
        Training scenarios whose AD gradient was computed (0 for finite differences).
    """

    names: tuple[str, ...]
    scales: tuple[str, ...]
    x: np.ndarray
    fun: float
    values: list[np.ndarray]
    costs: list[np.ndarray]
    slopes: np.ndarray
    gradient_kind: str
    n_simulations: int
    ad_excluded: int = 0
    ad_scenarios: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict.

        Returns
        -------
        dict
        """
        return {
            "names": list(self.names),
            "scales": list(self.scales),
            "x": self.x.tolist(),
            "fun": self.fun,
            "values": [v.tolist() for v in self.values],
            "costs": [c.tolist() for c in self.costs],
            "slopes": [None if not np.isfinite(s) else float(s) for s in self.slopes],
            "gradient_kind": self.gradient_kind,
            "n_simulations": self.n_simulations,
            "ad_excluded": self.ad_excluded,
            "ad_scenarios": self.ad_scenarios,
        }


def _ad_gradient() -> Callable[..., Any] | None:
    """An AD gradient of the objective's smooth surrogate, if :mod:`.gradient` has one.

    ``gradient.objective_gradient(problem, x, engine=...)`` if that module defines it,
    else one built on ``gradient.gradient_task`` (one compiled rollout with exact
    derivatives per training scenario): the per-run surrogate cost plus the constraint
    penalty where the surrogate constraint is positive, aggregated as the requirements
    say (the mean; the worst run's; the mean of the ``ceil(alpha n)`` worst runs'),
    differentiated with respect to the design values ``x``. Each scenario's gradient is
    checked against central differences of its surrogate
    (:func:`~cobot_design.tuning.scenario_gradient.gradient_check`, four more runs each); one
    that fails is left out of the aggregate's gradient (its cost still ranks it among the
    worst runs), and the function returns ``(gradient, n_excluded, n_scenarios)``.
    """
    try:
        from . import gradient
    except ImportError:
        return None
    direct = getattr(gradient, "objective_gradient", None)
    if direct is not None:
        return direct
    task_fn = getattr(gradient, "gradient_task", None)
    if task_fn is None:
        return None

    def objective_gradient(
        problem: TuningProblem, x: Any, engine: Any = None
    ) -> tuple[np.ndarray, int, int]:
        req = problem.requirements
        x = problem.check_X(x)[0]
        G, _ = problem.expand(x[None, :])
        variables = [v.to_dict() for v in problem.variables]
        tasks = [
            {
                "scenario": s.to_dict(),
                "controller": problem.controller,
                "gains": G[0].tolist(),
                "variables": variables,
                "x": x.tolist(),
                "requirements": req.to_dict(),
                "surrogate": {},
                "mode": "forward",
                "check": True,
            }
            for s in problem.train
        ]
        own = engine is None or isinstance(engine, str)
        eng = get_engine(engine)
        try:
            res = eng.map(task_fn, tasks)
        finally:
            if own:
                eng.close()
        n = len(tasks)
        if type(res) is not list or len(res) != n:
            got = len(res) if type(res) is list else type(res).__name__
            raise ValueError(f"engine {eng!r} returned {got} results for {n} tasks")
        c = np.zeros(n)
        dc = np.zeros((n, x.size))
        useful = np.ones(n, dtype=bool)
        for i, r in enumerate(res):
            where = f"scenario {tasks[i]['scenario'].get('name', '?')!r} from {eng!r}"
            check_gradient_result(r, x.size, where)
            if r["n_done"] < r["n"]:  # diverged: the finite penalty, flat in x
                c[i] = req.divergence_penalty
                continue
            pen = req.constraint_penalty * max(float(r["constraint"]), 0.0)
            c[i] = float(r["cost"]) + pen
            dc[i] = np.asarray(r["dcost"], dtype=float)
            if pen > 0:
                dc[i] += req.constraint_penalty * np.asarray(r["dconstraint"], dtype=float)
            useful[i] = r.get("informative", True) is not False
        rows = np.arange(n)
        if req.aggregate != "mean":
            k = 1 if req.aggregate == "worst" else max(1, math.ceil(req.cvar_alpha * n - 1e-9))
            rows = np.argsort(c)[::-1][:k]
        kept = rows[useful[rows]]
        g = dc[kept].mean(axis=0) if kept.size else np.full(x.size, np.nan)
        return g, int(n - useful.sum()), n

    return objective_gradient


def cost_profiles(
    problem: TuningProblem,
    x: Any,
    *,
    n_points: int = 9,
    half_width: float = 0.15,
    fd_step: float = 0.02,
    gradient: str = "auto",
    engine: Engine | str | None = None,
) -> CostProfiles:
    """Sweep the training objective along each design variable around ``x``.

    Parameters
    ----------
    problem : TuningProblem
    x : array_like, (n_vars,)
        The design (e.g. the tuned one).
    n_points : int
        Values per variable (>= 3), evenly spaced in unit coordinates over
        ``u_i +- half_width`` (clipped to the bounds), ``x_i`` added.
    half_width : float
        Half-width of the window in unit coordinates, in (0, 1].
    fd_step : float
        Finite-difference step in unit coordinates, in (0, 0.5).
    gradient : {"auto", "ad", "fd"}
        Slope source: ``"auto"`` uses AD where :mod:`cobot_design.tuning.gradient`
        offers ``objective_gradient``, else finite differences.
    engine : Engine or str, optional
        Where the runs go.

    Returns
    -------
    CostProfiles

    Raises
    ------
    ValueError
        Bad settings, or ``gradient="ad"`` when no AD gradient is available.
    """
    x = problem.check_X(x)[0]
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 3:
        raise ValueError(f"n_points must be an integer >= 3, got {n_points!r}")
    if not 0 < half_width <= 1:
        raise ValueError(f"half_width must lie in (0, 1], got {half_width!r}")
    if not 0 < fd_step < 0.5:
        raise ValueError(f"fd_step must lie in (0, 0.5), got {fd_step!r}")
    if gradient not in ("auto", "ad", "fd"):
        raise ValueError(f"gradient must be 'auto', 'ad' or 'fd', got {gradient!r}")
    ad = _ad_gradient() if gradient in ("auto", "ad") else None
    if gradient == "ad" and ad is None:
        raise ValueError(
            "no AD gradient: cobot_design.tuning.gradient offers no objective_gradient"
        )
    variables = problem.variables
    u = to_unit(variables, x)
    own = engine is None or isinstance(engine, str)
    eng = get_engine(engine)
    n_sim = 0
    values, costs = [], []
    try:
        fun = float(problem.evaluate(x[None, :], engine=eng).objective[0])
        n_sim += len(problem.train)
        slopes = np.full(len(variables), np.nan)
        for i, v in enumerate(variables):
            grid = np.clip(np.linspace(u[i] - half_width, u[i] + half_width, n_points), 0, 1)
            grid = np.unique(grid)
            grid = grid[~np.isclose(grid, u[i], rtol=0, atol=1e-12)]
            extra = []
            if ad is None:
                lo, hi = max(u[i] - fd_step, 0.0), min(u[i] + fd_step, 1.0)
                extra = [lo, hi]
            U = np.tile(u, (grid.size + len(extra), 1))
            U[:, i] = np.r_[grid, extra]
            X = from_unit(variables, U)
            f = problem.evaluate(X, engine=eng).objective
            n_sim += X.shape[0] * len(problem.train)
            vals = np.r_[X[: grid.size, i], x[i]]
            cs = np.r_[f[: grid.size], fun]
            order = np.argsort(vals)
            values.append(vals[order])
            costs.append(cs[order])
            if ad is None:
                a, b = X[grid.size, i], X[grid.size + 1, i]
                da = np.log(b) - np.log(a) if v.scale == "log" else b - a
                slopes[i] = (f[grid.size + 1] - f[grid.size]) / da if da > 0 else np.nan
        sweep = False  # the sweep's own central differences stand in for the slopes
        ad_excluded = ad_scenarios = 0
        if ad is not None:
            got = _ad_slopes(ad, problem, x, eng, strict=gradient == "ad")
            n_sim += got[3]
            if got[0] is None:
                sweep = True
            else:
                slopes, ad_excluded, ad_scenarios = got[0], got[1], got[2]
    finally:
        if own:
            eng.close()
    out = CostProfiles(
        names=problem.names,
        scales=tuple(v.scale for v in variables),
        x=x,
        fun=fun,
        values=values,
        costs=costs,
        slopes=slopes,
        gradient_kind="ad" if ad is not None and not sweep else "fd",
        n_simulations=n_sim,
        ad_excluded=ad_excluded,
        ad_scenarios=ad_scenarios,
    )
    if sweep:
        return replace(out, slopes=np.array([profile_slope(out, i) for i in range(len(values))]))
    return out


def _ad_slopes(
    ad: Callable[..., Any], problem: TuningProblem, x: np.ndarray, eng: Any, strict: bool
) -> tuple[np.ndarray | None, int, int, int]:
    """AD slopes per plot coordinate, scenarios left out, checked, and runs simulated.

    The slopes are None where the AD derivative is not finite and ``strict`` is false
    (``gradient="auto"``: the sweep's own differences stand in).
    """
    n_sim = len(problem.train)
    excluded = checked = 0
    try:
        g = ad(problem, x, engine=eng)  # df/dx, or (df/dx, left out, scenarios)
        if isinstance(g, tuple):
            g, excluded, checked = g
            n_sim += 2 * len(CHECK_STEPS) * len(problem.train)  # the checks' runs
        g = np.asarray(g, dtype=float).ravel()
    except ValueError as exc:
        # "auto" only: a design where the surrogate's AD derivative is not finite
        # (the shipped example's racing result hit one) keeps its profiles
        if strict or not re.search(r"dcost|dconstraint", str(exc)):
            raise
        return None, 0, 0, n_sim
    scale = [xi if v.scale == "log" else 1.0 for v, xi in zip(problem.variables, x, strict=True)]
    return g * np.asarray(scale), int(excluded), int(checked), n_sim


def profile_slope(profiles: CostProfiles, i: int) -> float:
    """The profile's own slope at the design along variable ``i``, per plot coordinate.

    The central difference of the swept objective between the design's two neighbours
    in the sweep (one-sided at a bound), in ``ln x`` for a log-scaled variable; NaN with
    fewer than two values.

    Parameters
    ----------
    profiles : CostProfiles
    i : int
        Index of the design variable.

    Returns
    -------
    float
    """
    vals, cs = profiles.values[i], profiles.costs[i]
    log = profiles.scales[i] == "log"
    t = np.log(vals) if log else np.asarray(vals, dtype=float)
    k = int(np.argmin(np.abs(vals - profiles.x[i])))
    lo, hi = max(k - 1, 0), min(k + 1, len(vals) - 1)
    if hi == lo or t[hi] == t[lo]:
        return float("nan")
    return float((cs[hi] - cs[lo]) / (t[hi] - t[lo]))


def plot_cost_profiles(profiles: CostProfiles, title: str = "") -> Any:
    """One panel per design variable: the objective along it and its slope at ``x``.

    A finite-difference slope is the slope of the plotted objective: it is drawn as a
    short tangent through the design. An AD slope is that of the smooth surrogate (a
    different function, module notes): drawn over the objective it was a line of
    another function's slope, near vertical where the surrogate's completion term is
    steep, so it is not drawn; each panel's title gives it beside the profile's own
    slope (:func:`profile_slope`).

    Parameters
    ----------
    profiles : CostProfiles
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    n = len(profiles.names)
    cols = min(n, 2)
    rows = -(-n // cols)
    fig, axs = plt.subplots(
        rows, cols, figsize=(5.5 * cols, 3.8 * rows), squeeze=False, layout="constrained"
    )
    for i, name in enumerate(profiles.names):
        ax = axs[i // cols][i % cols]
        vals, cs = profiles.values[i], profiles.costs[i]
        log = profiles.scales[i] == "log"
        per = f"per unit of ln {name}" if log else f"per unit of {name}"
        ax.plot(vals, cs, "o-", ms=4, label="training objective")
        xi = profiles.x[i]
        ax.plot([xi], [profiles.fun], "r*", ms=12, label="design")
        s = profiles.slopes[i]
        lo, hi = float(np.min(cs)), float(np.max(cs))
        pad = 0.15 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1.0)
        ax.set_ylim(lo - pad, hi + pad)
        notes = [f"the profile's {profile_slope(profiles, i):.3g}"]
        if np.isfinite(s) and profiles.gradient_kind == "fd":
            t0 = np.log(xi) if log else xi
            span = (np.log(vals[-1]) - np.log(vals[0])) if log else vals[-1] - vals[0]
            t = t0 + np.array([-1.0, 1.0]) * span / 6  # a short tangent through the design
            ax.plot(
                np.exp(t) if log else t,
                profiles.fun + s * (t - t0),
                "--",
                color="C3",
                label="finite-difference slope",
            )
            notes.append(f"finite differences {s:.3g}")
        elif np.isfinite(s) or profiles.ad_excluded:
            notes.append(f"AD of the smooth surrogate {s:.3g}")
        text = f"slope at the design, {per}:\n" + "; ".join(notes)
        if profiles.ad_excluded and profiles.gradient_kind == "ad":  # uninformative ones
            text += (
                f"\nAD leaves out {profiles.ad_excluded} of {profiles.ad_scenarios} scenarios "
                f"(slope > {CHECK_RATIO:g}x their central differences)"
            )
        ax.set_title(text, fontsize=7, loc="left")
        if log:
            from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

            ax.set_xscale("log")
            # every label a plain number: the powers of ten read "10^0" beside "0.5"
            ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
            lo_v, hi_v = float(np.min(vals)), float(np.max(vals))
            if np.floor(np.log10(hi_v)) > np.ceil(np.log10(lo_v)):  # two labelled decades
                ax.xaxis.set_minor_formatter(NullFormatter())
            else:  # at most one power of ten in range: label 2 and 5 times each decade
                # (matplotlib's log formatter labels a version-dependent subset there)
                ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
                ax.xaxis.set_minor_formatter(FormatStrFormatter("%g"))
        # the objective's own values on the axis, not an offset ("+1.133e2") to add
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_xlabel(f"{name} (SI units of the gain{', log axis' if log else ''})")
        ax.set_ylabel("training objective (mm-equivalent)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for j in range(n, rows * cols):
        axs[j // cols][j % cols].set_visible(False)
    if title:
        fig.suptitle(title)
    return fig
