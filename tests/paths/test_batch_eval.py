"""Vector evaluation of curves: each route equals the curve's own CasADi Functions."""

import casadi as ca
import numpy as np
import pytest

from cobot_design.paths._batch_eval import curve_evaluator, mapped_numpy, spline_numpy, sx_numpy
from cobot_design.paths.curves import from_experiment, parametric_curve, waypoint_spline


def _casadi(curve, s):
    """``[P, dP]`` (n, 4) by ``Function.map`` of the curve's own Functions."""
    f = [curve.functions[k].map(s.size) for k in ("P", "dP")]
    return np.hstack([np.array(g(s.reshape(1, -1))).T for g in f])


def _spline(closed):
    th = np.linspace(0.0, 2 * np.pi, 11)[:-1]
    pts = np.c_[0.36 + 0.09 * np.cos(th), -0.15 + 0.07 * np.sin(2 * th) + 0.05 * np.sin(th)]
    return waypoint_spline(pts, t_f=5.0, closed=closed, name="wp")


CURVES = {
    "circle": from_experiment("circle"),
    "ellipse": from_experiment("ellipse"),
    "expression": parametric_curve(
        lambda s: ca.vertcat(0.4 + 0.05 * ca.sqrt(1 + s**2) * ca.cos(s), ca.atan2(s, 3) / 20),
        -1.0,
        2.0,
        name="expr",
    ),
    "spline-closed": _spline(True),
    "spline-open": _spline(False),
}


def _parameters(curve):
    """Beyond both ends, uniformly and at every knot of a spline."""
    span = curve.s1 - curve.s0
    s = np.linspace(curve.s0 - 0.7 * span, curve.s1 + 1.3 * span, 5001)
    if curve.table is not None:
        s = np.concatenate([s, curve.table.knots, curve.table.knots + span])
    return s


@pytest.mark.parametrize("name", list(CURVES))
def test_vector_evaluation_equals_the_curve_functions(name):
    curve = CURVES[name]
    s = _parameters(curve)
    got = curve_evaluator(curve)(s)
    assert got.shape == (s.size, 4)
    # the same operations, to a few ulp (numpy's sin, cos, atan2 may differ from the C
    # library's by one; a parameter on a knot may fall in either neighbouring cell)
    assert np.max(np.abs(got - _casadi(curve, s))) <= 1e-15


@pytest.mark.parametrize("name", ["circle", "expression"])
def test_instruction_replay_and_mapped_fallback_agree(name):
    curve = CURVES[name]
    s = _parameters(curve)
    f = curve.functions["P"]
    replay = sx_numpy(f)
    assert replay is not None
    exact = np.array(f.map(s.size)(s.reshape(1, -1))).T
    assert np.max(np.abs(replay(s) - exact)) <= 1e-15
    # the fallback pads its last block: a vector that is not a whole number of blocks
    assert np.array_equal(mapped_numpy(f, block=1000)(s), exact)


def test_spline_tables_are_read_as_data_and_their_functions_are_not_replayed():
    curve = CURVES["spline-closed"]
    assert sx_numpy(curve.functions["P"]) is None  # interpolant calls: no numpy form
    s = _parameters(curve)
    assert np.max(np.abs(spline_numpy(curve.table)(s) - _casadi(curve, s))) <= 1e-15


def test_evaluators_are_built_once_per_curve():
    curve = CURVES["ellipse"]
    assert curve_evaluator(curve) is curve_evaluator(from_experiment("ellipse"))
