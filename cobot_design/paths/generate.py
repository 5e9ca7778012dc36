r"""Seeded random reference paths inside a robot's reachable workspace.

A planar chain with link lengths ``L_i`` reaches the annulus ``r_in <= |X| <= r_out``,
``r_out = sum L_i``, ``r_in = max(0, 2 max L_i - sum L_i)``
(:func:`~cobot_design.paths.ik_chain.chain_workspace`; for N = 2 ``|L1 - L2| <= |X| <=
L1 + L2``, :mod:`cobot_design.paths.ik`). :func:`generate_path` draws a smooth path of
one *family* inside the annulus shrunk by a ``margin`` (m) on both sides, from a seed:

- ``"loop"``: a closed circle, ellipse or smooth blob (a radius with 2nd to 4th
  harmonics) of radius ``0.05 .. 0.2`` times the band width ``W = r_out - r_in - 2
  margin``, anywhere in the band, not around the base;
- ``"arc"``: an open circular arc (radius ``0.08 .. 0.35 W``, span 60 to 240 degrees);
- ``"segment"``: a straight segment (``0.1 .. 0.6 W`` long) in any direction;
- ``"stretch"``: a pass near the stretched arm, ``|X|`` within ``1.05 .. 2`` margins of
  ``r_out`` (``det J`` near 0): a half ellipse whose vertex points outward (as the paper's
  Eq. (12), whose vertex *is* on the boundary) or a near-radial segment that ends there;
- ``"inner"``: the same toward the inner boundary ``r_in`` (the folded arm): a half
  ellipse whose vertex points at the base, or a near-radial segment ending near ``r_in``;
- ``"tangent"``: a circular arc tangent to a circle ``1.05 .. 2`` margins inside the
  outer boundary (internally) or outside the inner one (externally), centred on the
  tangent point.

Each draw is checked exactly: the extreme radii of the spline that the simulator will
follow (the roots of the radial rate ``P . dP/ds``, a quintic per cubic cell) must lie
in ``[r_in + margin, r_out - margin]``, and for N = 2 the closed-form inverse kinematics
(:func:`~cobot_design.paths.ik.inverse_kinematics`) must exist at every sampled point;
a failed draw is redrawn (the next draw of the same seeded generator), so the result
depends on the family, seed, robot, margin and scale only. The dynamics of a planar arm
without gravity do not depend on where around the base a task lies (the base angle is
cyclic), so directions are drawn uniformly for variety only.

Every path is a :func:`~cobot_design.paths.curves.waypoint_spline` (chord-length
parameter, ``|dP/ds| ~ 1``; natural at the ends of an open path, periodic for a loop)
through at most 64 cells, so one compiled simulation loop serves every generated open
path and one every loop (a spline table is run-time data,
:mod:`~cobot_design.paths.spline_table`).

**Nominal time.** A path's default traversal (its :attr:`Curve.t_f`) runs at
:data:`NOMINAL_SPEED`, the speed of the paper's circle (Eq. (11): ``2 pi 0.08 m / 30 s
= 16.8 mm/s``). :func:`~cobot_design.paths.durations.traversal_duration` sizes a run to
the path and the human: a human with stiffness leads at ``pace`` times that speed; a
pusher (no stiffness) settles where its push balances its damping,
``v = (f + D pace v_nom) / (D + D_h)`` (the force law of
:mod:`cobot_design.simulation.human` along the path, the robot's own friction
neglected). Measured (Table 1's robot, prototype sensing, the velocity-ratio law with the
shipped and the paper's circle gains, 50 paths of each family): the 225 pusher runs that
completed reached the end at 0.73 to 1.24 times the length over that speed (median
0.98), the 406 leader runs at 0.73 to 1.20 times the nominal time (median 0.98). The arm
starts from rest, where the motor-stopped gear lets a push through only in proportion to
the path's stall index ``kappa`` at its start
(:func:`~cobot_design.paths.durations.start_stall_index`):
:func:`~cobot_design.paths.durations.start_allowance` adds the start-up time
``2 tau ln(1 / kappa)`` (``derivations/velocity_ratio_startup.md``, Eq. (S12)), and the
duration is the length over the human's speed plus that allowance, times a slack of 1.25.

**Specs.** A generated path is named by plain data, a string
``"generated:<family>:<seed>[:key=value...]"`` with options ``links`` (the robot: 2,
Table 1's :class:`~cobot_design.params.CobotParams`, the default; N > 2,
:func:`~cobot_design.params.example_chain` ``(N)``), ``margin`` (m, default
:data:`DEFAULT_MARGIN`) and ``scale`` (sizes times ``scale`` in ``(0, 1]``, default 1),
e.g. ``"generated:segment:17"`` or ``"generated:loop:3:links=3:margin=0.01"``.
:func:`parse_spec` validates and canonicalises it (options sorted, defaults left out,
so equal paths have equal specs); :func:`generated_curve` resolves it to a cached
:class:`~cobot_design.paths.curves.Curve` (built holding
:data:`~cobot_design._threads.CASADI_LOCK`), the same in every process: the draw uses
``numpy.random.default_rng`` seeded from the seed and the family's index, never from
Python's salted ``hash``.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._threads import CASADI_LOCK
from ..params import ChainParams, CobotParams, example_chain
from .curves import Curve, waypoint_spline
from .ik import inverse_kinematics
from .ik_chain import chain_workspace

__all__ = [
    "FAMILIES",
    "SPEC_PREFIX",
    "DEFAULT_MARGIN",
    "NOMINAL_SPEED",
    "GeneratedPath",
    "PathSpec",
    "generate_path",
    "parse_spec",
    "is_generated",
    "make_spec",
    "generated_curve",
    "generated_path",
]

#: The path families (module notes), in the order that seeds their draws.
FAMILIES: tuple[str, ...] = ("loop", "arc", "segment", "stretch", "inner", "tangent")
#: First field of a generated-path spec.
SPEC_PREFIX = "generated"
#: Default distance kept from both workspace boundaries, m.
DEFAULT_MARGIN = 0.005
#: Speed of a path's default traversal, m/s: the paper's circle, Eq. (11).
NOMINAL_SPEED = 2.0 * math.pi * 0.08 / 30.0

_N_LOOP = 48  # waypoints of a loop (cells of its periodic spline)
_N_OPEN = 33  # waypoints of an open curve (32 cells)
_N_SEGMENT = 9
_ATTEMPTS = 200
_OPTIONS = {"links": 2, "margin": DEFAULT_MARGIN, "scale": 1.0}


@dataclass(frozen=True)
class GeneratedPath:
    """A generated path as data: waypoints, the check it passed, its nominal time.

    Attributes
    ----------
    family : str
        One of :data:`FAMILIES`.
    seed : int
        Seed of the draw.
    points : numpy.ndarray, (n, 2)
        Waypoints of the spline, m (a loop's first point is not repeated).
    closed : bool
        Loop (periodic spline) or open path (natural spline).
    length : float
        Arc length of the spline, m.
    r_min, r_max : float
        Smallest and largest ``|P(s)|`` of the spline (exact, module notes), m.
    workspace : tuple of float
        ``(r_in, r_out)`` of the robot, m.
    margin : float
        Distance kept from both boundaries, m.
    kind : str
        The shape drawn (``"circle"``, ``"ellipse"``, ``"blob"``, ``"arc"``,
        ``"segment"``, ``"bump"``, ``"reach"``, ``"tangent-outer"``,
        ``"tangent-inner"``).
    name : str
        Label (the spec, when made from one).
    """

    family: str
    seed: int
    points: np.ndarray = field(repr=False)
    closed: bool
    length: float
    r_min: float
    r_max: float
    workspace: tuple[float, float]
    margin: float
    kind: str
    name: str

    @property
    def nominal_time(self) -> float:
        """Duration of the default traversal at :data:`NOMINAL_SPEED`, s."""
        return self.length / NOMINAL_SPEED

    def curve(self) -> Curve:
        """The :class:`Curve` through the waypoints (builds CasADi graphs, holding the lock).

        Returns
        -------
        Curve
            A waypoint spline with ``t_f`` = :attr:`nominal_time`.
        """
        with CASADI_LOCK:
            return waypoint_spline(
                self.points, t_f=self.nominal_time, closed=self.closed, name=self.name
            )


@dataclass(frozen=True)
class PathSpec:
    """A parsed generated-path spec (module notes).

    Attributes
    ----------
    family : str
    seed : int
    links : int
        2 (Table 1) or N > 2 (the example chain).
    margin : float
        m.
    scale : float
        In ``(0, 1]``.
    """

    family: str
    seed: int
    links: int = 2
    margin: float = DEFAULT_MARGIN
    scale: float = 1.0

    def __str__(self) -> str:
        opts = [
            f"{k}={getattr(self, k)!r}"
            for k in sorted(_OPTIONS)
            if getattr(self, k) != _OPTIONS[k]
        ]
        return ":".join([SPEC_PREFIX, self.family, str(self.seed), *opts])

    def robot(self) -> CobotParams | ChainParams:
        """The robot the path is generated for.

        Returns
        -------
        CobotParams or ChainParams
            Table 1 for ``links = 2``, else ``example_chain(links)``.
        """
        return CobotParams() if self.links == 2 else example_chain(self.links)


# -- specs ---------------------------------------------------------------------------------
def is_generated(path: object) -> bool:
    """Whether ``path`` is a string naming a generated path (``"generated:..."``).

    Parameters
    ----------
    path : object

    Returns
    -------
    bool
        True for any string with the prefix, well-formed or not (:func:`parse_spec`
        checks the rest).
    """
    return isinstance(path, str) and path.split(":", 1)[0] == SPEC_PREFIX


def parse_spec(spec: str) -> PathSpec:
    """Parse and validate ``"generated:<family>:<seed>[:key=value...]"`` (module notes).

    Parameters
    ----------
    spec : str

    Returns
    -------
    PathSpec
        ``str()`` of it is the canonical spec.

    Raises
    ------
    ValueError
        Naming the spec and the malformed field.
    """
    if not isinstance(spec, str):
        raise ValueError(f"a generated-path spec must be a string, got {spec!r}")
    parts = spec.split(":")
    usage = (
        f"expected 'generated:<family>:<seed>[:links=N][:margin=m][:scale=x]' with a family "
        f"of {list(FAMILIES)}"
    )
    if len(parts) < 3 or parts[0] != SPEC_PREFIX:
        raise ValueError(f"generated-path spec {spec!r}: {usage}")
    family, seed_s = parts[1], parts[2]
    if family not in FAMILIES:
        raise ValueError(
            f"generated-path spec {spec!r}: unknown family {family!r}; choose one of "
            f"{list(FAMILIES)}"
        )
    if not seed_s.isdigit() or not seed_s.isascii():
        raise ValueError(
            f"generated-path spec {spec!r}: seed must be a non-negative integer, got {seed_s!r}"
        )
    opts: dict[str, float | int] = {}
    for item in parts[3:]:
        key, sep, value = item.partition("=")
        if not sep or key not in _OPTIONS:
            raise ValueError(
                f"generated-path spec {spec!r}: bad option {item!r}; options are "
                f"{sorted(_OPTIONS)} as key=value"
            )
        if key in opts:
            raise ValueError(f"generated-path spec {spec!r}: option {key!r} given twice")
        try:
            num = float(value)
        except ValueError:
            num = math.nan
        if not math.isfinite(num):
            raise ValueError(
                f"generated-path spec {spec!r}: {key} must be a number, got {value!r}"
            )
        if key == "links":
            if not num.is_integer() or num < 2:
                raise ValueError(
                    f"generated-path spec {spec!r}: links must be an integer >= 2, got {value!r}"
                )
            opts[key] = int(num)
        elif key == "margin":
            if num < 0:
                raise ValueError(
                    f"generated-path spec {spec!r}: margin must be >= 0, got {value!r}"
                )
            opts[key] = num
        else:
            if not 0 < num <= 1:
                raise ValueError(
                    f"generated-path spec {spec!r}: scale must lie in (0, 1], got {value!r}"
                )
            opts[key] = num
    return PathSpec(family, int(seed_s), **opts)  # type: ignore[arg-type]


def make_spec(
    family: str,
    seed: int,
    *,
    links: int = 2,
    margin: float = DEFAULT_MARGIN,
    scale: float = 1.0,
) -> str:
    """The canonical spec string of a generated path (module notes).

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.
    seed : int
        Non-negative.
    links : int
        2 (Table 1) or N > 2 (``example_chain(N)``).
    margin : float
        m.
    scale : float
        In ``(0, 1]``.

    Returns
    -------
    str

    Examples
    --------
    >>> make_spec("segment", 17)
    'generated:segment:17'
    >>> make_spec("loop", 3, links=3, margin=0.01)
    'generated:loop:3:links=3:margin=0.01'
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"generated path seed must be a non-negative integer, got {seed!r}")
    spec = f"{SPEC_PREFIX}:{family}:{int(seed)}"
    if int(seed) < 0:
        raise ValueError(f"generated path seed must be a non-negative integer, got {seed!r}")
    opts = {"links": links, "margin": margin, "scale": scale}
    spec += "".join(f":{k}={v!r}" for k, v in opts.items() if v != _OPTIONS[k])
    return str(parse_spec(spec))


# -- geometry ------------------------------------------------------------------------------
def _rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _unit(theta: float) -> np.ndarray:
    return np.array([math.cos(theta), math.sin(theta)])


def _spline(points: np.ndarray, closed: bool):
    """SciPy's spline through the waypoints, exactly as :func:`waypoint_spline` builds it."""
    from scipy.interpolate import CubicSpline

    pts = np.vstack([points, points[:1]]) if closed else points
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(chord <= 0):
        return None
    knots = np.concatenate([[0.0], np.cumsum(chord)])
    return CubicSpline(knots, pts, bc_type="periodic" if closed else "natural")


def _radius_range(sp) -> tuple[float, float]:
    """Exact ``min |P|, max |P|`` of a cubic spline: cell ends and roots of ``P . P'``."""
    c, x = sp.c, sp.x  # c: (4, n_cells, 2), powers of (s - x_i), highest first
    lo, hi = math.inf, -math.inf
    for i in range(c.shape[1]):
        h = x[i + 1] - x[i]
        px, py = np.poly1d(c[:, i, 0]), np.poly1d(c[:, i, 1])
        g = px * px.deriv() + py * py.deriv()  # d|P|^2/ds / 2, degree <= 5
        cand = [0.0, h]
        if g.order > 0 and np.any(g.coeffs != 0):
            for r in np.roots(g.coeffs):
                if abs(r.imag) <= 1e-9 * max(1.0, h) and 0.0 < r.real < h:
                    cand.append(float(r.real))
        u = np.array(cand)
        rad = np.hypot(px(u), py(u))
        lo, hi = min(lo, float(rad.min())), max(hi, float(rad.max()))
    return lo, hi


def _length(sp) -> float:
    """Arc length of the spline, m: 8-point Gauss-Legendre per cell (exact to ~1e-12)."""
    xg, wg = np.polynomial.legendre.leggauss(8)
    a, b = sp.x[:-1], sp.x[1:]
    s = (0.5 * (b - a))[:, None] * xg[None, :] + (0.5 * (a + b))[:, None]
    speed = np.linalg.norm(sp(s, 1), axis=-1)
    return float(np.sum(0.5 * (b - a) * (speed @ wg)))


def _band_point(rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    """A point uniform in area over the annulus ``lo <= |X| <= hi``."""
    r = math.sqrt(rng.uniform(lo * lo, hi * hi))
    return r * _unit(rng.uniform(-math.pi, math.pi))


def _draw(
    family: str, rng: np.random.Generator, R_lo: float, R_hi: float, m: float, scale: float
) -> tuple[np.ndarray, bool, str]:
    """One candidate: waypoints (before the exact check), closed, the kind drawn."""
    W = R_hi - R_lo
    theta = rng.uniform(-math.pi, math.pi)  # where around the base
    if family == "loop":
        kind = ("circle", "ellipse", "blob")[int(rng.integers(3))]
        rho = scale * W * rng.uniform(0.05, 0.2)
        phi = np.linspace(0.0, 2.0 * math.pi, _N_LOOP, endpoint=False) + rng.uniform(
            0, 2 * math.pi
        )
        if kind == "circle":
            local = rho * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        elif kind == "ellipse":
            b = rng.uniform(0.35, 1.0)
            local = np.stack([rho * np.cos(phi), b * rho * np.sin(phi)], axis=1)
            local = local @ _rot(rng.uniform(0, math.pi)).T
        else:
            a = rng.uniform(-1.0, 1.0, 3)
            a *= rng.uniform(0.05, 0.25) / np.abs(a).sum()
            psi = rng.uniform(0, 2 * math.pi, 3)
            k = np.arange(2, 5)[:, None]
            r = 1.0 + np.sum(a[:, None] * np.cos(k * phi[None, :] + psi[:, None]), axis=0)
            local = (rho / r.max()) * r[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        d = rng.uniform(R_lo + rho, R_hi - rho)
        pts = d * _unit(theta) + local
        return (pts[::-1] if rng.integers(2) else pts), True, kind
    if family == "arc":
        rho = scale * W * rng.uniform(0.08, 0.35)
        span = math.radians(rng.uniform(60.0, 240.0))
        c = _band_point(rng, 0.0, R_hi)
        a0 = rng.uniform(-math.pi, math.pi)
        phi = a0 + span * np.linspace(0.0, 1.0, _N_OPEN) * (1 if rng.integers(2) else -1)
        return c + rho * np.stack([np.cos(phi), np.sin(phi)], axis=1), False, "arc"
    if family == "segment":
        ell = scale * W * rng.uniform(0.1, 0.6)
        A = _band_point(rng, R_lo, R_hi)
        B = A + ell * _unit(rng.uniform(-math.pi, math.pi))
        return np.linspace(A, B, _N_SEGMENT), False, "segment"
    delta = m * rng.uniform(1.05, 2.0) if m > 0 else 0.0
    outer = family == "stretch" or (family == "tangent" and rng.integers(2) == 0)
    if family == "tangent":
        R_t = R_hi + m - delta if outer else R_lo - m + delta  # delta from the boundary
        rho = rng.uniform(0.2, 0.9) * (R_t if outer else scale * W)
        centre = (R_t - rho if outer else R_t + rho) * _unit(theta)
        half = min(rng.uniform(0.15, 0.5) * scale * W / rho, 0.5 * math.pi)
        phi = (theta if outer else theta + math.pi) + half * np.linspace(-1.0, 1.0, _N_OPEN)
        pts = centre + rho * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        kind = "tangent-outer" if outer else "tangent-inner"
        return (pts[::-1] if rng.integers(2) else pts), False, kind
    # stretch / inner: a half ellipse with its vertex at the target radius, or a near-radial
    # segment ending there
    R_t = R_hi + m - delta if family == "stretch" else R_lo - m + delta
    sign = 1.0 if family == "stretch" else -1.0  # vertex points away from / at the base
    if rng.integers(2) == 0:
        a_r = scale * W * rng.uniform(0.08, 0.3)  # radial semi-axis
        b_t = scale * W * rng.uniform(0.04, 0.25)  # tangential
        if family == "stretch":
            b_t = min(b_t, 0.9 * math.sqrt(a_r * R_t))  # the vertex is the farthest point
        tn = np.linspace(-math.pi / 2, math.pi / 2, _N_OPEN)
        local = np.stack([sign * a_r * np.cos(tn), b_t * np.sin(tn)], axis=1)  # vertex (+-a, 0)
        pts = (R_t - sign * a_r) * _unit(theta) + local @ _rot(theta).T
        return (pts[::-1] if rng.integers(2) else pts), False, "bump"
    ell = scale * W * rng.uniform(0.1, 0.5)
    beta = theta + math.radians(rng.uniform(-30.0, 30.0))  # direction of approach
    end = R_t * _unit(theta)
    start = end - sign * ell * _unit(beta)
    pts = np.linspace(start, end, _N_SEGMENT)
    return (pts[::-1] if rng.integers(2) else pts), False, "reach"


def generate_path(
    family: str,
    seed: int,
    robot: CobotParams | ChainParams | None = None,
    *,
    margin: float = DEFAULT_MARGIN,
    scale: float = 1.0,
    name: str | None = None,
) -> GeneratedPath:
    """Draw one path of ``family`` inside ``robot``'s workspace (module notes).

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.
    seed : int
        Seed (non-negative): the same family, seed, robot, margin and scale give the same
        path in every process.
    robot : CobotParams or ChainParams, optional
        Table 1 by default; any chain (its link lengths fix the annulus).
    margin : float
        Distance kept from both workspace boundaries, m (>= 0).
    scale : float
        Sizes relative to the defaults, in ``(0, 1]``.
    name : str, optional
        Label (default ``"<family>-<seed>"``).

    Returns
    -------
    GeneratedPath

    Raises
    ------
    ValueError
        Unknown family, bad seed, margin or scale, a workspace too thin for the margin,
        or no valid draw in 200 attempts (naming the family and seed).
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown path family {family!r}; choose one of {list(FAMILIES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"path seed must be a non-negative integer, got {seed!r}")
    if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a finite number >= 0 (m), got {margin!r}")
    if not (isinstance(scale, (int, float)) and 0 < scale <= 1):
        raise ValueError(f"scale must lie in (0, 1], got {scale!r}")
    robot = CobotParams() if robot is None else robot
    r_in, r_out = chain_workspace(robot)
    R_lo, R_hi = r_in + margin, r_out - margin
    if R_hi - R_lo < 0.1 * r_out:
        raise ValueError(
            f"margin {margin!r} m leaves a band {R_lo:.4g} .. {R_hi:.4g} m of the workspace "
            f"{r_in:.4g} .. {r_out:.4g} m: too thin to draw paths in"
        )
    two_link = robot.to_chain().n_links == 2 if isinstance(robot, ChainParams) else True
    rng = np.random.default_rng([int(seed), FAMILIES.index(family)])
    for _ in range(_ATTEMPTS):
        pts, closed, kind = _draw(family, rng, R_lo, R_hi, float(margin), float(scale))
        sp = _spline(pts, closed)
        if sp is None:
            continue
        lo, hi = _radius_range(sp)
        if lo < R_lo or hi > R_hi:
            continue
        if two_link:  # the closed-form IK exists at every sampled point
            _, ok = inverse_kinematics(sp(np.linspace(sp.x[0], sp.x[-1], 2001)), robot)
            if not ok.all():
                continue
        return GeneratedPath(
            family=family,
            seed=int(seed),
            points=pts,
            closed=closed,
            length=_length(sp),
            r_min=lo,
            r_max=hi,
            workspace=(r_in, r_out),
            margin=float(margin),
            kind=kind,
            name=name or f"{family}-{int(seed)}",
        )
    raise ValueError(
        f"no {family!r} path with seed {seed} fits the workspace {R_lo:.4g} .. {R_hi:.4g} m "
        f"in {_ATTEMPTS} draws"
    )


# -- resolving specs -----------------------------------------------------------------------
_PATHS: OrderedDict[str, GeneratedPath] = OrderedDict()
_CURVES: OrderedDict[str, Curve] = OrderedDict()
_CACHE_SIZE = 512
_LOCK = threading.Lock()


def _remember(store: OrderedDict, key: str, value):
    store[key] = value
    store.move_to_end(key)
    while len(store) > _CACHE_SIZE:
        store.popitem(last=False)
    return value


def generated_path(spec: str | PathSpec) -> GeneratedPath:
    """The :class:`GeneratedPath` a spec names (numpy only, no CasADi graph; cached).

    Parameters
    ----------
    spec : str or PathSpec
        ``"generated:<family>:<seed>[:key=value...]"`` (module notes).

    Returns
    -------
    GeneratedPath
        Named by the canonical spec.

    Raises
    ------
    ValueError
        A malformed spec (naming it) or a draw that fails (see :func:`generate_path`).
    """
    ps = spec if isinstance(spec, PathSpec) else parse_spec(spec)
    key = str(ps)
    with _LOCK:
        if key in _PATHS:
            _PATHS.move_to_end(key)
            return _PATHS[key]
    try:
        gp = generate_path(
            ps.family, ps.seed, ps.robot(), margin=ps.margin, scale=ps.scale, name=key
        )
    except ValueError as exc:
        raise ValueError(f"generated-path spec {key!r}: {exc}") from None
    with _LOCK:
        return _remember(_PATHS, key, gp)


def generated_curve(spec: str | PathSpec) -> Curve:
    """The :class:`Curve` a spec names, built once per process and cached.

    Its ``t_f`` is the path's :attr:`GeneratedPath.nominal_time`. The CasADi graphs are
    built holding :data:`~cobot_design._threads.CASADI_LOCK`.

    Parameters
    ----------
    spec : str or PathSpec
        ``"generated:<family>:<seed>[:key=value...]"`` (module notes).

    Returns
    -------
    Curve

    Raises
    ------
    ValueError
        A malformed spec (naming it).

    Examples
    --------
    >>> c = generated_curve("generated:segment:17")
    >>> c.name, c.closed
    ('generated:segment:17', False)
    """
    gp = generated_path(spec)
    with CASADI_LOCK:  # one builder at a time; a second caller finds it cached
        with _LOCK:
            if gp.name in _CURVES:
                _CURVES.move_to_end(gp.name)
                return _CURVES[gp.name]
        curve = gp.curve()
        with _LOCK:
            return _remember(_CURVES, gp.name, curve)


#: Names that moved to :mod:`cobot_design.paths.durations` (importable from here too).
_MOVED = frozenset(
    {
        "DURATION_SLACK",
        "START_TIME_CONSTANT",
        "STALL_INDEX_FLOOR",
        "HumanSpeedModel",
        "human_speed",
        "start_stall_index",
        "start_allowance",
        "traversal_duration",
    }
)


def __getattr__(name: str) -> Any:
    """The durations' names, from :mod:`cobot_design.paths.durations`, where they live."""
    if name in _MOVED:
        from . import durations

        return getattr(durations, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
