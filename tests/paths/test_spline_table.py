"""Spline tables: waypoint splines as runtime data of the compiled loop."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from cobot_design.paths.curves import waypoint_spline
from cobot_design.paths.spline_table import CAPACITIES, SplineTable


def _arc(n: int, closed: bool = False) -> np.ndarray:
    th = (
        np.linspace(0.0, 2 * np.pi, n, endpoint=not closed)
        if closed
        else np.linspace(-0.5, 2.5, n)
    )
    return np.c_[0.3 + 0.1 * np.cos(th), -0.1 + 0.1 * np.sin(th)]


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("n", [5, 40, 300])
def test_table_equals_scipy_spline(n, closed):
    pts = _arc(n, closed)
    curve = waypoint_spline(pts, t_f=10.0, closed=closed)
    p2 = np.vstack([pts, pts[:1]]) if closed else pts
    knots = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p2, axis=0), axis=1))]
    ref = CubicSpline(knots, p2, bc_type="periodic" if closed else "natural")
    s = np.linspace(curve.s0, curve.s1, 2001)
    np.testing.assert_allclose(curve.P(s), ref(s), rtol=0, atol=1e-12)
    np.testing.assert_allclose(curve.dP(s), ref(s, 1), rtol=0, atol=1e-10)
    np.testing.assert_allclose(curve.ddP(s), ref(s, 2), rtol=0, atol=1e-8)
    if closed:  # periodic: one period later is the same point
        np.testing.assert_allclose(curve.P(s + curve.s1), curve.P(s), rtol=0, atol=1e-12)
    else:  # open: clamped to the ends
        np.testing.assert_array_equal(curve.P(curve.s1 + 1.0), curve.P(curve.s1))
        np.testing.assert_array_equal(curve.P(curve.s0 - 1.0), curve.P(curve.s0))


@pytest.mark.parametrize("closed", [False, True])
def test_runtime_data_gives_the_curve_functions_numbers_exactly(closed):
    curve = waypoint_spline(_arc(40, closed), t_f=10.0, closed=closed)
    t = curve.table
    s = ca.SX.sym("s")
    d = ca.SX.sym("d", t.data.size)
    F = ca.Function("F", [s, d], list(SplineTable.evaluate(s, d, t.capacity, t.closed)))
    ss = np.linspace(curve.s0 - 0.5, curve.s1 + 0.5, 401)
    out = F.map(ss.size)(ss[None, :], t.data)
    for k, name in enumerate(("P", "dP", "ddP")):
        np.testing.assert_array_equal(np.array(out[k]).T, getattr(curve, name)(ss))


def test_capacity_is_the_smallest_that_holds_the_cells():
    for n_seg, cap in ((1, 64), (64, 64), (65, 512), (4096, 4096)):
        knots = np.arange(n_seg + 1, dtype=float)
        t = SplineTable(knots, np.zeros((4, n_seg, 2)), closed=False)
        assert t.capacity == cap
        assert t.data.size == SplineTable.data_size(cap)


def test_bad_tables_are_refused():
    with pytest.raises(ValueError, match="exceeds the largest spline table"):
        SplineTable(
            np.arange(CAPACITIES[-1] + 2, dtype=float),
            np.zeros((4, CAPACITIES[-1] + 1, 2)),
            closed=False,
        )
    with pytest.raises(ValueError, match="strictly increasing"):
        SplineTable(np.array([0.0, 1.0, 1.0]), np.zeros((4, 2, 2)), closed=False)
    with pytest.raises(ValueError, match="finite"):
        SplineTable(np.array([0.0, 1.0]), np.full((4, 1, 2), np.nan), closed=False)
    with pytest.raises(ValueError, match="coefficients"):
        SplineTable(np.array([0.0, 1.0]), np.zeros((4, 2, 2)), closed=False)
