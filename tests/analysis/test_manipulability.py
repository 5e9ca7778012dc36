"""Manipulability measures vs an independent numpy reference (SVD of J, np.linalg).

Tolerances: measures agree with numpy to rtol 1e-10 (both are double-precision closed
forms of the same quantities, a few dozen operations); at singular poses every measure is
below 1e-12 of its value at a regular pose (the derivation's exact zero, or round-off:
sin(pi) = 1.2e-16 in floats).
"""

import casadi as ca
import numpy as np
import pytest

from cobot_design import ChainParams, CobotParams, GearParams, LinkParams
from cobot_design.analysis import (
    MEASURES,
    OUTPUTS,
    manipulability,
    manipulability_function,
    manipulability_measures,
    singular_loci,
)
from cobot_design.model import numeric_model

from . import _reference as ref

RTOL = 1e-10


def chain3():
    return ChainParams(
        links=(
            LinkParams(0.30, 0.15, 0.8, 0.010),
            LinkParams(0.22, 0.10, 0.5, 0.004),
            LinkParams(0.12, 0.06, 0.2, 0.001),
        ),
        gears=(GearParams(0.0305, 0.0075), GearParams(0.0305, 0.0075)),
        name="chain3",
    )


@pytest.mark.parametrize("params", [CobotParams(), chain3()], ids=["paper", "chain3"])
def test_measures_match_numpy_svd_at_random_configurations(params):
    rng = np.random.default_rng(6)
    q = rng.uniform(-np.pi, np.pi, size=(40, params.n_links))
    got = manipulability_measures(q, params)
    for i, qi in enumerate(q):
        want = ref.measures(qi, params)
        for k in ("yoshikawa", "invcondition", "minsingular", "maxsingular", "dynamic"):
            np.testing.assert_allclose(got[k][i], want[k], rtol=RTOL, err_msg=f"{k} at {qi}")
        # the major axis of the velocity ellipse is the first left singular vector
        a = got["ellipse_angle"][i]
        u = want["ellipse_direction"]
        assert abs(abs(np.cos(a) * u[0] + np.sin(a) * u[1]) - 1.0) < 1e-9


def test_yoshikawa_is_L1_L2_abs_sin_q2_and_dynamic_is_w_over_det_M():
    p = CobotParams()
    rng = np.random.default_rng(1)
    q = rng.uniform(-2 * np.pi, 2 * np.pi, size=(50, 2))
    w = manipulability(q, p)
    np.testing.assert_allclose(w, p.L1 * p.L2 * np.abs(np.sin(q[:, 1])), rtol=1e-13, atol=0)
    wd = manipulability(q, p, "dynamic")
    det_m = np.array([np.linalg.det(ref.mass_matrix(qi, p)) for qi in q])
    np.testing.assert_allclose(wd, w / det_m, rtol=RTOL)
    # independent of q1 (the measures depend on the arm's shape only)
    q_shift = q + np.array([1.234, 0.0])
    np.testing.assert_allclose(manipulability(q_shift, p), w, rtol=1e-12)


def test_single_configuration_returns_floats():
    assert isinstance(manipulability([0.3, 1.2]), float)
    m = manipulability_measures([0.3, 1.2])
    assert set(m) == set(OUTPUTS) and all(v.ndim == 0 for v in m.values())
    assert 0.0 < float(m["invcondition"]) <= 1.0


@pytest.mark.parametrize("q2", [0.0, np.pi, -np.pi, 2 * np.pi, -2 * np.pi])
def test_zero_at_singular_poses_with_no_nan(q2):
    regular = manipulability_measures([0.0, np.pi / 2])
    for q1 in (-2.0, 0.0, 0.7):
        m = manipulability_measures([q1, q2])
        for k, v in m.items():
            assert np.isfinite(v), k
        for k in MEASURES:
            assert 0.0 <= float(m[k]) < 1e-12 * float(regular[k]), (k, float(m[k]))
        assert float(m["maxsingular"]) > 0.0
    if q2 == 0.0:  # the derivation's sin(0) = 0: exactly zero, not round-off
        assert all(float(manipulability_measures([0.3, 0.0])[k]) == 0.0 for k in MEASURES)


def test_three_link_chain_singular_when_collinear():
    p = chain3()
    q = np.array([[0.4, 0.0, 0.0], [0.4, np.pi, 0.0], [-1.0, 0.0, np.pi], [0.2, 0.0, 0.5]])
    m = manipulability_measures(q, p)
    for k in MEASURES:
        assert np.all(np.isfinite(m[k]))
        assert np.all(m[k][:3] < 1e-12 * m[k][3]), (k, m[k])
    assert m["yoshikawa"][3] > 1e-3  # bending only the last joint keeps rank 2


def test_gradient_at_regular_pose_is_finite():
    f = manipulability_function(parametric=True)
    q = ca.SX.sym("q", 2)
    p = ca.SX.sym("p", f.size1_in(1))
    out = f(q=q, p=p)
    g = ca.Function("g", [q, p], [ca.gradient(out["yoshikawa"], q)])
    val = np.array(g([0.3, 1.0], numeric_model().p)).ravel()
    np.testing.assert_allclose(val, [0.0, 0.32 * 0.23 * np.cos(1.0)], rtol=1e-12, atol=1e-15)


def test_parametric_function_matches_bound_and_other_params():
    p2 = CobotParams(L1=0.4, L2=0.1, d2=0.05, m2=1.0)
    f = manipulability_function(parametric=True)
    fb = manipulability_function(p2)
    q = [0.2, 0.9]
    a = f(q=q, p=numeric_model(p2).p)
    b = fb(q=q)
    for k in OUTPUTS:
        np.testing.assert_allclose(float(a[k]), float(b[k]), rtol=1e-14)
    np.testing.assert_allclose(float(b["yoshikawa"]), 0.4 * 0.1 * np.sin(0.9), rtol=1e-13)


def test_eps_only_guards():
    q = [0.3, 1.2]
    a = manipulability_measures(q, eps=1e-12)
    b = manipulability_measures(q, eps=1e-9)
    for k in OUTPUTS:
        np.testing.assert_allclose(float(a[k]), float(b[k]), rtol=1e-15)


def test_singular_loci_come_from_the_derivation():
    p = CobotParams()
    loci = singular_loci(p, n_points=73)
    assert [lc.label for lc in loci] == ["q2 = 0", "q2 = pi"]
    assert loci[0].conditions == {1: 0.0}
    assert loci[1].conditions == {1: pytest.approx(np.pi)}
    np.testing.assert_allclose(np.hypot(*loci[0].X.T), p.L1 + p.L2, rtol=1e-14)
    np.testing.assert_allclose(np.hypot(*loci[1].X.T), abs(p.L1 - p.L2), rtol=1e-12)
    assert loci[0].X.shape == (73, 2)
    assert len(singular_loci(chain3())) == 4  # q2, q3 in {0, pi}


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: manipulability([0.1, 0.2, 0.3]), r"shape \(2,\) or \(n, 2\)"),
        (lambda: manipulability([[0.1, 0.2], [np.nan, 0.0]]), r"q\[1\] = \[nan, 0.0\]"),
        (lambda: manipulability(np.zeros((0, 2))), "no configuration"),
        (lambda: manipulability("ab"), "numeric"),
        (lambda: manipulability([0.1, 0.2], measure="asada"), "unknown measure 'asada'"),
        (lambda: manipulability([0.1, 0.2], eps=0.0), "eps must be positive"),
        (lambda: manipulability([0.1, 0.2], eps=float("nan")), "eps must be positive"),
        (lambda: manipulability([0.1, 0.2], params={"L1": 1}), "CobotParams or ChainParams"),
        (lambda: singular_loci(n_points=1), "at least 2"),
    ],
)
def test_bad_inputs(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_docstring_examples_hold():
    import doctest
    import importlib

    # the package exports the function manipulability, which shadows the module name
    module = importlib.import_module("cobot_design.analysis.manipulability")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 3 and result.failed == 0


def test_many_points_equal_casadi_for_two_robots_in_turn(monkeypatch):
    """The vectorised evaluation gives each robot its own parameters, equal to CasADi.

    Robots of the same structure share one replayed Function and pass their parameter
    vector at the call, so alternating them must not leak one's values into the other's;
    and no ``Function.map`` is built per call (issue 13: that cost 45 ms at 400 x 400).
    """
    robots = (CobotParams(), CobotParams(L1=0.4, L2=0.1, d2=0.05, m2=1.0), chain3())
    rng = np.random.default_rng(3)
    qs = [rng.uniform(-4.0, 4.0, (300, p.n_links)) for p in robots]
    # the reference: the bound Function of each robot, point by point in CasADi's VM
    refs = []
    for p, q in zip(robots, qs, strict=True):
        f = manipulability_function(p)
        wrapped = np.remainder(q + np.pi, 2 * np.pi) - np.pi
        refs.append({k: np.array([float(f(q=w)[k]) for w in wrapped]) for k in OUTPUTS})

    def no_map(self, *args, **kwargs):
        raise AssertionError("Function.map built per call")

    monkeypatch.setattr(ca.Function, "map", no_map)
    for _ in range(2):
        for p, q, r in zip(robots, qs, refs, strict=True):
            got = manipulability_measures(q, p)
            for k in OUTPUTS:
                np.testing.assert_allclose(got[k], r[k], rtol=1e-14, atol=1e-16, err_msg=k)
