"""The numpy replay of an SX Function's instructions against CasADi's own evaluation.

Tolerance: rtol 1e-14 (the same operations in the same order; numpy's sin/cos/atan2 may
differ from the C library's by an ulp, which a few dozen operations grow to ~1e-15).
"""

import casadi as ca
import numpy as np
import pytest

from cobot_design.codegen._sx_numpy import NumpyEvaluator


def _many_ops():
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    a, b, c = x[0], x[1], x[2]
    outs = [
        ca.vertcat(
            ca.sin(a) * p[0] + ca.cos(b) ** 2 - 2 * c,
            ca.atan2(a, b) / (1 + ca.fabs(c)),
            ca.sqrt(ca.fmax(a * b, p[1])) - ca.fmin(a, c),
            ca.exp(-(a**2)) + ca.log(1 + c**2) + ca.tanh(b),
            ca.if_else(a > b, c, 0.0) + (a <= c) + ca.hypot(a, p[0]),
            p[0] * p[1] + 3.0,  # no per-point operand: broadcast over the points
        ),
        ca.sign(a) * ca.floor(3 * b) + ca.power(ca.fabs(c), 1.5) - ca.asin(ca.tanh(a)),
    ]
    return ca.Function("many", [x, p], outs)


def test_replay_equals_casadi_at_many_points():
    f = _many_ops()
    rng = np.random.default_rng(0)
    X = rng.uniform(-2.0, 2.0, (3, 500))
    p = np.array([0.7, 0.3])
    got = NumpyEvaluator(f)(X, p)
    ref = [r.full() for r in f.map(500)(X, p)]
    assert [g.shape for g in got] == [(6, 500), (1, 500)]
    for g, r in zip(got, ref, strict=True):
        np.testing.assert_allclose(g, r, rtol=1e-14, atol=1e-15)


def test_single_point_and_point_count_checks():
    f = _many_ops()
    ev = NumpyEvaluator(f)
    x = np.array([0.1, -0.4, 1.3])
    got = ev(x, np.array([0.7, 0.3]))
    np.testing.assert_allclose(got[0][:, 0], f(x, [0.7, 0.3])[0].full().ravel(), rtol=1e-14)
    with pytest.raises(ValueError, match="input 0 must have 3 rows"):
        ev(np.zeros((2, 5)), np.zeros(2))
    with pytest.raises(ValueError, match="takes 2 inputs"):
        ev(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="disagree"):
        ev(np.zeros((3, 5)), np.zeros((2, 4)))


def test_refuses_what_it_cannot_replay():
    x = ca.MX.sym("x", 2)
    with pytest.raises(NotImplementedError, match="not an SX Function"):
        NumpyEvaluator(ca.Function("mx", [x], [ca.sin(x)]))
    y = ca.SX.sym("y", 2, 2)
    with pytest.raises(NotImplementedError, match="not a dense column"):
        NumpyEvaluator(ca.Function("mat", [y], [y[0, 0]]))
