"""Manipulability maps over the workspace (an x-y grid) and over two joint angles.

See the module notes of :mod:`~cobot_design.analysis.manipulability_maps`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._pairs import check_arrays
from .._validate import positive, real_array
from ..params import ChainParams, CobotParams
from ..paths.ik import inverse_kinematics
from ..paths.ik_chain import chain_workspace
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
from ._self_motion import best_postures
from .manipulability import DEFAULT_EPS, MEASURE_UNITS, SingularLocus, singular_loci

__all__ = [
    "WorkspaceMap",
    "workspace_map",
    "JointSpaceMap",
    "joint_space_map",
    "MAX_MAP_POINTS",
    "SELF_MOTION_SAMPLES",
]


def _sealed(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only in place: for arrays this module just created (no copy)."""
    a.setflags(write=False)
    return a


def _on_grid(vals: dict[str, np.ndarray], reachable: np.ndarray) -> dict[str, np.ndarray]:
    """Values at the reachable points spread over the grid (NaN elsewhere), read-only."""
    values = {}
    for k, v in vals.items():
        full = np.full(reachable.shape, np.nan)
        full[reachable] = v
        values[k] = _sealed(full)
    return values


def _loci_meta(loci: tuple[SingularLocus, ...]) -> list[dict[str, Any]]:
    return [
        {"label": lc.label, "conditions": {str(k): v for k, v in lc.conditions.items()}}
        for lc in loci
    ]


def _loci_arrays(loci: tuple[SingularLocus, ...]) -> dict[str, np.ndarray]:
    return {f"locus{i}_X": lc.X for i, lc in enumerate(loci)}


def _map_files(
    res: WorkspaceMap | JointSpaceMap, meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Add what both maps store to their own ``meta`` and ``arrays``.

    That is the measures, the singular loci, ``eps``, the robot and the compute time.
    """
    arrays = {**arrays, **{f"value_{k}": v for k, v in res.values.items()}}
    arrays.update(_loci_arrays(res.singular_loci))
    meta = {
        **meta,
        "eps": res.eps,
        "params_toml": params_to_text(res.params),
        "outputs": list(res.values),
        "singular_loci": _loci_meta(res.singular_loci),
        "compute_time": res.compute_time,
    }
    return meta, arrays


def _map_fields(meta: dict[str, Any], arr: dict[str, np.ndarray]) -> dict[str, Any]:
    """The fields :func:`_map_files` added, read back (constructor keywords)."""
    return {
        "values": {k: frozen(arr[f"value_{k}"]) for k in meta["outputs"]},
        "eps": float(meta["eps"]),
        "params": params_from_text(meta["params_toml"]),
        "singular_loci": _loci_from(meta["singular_loci"], arr),
        "compute_time": float(meta["compute_time"]),
    }


def _check_map(
    meta: dict[str, Any],
    arr: dict[str, np.ndarray],
    shapes: dict,
    grid: tuple[str, str],
    finite: tuple[str, ...],
) -> None:
    """Shapes of a map's arrays: the grid axes, ``N`` from the robot, one locus per entry."""
    n = params_from_text(meta["params_toml"]).n_links
    positive("eps", meta["eps"])
    shapes = {**shapes, **{f"value_{k}": grid for k in meta["outputs"]}}
    shapes.update({f"locus{i}_X": (f"m{i}", 2) for i in range(len(meta["singular_loci"]))})
    # grid axes and fixed joints are inputs (finite); measures are NaN where unreachable
    check_arrays(arr, shapes, dims={"N": n}, finite=finite, bools=("reachable",))


def _loci_from(meta: list[dict[str, Any]], arrays: dict[str, np.ndarray]) -> tuple:
    return tuple(
        SingularLocus(
            label=m["label"],
            conditions={int(k): float(v) for k, v in m["conditions"].items()},
            X=frozen(arrays[f"locus{i}_X"]),
        )
        for i, m in enumerate(meta)
    )


# -- workspace map ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class WorkspaceMap(SavedResult):
    """Manipulability measures over an x-y grid of end-effector positions.

    Attributes
    ----------
    x, y : numpy.ndarray, shapes (nx,), (ny,)
        Grid coordinates, m.
    q : numpy.ndarray, shape (ny, nx, N)
        Joint angles of the chosen elbow branch (N = 3: of the best posture), rad; NaN
        where unreachable.
    reachable : numpy.ndarray of bool, shape (ny, nx)
        Whether each grid point is in the workspace.
    values : dict of str to numpy.ndarray, each (ny, nx)
        Every output of :data:`OUTPUTS`; NaN where unreachable (see :meth:`masked`).
    elbow : int
        Branch of the inverse kinematics: +1 (q2 in [0, pi], the paper's) or -1; 0 for
        N = 3 (every posture of the self-motion, both branches).
    eps : float
        The guard used, m^2.
    params : CobotParams or ChainParams
        The robot.
    singular_loci : tuple of SingularLocus
        The symbolic singular loci in the workspace.
    compute_time : float
        Wall time of inverse kinematics and measures, s.
    best_for : str or None
        N = 3: the measure whose maximum over the self-motion chose the posture ``q``
        (the other outputs are evaluated at that posture); None for N = 2.
    self_motion_samples : int
        N = 3: samples along each arc of the self-motion before refinement; 0 for N = 2.
    """

    x: np.ndarray
    y: np.ndarray
    q: np.ndarray
    reachable: np.ndarray
    values: dict[str, np.ndarray]
    elbow: int
    eps: float
    params: CobotParams | ChainParams
    singular_loci: tuple[SingularLocus, ...] = field(default=())
    compute_time: float = 0.0
    best_for: str | None = None
    self_motion_samples: int = 0

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)``, m."""
        return float(self.x[0]), float(self.x[-1]), float(self.y[0]), float(self.y[-1])

    def masked(self, measure: Measure = "yoshikawa") -> np.ma.MaskedArray:
        """The values of ``measure`` as a masked array (unreachable points masked).

        Parameters
        ----------
        measure : str
            One of :data:`MEASURES`.

        Returns
        -------
        numpy.ma.MaskedArray
            Shape (ny, nx).
        """
        check_measure(measure)
        return np.ma.MaskedArray(self.values[measure], mask=~self.reachable)

    def summary(self) -> dict[str, Any]:
        """Minimum and maximum of each measure over the reachable points (JSON-able).

        Returns
        -------
        dict of str to Any
            Grid size, extent, elbow, reachable points, compute time and per-measure range.
        """
        return {
            "grid": [int(self.x.size), int(self.y.size)],
            "extent_m": list(self.extent),
            "elbow": self.elbow,
            **(
                {}
                if self.best_for is None
                else {"best_for": self.best_for, "self_motion_samples": self.self_motion_samples}
            ),
            "reachable_points": int(self.reachable.sum()),
            "compute_time_s": self.compute_time,
            "measures": {
                k: {
                    "min": float(np.min(self.values[k][self.reachable])),
                    "max": float(np.max(self.values[k][self.reachable])),
                    "unit": MEASURE_UNITS[k],
                }
                for k in MEASURES
            },
        }

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {"x": self.x, "y": self.y, "q": self.q, "reachable": self.reachable}
        meta: dict[str, Any] = {"elbow": self.elbow}
        if self.best_for is not None:
            meta.update(best_for=self.best_for, self_motion_samples=self.self_motion_samples)
        return _map_files(self, meta, arrays)

    @classmethod
    def _from_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> WorkspaceMap:
        return cls(
            x=frozen(arr["x"]),
            y=frozen(arr["y"]),
            q=frozen(arr["q"]),
            reachable=frozen(arr["reachable"]),
            elbow=int(meta["elbow"]),
            best_for=meta.get("best_for"),
            self_motion_samples=int(meta.get("self_motion_samples", 0)),
            **_map_fields(meta, arr),
        )

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
        chain = params_from_text(meta["params_toml"]).n_links > 2
        allowed = (0,) if chain else (1, -1)
        if meta["elbow"] not in allowed or isinstance(meta["elbow"], bool):
            raise ValueError(
                f"elbow must be {' or '.join(map(str, allowed))}, got {meta['elbow']!r}"
            )
        if chain and (
            meta.get("best_for") not in MEASURES or int(meta.get("self_motion_samples", 0)) < 3
        ):
            raise ValueError(
                f"a chain's map needs best_for in {list(MEASURES)} and "
                f"self_motion_samples >= 3, got {meta.get('best_for')!r}, "
                f"{meta.get('self_motion_samples')!r}"
            )
        shapes = {"x": ("nx",), "y": ("ny",), "q": ("ny", "nx", "N"), "reachable": ("ny", "nx")}
        _check_map(meta, arr, shapes, ("ny", "nx"), ("x", "y"))


#: Largest map, in grid points (a 4096 x 4096 map holds ~1.6 GB of measures and poses).
MAX_MAP_POINTS = 4096 * 4096


def _resolution(resolution: int | tuple[int, int]) -> tuple[int, int]:
    pair: tuple[int, ...]
    if isinstance(resolution, (int, np.integer)) and not isinstance(resolution, bool):
        pair = (int(resolution), int(resolution))
    else:
        try:
            if isinstance(resolution, bool):
                raise TypeError  # a bool is not a resolution
            pair = tuple(int(r) for r in resolution)
        except TypeError:
            raise ValueError(f"resolution must be an int or a pair, got {resolution!r}") from None
    if len(pair) != 2 or min(pair) < 2:
        raise ValueError(f"resolution must be >= 2 points per axis, got {resolution!r}")
    if pair[0] * pair[1] > MAX_MAP_POINTS:
        raise ValueError(
            f"resolution {resolution!r} asks for {pair[0] * pair[1]:.3g} grid points, more "
            f"than the limit of {MAX_MAP_POINTS} (4096 x 4096)"
        )
    return pair[0], pair[1]


def workspace_map(
    params: CobotParams | ChainParams | None = None,
    *,
    resolution: int | tuple[int, int] = 200,
    extent: tuple[float, float, float, float] | None = None,
    elbow: Literal[1, -1] = 1,
    eps: float = DEFAULT_EPS,
    best_for: Measure | None = None,
    self_motion: int | None = None,
) -> WorkspaceMap:
    """Every measure over an x-y grid, for one elbow branch, vectorised over the grid.

    For a chain of N = 3 links the map is at the **best posture** of each point: a
    reachable point has a one-dimensional family of postures (the self-motion), and
    the map holds, at each point, the posture of the family where ``best_for`` is
    largest, with every output evaluated there (so ``values[best_for]`` is the
    maximum of that measure over the self-motion). The family is parametrised exactly
    by the absolute angle ``psi = q1 + q2 + q3`` of the last link: the first two links
    reach the wrist ``X - L3 (cos psi, sin psi)`` in closed form, on both elbow
    branches, wherever ``|psi - atan2(X)|`` lies in a range known in closed form (law
    of cosines). The family is thus four arcs (two signs of ``psi - atan2(X)``, two
    branches, joined at their ends); each is sampled at ``self_motion`` evenly spaced
    angles, ends included, and the best sample is refined by golden-section search
    over its two neighbouring intervals (to ~1e-10 of an interval). A maximum
    narrower than one interval could be missed (compare a larger ``self_motion``).

    Parameters
    ----------
    params : CobotParams or ChainParams (N = 2 or 3), optional
        Robot; Table 1 of the paper by default.
    resolution : int or (int, int)
        Grid points along x and y (``(nx, ny)``).
    extent : (xmin, xmax, ymin, ymax), optional
        Grid bounds, m; default the square of half-width 1.05 (L1 + L2) (N = 3:
        1.05 times the reach, sum L_i).
    elbow : {1, -1}
        N = 2: branch of the inverse kinematics (+1, q2 in [0, pi], is the paper's).
        N = 3: not used (the self-motion covers both branches; the map's ``elbow`` is 0).
    eps : float
        See :func:`~cobot_design.analysis.manipulability_function`.
    best_for : str, optional
        N = 3 only: the measure (one of :data:`MEASURES`) maximised over the
        self-motion; default ``"yoshikawa"``.
    self_motion : int, optional
        N = 3 only: samples along each arc of the self-motion before refinement
        (>= 3; default 61: an arc spans at most pi, so steps of at most 3 degrees).

    Returns
    -------
    WorkspaceMap

    Raises
    ------
    ValueError
        N > 3, a bad extent or resolution, a grid with no reachable point, a
        non-finite measure (naming the point), or ``best_for`` / ``self_motion``
        given for N = 2.

    Notes
    -----
    On the planar arm every measure depends on q2 alone, so the two elbow branches give
    the same values; the branch matters for the joint angles ``q`` of the map. The
    reachable set of a chain is the annulus ``max(0, 2 max L_i - sum L_i) <= |X| <=
    sum L_i`` (:func:`~cobot_design.paths.ik_chain.chain_workspace`).
    """
    params = as_params(params)
    eps = positive("eps", eps)
    if params.n_links == 3:
        return _chain_workspace_map(params, resolution, extent, eps, best_for, self_motion)
    if best_for is not None or self_motion is not None:
        raise ValueError(
            f"best_for and self_motion apply to chains of N = 3 links, this "
            f"robot has N = {params.n_links}; got best_for={best_for!r}, "
            f"self_motion={self_motion!r}"
        )
    L1, L2 = link_lengths(params)
    x, y, XY = _workspace_grid(resolution, extent, L1 + L2)
    (xmin, xmax), (ymin, ymax) = (x[0], x[-1]), (y[0], y[-1])
    t0 = time.perf_counter()
    q, reachable = inverse_kinematics(XY, params, elbow)
    if not reachable.any():
        raise ValueError(
            f"the grid x in [{xmin:g}, {xmax:g}] m, y in [{ymin:g}, {ymax:g}] m has no "
            f"reachable point: the workspace is the annulus |L1 - L2| = {abs(L1 - L2):g} m "
            f"<= |X| <= L1 + L2 = {L1 + L2:g} m"
        )
    q_in = q[reachable]
    vals = evaluate(params, eps, q_in)
    check_values(vals, q_in, "reachable grid point")
    values = _on_grid(vals, reachable)
    elapsed = time.perf_counter() - t0
    return WorkspaceMap(
        x=_sealed(x),
        y=_sealed(y),
        q=_sealed(q),
        reachable=_sealed(reachable),
        values=values,
        elbow=int(elbow),
        eps=eps,
        params=params,
        singular_loci=singular_loci(params),
        compute_time=elapsed,
    )


def _workspace_grid(
    resolution: int | tuple[int, int],
    extent: tuple[float, float, float, float] | None,
    reach: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid of a workspace map: ``x``, ``y`` and the points ``XY`` (ny, nx, 2), m.

    ``extent`` (checked) defaults to the square of half-side ``1.05 reach`` around the
    base, ``reach`` being the robot's outer radius.
    """
    nx, ny = _resolution(resolution)
    if extent is None:
        r = 1.05 * reach
        extent = (-r, r, -r, r)
    (xmin, xmax), (ymin, ymax) = _intervals(
        "extent", extent, (4,), "(xmin, xmax, ymin, ymax) in m", "xmin < xmax and ymin < ymax"
    )
    x = np.linspace(xmin, xmax, nx)
    y = np.linspace(ymin, ymax, ny)
    return x, y, np.stack(np.meshgrid(x, y), axis=-1)


#: Default samples of the last link's angle over the self-motion of a 3-link chain.
SELF_MOTION_SAMPLES = 61


def _chain_workspace_map(
    params: CobotParams | ChainParams,
    resolution: int | tuple[int, int],
    extent: tuple[float, float, float, float] | None,
    eps: float,
    best_for: Measure | None,
    self_motion: int | None,
) -> WorkspaceMap:
    """:func:`workspace_map` of a 3-link chain: the best posture of each self-motion."""
    best: Measure = "yoshikawa" if best_for is None else best_for
    if best not in MEASURES:
        raise ValueError(f"best_for must be one of {list(MEASURES)}, got {best_for!r}")
    samples = SELF_MOTION_SAMPLES if self_motion is None else self_motion
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 3:
        raise ValueError(
            f"self_motion must be an int >= 3 (samples of the last link's "
            f"angle), got {self_motion!r}"
        )
    samples = int(samples)
    r_in, r_out = chain_workspace(params)
    x, y, XY = _workspace_grid(resolution, extent, r_out)
    (xmin, xmax), (ymin, ymax) = (x[0], x[-1]), (y[0], y[-1])
    ny, nx = XY.shape[:2]
    t0 = time.perf_counter()
    radius = np.hypot(XY[..., 0], XY[..., 1])
    tol = _CHAIN_TOL * r_out
    reachable = (radius >= r_in - tol) & (radius <= r_out + tol)
    if not reachable.any():
        raise ValueError(
            f"the grid x in [{xmin:g}, {xmax:g}] m, y in [{ymin:g}, {ymax:g}] m has no "
            f"reachable point: the workspace is the annulus {r_in:g} m <= |X| <= {r_out:g} m"
        )
    q_in, found = best_postures(params, eps, XY[reachable], samples, best)
    if not found.all():
        i = int(np.argmin(found))
        p = XY[reachable][i]
        raise ValueError(
            f"no posture found at X = ({p[0]:.6g}, {p[1]:.6g}) m, inside the "
            f"workspace; try a larger self_motion than {samples}"
        )
    vals = evaluate(params, eps, q_in)
    check_values(vals, q_in, "reachable grid point")
    q = np.full((ny, nx, 3), np.nan)
    q[reachable] = q_in
    values = _on_grid(vals, reachable)
    elapsed = time.perf_counter() - t0
    return WorkspaceMap(
        x=_sealed(x),
        y=_sealed(y),
        q=_sealed(q),
        reachable=_sealed(reachable),
        values=values,
        elbow=0,
        eps=eps,
        params=params,
        singular_loci=singular_loci(params),
        compute_time=elapsed,
        best_for=best,
        self_motion_samples=samples,
    )


_CHAIN_TOL = 1e-12  # relative to the reach: round-off at the boundary of the annulus


# -- joint-space map --------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class JointSpaceMap(SavedResult):
    """Manipulability measures over a grid of two joint angles.

    Attributes
    ----------
    joints : (int, int)
        0-based indices of the joints along the horizontal and vertical axes.
    a, b : numpy.ndarray, shapes (na,), (nb,)
        Their values, rad.
    q_fixed : numpy.ndarray, shape (N,)
        Values of the other joints, rad (entries at ``joints`` are ignored).
    values : dict of str to numpy.ndarray, each (nb, na)
        Every output of :data:`OUTPUTS`.
    eps : float
        The guard used, m^2.
    params : CobotParams or ChainParams
        The robot.
    singular_loci : tuple of SingularLocus
        The symbolic singular configurations (their ``conditions`` are lines or points
        of this map).
    compute_time : float
        Wall time of the measures, s.
    """

    joints: tuple[int, int]
    a: np.ndarray
    b: np.ndarray
    q_fixed: np.ndarray
    values: dict[str, np.ndarray]
    eps: float
    params: CobotParams | ChainParams
    singular_loci: tuple[SingularLocus, ...] = field(default=())
    compute_time: float = 0.0

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {"a": self.a, "b": self.b, "q_fixed": self.q_fixed}
        return _map_files(self, {"joints": list(self.joints)}, arrays)

    @classmethod
    def _from_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> JointSpaceMap:
        return cls(
            joints=(int(meta["joints"][0]), int(meta["joints"][1])),
            a=frozen(arr["a"]),
            b=frozen(arr["b"]),
            q_fixed=frozen(arr["q_fixed"]),
            **_map_fields(meta, arr),
        )

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
        shapes = {"a": ("na",), "b": ("nb",), "q_fixed": ("N",)}
        _check_map(meta, arr, shapes, ("nb", "na"), ("a", "b", "q_fixed"))


def joint_space_map(
    params: CobotParams | ChainParams | None = None,
    *,
    resolution: int | tuple[int, int] = 181,
    ranges: tuple[tuple[float, float], tuple[float, float]] = ((-np.pi, np.pi), (-np.pi, np.pi)),
    joints: tuple[int, int] = (0, 1),
    q_fixed: Any = None,
    eps: float = DEFAULT_EPS,
) -> JointSpaceMap:
    """Every measure over a grid of two joint angles, vectorised over the grid.

    Parameters
    ----------
    params : CobotParams or ChainParams, optional
        Robot (any N >= 2); Table 1 of the paper by default.
    resolution : int or (int, int)
        Grid points along each axis; the default 181 over [-pi, pi] hits 0 and +-pi.
    ranges : ((float, float), (float, float))
        Bounds of the two joints, rad.
    joints : (int, int)
        0-based indices of the joints on the axes (default q1, q2).
    q_fixed : array_like, shape (N,), optional
        Values of the other joints, rad (default zeros).
    eps : float
        See :func:`~cobot_design.analysis.manipulability_function`.

    Returns
    -------
    JointSpaceMap

    Raises
    ------
    ValueError
        Bad joints, ranges, resolution or ``q_fixed``, or a non-finite measure.
    """
    params = as_params(params)
    eps = positive("eps", eps)
    n = params.n_links
    try:
        i, j = (int(k) for k in joints)
    except (TypeError, ValueError):
        raise ValueError(f"joints must be two joint indices, got {joints!r}") from None
    if i == j or not (0 <= i < n and 0 <= j < n):
        raise ValueError(f"joints must be two different indices in [0, {n - 1}], got {joints!r}")
    na, nb = _resolution(resolution)
    (a0, a1), (b0, b1) = _intervals(
        "ranges", ranges, (2, 2), "((min, max), (min, max)) in rad", "min < max"
    )
    qf = np.zeros(n) if q_fixed is None else as_q(q_fixed, n, "q_fixed")[0][0]
    t0 = time.perf_counter()
    a = np.linspace(a0, a1, na)
    b = np.linspace(b0, b1, nb)
    A, B = np.meshgrid(a, b)  # (nb, na)
    q = np.tile(qf, (A.size, 1))
    q[:, i] = A.ravel()
    q[:, j] = B.ravel()
    vals = evaluate(params, eps, q)
    check_values(vals, q, "grid point")
    values = {k: frozen(v.reshape(nb, na)) for k, v in vals.items()}
    elapsed = time.perf_counter() - t0
    return JointSpaceMap(
        joints=(i, j),
        a=frozen(a),
        b=frozen(b),
        q_fixed=frozen(qf),
        values=values,
        eps=eps,
        params=params,
        singular_loci=singular_loci(params),
        compute_time=elapsed,
    )


def _intervals(
    name: str, value: Any, shape: tuple[int, ...], form: str, order: str
) -> list[list[float]]:
    """Two ``(low, high)`` intervals written as ``form``: finite, with low < high."""
    try:
        arr = real_array(name, value, shape, finite=False).reshape(2, 2)
    except ValueError:
        raise ValueError(f"{name} must be {form}, got {value!r}") from None
    if not np.all(np.isfinite(arr)) or np.any(arr[:, 0] >= arr[:, 1]):
        raise ValueError(f"{name} must be finite with {order}, got {value!r}")
    return arr.tolist()
