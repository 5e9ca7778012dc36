"""Symbolic model vs independent closed forms and invariants.

Tolerances: 1e-12 absolute on matrices of order 1 (values in kg m^2 and m), the
double-precision evaluation error of a few dozen flops is ~1e-15.
"""

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from cobot_design import CobotParams, derive

TOL = 1e-12


@pytest.fixture(scope="module")
def model():
    return derive()


def _closed_form_M(q2, L1, d1, d2, m1, m2, I1, I2):
    """Textbook 2-link planar arm, inertias about the centres of mass."""
    c2 = np.cos(q2)
    m11 = m1 * d1**2 + I1 + m2 * (L1**2 + d2**2 + 2 * L1 * d2 * c2) + I2
    m12 = m2 * (d2**2 + L1 * d2 * c2) + I2
    m22 = m2 * d2**2 + I2
    return np.array([[m11, m12], [m12, m22]])


positive = st.floats(0.05, 2.0)
angles = st.floats(-2 * np.pi, 2 * np.pi)


@settings(max_examples=200, deadline=None)
@given(
    q1=angles,
    q2=angles,
    L1=positive,
    L2=positive,
    f1=st.floats(0, 1),
    f2=st.floats(0, 1),
    m1=positive,
    m2=positive,
    I1=st.floats(0, 0.1),
    I2=st.floats(0, 0.1),
)
def test_mass_matrix_matches_closed_form(q1, q2, L1, L2, f1, f2, m1, m2, I1, I2):
    model = derive()
    p = model.params
    values = {
        p["L1"]: L1,
        p["L2"]: L2,
        p["d1"]: f1 * L1,
        p["d2"]: f2 * L2,
        p["m1"]: m1,
        p["m2"]: m2,
        p["I1"]: I1,
        p["I2"]: I2,
    }
    M = np.array(model.M.subs(values).subs({model.q[0]: q1, model.q[1]: q2}), dtype=float)
    expected = _closed_form_M(q2, L1, f1 * L1, f2 * L2, m1, m2, I1, I2)
    np.testing.assert_allclose(M, expected, rtol=0, atol=TOL)


def _numeric(model, expr, nq):
    syms = [*model.q, *model.dq, *model.params.values()]
    return sp.lambdify(syms, expr, "numpy")


@pytest.mark.parametrize("n", [2, 3])
def test_M_spd_and_Mdot_minus_2C_skew(n):
    model = derive(n)
    rng = np.random.default_rng(1234)
    f_M = _numeric(model, model.M, n)
    f_C = _numeric(model, model.C, n)
    Mdot = sp.zeros(n, n)
    for i in range(n):
        Mdot += model.M.diff(model.q[i]) * model.dq[i]
    f_Mdot = _numeric(model, Mdot, n)
    names = list(model.params)
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, n)
        dq = rng.uniform(-3, 3, n)
        pv = []
        for name in names:
            if name.startswith("d"):
                pv.append(None)
            else:
                pv.append(rng.uniform(0.05, 1.0))
        lengths = {nm: v for nm, v in zip(names, pv, strict=True) if nm.startswith("L")}
        pv = [
            rng.uniform(0, 1) * lengths["L" + nm[1:]] if v is None else v
            for nm, v in zip(names, pv, strict=True)
        ]
        args = [*q, *dq, *pv]
        M = np.array(f_M(*args), dtype=float)
        np.testing.assert_allclose(M, M.T, atol=TOL)
        assert np.linalg.eigvalsh(M).min() > 0
        N = np.array(f_Mdot(*args), dtype=float) - 2 * np.array(f_C(*args), dtype=float)
        np.testing.assert_allclose(N, -N.T, atol=TOL)


def test_det_J_is_L1_L2_sin_q2_exactly(model):
    L1, L2 = model.params["L1"], model.params["L2"]
    assert sp.simplify(model.det_J - L1 * L2 * sp.sin(model.q[1])) == 0
    # and computed from J itself, not copied from the closed form
    assert sp.simplify(model.J.det() - model.det_J) == 0


def test_singular_configurations_n2(model):
    q2 = model.q[1]
    assert model.singular_configurations == [{q2: 0}, {q2: sp.pi}]


def test_singular_configurations_n3_make_J_rank_deficient():
    model = derive(3)
    assert len(model.singular_configurations) == 4
    for conf in model.singular_configurations:
        assert sp.simplify(model.manipulability_sq.subs(conf)) == 0
        JJt = (model.J * model.J.T).subs(conf)
        assert sp.simplify(JJt.det()) == 0


def test_manipulability_identity_matches_J_numerically_n3():
    model = derive(3)
    syms = [*model.q, *model.params.values()]
    f_m = sp.lambdify(syms, model.manipulability_sq)
    f_J = sp.lambdify(syms, model.J)
    rng = np.random.default_rng(7)
    for _ in range(50):
        args = [*rng.uniform(-3, 3, 3), *rng.uniform(0.1, 1, len(model.params))]
        J = np.array(f_J(*args), dtype=float)
        assert f_m(*args) == pytest.approx(np.linalg.det(J @ J.T), rel=1e-10, abs=1e-14)


def test_eom_is_euler_lagrange(model):
    """M ddq + C dq equals d/dt dL/d(dq) - dL/dq computed independently."""
    n = model.n_links
    Lg = model.lagrangian
    el = sp.zeros(n, 1)
    for i in range(n):
        p_i = Lg.diff(model.dq[i])
        dt_p = sum(
            (
                p_i.diff(model.q[j]) * model.dq[j] + p_i.diff(model.dq[j]) * model.ddq[j]
                for j in range(n)
            ),
            sp.S.Zero,
        )
        el[i] = dt_p - Lg.diff(model.q[i])
    lhs = model.M * model.ddq + model.C * model.dq
    assert sp.simplify(lhs - el) == sp.zeros(n, 1)


def test_gear_constraint_is_eq_1(model):
    r_r, r_s = model.params["r_r"], model.params["r_s"]
    assert model.A == sp.Matrix([[r_r + r_s, -r_r]])
    assert model.S == sp.Matrix([[r_s]])
    w_s = model.w_s[0]
    dq1, dq2 = model.dq
    assert sp.expand(model.gear_residual[0] - (dq1 * (r_r + r_s) - dq2 * r_r - w_s * r_s)) == 0


def test_eom_contains_multiplier_and_human_force(model):
    lam = model.lam[0]
    Fx, Fy = model.F
    assert sp.expand(model.eom.diff(lam) + model.A.T) == sp.zeros(2, 1)
    assert sp.expand(model.eom.jacobian([Fx, Fy]) + model.J.T) == sp.zeros(2, 2)


@pytest.mark.parametrize(
    ("q", "expected"),
    [((-1.2675, -4.5396), (0.30, -0.20)), ((-0.5896, -5.0503), (0.45, -0.04))],
    ids=["table2_circle_start", "table3_pose"],
)
def test_forward_kinematics_of_paper_poses(model, q, expected):
    subs = model.subs_params(CobotParams().symbol_values())
    X = model.X.subs(subs).subs({model.q[0]: q[0], model.q[1]: q[1]})
    np.testing.assert_allclose(np.array(X, dtype=float).ravel(), expected, atol=1e-4)


def test_params_keyed_by_cobotparams_fields(model):
    assert set(model.params) == set(CobotParams().symbol_values())


def test_subs_params_rejects_unknown(model):
    with pytest.raises(ValueError, match="unknown parameter 'L9' = 1.0"):
        model.subs_params({"L9": 1.0})


@pytest.mark.parametrize("bad", [0, -1, 2.5, "two"])
def test_derive_rejects_bad_chain(bad):
    with pytest.raises(ValueError, match="chain must"):
        derive(bad)


def test_derive_caps_the_number_of_links():
    """Issue 9 item 12: ``derive --links 12`` ran unbounded (about 2.3x per link)."""
    from cobot_design.symbolic.derive import MAX_DERIVE_LINKS

    assert MAX_DERIVE_LINKS == 8
    with pytest.raises(ValueError, match="N = 12 links exceeds the limit of 8"):
        derive(12)
    with pytest.raises(ValueError, match="N = 9 links exceeds"):
        derive(9)
    # the time estimate of the message overflowed (simulate --links 1000: OverflowError)
    with pytest.raises(ValueError, match="N = 1000 links exceeds the limit of 8"):
        derive(1000)
    # it extrapolated the time to the N asked for: "N = 99 about 3.93e+34 s"
    with pytest.raises(ValueError, match=r"N = 6 takes about 9 s, N = 8 about 48 s\)$"):
        derive(99)
