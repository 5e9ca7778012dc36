import casadi as ca
import numpy as np
import pytest

from cobot_design import numeric_model
from cobot_design.paths.curves import from_experiment, parametric_curve
from cobot_design.paths.reference import check_workspace, joint_path

MODEL = numeric_model()


def test_circle_reference_starts_at_table_2_and_is_consistent():
    jp = joint_path(from_experiment("circle"))
    # Table 2 (-1.2675, -4.5396) is given to 4 decimals
    assert np.allclose(jp.q(0.0), [-1.2675, -4.5396], atol=1e-4)
    s = np.linspace(0, 30, 301)
    q = jp.q(s)
    X = np.array([MODEL.forward_kinematics(qi) for qi in q])
    assert np.max(np.abs(X - jp.curve.P(s))) < 1e-14
    # dq/ds equals J^-1 dP/ds away from singular poses (Eq. 3), to the central difference
    dP = jp.curve.dP(s)
    dq = np.array([np.linalg.solve(MODEL.jacobian(qi), v) for qi, v in zip(q, dP, strict=True)])
    assert np.max(np.abs(dq - jp.dq_ds(s))) < 1e-8


def test_closed_reference_is_continuous_across_laps():
    jp = joint_path(from_experiment("circle"))
    s = np.linspace(-30, 60, 9001)
    q = jp.q(s)
    assert np.max(np.abs(np.diff(q, axis=0))) < 2e-3  # |dq/ds| <= 0.11, ds = 0.01: no 2 pi jumps
    assert np.allclose(jp.q(35.0), jp.q(5.0), atol=1e-12)


def test_ellipse_touches_the_boundary_at_its_rightmost_point():
    jp = joint_path(from_experiment("ellipse"))
    assert jp.boundary_s == pytest.approx([10.0], abs=1e-9)
    # Table 3's q2 on the paper's branch (elbow +1 shifted by -2 pi)
    assert jp.q(0.0) == pytest.approx([-0.41235536, -5.0503], abs=1e-4)
    assert jp.q(10.0)[1] == pytest.approx(-2 * np.pi, abs=1e-6)  # stretched


def test_flip_is_smooth_and_keep_has_a_kink():
    e = from_experiment("ellipse")
    flip = joint_path(e, through_boundary="flip")
    keep = joint_path(e, through_boundary="keep")
    t = np.array([10 - 1e-3, 10 + 1e-3])
    d_flip = flip.dq_ds(t)
    d_keep = keep.dq_ds(t)
    # flip: dq2/ds continuous through the stretched pose; keep: it changes sign
    assert abs(d_flip[0, 1] - d_flip[1, 1]) < 1e-3 * abs(d_flip[0, 1])
    assert d_keep[0, 1] * d_keep[1, 1] < 0
    assert abs(d_keep[0, 1] + d_keep[1, 1]) < 1e-3 * abs(d_keep[0, 1])
    # both reach the path
    for jp in (flip, keep):
        X = MODEL.forward_kinematics(jp.q(15.0))
        assert np.allclose(X, e.P(15.0), atol=1e-14)
    assert np.all(np.isfinite(flip.time_indexed(np.linspace(0, 20, 20001))["dq_d"]))


def test_time_indexed_reference_velocity_and_end_of_open_path():
    jp = joint_path(from_experiment("ellipse"))
    r = jp.time_indexed(np.array([5.0, 25.0]))
    assert np.allclose(r["dX_d"][0], jp.curve.dP(5.0))
    assert np.allclose(r["dX_d"][1], 0.0) and np.allclose(r["dq_d"][1], 0.0)
    assert np.allclose(r["X_d"][1], jp.curve.P(20.0))


def test_path_outside_workspace_is_rejected_naming_the_point():
    c = parametric_curve(
        lambda s: ca.vertcat(0.45 + 0.2 * ca.cos(s), 0.2 * ca.sin(s)),
        0.0,
        2 * np.pi,
        name="too_far",
    )
    with pytest.raises(
        ValueError,
        match=r"'too_far'.*first unreachable point at s = 0, "
        r"farthest at s = 0: X = \(0.65, 0\) m, \|X\| = 0.65 m, 100 mm outside",
    ):
        check_workspace(c)
    with pytest.raises(ValueError, match="first unreachable point"):
        joint_path(c)


def test_bad_options():
    with pytest.raises(ValueError, match="through_boundary"):
        joint_path(from_experiment("circle"), through_boundary="jump")
    with pytest.raises(ValueError, match="elbow"):
        joint_path(from_experiment("circle"), elbow=2)


def _polar(r, th):
    return ca.vertcat(r * ca.cos(th), r * ca.sin(th))


# s in [0, 2] on a 4001-point grid (h = 5e-4); a peak of the radius half-way between two
# samples, 1/k = 5e-3 wide: the samples reach 0.549956 m, the curve 0.550018 m
_H = 2.0 / 4000
_C = 1.0 + _H / 2


def test_excursion_between_samples_is_found_and_reported_in_um():
    bump = parametric_curve(
        lambda s: _polar(0.5 + 0.050018 * ca.exp(-((200 * (s - _C)) ** 2) / 2), 0.2 * (s - 1)),
        0.0,
        2.0,
        name="bump",
    )
    s, X = bump.dense(4001)
    assert np.hypot(*X.T).max() < 0.55  # the grid alone accepts it
    with pytest.raises(
        ValueError,
        match=r"'bump'.*farthest at s = 1.00025: .*"
        r"\|X\| = 0.550018 m, 18 um outside the reachable 0.09 m <= \|X\| "
        r"<= 0.55 m",
    ):
        check_workspace(bump)


def test_dip_inside_the_inner_radius_between_samples_is_found():
    dip = parametric_curve(
        lambda s: _polar(
            0.2 - (0.11 + 18e-6) * ca.exp(-((200 * (s - _C)) ** 2) / 2), 0.2 * (s - 1)
        ),
        0.0,
        2.0,
        name="dip",
    )
    with pytest.raises(ValueError, match=r"\|X\| = 0.089982 m, 18 um inside"):
        check_workspace(dip)


def test_curves_touching_the_boundary_exactly_are_accepted():
    check_workspace(from_experiment("ellipse"))  # rightmost point exactly at 0.55 m
    exact = parametric_curve(
        lambda s: _polar(0.5 + 0.05 * ca.exp(-((200 * (s - _C)) ** 2) / 2), 0.2 * (s - 1)),
        0.0,
        2.0,
        name="exact",
    )
    check_workspace(exact)


def test_an_arc_along_the_boundary_is_one_touch_not_hundreds():
    # radius 0.55 m for |s| <= 0.3 rad (round-off makes |c2| wiggle about 1), inside else
    def arc(s):
        return _polar(0.55 - 0.05 * ca.fmax(ca.fabs(s) - 0.3, 0) ** 2, s)

    jp = joint_path(parametric_curve(arc, -0.6, 0.6, name="arc"))
    assert jp.boundary_s == pytest.approx([0.0], abs=1e-12)
    # the branch flips once: symmetric poses either side of the arc
    q = jp.q(np.array([-0.5, 0.5]))
    assert q[0] == pytest.approx(-q[1], abs=1e-9) and q[0, 1] > 0.1
    # a closed curve on the boundary all along never leaves it: no touch
    ring = parametric_curve(lambda s: _polar(0.55, s), 0.0, 2 * np.pi, closed=True)
    assert joint_path(ring).boundary_s.size == 0
