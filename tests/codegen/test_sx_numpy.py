"""The numpy replay of an SX Function's instructions against CasADi's own evaluation.

Tolerance: rtol 1e-14 (the same operations in the same order; numpy's sin/cos/atan2 may
differ from the C library's by an ulp, which a few dozen operations grow to ~1e-15).
"""

import casadi as ca
import numpy as np
import pytest

from cobot_design.codegen import _sx_numpy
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


def _pairs_function():
    """Sines and cosines: of an input, of a parameter (one value for every point), in
    either order, and of a value whose slot CasADi may reuse before the partner."""
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p")
    a, b = x[0], x[1]
    u = a * b + 0.3
    outs = ca.vertcat(
        ca.cos(a) * 2 + ca.sin(a),
        ca.sin(b) - ca.cos(b) * ca.sin(u),
        ca.cos(u) + ca.sin(p) * ca.cos(p),
        ca.sin(a + b),  # no partner: numpy's sin alone
    )
    return ca.Function("pairs", [x, p], [outs])


@pytest.fixture
def fake_sincos(monkeypatch):
    """A registered sincos (numpy's own sin and cos) that counts its calls."""
    calls = []

    def sincos(x, s, c):
        calls.append(x.size)
        np.sin(x, out=s)
        np.cos(x, out=c)

    monkeypatch.setattr(_sx_numpy, "_SINCOS_FN", [sincos])
    return calls


def test_sincos_pairs_give_the_unfused_bits(fake_sincos):
    f = _pairs_function()
    ev = NumpyEvaluator(f)
    assert ev._pairs == 4  # a, b, u and the parameter p
    rng = np.random.default_rng(1)
    X = rng.uniform(-4.0, 4.0, (2, 300))
    fused = ev(X, np.array([0.9]))[0]
    assert len(fake_sincos) == 3  # p is one value: numpy's scalar sin and cos
    _sx_numpy.set_sincos(None)
    plain = ev(X, np.array([0.9]))[0]
    assert len(fake_sincos) == 3
    assert np.array_equal(fused.view(np.int64), plain.view(np.int64))
    ref = f.map(300)(X, 0.9).full()
    np.testing.assert_allclose(fused, ref, rtol=1e-14, atol=1e-15)


def test_no_pair_across_a_rewritten_argument():
    # (kind, out, ins, const) steps by hand: slot 0 is rewritten between sin and cos
    sin, cos = ca.OP_SIN, ca.OP_COS
    steps = [
        (_sx_numpy._INPUT, 0, (0, 0), 0.0),
        (_sx_numpy._UN, 1, (sin, 0), 0.0),
        (_sx_numpy._BIN, 0, (ca.OP_MUL, 1, 1), 0.0),
        (_sx_numpy._UN, 2, (cos, 0), 0.0),
        (_sx_numpy._UN, 3, (cos, 1), 0.0),
        (_sx_numpy._OUTPUT, 1, (0, 0), 0.0),  # reads slot 1: no rewrite
        (_sx_numpy._UN, 4, (sin, 1), 0.0),
    ]
    fused, pairs = _sx_numpy._fused(steps)
    assert pairs == 1
    assert fused[:4] == steps[:4]  # the first pair's argument changed in between
    assert fused[4][0] == _sx_numpy._SINCOS and fused[4][2] == (cos, 1, 0)
    assert fused[6] == (_sx_numpy._PARTNER, 4, (0,), 0.0)
