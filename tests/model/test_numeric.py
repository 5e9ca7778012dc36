"""NumericModel (CasADi) vs SymPy lambdify, invariants, input validation, sensitivities.

Tolerance: ``|a - b| <= 1e-12 * max(1, |b|)`` elementwise, ``b`` the SymPy value (a few
dozen double operations on values of order 1; observed differences ~1e-16, and for the
constrained dynamics, referenced by a LAPACK solve of the saddle-point system, at most
7e-14 over 2000 points). Invariant residuals are scaled by their largest term (below).
Points: fixed seeds.
"""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from cobot_design import (
    ChainParams,
    CobotParams,
    GearParams,
    LinkParams,
    derive,
    numeric_model,
)
from tests._sympy_reference import random_inputs, sympy_reference

RTOL = 1e-12
N_POINTS = 200

CHAIN3 = ChainParams(
    (
        LinkParams(0.3, 0.12, 0.8, 0.01),
        LinkParams(0.25, 0.1, 0.5, 0.005, 0.002),
        LinkParams(0.15, 0.07, 0.3, 0.002),
    ),
    (GearParams(0.03, 0.008), GearParams(0.025, 0.006)),
    name="chain3_test",
)

ROBOTS = {"paper": CobotParams(), "chain3": CHAIN3}


def _close(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    return bool(np.all(np.abs(a - b) <= RTOL * np.maximum(1.0, np.abs(b))))


@pytest.fixture(scope="module", params=list(ROBOTS), ids=list(ROBOTS))
def robot(request):
    params = ROBOTS[request.param]
    return numeric_model(params), sympy_reference(params)


def _method_outputs(model, name, args):
    out = getattr(model, name)(*args)
    return out if isinstance(out, tuple) else (out,)


def test_every_method_matches_sympy(robot):
    model, refs = robot
    rng = np.random.default_rng(11)
    assert set(refs) == set(model.functions) - ({"jacobian_det"} - set(refs))
    for name, ref in refs.items():
        f = model.function(name)
        inputs = random_inputs(f, rng, N_POINTS)
        for k in range(N_POINTS if f.n_in() else 1):
            args = [x[k] for x in inputs]
            got = _method_outputs(model, name, args)
            want = ref(*args)
            assert len(got) == len(want)
            for a, b in zip(got, want, strict=True):
                assert _close(a, b), f"{name} at {args}: {a} vs {b}"


def test_constrained_dynamics_satisfy_gear_and_eom(robot):
    model, _ = robot
    sym = derive(model.params)
    values = sym.subs_params(model.params.symbol_values())
    args = [*sym.q, *sym.dq, *sym.ddq, *sym.lam, *sym.F]
    eom = sp.lambdify(args, sym.eom.subs(values), "numpy")
    A, S = model.gear_matrix()
    rng = np.random.default_rng(5)
    n, g = model.n_links, model.n_gears
    for _ in range(N_POINTS):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n)
        w_s, dw_s = rng.uniform(-50, 50, g), rng.uniform(-500, 500, g)
        F = rng.uniform(-30, 30, 2)
        ddq, lam = model.constrained_dynamics(q, dq, w_s, dw_s, F)
        # index-reduced gear constraint A ddq = S dw_s (derivations/ "Constrained
        # equations of motion"), relative to the size of S dw_s
        scale = max(1.0, float(np.max(np.abs(S @ dw_s))))
        assert np.all(np.abs(A @ ddq - S @ dw_s) <= RTOL * scale)
        # EOM residual M ddq + C dq + B dq - A^T lam - J^T F = 0 (Eq. 1); its terms are
        # torques, scaled by the largest of them
        res = np.array(eom(*q, *dq, *ddq, *lam, *F), dtype=float).ravel()
        M = model.mass_matrix(q)
        J = model.jacobian(q)
        terms = [M @ ddq, A.T @ lam, J.T @ F, model.coriolis_matrix(q, dq) @ dq]
        scale = max(1.0, max(float(np.max(np.abs(t))) for t in terms))
        assert np.all(np.abs(res) <= RTOL * scale), res


def test_w_s_does_not_change_the_index_reduced_dynamics():
    m = numeric_model()
    a = m.constrained_dynamics([0.1, 0.2], [0.3, -0.4], [5.0], [2.0], [1.0, -1.0])
    b = m.constrained_dynamics([0.1, 0.2], [0.3, -0.4], [-7.0], [2.0], [1.0, -1.0])
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_golden_value_table_2_pose():
    # Table 2 pose -> the circle's start point (0.30, -0.20) m (docs/design-notes.md section 3)
    x = numeric_model().forward_kinematics([-1.2675, -4.5396])
    np.testing.assert_allclose(x, [0.30, -0.20], rtol=0, atol=2e-5)


def test_jacobian_det_closed_form():
    m = numeric_model()
    p = m.params
    for q2 in np.linspace(-3, 3, 13):
        assert abs(m.jacobian_det([0.4, q2]) - p.L1 * p.L2 * np.sin(q2)) <= 1e-15


# -- bad input ---------------------------------------------------------------------------
GOOD = {"q": [0.1, 0.2], "dq": [0.3, 0.4], "w_s": [1.0], "dw_s": [0.5], "F": [1.0, 2.0]}


@pytest.mark.parametrize("arg", list(GOOD))
@pytest.mark.parametrize(
    "bad,match",
    [
        ([1.0, 2.0, 3.0, 4.0, 5.0], "must have shape"),
        ([[1.0, 2.0], [3.0, 4.0]], "must have shape"),
        ([float("nan")] * 2, "must be finite"),
        ([float("inf")] * 2, "must be finite"),
        (["a", "b"], "must be numeric"),
        (["1.0", "2.0"], "must be numeric"),
        ([1 + 2j, 0j], "must be numeric"),
        ([[1.0], [2.0, 3.0]], "must be numeric"),
        (None, "must be numeric"),
    ],
    ids=[
        "too-long",
        "matrix",
        "nan",
        "inf",
        "strings",
        "numeric-strings",
        "complex",
        "ragged",
        "none",
    ],
)
def test_bad_input_names_the_argument(arg, bad, match):
    m = numeric_model()
    kwargs = dict(GOOD)
    flat_pair = isinstance(bad, list) and len(bad) == 2 and not isinstance(bad[0], list)
    if arg in ("w_s", "dw_s") and flat_pair:
        bad = bad[:1]  # shape (1,) NaN/inf/str... for the inputs with one entry
    kwargs[arg] = bad
    with pytest.raises(ValueError, match=rf"^{arg} {match}"):
        m.constrained_dynamics(**kwargs)


@pytest.mark.parametrize(
    "method,args",
    [
        ("mass_matrix", ([0.1],)),
        ("coriolis_matrix", ([0.1, 0.2], [0.3])),
        ("jacobian", ([0.1, "x"],)),
        ("jacobian_det", ([np.nan, 0.0],)),
        ("forward_kinematics", ([0.1, 0.2, 0.3],)),
        ("kinetic_energy", ([0.1, 0.2], [np.inf, 0.0])),
        ("manipulability_sq", (object(),)),
    ],
)
def test_bad_input_every_method(method, args):
    m = numeric_model()
    name = "dq" if method in ("coriolis_matrix", "kinetic_energy") else "q"
    with pytest.raises(ValueError, match=rf"^{name} must"):
        getattr(m, method)(*args)


def test_column_vector_is_accepted():
    m = numeric_model()
    np.testing.assert_array_equal(
        m.mass_matrix(np.array([[0.1], [0.2]])), m.mass_matrix([0.1, 0.2])
    )


def test_bad_params_and_unknown_function():
    with pytest.raises(ValueError, match="params must be CobotParams or ChainParams"):
        numeric_model({"L1": 0.3})
    with pytest.raises(ValueError, match="unknown model function 'inverse_dynamics'"):
        numeric_model().function("inverse_dynamics")
    with pytest.raises(ValueError, match="jacobian_det needs a square Jacobian"):
        numeric_model(CHAIN3).jacobian_det([0.1, 0.2, 0.3])


# -- Functions for larger graphs: parameters bound or as inputs ----------------------------
def test_bound_function_equals_function_with_p():
    m = numeric_model()
    f_p = m.functions["constrained_dynamics"]
    f = m.function("constrained_dynamics")
    assert f.n_in() == f_p.n_in() - 1
    assert f.name_in() == ["q", "dq", "w_s", "dw_s", "F"]
    args = [[0.1, -0.5], [1.0, 2.0], 3.0, -4.0, [5.0, 6.0]]
    for a, b in zip(f(*args), f_p(*args, m.p), strict=True):
        np.testing.assert_array_equal(np.array(a), np.array(b))
    # called by keyword, as in CasADi's examples
    out = f(q=args[0], dq=args[1], w_s=args[2], dw_s=args[3], F=args[4])
    np.testing.assert_array_equal(np.array(out["ddq"]), np.array(f(*args)[0]))


def test_bound_function_embeds_in_a_casadi_graph():
    m = numeric_model()
    q = ca.MX.sym("q", 2)
    fk = m.function("forward_kinematics")
    J = ca.Function("J_ad", [q], [ca.jacobian(fk(q), q)])
    for qv in ([0.3, 1.1], [-2.0, 0.4]):
        np.testing.assert_allclose(np.array(J(qv)), m.jacobian(qv), rtol=0, atol=1e-15)


def test_mass_matrix_sensitivity_ad_vs_finite_difference():
    # dM/dp by CasADi AD vs central differences, h = 1e-6 relative: the truncation
    # error is O(h^2 |d3M/dp3|) ~ 1e-12 and the rounding error ~ eps |M| / h ~ 1e-10;
    # hence the 1e-8 tolerance on derivatives of order 1.
    m = numeric_model()
    f = m.functions["mass_matrix"]
    q_s, p_s = ca.SX.sym("q", 2), ca.SX.sym("p", f.size1_in(1))
    dMdp = ca.Function("dMdp", [q_s, p_s], [ca.jacobian(ca.vec(f(q_s, p_s)), p_s)])
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        ad = np.array(dMdp(q, m.p))
        fd = np.zeros_like(ad)
        for j, pj in enumerate(m.p):
            h = 1e-6 * max(1.0, abs(pj))
            up, dn = m.p.copy(), m.p.copy()
            up[j] += h
            dn[j] -= h
            fd[:, j] = (np.array(f(q, up)) - np.array(f(q, dn))).ravel(order="F") / (2 * h)
        np.testing.assert_allclose(ad, fd, rtol=0, atol=1e-8)
    # and the derivative w.r.t. m2 is the closed form: dM11/dm2 = L1^2 + d2^2 + 2 L1 d2 c2
    P = m.params
    i = m.param_names.index("m2")
    q = [0.0, 0.7]
    expected = P.L1**2 + P.d2**2 + 2 * P.L1 * P.d2 * np.cos(0.7)
    assert abs(float(dMdp(q, m.p)[0, i]) - expected) <= 1e-14


def test_three_link_chain():
    m = numeric_model(CHAIN3)
    assert m.n_links == 3 and m.n_gears == 2
    assert "jacobian_det" not in m.functions
    A, S = m.gear_matrix()
    np.testing.assert_array_equal(A, [[0.038, -0.03, 0.0], [0.0, 0.031, -0.025]])
    np.testing.assert_array_equal(S, np.diag([0.008, 0.006]))
    ddq, lam = m.constrained_dynamics([0.1, 0.2, 0.3], [0.1, 0.0, -0.1], [0, 0], [1, 2], [0, 0])
    assert ddq.shape == (3,) and lam.shape == (2,)
    np.testing.assert_allclose(A @ ddq, S @ [1, 2], rtol=0, atol=1e-14)


def test_single_link_without_gear():
    # N = 1: no gear, ddq = (J^T F - b dq) / (m d^2 + I)
    link = LinkParams(0.5, 0.2, 2.0, 0.01, 0.003)
    m = numeric_model(ChainParams((link,), ()))
    q, dq, F = 0.4, -1.5, np.array([3.0, -2.0])
    ddq, lam = m.constrained_dynamics([q], [dq], [], [], F)
    JtF = 0.5 * (-np.sin(q) * F[0] + np.cos(q) * F[1])
    expected = (JtF - 0.003 * dq) / (2.0 * 0.2**2 + 0.01)
    assert lam.shape == (0,)
    assert abs(ddq[0] - expected) <= RTOL * max(1.0, abs(expected))
