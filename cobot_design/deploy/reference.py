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
   - **N > 2** (:class:`~cobot_design.paths.ik_chain.ChainJointPath`, a redundancy
     resolution solved offline by IPOPT and projected by Gauss-Newton): tabulated, a
     cubic Hermite interpolant of the dense tables ``q_grid`` and ``dq_grid``
     (:data:`~cobot_design.paths.reference.DENSE_SAMPLES` points); its error against
     the exact reference is measured in ``tests/deploy/test_reference.py`` and
     ``docs/code-export.md``;

4. ``dq_d = (q_d(u + h) - q_d(u - h)) / (2 h) ds/dt``, the central difference of
   :class:`JointPath` with ``h = 1e-6 (s_1 - s_0)`` (one-sided at the ends of an open
   curve) for N = 2; for N > 2 the Hermite interpolant's own derivative.

Units: m, rad, s; ``s`` is the curve's parameter.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from ..paths.ik import link_lengths
from ..paths.ik_chain import ChainJointPath
from ..paths.reference import JointPath

__all__ = ["reference_tables", "time_reference", "time_reference_function"]

#: Point and tangent ``(P(s), dP/ds(s))`` of the curve, as expressions of ``s``.
PointFn = Callable[[ca.SX], tuple[ca.SX, ca.SX]]


def reference_tables(jp: JointPath) -> np.ndarray:
    """The numbers :func:`time_reference` reads at run time, as one vector.

    Parameters
    ----------
    jp : JointPath
        The joint path (N = 2: closed form; :class:`ChainJointPath`: tabulated).

    Returns
    -------
    numpy.ndarray
        N = 2: the dense grid ``s_grid`` then ``q_grid`` row by row (the unwrapping
        guide); N > 2: ``s_grid``, the row indices ``0 .. M - 1`` and the rows
        ``(q_grid, dq_grid)``.
    """
    M = jp.s_grid.size
    if isinstance(jp, ChainJointPath):
        rows = np.hstack([jp.q_grid, jp.dq_grid])
        return np.concatenate([jp.s_grid, np.arange(M, dtype=float), rows.ravel()])
    return np.concatenate([jp.s_grid, jp.q_grid.ravel()])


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
    q1 = ca.atan2(y, x) - ca.atan2(L2 * ca.sin(q2), L1 + L2 * ca.cos(q2))
    two_pi = 2.0 * np.pi
    q1 = (
        q1
        - two_pi * ca.if_else(q1 > np.pi, 1.0, 0.0)
        + two_pi * ca.if_else(q1 <= -np.pi, 1.0, 0.0)
    )
    return ca.vertcat(q1, q2)


def _guide(jp: JointPath, u: ca.SX, tables: ca.SX) -> ca.SX:
    """Linear interpolation of ``q_grid`` at ``u`` (the unwrapping guide)."""
    M, n = jp.q_grid.shape
    table = ca.interpolant("q_guide", "linear", [M], n, {"lookup_mode": ["exact"]})
    return table(u, tables[:M], tables[M : M + M * n])


def _q2(jp: JointPath, u: ca.SX, loops: ca.SX | float, X: ca.SX, tables: ca.SX) -> ca.SX:
    """``q_d`` at the folded parameter ``u`` of point ``X``: :meth:`JointPath._continued`."""
    raw = _ik2(jp, X, _branch(jp, u))
    guide = _guide(jp, u, tables)
    two_pi = 2 * np.pi
    # numpy's round is half-to-even; floor(x + 1/2) differs only at exact halves
    out = raw - two_pi * ca.floor((raw - guide) / two_pi + 0.5)
    lap = ca.DM(jp.q_grid[-1] - jp.q_grid[0])
    return out + loops * lap


def _hermite(jp: JointPath, u: ca.SX, tables: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Cubic Hermite interpolant of ``(q_grid, dq_grid)`` at ``u`` and its derivative."""
    M, n = jp.q_grid.shape
    s_first, h = _uniform_cell(jp)
    row = ca.interpolant("q_dq_row", "linear", [M], 2 * n, {"lookup_mode": ["exact"]})
    grid, rows = tables[M : 2 * M], tables[2 * M : 2 * M + 2 * n * M]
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


def _fold(jp: JointPath, s: ca.SX) -> tuple[ca.SX, ca.SX | float]:
    """:meth:`JointPath._fold`: ``s`` into the first lap (closed) or clipped (open)."""
    c = jp.curve
    if not c.closed:
        return ca.fmin(ca.fmax(s, c.s0), c.s1), 0.0
    period = c.s1 - c.s0
    n = ca.floor((s - c.s0) / period)
    return s - n * period, n


def time_reference(
    jp: JointPath, t: ca.SX, tables: ca.SX, point: PointFn, *, pace: float = 1.0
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

    Returns
    -------
    dict of str to casadi.SX
        ``q_d`` (rad), ``dq_d`` (rad/s), ``X_d`` (m), ``dX_d`` (m/s), ``s`` (the
        folded or clipped parameter).
    """
    c = jp.curve
    rate = c.rate * pace
    s = c.s0 + rate * t
    chain = isinstance(jp, ChainJointPath)
    if c.closed:
        sdot: ca.SX | float = rate
    else:
        moving = ca.if_else(ca.logic_and(s >= c.s0, s <= c.s1), 1.0, 0.0)
        s = ca.fmin(ca.fmax(s, c.s0), c.s1)
        sdot = rate * moving
    u, loops = _fold(jp, s)
    P, dP = point(u)
    if chain:
        q, dq_ds = _hermite(jp, u, tables)
        q = q + loops * ca.DM(jp.q_grid[-1] - jp.q_grid[0])
    else:
        h = 1e-6 * jp.period
        lo, hi = s - h, s + h
        if not c.closed:  # one-sided at the ends
            lo, hi = ca.fmax(lo, c.s0), ca.fmin(hi, c.s1)
        q = _q2(jp, u, loops, P, tables)
        u_lo, n_lo = _fold(jp, lo)
        u_hi, n_hi = _fold(jp, hi)
        q_lo = _q2(jp, u_lo, n_lo, point(u_lo)[0], tables)
        q_hi = _q2(jp, u_hi, n_hi, point(u_hi)[0], tables)
        dq_ds = (q_hi - q_lo) / (hi - lo)
        if not c.closed:  # not needed where the traversal stands still: 0 there
            dq_ds = ca.if_else(sdot != 0, dq_ds, ca.DM.zeros(q.numel()))
    return {"q_d": q, "dq_d": dq_ds * sdot, "X_d": P, "dX_d": dP * sdot, "s": s}


def time_reference_function(
    jp: JointPath, point: PointFn | None = None, *, pace: float = 1.0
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

    k = reference_tables(jp)
    t, tab = ca.SX.sym("t"), ca.SX.sym("tables", k.size)
    r = time_reference(jp, t, tab, point, pace=pace)
    outs = [r["q_d"], r["dq_d"], r["X_d"], r["dX_d"]]
    fn = ca.Function(
        "time_reference", [t, tab], outs, ["t", "tables"], ["q_d", "dq_d", "X_d", "dX_d"]
    )
    return fn, k
