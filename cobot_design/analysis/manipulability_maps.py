r"""Manipulability maps over the workspace and joint space, and profiles along paths.

The measures of :mod:`cobot_design.analysis.manipulability` (Yoshikawa the paper, inverse
condition number, minimum singular value, Yoshikawa's dynamic manipulability [2]_),
evaluated for many configurations at once: the parametric CasADi Function's
instructions replayed by numpy over whole arrays (``_evaluate`` in that module; no
``Function.map`` is built and no ``DM`` converted per call):

- :func:`workspace_map`: an x-y grid of end-effector positions through the closed-form
  inverse kinematics of :mod:`cobot_design.paths.ik` (one elbow branch; unreachable
  points masked), with the symbolic singular loci; for a three-link chain, at the best
  posture of each point's self-motion;
- :func:`joint_space_map`: a grid of two joint angles;
- :func:`path_profile`: along a path (a paper preset of Eqs. (11), (12) of [3]_, any
  object with ``X_d(t)``, or points), through the inverse kinematics;
- :func:`trajectory_profile`: along joint angles (e.g. a simulation's), any N.

Results are frozen dataclasses of numpy arrays and metadata, saved as ``.npz`` + ``.json``
(atomically) and loaded back; plotting (:mod:`cobot_design.analysis.manipulability_plots`)
takes them and never recomputes.

References
----------
.. [1] T. Yoshikawa, "Manipulability of robotic mechanisms", The International Journal
   of Robotics Research 4(2), 3-9, 1985.
.. [2] T. Yoshikawa, "Dynamic manipulability of robot manipulators", Journal of Robotic
   Systems 2(1), 113-124, 1985.
.. [3] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np

from .._pairs import check_arrays
from .._validate import finite_array, positive, real_array
from ..model.numeric import numeric_model
from ..params import ChainParams, CobotParams
from ..paths.curves import Curve, from_experiment
from ..paths.ik import inverse_kinematics, unwrap_to
from ..paths.ik_chain import Redundancy, chain_joint_path, chain_workspace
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
)
from ._results_io import SavedResult, params_from_text, params_to_text
from ._self_motion import best_postures
from .manipulability import DEFAULT_EPS, MEASURE_UNITS, SingularLocus, singular_loci

__all__ = [
    "WorkspaceMap",
    "workspace_map",
    "JointSpaceMap",
    "joint_space_map",
    "ProfileMinimum",
    "ManipulabilityProfile",
    "path_profile",
    "trajectory_profile",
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


def _lengths(params: CobotParams | ChainParams) -> tuple[float, float]:
    if params.n_links != 2:
        raise ValueError(
            f"workspace maps need N = 2 links (closed-form inverse kinematics) or N = 3 "
            f"(best posture over the self-motion), got N = {params.n_links}; use "
            f"joint_space_map (a slice, the other joints fixed) or trajectory_profile"
        )
    if isinstance(params, CobotParams):
        return params.L1, params.L2
    return params.links[0].length, params.links[1].length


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
    L1, L2 = _lengths(params)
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


# -- profiles along a path or a trajectory ----------------------------------------------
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
            f"redundancy applies to chains of N > 2 links, this robot has N = 2; "
            f"got redundancy={redundancy!r}"
        )
    L1, L2 = _lengths(params)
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
