r"""The time-indexed joint reference as CasADi expressions, for the board's controller step.

The simulation's time-indexed reference
(:meth:`~cobot_design.paths.reference.JointPath.time_indexed`) is a table computed in numpy
before the run. On the board it is computed each sample from
the time ``t`` alone, by the same steps, as expressions of one CasADi graph
(:func:`time_reference`) that the on-board step (:mod:`cobot_design.deploy.onboard`)
compiles to C:

1. traversal ``s(t) = s_0 + r t``, ``r = (s_1 - s_0) / t_f`` (the curve's
   :attr:`~cobot_design.paths.curves.Curve.rate`); a closed curve folds ``s`` into its
   first lap, ``u = s - n (s_1 - s_0)``, ``n = floor((s - s_0) / (s_1 - s_0))``; an
   open one stops at ``s_1`` (``ds/dt = 0`` outside ``[s_0, s_1]``);
2. the curve point ``X_d = P(u)``, ``dX_d = P'(u) ds/dt`` (the simulator's own curve
   evaluation: closed form, or the spline table read from the constants);
3. the joint angles ``q_d(u)``:

   - **N = 2**: the closed-form inverse kinematics of :mod:`cobot_design.paths.ik`
     (law of cosines, ``q2 = e acos(c2)``, ``q1 = atan2(y, x) - atan2(L2 sin q2,
     L1 + L2 cos q2)`` wrapped to ``(-pi, pi]``) on the branch ``e`` of the joint
     path's schedule (``elbow``, flipped at each boundary touch passed), then shifted by
     ``2 pi round((q - g) / 2 pi)`` next to the guide ``g(u)``, the linear
     interpolation of the joint path's dense table (:attr:`JointPath.q_grid`), plus the
     whole laps' increment ``n (q_grid[-1] - q_grid[0])``: the same operations as
     :meth:`JointPath._continued`, so the board's ``q_d`` equals the simulator's to
     round-off;
   - **N > 2** (:class:`~cobot_design.paths.ik_chain.ChainJointPath`, the redundancy
     resolved offline by IPOPT at the path's nodes): ``chain_ik="exact"`` (default)
     evaluates the node spline as SciPy's ``PPoly`` does (its coefficients a table) and
     projects it onto ``X = P(u)`` by the damped minimum-norm Gauss-Newton steps of
     :func:`~cobot_design.paths.ik_chain.project_to_point`, each taken only while the
     residual exceeds ``1e-13 sum L_i`` (its stopping rule), for a fixed number of
     steps: the most the simulator's iteration needs on a fine scan of the path
     (40001 parameters, and 4000 around each boundary touch, where the damped steps
     converge slowly: 31 on the ellipse for the 3-link example) plus 8; then continued
     as for N = 2. ``chain_ik="table"`` is a cubic Hermite interpolant of the dense
     tables ``q_grid`` and ``dq_grid`` instead (cheaper, 1e-12 rad away from a
     boundary touch but 6e-5 rad next to the kink of ``q_d`` there);

4. ``dq_d``, as :class:`JointPath` computes it: for N = 2 the closed form
   ``J^-1 dX_d`` (``derivations/ik_rate.md``) where ``1 - |c2| >=``
   :data:`~cobot_design.paths.reference.RATE_MARGIN`, else (within about ``h`` of a
   boundary touch) and for N > 2 ``(q_d(u + h) - q_d(u - h)) / (2 h) ds/dt``, the central
   difference with ``h = 1e-6 (s_1 - s_0)`` (one-sided at the ends of an open curve);
   the Hermite table's own derivative for ``chain_ik="table"``.

The board's reference then differs from the simulator's by round-off: ``q_d`` by
<= 3e-12 rad, ``dq_d`` by <= 5e-11 rad/s (N = 2), and for the chain, whose central
difference amplifies it, by up to 3e-7 rad/s at the sample on the stretched-arm touch,
where the projection is ill-conditioned (``tests/deploy/test_reference.py``).

Units: m, rad, s; ``s`` is the curve's parameter.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import casadi as ca
import numpy as np

from ..paths.ik import link_lengths
from ..paths.ik_chain import ChainJointPath
from ..paths.reference import RATE_MARGIN, JointPath

__all__ = [
    "ChainIK",
    "PROJECTION_TOL",
    "PROJECTION_MAX_ITER",
    "reference_tables",
    "time_reference",
    "time_reference_function",
]

#: Residual at which the chain's projection stops, relative to the reach ``sum L_i``, and
#: its most iterations: those of :func:`~cobot_design.paths.ik_chain.project_to_point`
#: (its module notes; ``tests/deploy/test_reference.py`` checks they agree).
PROJECTION_TOL = 1e-13
PROJECTION_MAX_ITER = 200

ChainIK = Literal["exact", "table"]

#: Point and tangent ``(P(s), dP/ds(s))`` of the curve, as expressions of ``s``.
PointFn = Callable[[ca.SX], tuple[ca.SX, ca.SX]]


def reference_tables(jp: JointPath, chain_ik: ChainIK = "exact") -> np.ndarray:
    """The numbers :func:`time_reference` reads at run time, as one vector.

    Parameters
    ----------
    jp : JointPath
        The joint path (N = 2: closed form; :class:`ChainJointPath`: see ``chain_ik``).
    chain_ik : {"exact", "table"}
        For N > 2: the simulator's projection of the node spline (module notes) or the
        Hermite table of the dense grid.

    Returns
    -------
    numpy.ndarray
        The dense grid ``s_grid`` then ``q_grid`` row by row (the unwrapping guide);
        for N > 2 ``"exact"`` then the node spline (:func:`_chain_spline`: knots, their
        indices, row indices, rows of cubic coefficients), for ``"table"`` the row
        indices ``0 .. M - 1`` and the rows ``(q_grid, dq_grid)``.
    """
    M = jp.s_grid.size
    guide = [jp.s_grid, jp.q_grid.ravel()]
    if not isinstance(jp, ChainJointPath):
        return np.concatenate(guide)
    if chain_ik == "table":
        rows = np.hstack([jp.q_grid, jp.dq_grid])
        return np.concatenate([*guide, np.arange(M, dtype=float), rows.ravel()])
    knots, coef, _ = _chain_spline(jp)
    m = knots.size - 1
    rows = np.transpose(coef, (1, 0, 2)).reshape(m, -1)  # cell i: c[0] (N), .., c[3]
    return np.concatenate(
        [*guide, knots, np.arange(m + 1, dtype=float), np.arange(m, dtype=float), rows.ravel()]
    )


def _chain_spline(jp: ChainJointPath) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The node spline of :func:`~cobot_design.paths.ik_chain.chain_joint_path`, as data.

    Rebuilt from the path's nodes by the same construction (SciPy's ``CubicSpline``:
    not-a-knot when open; periodic after removing the lap's trend when closed) and
    checked against ``jp.spline`` at every node and cell middle.

    Returns
    -------
    knots : numpy.ndarray, (m + 1,)
    coefficients : numpy.ndarray, (4, m, N)
        Highest power first (SciPy's ``PPoly.c``).
    lap : numpy.ndarray or None
        The per-lap joint increment of a closed curve (the trend added back).
    """
    from scipy.interpolate import CubicSpline

    curve = jp.curve
    s, q = jp.s_nodes, jp.q_nodes
    lap = None
    if not curve.closed:
        cs = CubicSpline(s, q, axis=0, bc_type="not-a-knot")
    else:
        period = curve.s1 - curve.s0
        turns = np.round((jp.q_grid[-1] - jp.q_grid[0]) / (2 * np.pi))
        lap = 2 * np.pi * turns
        s_ext = np.r_[s, curve.s1]
        trend = np.outer((s_ext - curve.s0) / period, lap)
        cs = CubicSpline(s_ext, np.vstack([q, q[:1] + lap]) - trend, axis=0, bc_type="periodic")
    assert jp.spline is not None
    x = np.concatenate([cs.x, 0.5 * (cs.x[1:] + cs.x[:-1])])
    mine = (
        cs(x) if lap is None else cs(x) + ((x - curve.s0) / (curve.s1 - curve.s0))[:, None] * lap
    )
    if not np.array_equal(mine, np.asarray(jp.spline(x))):
        raise ValueError("the chain's node spline cannot be rebuilt (its construction changed)")
    return np.asarray(cs.x, dtype=float), np.asarray(cs.c, dtype=float), lap


def _uniform_cell(jp: JointPath) -> tuple[float, float]:
    """``(s_grid[0], spacing)`` of the equidistant dense grid (refused otherwise)."""
    ds = np.diff(jp.s_grid)
    if not np.allclose(ds, ds.mean(), rtol=1e-9, atol=0.0):
        raise ValueError("the joint path's dense grid is not equidistant")
    return float(jp.s_grid[0]), float(ds.mean())


def _branch(jp: JointPath, u: ca.SX) -> ca.SX | float:
    """:meth:`JointPath.branch` at ``u``: ``elbow``, flipped at each touch passed."""
    if jp.through_boundary == "keep" or jp.boundary_s.size == 0:
        return float(jp.elbow)
    sign: ca.SX | float = float(jp.elbow)
    for b in jp.boundary_s:
        sign = sign * ca.if_else(u > float(b), -1.0, 1.0)
    return sign


def _ik2(jp: JointPath, X: ca.SX, elbow: ca.SX | float) -> ca.SX:
    """:func:`~cobot_design.paths.ik.inverse_kinematics` of one point, same operations."""
    L1, L2 = link_lengths(jp.params)
    x, y = X[0], X[1]
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    c2 = ca.fmin(ca.fmax(c2, -1.0), 1.0)
    q2 = elbow * ca.acos(c2)
    s2 = elbow * ca.sqrt((1.0 - c2) * (1.0 + c2))  # sin q2 (cos q2 = c2)
    q1 = ca.atan2(y, x) - ca.atan2(L2 * s2, L1 + L2 * c2)
    two_pi = 2.0 * np.pi
    q1 = (
        q1
        - two_pi * ca.if_else(q1 > np.pi, 1.0, 0.0)
        + two_pi * ca.if_else(q1 <= -np.pi, 1.0, 0.0)
    )
    return ca.vertcat(q1, q2)


def _ik2_rate(jp: JointPath, X: ca.SX, dX: ca.SX, elbow: ca.SX | float) -> tuple[ca.SX, ca.SX]:
    """:func:`~cobot_design.paths.ik.inverse_kinematics_rate` of one point: ``dq``, margin.

    The closed-form ``J^-1 dX`` of ``derivations/ik_rate.md`` (Eqs. (1), (2)), the same
    operations; ``margin = 1 - |c2|``.
    """
    L1, L2 = link_lengths(jp.params)
    x, y, dx, dy = X[0], X[1], dX[0], dX[1]
    r2 = x * x + y * y
    c2 = (r2 - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    cc = ca.fmin(ca.fmax(c2, -1.0), 1.0)
    s2 = elbow * ca.sqrt((1.0 - cc) * (1.0 + cc))  # sin q2
    dq2 = -(x * dx + y * dy) / (L1 * L2 * s2)
    dq1 = (x * dy - y * dx - L2 * (L2 + L1 * cc) * dq2) / r2
    return ca.vertcat(dq1, dq2), 1.0 - ca.fabs(c2)


def _guide(jp: JointPath, u: ca.SX, tables: ca.SX) -> ca.SX:
    """Linear interpolation of ``q_grid`` at ``u`` (the unwrapping guide)."""
    M, n = jp.q_grid.shape
    table = ca.interpolant("q_guide", "linear", [M], n, {"lookup_mode": ["exact"]})
    return table(u, tables[:M], tables[M : M + M * n])


def _continue(jp: JointPath, u: ca.SX, loops: ca.SX | float, raw: ca.SX, tables: ca.SX) -> ca.SX:
    """:meth:`JointPath._continued`: ``raw`` next to the dense table, plus whole laps."""
    guide = _guide(jp, u, tables)
    two_pi = 2 * np.pi
    # numpy's round is half-to-even; floor(x + 1/2) differs only at exact halves
    out = raw - two_pi * ca.floor((raw - guide) / two_pi + 0.5)
    lap = ca.DM(jp.q_grid[-1] - jp.q_grid[0])
    return out + loops * lap


def _q2(jp: JointPath, u: ca.SX, loops: ca.SX | float, X: ca.SX, tables: ca.SX) -> ca.SX:
    """``q_d`` at the folded parameter ``u`` of point ``X``: closed-form IK, continued."""
    return _continue(jp, u, loops, _ik2(jp, X, _branch(jp, u)), tables)


def _hermite(jp: JointPath, u: ca.SX, tables: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Cubic Hermite interpolant of ``(q_grid, dq_grid)`` at ``u`` and its derivative."""
    M, n = jp.q_grid.shape
    s_first, h = _uniform_cell(jp)
    row = ca.interpolant("q_dq_row", "linear", [M], 2 * n, {"lookup_mode": ["exact"]})
    o = M + M * n  # after the unwrapping guide
    grid, rows = tables[o : o + M], tables[o + M : o + M + 2 * n * M]
    i = ca.fmin(ca.fmax(ca.floor((u - s_first) / h), 0.0), M - 2.0)
    a, b = row(i, grid, rows), row(i + 1.0, grid, rows)
    q0, m0, q1, m1 = a[:n], a[n:] * h, b[:n], b[n:] * h
    tau = (u - (s_first + i * h)) / h
    t2, t3 = tau * tau, tau * tau * tau
    q = (2 * t3 - 3 * t2 + 1) * q0 + (t3 - 2 * t2 + tau) * m0 + (-2 * t3 + 3 * t2) * q1
    q = q + (t3 - t2) * m1
    dq = (6 * t2 - 6 * tau) * q0 + (3 * t2 - 4 * tau + 1) * m0 + (-6 * t2 + 6 * tau) * q1
    dq = (dq + (3 * t2 - 2 * tau) * m1) / h
    return q, dq


def _spline_eval(jp: ChainJointPath, u: ca.SX, tables: ca.SX) -> ca.SX:
    """The node spline at ``u`` as SciPy's ``PPoly`` evaluates it (powers summed upward)."""
    M, n = jp.q_grid.shape
    knots, _, lap = _chain_spline(jp)
    m = knots.size - 1
    o = M + M * n
    kn, idx = tables[o : o + m + 1], tables[o + m + 1 : o + 2 * m + 2]
    row_grid = tables[o + 2 * m + 2 : o + 3 * m + 2]
    rows = tables[o + 3 * m + 2 : o + 3 * m + 2 + 4 * n * m]
    locate = ca.interpolant("spline_cell", "linear", [m + 1], 1, {"lookup_mode": ["binary"]})
    row = ca.interpolant("spline_coef", "linear", [m], 4 * n, {"lookup_mode": ["exact"]})
    i = ca.fmin(ca.fmax(ca.floor(locate(u, kn, idx)), 0.0), m - 1.0)
    r = row(i, row_grid, rows)
    x_i = ca.interpolant("spline_knot", "linear", [m + 1], 1, {"lookup_mode": ["exact"]})
    ds = u - x_i(i, idx, kn)
    # PPoly's c[0] multiplies ds^3, c[3] is the constant term
    c0, c1, c2, c3 = r[0:n], r[n : 2 * n], r[2 * n : 3 * n], r[3 * n : 4 * n]
    q = c3 + c2 * ds + c1 * (ds * ds) + c0 * ((ds * ds) * ds)
    if lap is not None:
        q = q + ((u - jp.curve.s0) / (jp.curve.s1 - jp.curve.s0)) * ca.DM(lap)
    return q


#: Gauss-Newton iterations of the board's projection, beyond the most the simulator's
#: needs on a fine scan of the path (:func:`_projection_iterations`).
_ITER_MARGIN = 8


def _projection_iterations(jp: ChainJointPath) -> int:
    """The most damped Gauss-Newton steps :func:`project_to_point` takes along the path.

    Counted by the same iteration over 40001 parameters and, around each boundary
    touch (where the damped steps converge slowly), 4000 more within 1e-2 of it.
    """
    c = jp.curve
    s = [np.linspace(c.s0, c.s1, 40001)]
    for b in jp.boundary_s:
        d = np.geomspace(1e-9, 1e-2, 2000) * (c.s1 - c.s0)
        s += [np.clip(b - d, c.s0, c.s1), np.clip(b + d, c.s0, c.s1)]
    u = np.concatenate(s)
    L = np.array([link.length for link in jp.params.to_chain().links], dtype=float)
    assert jp.spline is not None
    q = np.asarray(jp.spline(u), dtype=float)
    X = c.P(u)
    reach = float(L.sum())
    most = 0
    for it in range(PROJECTION_MAX_ITER + 1):
        phi = np.cumsum(q, axis=-1)
        r = X - np.stack([np.cos(phi) @ L, np.sin(phi) @ L], axis=-1)
        err = np.hypot(r[:, 0], r[:, 1])
        todo = err > PROJECTION_TOL * reach
        if not todo.any():
            break
        most = it + 1
        q[todo] = _gn_step(q[todo], r[todo], err[todo], L)
    return most


def _gn_step(q: np.ndarray, r: np.ndarray, err: np.ndarray, L: np.ndarray) -> np.ndarray:
    """One minimum-norm damped Gauss-Newton step of ``project_to_point`` (numpy, rows)."""
    phi = np.cumsum(q, axis=-1)
    cs = np.cumsum((L * np.cos(phi))[..., ::-1], axis=-1)[..., ::-1]
    sn = np.cumsum((L * np.sin(phi))[..., ::-1], axis=-1)[..., ::-1]
    a, b = -sn, cs
    mu2 = err * float(L.sum())
    m00 = np.sum(a * a, axis=-1) + mu2
    m11 = np.sum(b * b, axis=-1) + mu2
    m01 = np.sum(a * b, axis=-1)
    det = m00 * m11 - m01 * m01
    y0 = (m11 * r[:, 0] - m01 * r[:, 1]) / det
    y1 = (m00 * r[:, 1] - m01 * r[:, 0]) / det
    return q + a * y0[:, None] + b * y1[:, None]


def _project(jp: ChainJointPath, guide: ca.SX, X: ca.SX, iterations: int) -> ca.SX:
    """:func:`~cobot_design.paths.ik_chain.project_to_point` of one point, same steps.

    ``iterations`` damped minimum-norm Gauss-Newton steps, each taken only while the
    residual exceeds ``1e-13 sum L_i`` (the simulator's stopping rule), so the result is
    the simulator's as long as it stops within ``iterations`` (checked when built).
    """
    L = [float(link.length) for link in jp.params.to_chain().links]
    n, reach = len(L), float(sum(L))
    q = guide
    for _ in range(iterations):
        phi = [q[0]]
        for i in range(1, n):
            phi.append(phi[-1] + q[i])
        cx = [L[i] * ca.cos(phi[i]) for i in range(n)]
        sy = [L[i] * ca.sin(phi[i]) for i in range(n)]
        fx, fy = cx[0], sy[0]
        for i in range(1, n):
            fx, fy = fx + cx[i], fy + sy[i]
        r0, r1 = X[0] - fx, X[1] - fy
        err = ca.sqrt(r0 * r0 + r1 * r1)
        c_suf, s_suf = [cx[n - 1]], [sy[n - 1]]  # suffix sums: column j of the Jacobian
        for j in range(n - 2, -1, -1):
            c_suf.insert(0, cx[j] + c_suf[0])
            s_suf.insert(0, sy[j] + s_suf[0])
        a = [-s_suf[j] for j in range(n)]
        b = c_suf
        mu2 = err * reach
        m00, m11, m01 = a[0] * a[0], b[0] * b[0], a[0] * b[0]
        for j in range(1, n):
            m00, m11, m01 = m00 + a[j] * a[j], m11 + b[j] * b[j], m01 + a[j] * b[j]
        m00, m11 = m00 + mu2, m11 + mu2
        det = m00 * m11 - m01 * m01
        y0 = (m11 * r0 - m01 * r1) / det
        y1 = (m00 * r1 - m01 * r0) / det
        step = ca.vertcat(*[a[j] * y0 + b[j] * y1 for j in range(n)])
        q = ca.if_else(err > PROJECTION_TOL * reach, q + step, q)
    return q


def _q_chain(
    jp: ChainJointPath, u: ca.SX, loops: ca.SX | float, X: ca.SX, tables: ca.SX, iterations: int
) -> ca.SX:
    """``q_d`` of a chain at ``u``: the projected node spline, continued (as for N = 2)."""
    raw = _project(jp, _spline_eval(jp, u, tables), X, iterations)
    return _continue(jp, u, loops, raw, tables)


def _fold(jp: JointPath, s: ca.SX) -> tuple[ca.SX, ca.SX | float]:
    """:meth:`JointPath._fold`: ``s`` into the first lap (closed) or clipped (open)."""
    c = jp.curve
    if not c.closed:
        return ca.fmin(ca.fmax(s, c.s0), c.s1), 0.0
    period = c.s1 - c.s0
    n = ca.floor((s - c.s0) / period)
    return s - n * period, n


def time_reference(
    jp: JointPath,
    t: ca.SX,
    tables: ca.SX,
    point: PointFn,
    *,
    pace: float = 1.0,
    chain_ik: ChainIK = "exact",
) -> dict[str, ca.SX]:
    """The reference at time ``t`` as :meth:`JointPath.time_indexed` computes it.

    Parameters
    ----------
    jp : JointPath
        The joint path (its curve, branch schedule and dense tables).
    t : casadi.SX
        Time since the start of the traversal, s (scalar).
    tables : casadi.SX
        Symbols of :func:`reference_tables` (read at run time).
    point : callable
        ``s -> (P(s), dP/ds(s))``, the curve's evaluation (the simulator's own, e.g.
        reading a spline table from its constants).
    pace : float
        Multiplier of the curve's parameter speed (1: the curve in ``t_f``).
    chain_ik : {"exact", "table"}
        For N > 2 (module notes): the simulator's projection of the node spline, or the
        cheaper Hermite table (not exact next to a boundary touch).

    Returns
    -------
    dict of str to casadi.SX
        ``q_d`` (rad), ``dq_d`` (rad/s), ``X_d`` (m), ``dX_d`` (m/s), ``s`` (the
        clipped parameter).

    Raises
    ------
    ValueError
        An unknown ``chain_ik``.
    """
    if chain_ik not in ("exact", "table"):
        raise ValueError(f"chain_ik must be 'exact' or 'table', got {chain_ik!r}")
    c = jp.curve
    rate = c.rate * pace
    s = c.s0 + rate * t
    if c.closed:
        sdot: ca.SX | float = rate
    else:
        moving = ca.if_else(ca.logic_and(s >= c.s0, s <= c.s1), 1.0, 0.0)
        s = ca.fmin(ca.fmax(s, c.s0), c.s1)
        sdot = rate * moving
    u, loops = _fold(jp, s)
    P, dP = point(u)
    out = {"X_d": P, "dX_d": dP * sdot, "s": s}
    if isinstance(jp, ChainJointPath) and chain_ik == "table":
        q, dq_ds = _hermite(jp, u, tables)
        out.update(q_d=q + loops * ca.DM(jp.q_grid[-1] - jp.q_grid[0]), dq_d=dq_ds * sdot)
        return out
    if isinstance(jp, ChainJointPath):
        its = _projection_iterations(jp) + _ITER_MARGIN

        def q_at(uu: ca.SX, nn: ca.SX | float, X: ca.SX) -> ca.SX:
            return _q_chain(jp, uu, nn, X, tables, its)

    else:

        def q_at(uu: ca.SX, nn: ca.SX | float, X: ca.SX) -> ca.SX:
            return _q2(jp, uu, nn, X, tables)

    h = 1e-6 * jp.period
    lo, hi = s - h, s + h
    if not c.closed:  # one-sided at the ends
        lo, hi = ca.fmax(lo, c.s0), ca.fmin(hi, c.s1)
    q = q_at(u, loops, P)
    u_lo, n_lo = _fold(jp, lo)
    u_hi, n_hi = _fold(jp, hi)
    dq_ds = (q_at(u_hi, n_hi, point(u_hi)[0]) - q_at(u_lo, n_lo, point(u_lo)[0])) / (hi - lo)
    if not isinstance(jp, ChainJointPath):  # the closed form, but next to a boundary touch
        exact, margin = _ik2_rate(jp, P, dP, _branch(jp, u))
        dq_ds = ca.if_else(margin >= RATE_MARGIN, exact, dq_ds)
    if not c.closed:  # not needed where the traversal stands still: 0 there
        dq_ds = ca.if_else(sdot != 0, dq_ds, ca.DM.zeros(q.numel()))
    out.update(q_d=q, dq_d=dq_ds * sdot)
    return out


def time_reference_function(
    jp: JointPath,
    point: PointFn | None = None,
    *,
    pace: float = 1.0,
    chain_ik: ChainIK = "exact",
) -> tuple[ca.Function, np.ndarray]:
    """:func:`time_reference` as a Function ``(t, tables) -> (q_d, dq_d, X_d, dX_d)``.

    Parameters
    ----------
    jp : JointPath
        The joint path.
    point : callable, optional
        The curve's evaluation (default: the curve's closed-form Functions; a spline
        curve's table Functions).
    pace : float
        Multiplier of the curve's parameter speed.
    chain_ik : {"exact", "table"}
        As for :func:`time_reference`.

    Returns
    -------
    function : casadi.Function
        ``t`` (s) and ``tables`` to ``q_d`` (rad), ``dq_d`` (rad/s), ``X_d`` (m),
        ``dX_d`` (m/s).
    tables : numpy.ndarray
        :func:`reference_tables` of ``jp``, the value of the second input.
    """
    if point is None:
        f = jp.curve.functions

        def point(s: ca.SX) -> tuple[ca.SX, ca.SX]:
            return f["P"](s), f["dP"](s)

    k = reference_tables(jp, chain_ik)
    t, tab = ca.SX.sym("t"), ca.SX.sym("tables", k.size)
    r = time_reference(jp, t, tab, point, pace=pace, chain_ik=chain_ik)
    outs = [r["q_d"], r["dq_d"], r["X_d"], r["dX_d"]]
    fn = ca.Function(
        "time_reference", [t, tab], outs, ["t", "tables"], ["q_d", "dq_d", "X_d", "dX_d"]
    )
    return fn, k
