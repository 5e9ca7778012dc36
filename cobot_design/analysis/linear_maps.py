r"""Stability maps over two gains, and the effect of the sample period and the motor.

Built on :mod:`cobot_design.analysis.linear`: at one time ``t`` of the run the sampled
closed loop is linearised for every point of a gain grid and a growth rate (1/s) is
mapped.

Metric (``metric``)
    ``"window"`` (default): the largest finite-time Lyapunov exponent of the linear
    time-varying loop over ``[t, t + window]``: the reduced Jacobians along the run are
    multiplied with QR re-orthonormalisation, :math:`\lambda_1 = \sum_j \ln|R_{j,11}| /
    (n T_s)`. ``"frozen"``: ``ln(rho) / T_s`` of the frozen-time eigenvalues at ``t``.
    The loop varies along the path and the velocity-ratio law switches its active
    joint (Omega of Eq. (9) puts 0 on the joint with the larger ratio), so frozen-time
    eigenvalues wander across the unit circle: with the paper's gains on the circle
    they reach ``+8.3 1/s`` (``rho = 1.0083``) at t = 16.7 s although the run converges.
    The window metric averages that variation; a window shorter than about 0.5 s is
    biased upward by transient (non-normal) growth.
Threshold (``growth_tol``, default :data:`GROWTH_TOL` = 5 1/s)
    The slow "steering" modes of the cobot (transverse error and heading, rates of
    0.05-3 1/s, set by the speed along the path and its curvature as much as by the
    gains) straddle zero along the path for every gain set whose run stays bounded; the
    gain-driven instabilities grow at 14-60 1/s. A point is *unstable* when a mode grows
    faster than ``growth_tol``; the slow modes (``|rate| < growth_tol``) are not decided
    by a linear test at one point and are left to simulation.
Operating point (``operating_point``)
    ``"per-gain"`` (default): every gain set gets its own nominal run up to ``t`` (the
    compiled simulator, a few ms per run) and along the window. ``"frozen"``: the base
    gains' run, with only the gains changed in the Jacobians. The shortcut misleads
    away from the base gains: the law multiplies the errors by Omega(dq), so its
    Jacobian holds ``K1 e_p dOmega/ddq``, which scales with the gain times the *base*
    run's error (at t = 15 s on the circle it calls K11 >= 10 1/s unstable; those runs
    converge).
Batch
    The per-gain runs are split over ``workers`` threads (the compiled loop releases
    the GIL). The window trajectories and the Jacobians of all grid points (and window
    samples) are evaluated straight into numpy, over ``workers`` threads: in compiled
    C when the run has a compiled loop and the map needs at least 50 000 Jacobians
    (``analysis._compiled``, cached with the loop), else by mapped calls on CasADi's
    threads (``analysis._batched``); the exponents
    by batched QR. Memory is bounded by groups of 4000 Jacobians.

:func:`timing_sweep` varies the controller's sample period ``T_s`` (s) or the time
constant ``tau`` (s) of a first-order motor servo ``1 / (tau s + 1)``, each value with
its own nominal run, and reports the frozen ``rho``, ``ln(rho) / T_s`` (comparable
across sample periods) and the window exponent.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot",
   Eq. (10) and the gains of Sect. 3.1.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._pairs import check_arrays
from .._validate import nonnegative, positive, real, real_array
from ..control.base import Controller
from ..control.defaults import RECOMMENDED_CONTROLLER
from ..paths.curves import Curve
from ..simulation.human import Human
from ..simulation.motor import Motor, first_order_servo
from ..simulation.run import resolve_settings
from ._batched import resolve_workers
from ._linearise import (
    Loop,
    finite_times,
    linearise_batch,
    loop_metadata,
    plain_data,
    prepare_loop,
    sample_indices,
    saturated_at,
    window_exponents,
)
from ._measures import frozen
from ._results_io import SavedResult
from .linear import STABILITY_TOL, continuous_poles, damping_ratio

__all__ = ["GROWTH_TOL", "StabilityMap", "stability_map", "TimingSweep", "timing_sweep"]

OperatingPoint = Literal["per-gain", "frozen"]
Metric = Literal["window", "frozen"]
#: Growth rate, 1/s, above which a map point is called unstable (module notes).
GROWTH_TOL = 5.0


def _given_t_f(settings: dict[str, Any]) -> float | None:
    """The duration the caller gave: ``t_f=``, else that of ``settings=``, else ``None``."""
    if settings.get("t_f") is not None:
        return settings["t_f"]
    return resolve_settings(settings.get("settings")).timing.t_f


def _known(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")


def _grid(name: str, values: Any, base: float) -> np.ndarray:
    if values is None:
        b = abs(base) if base != 0 else 1.0
        return b * np.geomspace(1e-2, 1e4, 13)
    arr = real_array(name, values).ravel()
    if arr.size == 0:
        raise ValueError(f"{name} must hold at least one value")
    return arr


def _eig_summary(ev: np.ndarray, T_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``rho``, growth rate ``ln(rho)/T_s`` (1/s) and damping of the dominant mode."""
    rho = np.abs(ev).max(axis=-1)
    with np.errstate(divide="ignore"):
        growth = np.log(rho) / T_s
    dom = ev[..., 0]
    zeta = damping_ratio(continuous_poles(dom, T_s))
    return rho, growth, zeta


def _states_batch(loop, k: int, cs: np.ndarray, workers: int) -> np.ndarray:
    """State at sample ``k`` of one run per row of constants ``cs``, on ``workers`` threads.

    The rows are split into one task per thread (the compiled loop releases the GIL);
    each run is :meth:`Loop.states`, exactly the simulator's state.
    """

    def part(rows: np.ndarray) -> np.ndarray:
        return np.stack([loop.states([k], c=c)[0] for c in rows])

    if workers == 1 or len(cs) == 1 or loop.sim.compiled is None:
        return part(cs)  # CasADi's virtual machine holds the GIL: threads would not help
    with ThreadPoolExecutor(max_workers=workers) as ex:
        return np.concatenate(list(ex.map(part, np.array_split(cs, min(workers, len(cs))))))


# -- stability map -----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class StabilityMap(SavedResult):
    r"""Spectral radius of the linearised loop over a grid of two gains at one time.

    Attributes
    ----------
    names : tuple of str
        The two gains varied, ``(x, y)`` (e.g. ``("K11", "K21")``).
    x, y : numpy.ndarray
        Their values (units of the gains: ``K1`` in 1/s, ``K2`` dimensionless).
    growth_rate : numpy.ndarray, (len(y), len(x))
        The metric, 1/s: the largest finite-time Lyapunov exponent over the window, or
        ``ln(rho) / T_s`` of the frozen eigenvalues (NaN where the run did not reach
        ``t``).
    spectral_radius : numpy.ndarray, (len(y), len(x))
        The per-sample equivalent ``exp(growth_rate T_s)`` (for ``"frozen"``, exactly
        ``rho = max |z|``).
    damping : numpy.ndarray, (len(y), len(x))
        Damping ratio of the dominant frozen-time mode at ``t``.
    reached : numpy.ndarray of bool
        The nominal run reached ``t`` with a finite state.
    saturated : numpy.ndarray of bool
        The motor's limit is active at the operating point.
    t : float
        Time of the operating point, s.
    T_s : float
    base_gains : numpy.ndarray
        The other gains (and the base values), in the controller's order.
    gain_names : tuple of str
    operating_point : str
        ``"per-gain"`` or ``"frozen"`` (module notes).
    metric : str
        ``"window"`` or ``"frozen"``.
    growth_tol : float
        Growth rate, 1/s, above which a point is unstable.
    metadata : dict
    """

    names: tuple
    x: np.ndarray
    y: np.ndarray
    spectral_radius: np.ndarray
    growth_rate: np.ndarray
    damping: np.ndarray
    reached: np.ndarray
    saturated: np.ndarray
    t: float
    T_s: float
    base_gains: np.ndarray
    gain_names: tuple
    operating_point: str
    metric: str = "window"
    growth_tol: float = 5.0
    metadata: dict = field(default_factory=dict)

    @property
    def unstable(self) -> np.ndarray:
        """A mode grows faster than ``growth_tol``, or the growth rate is unknown.

        Unknown: the run did not reach ``t``, or the growth rate is not a number (the
        window's trajectory went non-finite).
        """
        with np.errstate(invalid="ignore"):
            return ~self.reached | ~(self.growth_rate <= self.growth_tol)

    @property
    def stable(self) -> np.ndarray:
        """Not :attr:`unstable`: no mode grows faster than ``growth_tol`` (module notes)."""
        return ~self.unstable

    def boundary(self) -> np.ndarray:
        """For each ``y``, the first ``x`` (scanning up from the smallest) that is unstable.

        Returns
        -------
        numpy.ndarray, (len(y),)
            NaN where every ``x`` of the row is stable.
        """
        order = np.argsort(self.x)
        out = np.full(self.y.size, np.nan)
        for i in range(self.y.size):
            row = self.stable[i, order]
            bad = np.flatnonzero(~row)
            if bad.size:
                out[i] = self.x[order][bad[0]]
        return out

    def summary(self) -> dict[str, Any]:
        """Plain numbers: stable fraction, the spectral radius range, the boundary.

        Returns
        -------
        dict of str to Any
            JSON-able numbers.
        """
        rho = self.spectral_radius
        return {
            "names": list(self.names),
            "t": self.t,
            "operating_point": self.operating_point,
            "metric": self.metric,
            "growth_tol_1_s": self.growth_tol,
            "growth_rate_max_1_s": (
                float(np.nanmax(self.growth_rate)) if np.isfinite(self.growth_rate).any() else None
            ),
            "stable_fraction": float(self.stable.mean()),
            "rho_min": float(np.nanmin(rho)) if np.isfinite(rho).any() else None,
            "rho_max": float(np.nanmax(rho)) if np.isfinite(rho).any() else None,
            "not_reached": int((~self.reached).sum()),
            "first_unstable_x_per_y": dict(
                zip(map(float, self.y), map(float, self.boundary()), strict=True)
            ),
        }

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {
            k: getattr(self, k)
            for k in (
                "x",
                "y",
                "spectral_radius",
                "growth_rate",
                "damping",
                "reached",
                "saturated",
                "base_gains",
            )
        }
        meta = {
            "names": list(self.names),
            "t": self.t,
            "T_s": self.T_s,
            "gain_names": list(self.gain_names),
            "operating_point": self.operating_point,
            "metric": self.metric,
            "growth_tol": self.growth_tol,
            "metadata": self.metadata,
        }
        return meta, arrays

    @classmethod
    def _from_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> StabilityMap:
        return cls(
            **{k: frozen(v) for k, v in arr.items()},
            names=tuple(meta["names"]),
            t=float(meta["t"]),
            T_s=float(meta["T_s"]),
            gain_names=tuple(meta["gain_names"]),
            operating_point=meta["operating_point"],
            metric=meta["metric"],
            growth_tol=float(meta["growth_tol"]),
            metadata=meta["metadata"],
        )

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
        real("t", meta["t"])
        positive("T_s", meta["T_s"])
        real("growth_tol", meta["growth_tol"])
        _known("operating_point", meta["operating_point"], ("per-gain", "frozen"))
        _known("metric", meta["metric"], ("window", "frozen"))
        grid = ("ny", "nx")
        shapes = {
            "x": ("nx",),
            "y": ("ny",),
            "spectral_radius": grid,
            "growth_rate": grid,
            "damping": grid,
            "reached": grid,
            "saturated": grid,
            "base_gains": ("ng",),
        }
        # the grid and the gains are inputs: finite; the metrics are NaN where not reached
        check_arrays(
            arr,
            shapes,
            dims={"ng": len(meta["gain_names"])},
            finite=("x", "y", "base_gains"),
            bools=("reached", "saturated"),
        )


def stability_map(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    *,
    names: Sequence[str] = ("K11", "K21"),
    x_values: Sequence[float] | np.ndarray | None = None,
    y_values: Sequence[float] | np.ndarray | None = None,
    t: float = 15.0,
    gains: dict[str, float] | Sequence[float] | None = None,
    human: str | Human | None = None,
    operating_point: OperatingPoint = "per-gain",
    metric: Metric = "window",
    window: float = 0.5,
    growth_tol: float = GROWTH_TOL,
    workers: int | None = None,
    **settings: Any,
) -> StabilityMap:
    r"""Map the spectral radius of the linearised loop over two gains at time ``t``.

    Parameters
    ----------
    path, controller
        As in :func:`cobot_design.simulate`.
    names : pair of str
        The gains on the x and y axes (e.g. ``("K11", "K21")`` of Eq. (10)).
    x_values, y_values : sequence of float, optional
        Grid values (default: 13 values from 1e-2 to 1e4 times the base gain,
        logarithmically spaced).
    t : float
        Time of the operating point, s, within the run.
    gains : dict or sequence, optional
        The other gains (the controller's defaults otherwise).
    human : str or Human, optional
        The human in the loop (default the settings', the ``"leader"``).
    operating_point : {"per-gain", "frozen"}
        See the module notes.
    metric : {"window", "frozen"}
        ``"window"``: the largest finite-time Lyapunov exponent of the linearised loop
        over ``[t, t + window]`` (1/s, the time variation and Omega's switching
        included); ``"frozen"``: ``ln(rho) / T_s`` of the frozen-time eigenvalues at
        ``t``.
    window : float
        Window of the ``"window"`` metric, s.
    growth_tol : float
        Growth rate, 1/s, above which a point is unstable (module notes).
    workers : int, optional
        Threads for the per-gain runs and the batched Jacobians (default: the number
        of CPUs).
    **settings
        The run, as in :func:`~cobot_design.analysis.linear.linearise_loop`
        (``settings=`` a RunSettings or preset name, ``params``, overrides such as
        ``T_s``, ``motor``); ``t_f`` defaults to just past ``t`` unless given.

    Returns
    -------
    StabilityMap

    Raises
    ------
    ValueError
        An unknown gain name, a non-finite gain value, ``t`` outside the run, an unknown
        controller, human or operating point.
    """
    t, window, growth_tol = _check_map_options(
        names, operating_point, metric, t, window, growth_tol
    )
    if _given_t_f(settings) is None:
        settings["t_f"] = max(t, 0.0) + (window if metric == "window" else 0.0) + 0.01
    loop = prepare_loop(path, controller, gains, human, ("force",), ("X", "e_n", "w_s"), settings)
    prep = loop.prep
    gnames = prep.controller.gain_names
    for nm in names:
        if nm not in gnames:
            raise ValueError(
                f"unknown gain {nm!r} for controller {prep.controller.name!r}; "
                f"gains are {list(gnames)}"
            )
    ix, iy = gnames.index(names[0]), gnames.index(names[1])
    xv = _grid("x_values", x_values, loop.gains[ix])
    yv = _grid("y_values", y_values, loop.gains[iy])
    (k,) = sample_indices(prep, np.array([t]), "t")
    k = int(k)
    workers = resolve_workers(workers)
    XX, YY = np.meshgrid(xv, yv)
    G = np.repeat(loop.gains[None, :], XX.size, axis=0)
    G[:, ix], G[:, iy] = XX.ravel(), YY.ravel()
    c_sim = np.repeat(loop.c[None, :], XX.size, axis=0)
    c_sim[:, prep.sim.c["gains"]] = G
    if operating_point == "per-gain":
        Z = _states_batch(loop, k, c_sim, workers)
    else:
        Z = np.repeat(loop.states([k])[:1], XX.size, axis=0)
    reached = np.all(np.isfinite(Z), axis=1)
    if not reached.any():
        raise ValueError(f"no run of the grid reaches t = {t:g} s with a finite state")
    idx = np.flatnonzero(reached)
    growth, zeta, structural = _grid_growth(
        loop, k, c_sim, Z, idx, metric, operating_point, window, workers
    )
    sat = np.zeros(XX.size, dtype=bool)
    sat[idx] = saturated_at(loop, Z[idx], np.full(idx.size, k), c_sim[idx], workers)
    meta = loop_metadata(loop)
    meta["structural"] = structural
    meta.update(
        metric=metric, window=window if metric == "window" else None, growth_tol=growth_tol
    )
    with np.errstate(over="ignore"):
        rho = np.exp(growth * prep.T_s)
    shape = XX.shape
    return StabilityMap(
        names=tuple(names),
        x=frozen(xv),
        y=frozen(yv),
        spectral_radius=frozen(rho.reshape(shape)),
        growth_rate=frozen(growth.reshape(shape)),
        damping=frozen(zeta.reshape(shape)),
        reached=frozen(reached.reshape(shape)),
        saturated=frozen(sat.reshape(shape)),
        t=k * prep.T_s,
        T_s=prep.T_s,
        base_gains=frozen(loop.gains),
        gain_names=tuple(gnames),
        operating_point=operating_point,
        metric=metric,
        growth_tol=growth_tol,
        metadata=plain_data(meta),
    )


def _check_map_options(
    names: Sequence[str],
    operating_point: str,
    metric: str,
    t: float,
    window: float,
    growth_tol: float,
) -> tuple[float, float, float]:
    """Refuse :func:`stability_map`'s bad options; ``t``, ``window``, ``growth_tol`` checked."""
    if operating_point not in ("per-gain", "frozen"):
        raise ValueError(
            f"operating_point must be 'per-gain' or 'frozen', got {operating_point!r}"
        )
    if metric not in ("window", "frozen"):
        raise ValueError(f"metric must be 'window' or 'frozen', got {metric!r}")
    t = real("t", t)
    window = positive("window", window)
    growth_tol = nonnegative("growth_tol", growth_tol)
    if isinstance(names, str) or len(names) != 2 or names[0] == names[1]:
        raise ValueError(f"names must be two different gain names, got {names!r}")
    return t, window, growth_tol


def _grid_growth(
    loop: Loop,
    k: int,
    c_sim: np.ndarray,
    Z: np.ndarray,
    idx: np.ndarray,
    metric: str,
    operating_point: str,
    window: float,
    workers: int,
) -> tuple[np.ndarray, np.ndarray, Any]:
    """Growth rate, 1/s, and damping per grid point (NaN where not reached); structure."""
    prep = loop.prep
    n = c_sim.shape[0]
    growth = np.full(n, np.nan)
    zeta = np.full(n, np.nan)
    c_lin = c_sim.copy()
    c_lin[:, prep.sim.c["resolution"]] = 0.0
    res = linearise_batch(loop, Z[idx], c_lin[idx], np.full(idx.size, k), workers)
    rho_f, growth_f, zeta_f = _eig_summary(res["eigenvalues"], prep.T_s)
    zeta[idx] = zeta_f
    structural = res["structural"]
    if metric == "frozen":
        growth[idx] = growth_f
    else:
        n_win = max(1, int(round(window / prep.T_s)))
        # frozen: every gain set's Jacobians along the base run's trajectory
        c_traj = loop.c if operating_point == "frozen" else None
        ex, structural = window_exponents(
            loop, Z[idx], c_sim[idx], k, n_win, c_traj=c_traj, workers=workers
        )
        growth[idx] = ex[:, 0]
    return growth, zeta, structural


# -- T_s and motor sweeps ------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TimingSweep(SavedResult):
    r"""The linearised loop at one time for several sample periods or motor time constants.

    Attributes
    ----------
    parameter : str
        ``"T_s"`` (controller sample period, s) or ``"motor_tau"`` (first-order servo
        time constant, s).
    values : numpy.ndarray
        The values swept, s.
    T_s : numpy.ndarray
        Sample period of each case, s.
    spectral_radius : numpy.ndarray
        ``rho`` per value (NaN where the run did not reach ``t``).
    growth_rate : numpy.ndarray
        ``ln(rho) / T_s``, 1/s (comparable across sample periods).
    poles : numpy.ndarray of complex, (n, nr)
        Equivalent continuous poles ``ln(z) / T_s``, 1/s, by decreasing ``|z|``.
    damping : numpy.ndarray
        Damping ratio of the dominant mode.
    exponent : numpy.ndarray
        Largest finite-time Lyapunov exponent over ``[t, t + window]``, 1/s (NaN when
        no window was asked for).
    saturated : numpy.ndarray of bool
        The motor's limit is active at the operating point (the run has left the
        linear region: its frozen eigenvalues miss the saturated channel).
    t : float
        Time of the operating point, s.
    metadata : dict
    """

    parameter: str
    values: np.ndarray
    T_s: np.ndarray
    spectral_radius: np.ndarray
    growth_rate: np.ndarray
    poles: np.ndarray
    damping: np.ndarray
    exponent: np.ndarray
    saturated: np.ndarray
    t: float
    metadata: dict = field(default_factory=dict)

    @property
    def stable(self) -> np.ndarray:
        """``rho < 1 - STABILITY_TOL`` per value."""
        with np.errstate(invalid="ignore"):
            return self.spectral_radius < 1 - STABILITY_TOL

    def summary(self) -> dict[str, Any]:
        """Plain numbers per value.

        Returns
        -------
        dict of str to Any
            JSON-able numbers.
        """
        return {
            "parameter": self.parameter,
            "t": self.t,
            "values": self.values.tolist(),
            "spectral_radius": self.spectral_radius.tolist(),
            "growth_rate_1_s": self.growth_rate.tolist(),
            "exponent_1_s": self.exponent.tolist(),
            "saturated": self.saturated.tolist(),
            "stable": self.stable.tolist(),
        }

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {
            k: getattr(self, k)
            for k in (
                "values",
                "T_s",
                "spectral_radius",
                "growth_rate",
                "poles",
                "damping",
                "exponent",
                "saturated",
            )
        }
        meta = {"parameter": self.parameter, "t": self.t, "metadata": self.metadata}
        return meta, arrays

    @classmethod
    def _from_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> TimingSweep:
        return cls(
            **{k: frozen(v) for k, v in arr.items()},
            parameter=meta["parameter"],
            t=float(meta["t"]),
            metadata=meta["metadata"],
        )

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
        real("t", meta["t"])
        _known("parameter", meta["parameter"], ("T_s", "motor_tau"))
        one = ("n",)
        shapes = {
            "values": one,
            "T_s": one,
            "spectral_radius": one,
            "growth_rate": one,
            "poles": ("n", "nr"),
            "damping": one,
            "exponent": one,
            "saturated": one,
        }
        # the values swept and the sample periods are inputs; NaN marks unreached runs
        check_arrays(
            arr, shapes, finite=("values", "T_s"), bools=("saturated",), complex_ok=("poles",)
        )
        if not (arr["T_s"] > 0).all():
            raise ValueError("array 'T_s' must be positive")


def timing_sweep(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    *,
    parameter: Literal["T_s", "motor_tau"] = "T_s",
    values: Sequence[float] | np.ndarray = (2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2),
    t: float = 15.0,
    window: float | None = 0.5,
    gains: dict[str, float] | Sequence[float] | None = None,
    human: str | Human | None = None,
    **settings: Any,
) -> TimingSweep:
    r"""Linearise the loop at time ``t`` for several ``T_s`` or motor time constants.

    Parameters
    ----------
    path, controller, gains, human
        As in :func:`~cobot_design.analysis.linear_maps.stability_map`.
    parameter : {"T_s", "motor_tau"}
        What to vary: the controller's sample period, s, or the time constant, s, of a
        first-order motor servo ``1 / (tau s + 1)`` (limits of the run's motor).
    values : sequence of float
        Positive values, s. Swept sample periods longer than the motor's time constant
        integrate the plant in as many RK4 steps per sample as that constant needs
        (unless ``substeps`` is given).
    t : float
        Time of the operating point, s.
    window : float, optional
        Window of the finite-time Lyapunov exponent, s (``None``: frozen-time only).
    **settings
        The run, as in :func:`stability_map`; ``t_f`` defaults to just past ``t`` (and
        the window) unless given.

    Returns
    -------
    TimingSweep

    Raises
    ------
    ValueError
        An unknown parameter, a non-positive or non-finite value, ``t`` outside the run.
    """
    if parameter not in ("T_s", "motor_tau"):
        raise ValueError(f"parameter must be 'T_s' or 'motor_tau', got {parameter!r}")
    vals = finite_times("values", values)
    if np.any(vals <= 0):
        raise ValueError(f"values of {parameter} must be positive, got {vals.tolist()!r}")
    if parameter in settings:
        raise ValueError(f"{parameter} is swept: do not also pass it in settings")
    t = real("t", t)
    if window is not None:
        window = positive("window", window)
    base_motor = (
        settings.pop("motor", None) or resolve_settings(settings.get("settings")).motor.motor()
    )
    given_t_f = _given_t_f(settings)
    base_substeps = resolve_settings(settings.get("settings")).timing.substeps
    rows: list[tuple[float, np.ndarray | None, float, bool]] = []
    meta: dict[str, Any] = {}
    for v in vals:
        s = dict(settings)
        if given_t_f is None:
            s["t_f"] = t + (window or 0.0) + max(0.01, 2 * (v if parameter == "T_s" else 1e-3))
        if parameter == "T_s":
            s["T_s"] = float(v)
            s["motor"] = base_motor
            if "substeps" not in settings:
                # the plant stays resolved at any T_s: at least the RK4 steps per sample
                # that keep each step within the motor's time constant (Motor.check_step)
                need = math.ceil(float(v) / base_motor.time_constant * (1 - 1e-12))
                s["substeps"] = max(base_substeps, need)
        else:
            s["motor"] = Motor(
                first_order_servo(float(v)), base_motor.speed_limit, base_motor.accel_limit
            )
            s.setdefault("backend", "vm")  # a new servo is a new structure: skip the compile
        loop = prepare_loop(path, controller, gains, human, ("force",), ("X",), s)
        (k,) = sample_indices(loop.prep, np.array([t]), "t")
        Z = loop.states([int(k)])
        T_s = loop.prep.T_s
        if not np.all(np.isfinite(Z)):
            rows.append((T_s, None, np.nan, False))
            continue
        res = linearise_batch(loop, Z, loop.c_lin[None, :], np.array([int(k)]))
        lam = np.nan
        if window is not None:
            n_win = max(1, int(round(window / T_s)))
            lam = float(window_exponents(loop, Z, loop.c[None, :], int(k), n_win)[0][0, 0])
        sat = bool(saturated_at(loop, Z, np.array([int(k)]), loop.c[None, :])[0])
        rows.append((T_s, res["eigenvalues"][0], lam, sat))
        meta = loop_metadata(loop)
    nr = max((len(r[1]) for r in rows if r[1] is not None), default=0)
    poles = np.full((len(rows), nr), np.nan + 0j)
    rho = np.full(len(rows), np.nan)
    growth = np.full(len(rows), np.nan)
    zeta = np.full(len(rows), np.nan)
    for i, (T_s, ev, _, _) in enumerate(rows):
        if ev is None:
            continue
        poles[i, : len(ev)] = continuous_poles(ev, T_s)
        r, g, z = _eig_summary(ev[None, :], T_s)
        rho[i], growth[i], zeta[i] = r[0], g[0], z[0]
    meta.pop(parameter if parameter == "T_s" else "motor", None)
    return TimingSweep(
        parameter=parameter,
        values=frozen(vals),
        T_s=frozen(np.array([r[0] for r in rows])),
        spectral_radius=frozen(rho),
        growth_rate=frozen(growth),
        poles=frozen(poles),
        damping=frozen(zeta),
        exponent=frozen(np.array([r[2] for r in rows])),
        saturated=frozen(np.array([r[3] for r in rows], dtype=bool)),
        t=t,
        metadata=plain_data({**meta, "window": window}),
    )
