"""SymPy -> CasADi translator vs SymPy's own evaluation at random points.

Agreement criterion (all tests here): ``|a - b| <= 1e-12 * max(1, |b|)`` elementwise,
``b`` being SymPy's value (``lambdify`` with the ``math`` module). Each expression is a
handful of double operations, so the two sides differ by a few ulps at most.
Points come from a fixed seed (``numpy.random.default_rng(7)``).
"""

import math
import time

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from cobot_design.codegen import UnsupportedSymPyError, sympy_to_casadi

RTOL = 1e-12
N_POINTS = 50
x, y, z = sp.symbols("x y z", real=True)


def _close(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    both_nan = np.isnan(a) & np.isnan(b)
    ok = np.abs(a - b) <= RTOL * np.maximum(1.0, np.abs(b))
    return bool(np.all(ok | both_nan))


def _check(expr, lo=-2.0, hi=2.0, kind=ca.SX, seed=7):
    """Compare CasADi and SymPy for expr(x, y, z) at N_POINTS uniform points in [lo, hi]."""
    X = kind.sym("X", 3)
    out = sympy_to_casadi(expr, {x: X[0], y: X[1], z: X[2]}, kind=kind)
    f = ca.Function("f", [X], [out])
    ref = sp.lambdify((x, y, z), expr, "math")
    rng = np.random.default_rng(seed)
    for pt in rng.uniform(lo, hi, size=(N_POINTS, 3)):
        got = np.array(f(pt)).squeeze()
        want = np.asarray(ref(*pt), dtype=float).squeeze()
        assert _close(got, want), f"{expr} at {pt}: casadi {got}, sympy {want}"


# (expression, sampling interval) for every construct the translator supports
CASES = [
    (x + y - 3 * z + sp.Rational(2, 7), (-2, 2)),
    (x * y * z / 5, (-2, 2)),
    (sp.pi * x + sp.E * y + sp.Float(0.125) * z, (-2, 2)),
    (x**2 + y**3 - z**-1 + x**-3, (0.3, 2)),
    (sp.sqrt(x) + 1 / sp.sqrt(y) + x ** sp.Rational(3, 2) + x**y, (0.1, 3)),
    (sp.sin(x) + sp.cos(y) + sp.tan(z), (-1.2, 1.2)),
    (sp.asin(x) + sp.acos(y) + sp.atan(3 * z), (-0.99, 0.99)),
    (sp.atan2(x, y) + sp.atan2(-z, x), (-2, 2)),
    (sp.sinh(x) + sp.cosh(y) + sp.tanh(z), (-2, 2)),
    (sp.asinh(x) + sp.atanh(y / 3), (-2, 2)),
    (sp.acosh(x), (1.0, 4.0)),
    (sp.exp(x) + sp.log(y), (0.1, 3)),
    (sp.Abs(x) * sp.sign(y) + sp.sign(0 * z), (-2, 2)),
    (sp.floor(x) + sp.ceiling(y), (-3, 3)),
    (sp.Min(x, y, z) + sp.Max(x, y), (-2, 2)),
    (sp.Piecewise((x, y > 0), (y**2, z <= 0.5), (z, True)), (-2, 2)),
    (sp.Piecewise((x, (x > 0) & (y < 1)), (-x, sp.Or(z > 1, sp.Not(y > 0))), (0, True)), (-2, 2)),
    (sp.Piecewise((x, sp.Eq(sp.floor(y), 0)), (z, sp.Ne(sp.floor(y), 1)), (1, True)), (-2, 2)),
    (sp.Piecewise((x, x >= 0)), (-2, 2)),  # NaN outside every condition, as in SymPy
]


@pytest.mark.parametrize("kind", [ca.SX, ca.MX], ids=["SX", "MX"])
@pytest.mark.parametrize("expr,interval", CASES, ids=[str(c[0])[:40] for c in CASES])
def test_construct_matches_sympy(expr, interval, kind):
    _check(expr, *interval, kind=kind)


def test_piecewise_without_default_is_nan_outside():
    X = ca.SX.sym("X")
    f = ca.Function("f", [X], [sympy_to_casadi(sp.Piecewise((x, x >= 0)), {x: X})])
    assert float(f(2.0)) == 2.0
    assert math.isnan(float(f(-1.0)))


def test_matrix_keeps_shape_and_structural_zeros():
    expr = sp.Matrix([[sp.sin(x), 0], [x * y, 2]])
    X = ca.SX.sym("X", 2)
    out = sympy_to_casadi(expr, {x: X[0], y: X[1]})
    assert out.shape == (2, 2)
    assert out.is_dense()  # dense outputs: C callers get plain column-major arrays
    f = ca.Function("f", [X], [out])
    np.testing.assert_allclose(
        np.array(f([0.3, -2.0])), [[math.sin(0.3), 0], [-0.6, 2]], rtol=RTOL, atol=0
    )


def test_constant_expression_gives_casadi_scalar():
    out = sympy_to_casadi(sp.Integer(3) / 4, {}, kind=ca.MX)
    assert isinstance(out, ca.MX)
    assert float(ca.evalf(out)) == 0.75


def test_numbers_in_mapping():
    assert float(ca.evalf(sympy_to_casadi(x * y, {x: 2.0, y: ca.SX(1.5)}))) == 3.0


def test_unsupported_function_is_named():
    X = ca.SX.sym("X")
    with pytest.raises(UnsupportedSymPyError, match="'gamma'"):
        sympy_to_casadi(sp.gamma(x) + 1, {x: X})
    with pytest.raises(UnsupportedSymPyError, match="'besselj'"):
        sympy_to_casadi(sp.besselj(0, x), {x: X})
    # an UnsupportedSymPyError is a ValueError, so CLI error handling catches it
    assert issubclass(UnsupportedSymPyError, ValueError)


def test_non_real_number_is_rejected():
    with pytest.raises(UnsupportedSymPyError, match="non-real"):
        sympy_to_casadi(sp.I * x, {x: ca.SX.sym("X")})


def test_missing_symbol_is_named():
    with pytest.raises(ValueError, match="symbol y has no CasADi value"):
        sympy_to_casadi(x + y, {x: ca.SX.sym("X")})


def test_bad_mapping_key_and_kind():
    with pytest.raises(ValueError, match="mapping keys must be SymPy symbols"):
        sympy_to_casadi(x, {"x": ca.SX.sym("X")})
    with pytest.raises(ValueError, match="kind must be casadi.SX or casadi.MX"):
        sympy_to_casadi(x, {x: ca.SX.sym("X")}, kind=ca.DM)


@pytest.mark.parametrize("kind", [ca.SX, ca.MX], ids=["SX", "MX"])
def test_shared_subexpressions_do_not_blow_up(kind):
    # e_{k+1} = sin(e_k + y) * cos(e_k): e_k occurs twice at each level, so as a tree
    # the expression has ~2^depth nodes; as a DAG it is linear in depth. The
    # translation must keep the DAG. (A recurrence like sin(e) cos(e) + e is no test:
    # SymPy flattens the nested sums, which grows the DAG quadratically by itself.)
    depth = 40
    e = x
    for _ in range(depth):
        e = sp.sin(e + y) * sp.cos(e)
    X = kind.sym("X", 2)
    t0 = time.perf_counter()
    out = sympy_to_casadi(e, {x: X[0], y: X[1]}, kind=kind)
    elapsed = time.perf_counter() - t0
    f = ca.Function("f", [X], [out])
    # per level: +, sin, cos, * (4 instructions); plus reading inputs, writing output
    assert f.n_instructions() <= 4 * depth + 6, f.n_instructions()
    assert elapsed < 2.0
    # and the value is right (reference by direct recursion in floats)
    v, w = 0.3, 0.7
    for _ in range(depth):
        v = math.sin(v + w) * math.cos(v)
    assert abs(float(f([0.3, 0.7])) - v) <= RTOL * max(1.0, abs(v))


def test_deep_expression_no_recursion_error():
    e = x
    for k in range(3000):
        e = sp.Add(e, sp.Mul(k + 1, y, evaluate=False), evaluate=False)
    X = ca.SX.sym("X", 2)
    out = sympy_to_casadi(e, {x: X[0], y: X[1]})
    f = ca.Function("f", [X], [out])
    assert abs(float(f([1.0, 2.0])) - (1.0 + 2.0 * 3000 * 3001 / 2)) < 1e-6
