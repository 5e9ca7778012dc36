"""Manipulability profiles along a path (through the inverse kinematics) or joint angles.

See the module notes of :mod:`~cobot_design.analysis.manipulability_maps`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np

from .._pairs import check_arrays
from .._validate import finite_array, positive, real_array
from ..model.numeric import numeric_model
from ..params import ChainParams, CobotParams
from ..paths.curves import Curve, from_experiment
from ..paths.ik import inverse_kinematics, unwrap_to
from ..paths.ik_chain import REDUNDANCY, Redundancy, chain_joint_path
from ..paths.presets import PaperExperiment
from ._measures import (
    MEASURES,
    Measure,
    as_params,
    as_q,
    check_measure,
    check_values,
    evaluate,
    frozen,
    link_lengths,
)
from ._results_io import SavedResult, params_from_text, params_to_text
from .manipulability import DEFAULT_EPS, MEASURE_UNITS

__all__ = ["ProfileMinimum", "ManipulabilityProfile", "path_profile", "trajectory_profile"]


@dataclass(frozen=True)
class ProfileMinimum:
    """Where a measure is smallest along a profile.

    Attributes
    ----------
    measure : str
        The measure's name.
    value : float
        Its minimum, in :data:`MEASURE_UNITS`.
    index : int
        Sample index of the (first) minimum.
    t : float or None
        Time there, s (None if the profile has no time).
    s : float
        Arc length of the end-effector path there, m.
    X : tuple of float
        End-effector position there, m.
    q : tuple of float
        Joint angles there, rad.
    """

    measure: str
    value: float
    index: int
    t: float | None
    s: float
    X: tuple[float, ...]
    q: tuple[float, ...]

    def as_dict(self) -> dict[str, Any]:
        """A JSON-able dict.

        Returns
        -------
        dict of str to Any
            The fields, with their units in the keys.
        """
        return {
            "measure": self.measure,
            "value": self.value,
            "unit": MEASURE_UNITS[self.measure],
            "index": self.index,
            "t_s": self.t,
            "s_m": self.s,
            "X_m": list(self.X),
            "q_rad": list(self.q),
        }


@dataclass(frozen=True, eq=False)
class ManipulabilityProfile(SavedResult):
    """Every measure along a path (via inverse kinematics) or a joint trajectory.

    Attributes
    ----------
    q : numpy.ndarray, shape (n, N)
        Joint angles, rad (continuous: unwrapped along the samples).
    X : numpy.ndarray, shape (n, 2)
        End-effector positions, m.
    t : numpy.ndarray or None, shape (n,)
        Times, s, if known.
    s : numpy.ndarray, shape (n,)
        Arc length of the end-effector path from the first sample, m.
    values : dict of str to numpy.ndarray, each (n,)
        Every output of :data:`OUTPUTS`.
    source : str
        What was profiled (``"ellipse"``, ``"points"``, ``"trajectory"``...).
    elbow : int or None
        Inverse-kinematics branch for a path; None for a joint trajectory.
    eps : float
        The guard used, m^2.
    params : CobotParams or ChainParams
        The robot.
    """

    q: np.ndarray
    X: np.ndarray
    t: np.ndarray | None
    s: np.ndarray
    values: dict[str, np.ndarray]
    source: str
    elbow: int | None
    eps: float
    params: CobotParams | ChainParams

    def minimum(self, measure: Measure = "yoshikawa") -> ProfileMinimum:
        """The smallest value of ``measure`` and where it occurs (first if tied).

        Parameters
        ----------
        measure : str
            One of :data:`MEASURES`.

        Returns
        -------
        ProfileMinimum
            Value, index, time, arc length, point and configuration.
        """
        check_measure(measure)
        v = self.values[measure]
        i = int(np.argmin(v))
        return ProfileMinimum(
            measure=measure,
            value=float(v[i]),
            index=i,
            t=None if self.t is None else float(self.t[i]),
            s=float(self.s[i]),
            X=tuple(float(c) for c in self.X[i]),
            q=tuple(float(c) for c in self.q[i]),
        )

    def summary(self) -> dict[str, Any]:
        """The minimum of each measure and where it occurs (JSON-able).

        Returns
        -------
        dict of str to Any
            Source, number of points, elbow, path length and the minima.
        """
        return {
            "source": self.source,
            "n_points": int(self.q.shape[0]),
            "elbow": self.elbow,
            "length_m": float(self.s[-1]),
            "minima": {k: self.minimum(k).as_dict() for k in MEASURES},
        }

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {"q": self.q, "X": self.X, "s": self.s}
        if self.t is not None:
            arrays["t"] = self.t
        arrays.update({f"value_{k}": v for k, v in self.values.items()})
        meta = {
            "source": self.source,
            "elbow": self.elbow,
            "eps": self.eps,
            "params_toml": params_to_text(self.params),
            "outputs": list(self.values),
            "has_time": self.t is not None,
        }
        return meta, arrays

    @classmethod
    def _from_files(
        cls, meta: dict[str, Any], arr: dict[str, np.ndarray]
    ) -> ManipulabilityProfile:
        return cls(
            q=frozen(arr["q"]),
            X=frozen(arr["X"]),
            t=frozen(arr["t"]) if meta["has_time"] else None,
            s=frozen(arr["s"]),
            values={k: frozen(arr[f"value_{k}"]) for k in meta["outputs"]},
            source=str(meta["source"]),
            elbow=None if meta["elbow"] is None else int(meta["elbow"]),
            eps=float(meta["eps"]),
            params=params_from_text(meta["params_toml"]),
        )

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
        n_links = params_from_text(meta["params_toml"]).n_links
        positive("eps", meta["eps"])
        shapes: dict[str, tuple[str | int, ...]] = {"q": ("n", "N"), "X": ("n", 2), "s": ("n",)}
        shapes.update({f"value_{k}": ("n",) for k in meta["outputs"]})
        if meta["has_time"]:
            shapes["t"] = ("n",)
        # a profile is of a path the robot follows: its samples are finite
        check_arrays(
            arr,
            shapes,
            dims={"N": n_links},
            finite=tuple(k for k in shapes if k in ("q", "X", "s", "t")),
        )


def _as_times(t: Any, n: int | None) -> np.ndarray:
    """Finite times, s, one per point (``n``), or at least one if ``n`` is None."""
    arr = real_array("t", t, finite=False).ravel()
    if n is not None and arr.size != n:
        raise ValueError(f"t must hold one time per point ({n}), got {arr.size}")
    if arr.size == 0:
        raise ValueError("t must hold at least one time, s")
    return finite_array("t", arr, unit="s")


def _profile(
    params: CobotParams | ChainParams,
    q: np.ndarray,
    X: np.ndarray,
    t: np.ndarray | None,
    source: str,
    elbow: int | None,
    eps: float,
) -> ManipulabilityProfile:
    vals = evaluate(params, eps, q)
    check_values(vals, q, "sample")
    ds = np.linalg.norm(np.diff(X, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    return ManipulabilityProfile(
        q=frozen(q),
        X=frozen(X),
        t=None if t is None else frozen(t),
        s=frozen(s),
        values={k: frozen(v) for k, v in vals.items()},
        source=source,
        elbow=elbow,
        eps=eps,
        params=params,
    )


def path_profile(
    path: Any,
    params: CobotParams | ChainParams | None = None,
    *,
    t: Any = None,
    n_points: int = 1001,
    elbow: Literal[1, -1] = 1,
    eps: float = DEFAULT_EPS,
    source: str | None = None,
    redundancy: Redundancy | None = None,
) -> ManipulabilityProfile:
    """Every measure along an end-effector path, through the inverse kinematics.

    For N = 2 the closed-form inverse kinematics on the ``elbow`` branch; for a chain of
    N > 2 links the posture along the path is the redundancy-resolved joint reference of
    :func:`~cobot_design.paths.ik_chain.chain_joint_path` (the one the simulation
    follows), whose branch ``elbow`` selects.

    Parameters
    ----------
    path : PaperExperiment, Curve, object with ``X_d(t)``, or array_like of shape (n, 2)
        The path: a preset (:func:`~cobot_design.paths.get_experiment`), a
        :class:`~cobot_design.paths.curves.Curve` (along its default traversal), any
        object with a vectorised ``X_d(t)`` (m) and, unless ``t`` is given, a duration
        ``t_f`` (s), or points in m.
    params : CobotParams or ChainParams, optional
        Robot; Table 1 of the paper by default. For N > 2, ``path`` must be a preset
        (:class:`~cobot_design.paths.PaperExperiment`) or a
        :class:`~cobot_design.paths.curves.Curve` (the resolution optimises along it).
    t : array_like, optional
        Sample times, s. Default for an ``X_d`` path: ``n_points`` evenly over
        ``[0, t_f]`` (an odd count puts a sample at ``t_f / 2``, the ellipse's rightmost
        point); for points: none (profiles are then over arc length).
    n_points : int
        Samples when ``t`` is not given (>= 2).
    elbow : {1, -1}
        Inverse-kinematics branch, kept along the whole path (+1 is the paper's).
    eps : float
        See :func:`~cobot_design.analysis.manipulability_function`.
    source : str, optional
        Label for plots and summaries (default: the path's ``name``, or ``"points"``).
    redundancy : {"nominal", "manipulability"}, optional
        N > 2 only: the redundancy resolution (default ``"nominal"``).

    Returns
    -------
    ManipulabilityProfile
        With ``q`` unwrapped along the path and, if the path has an initial pose
        ``q0`` (the paper's Tables 2 and 3), shifted by multiples of 2 pi next to it.

    Raises
    ------
    ValueError
        A bad shape, a non-finite point, or a point outside the workspace (the first
        one is named); for N > 2 a path of points, for N = 2 a ``redundancy``.
    """
    params = as_params(params)
    eps = positive("eps", eps)
    if params.n_links > 2:
        return _chain_path_profile(
            path, params, t, n_points, elbow, eps, source, redundancy or "nominal"
        )
    if redundancy is not None:
        raise ValueError(
            f"redundancy applies to chains of N > 2 links (one of {list(REDUNDANCY)}); "
            f"leave it None for this robot of N = 2, got redundancy={redundancy!r}"
        )
    L1, L2 = link_lengths(params)
    if isinstance(path, Curve):  # its default traversal: X_d(t) = P(s0 + rate t)
        path = _CurveTraversal(path)
    if isinstance(path, (np.ndarray, list, tuple)):
        X = real_array("path points", path, (None, 2), finite=False)
        source_default = "points"
        times = None if t is None else _as_times(t, X.shape[0])
    elif callable(getattr(path, "X_d", None)):
        source_default = str(getattr(path, "name", type(path).__name__))
        if t is None:
            n_points = int(n_points)
            if n_points < 2:
                raise ValueError(f"n_points must be at least 2, got {n_points}")
            t_f = getattr(path, "t_f", None)
            if t_f is None:
                raise ValueError(f"path {source_default!r} has no duration t_f: pass the times t")
            times = np.linspace(0.0, float(t_f), n_points)
        else:
            times = _as_times(t, None)
        X = np.asarray(path.X_d(times), dtype=float).reshape(times.size, -1)
    else:
        raise ValueError(
            f"path must be an (n, 2) array of points or have a method X_d(t), got {path!r}"
        )
    if X.ndim != 2 or X.shape[1] != 2 or X.shape[0] == 0:
        raise ValueError(f"path points must have shape (n, 2), got {X.shape}")
    bad = ~np.all(np.isfinite(X), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"path point {i} = {X[i].tolist()} m is not finite")
    X = X + 0.0  # no negative zeros in reports: -0.04 sin(0) is -0.0
    q, reachable = inverse_kinematics(X, params, elbow)
    if not reachable.all():
        i = int(np.argmax(~reachable))
        r = float(np.hypot(*X[i]))
        where = f"t = {times[i]:g} s, " if times is not None else ""
        raise ValueError(
            f"path point {i} ({where}X = ({X[i, 0]:.6g}, {X[i, 1]:.6g}) m, |X| = {r:.6g} m) "
            f"is outside the workspace |L1 - L2| = {abs(L1 - L2):g} m <= |X| <= "
            f"L1 + L2 = {L1 + L2:g} m"
        )
    q_cont = np.unwrap(q, axis=0)
    q0 = getattr(path, "q0", None)
    if q0 is not None and np.shape(q0) == (2,):
        q_cont = q_cont + (unwrap_to(q_cont[0], q0) - q_cont[0])
    label = source if source is not None else source_default
    return _profile(params, q_cont, X, times, str(label), int(elbow), eps)


class _CurveTraversal:
    """A Curve seen as a time-parametrised path: ``X_d(t)``, ``t_f``, ``name``."""

    def __init__(self, curve: Curve) -> None:
        self.curve, self.t_f, self.name = curve, curve.t_f, curve.name

    def X_d(self, t: Any) -> np.ndarray:
        return self.curve.P(self.curve.s_of_t(np.asarray(t, dtype=float)))


def _chain_path_profile(
    path: Any,
    params: CobotParams | ChainParams,
    t: Any,
    n_points: int,
    elbow: Literal[1, -1],
    eps: float,
    source: str | None,
    redundancy: Redundancy,
) -> ManipulabilityProfile:
    """:func:`path_profile` of an N > 2 chain: the posture of its joint reference."""
    if isinstance(path, PaperExperiment):
        curve = from_experiment(path)
    elif isinstance(path, Curve):
        curve = path
    else:
        raise ValueError(
            f"a path profile of an N = {params.n_links} link chain needs a preset or a Curve "
            f"(its redundancy is resolved along the curve), got {type(path).__name__}"
        )
    if t is None:
        n_points = int(n_points)
        if n_points < 2:
            raise ValueError(f"n_points must be at least 2, got {n_points}")
        times = np.linspace(0.0, float(curve.t_f), n_points)
    else:
        times = _as_times(t, None)
    jp = chain_joint_path(curve, params, redundancy=redundancy, elbow=elbow)
    s = curve.s_of_t(times)
    X = curve.P(s) + 0.0
    label = source if source is not None else curve.name
    return _profile(params, jp.q(s), X, times, str(label), int(elbow), eps)


def trajectory_profile(
    q: Any,
    params: CobotParams | ChainParams | None = None,
    *,
    t: Any = None,
    source: str = "trajectory",
    eps: float = DEFAULT_EPS,
) -> ManipulabilityProfile:
    """Every measure along a joint trajectory (e.g. a simulation's joint angles).

    Parameters
    ----------
    q : array_like, shape (n, N), or an object with attributes ``q`` (and ``t``)
        Joint angles, rad, one row per sample. A simulation result can be passed as
        its ``q`` array (or itself, if it has ``q`` of shape (n, N) and ``t``).
    params : CobotParams or ChainParams, optional
        Robot (any N); Table 1 of the paper by default.
    t : array_like, shape (n,), optional
        Sample times, s.
    source : str
        A label for plots and summaries.
    eps : float
        See :func:`~cobot_design.analysis.manipulability_function`.

    Returns
    -------
    ManipulabilityProfile
        With ``X`` from the forward kinematics and ``elbow`` None.

    Raises
    ------
    ValueError
        A wrong shape or a non-finite angle or time (naming the first bad sample).
    """
    params = as_params(params)
    eps = positive("eps", eps)
    if not isinstance(q, (np.ndarray, list, tuple)) and hasattr(q, "q"):
        if t is None:
            t = getattr(q, "t", None)
        q = q.q
    qq, _ = as_q(q, params.n_links)
    times = None if t is None else _as_times(t, qq.shape[0])
    fk = numeric_model(params).function("forward_kinematics")
    X = np.array(fk.map(qq.shape[0])(ca.DM(np.ascontiguousarray(qq.T)))).T
    return _profile(params, qq, X, times, str(source), None, eps)
