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


# --- the vectorised reference against the previous, pointwise one (issue 24) ----------
#
# The previous implementation, kept here as the reference: the curve through its own
# CasADi Functions (``curve.P``, ``curve.dP``), both elbow branches solved at every point
# and selected, ``q`` evaluated separately at ``s``, ``s - h`` and ``s + h``.


def _old_raw(jp, s):
    X = jp.curve.P(s)
    if getattr(jp, "spline", None) is not None:  # a redundant chain
        from cobot_design.paths.ik_chain import project_to_point

        L = np.array([link.length for link in jp.params.links])
        return project_to_point(np.asarray(jp.spline(s)), X, L)
    from cobot_design.paths.ik import inverse_kinematics

    br = jp.branch(s)
    q_p, _ = inverse_kinematics(X, jp.params, 1, tol=1e-9)
    q_m, _ = inverse_kinematics(X, jp.params, -1, tol=1e-9)
    return np.where(br[..., None] > 0, q_p, q_m)


def _old_q(jp, s):
    from cobot_design.paths.ik import unwrap_to

    s = np.asarray(s, dtype=float)
    c = jp.curve
    if c.closed:
        loops = np.floor((s - c.s0) / jp.period)
        u = s - loops * jp.period
    else:
        u, loops = np.clip(s, c.s0, c.s1), np.zeros(s.shape)
    guide = np.stack(
        [np.interp(u, jp.s_grid, jp.q_grid[:, j]) for j in range(jp.q_grid.shape[1])], -1
    )
    return unwrap_to(_old_raw(jp, u), guide) + loops[..., None] * (jp.q_grid[-1] - jp.q_grid[0])


def _old_time_indexed(jp, t):
    c = jp.curve
    s = c.s0 + c.rate * t
    moving = np.ones(t.shape)
    if not c.closed:
        moving = ((s >= c.s0) & (s <= c.s1)).astype(float)
        s = np.clip(s, c.s0, c.s1)
    sdot = c.rate * moving
    h = 1e-6 * jp.period
    lo, hi = s - h, s + h
    if not c.closed:
        lo, hi = np.maximum(lo, c.s0), np.minimum(hi, c.s1)
    dq = (_old_q(jp, hi) - _old_q(jp, lo)) / (hi - lo)[:, None]
    return {
        "s": s,
        "X_d": c.P(s),
        "dX_d": c.dP(s) * sdot[:, None],
        "q_d": _old_q(jp, s),
        "dq_d": dq * sdot[:, None],
    }


def _spline_curve(closed):
    from cobot_design.paths.curves import waypoint_spline

    th = np.linspace(0.0, 2 * np.pi, 13)[:-1]
    pts = np.c_[0.36 + 0.09 * np.cos(th) + 0.01 * np.sin(3 * th), -0.15 + 0.07 * np.sin(th)]
    return waypoint_spline(pts if closed else pts[:8], t_f=6.0, closed=closed, name="wp")


def _references():
    from cobot_design.params import example_chain
    from cobot_design.paths.ik_chain import chain_joint_path

    circle, ellipse = from_experiment("circle"), from_experiment("ellipse")
    yield "circle", joint_path(circle)
    yield "ellipse-flip", joint_path(ellipse)
    yield "ellipse-keep", joint_path(ellipse, through_boundary="keep")
    yield "ellipse-elbow-down", joint_path(ellipse, elbow=-1)
    yield "spline-closed", joint_path(_spline_curve(True))
    yield "spline-open", joint_path(_spline_curve(False))
    yield "chain3-ellipse", chain_joint_path(ellipse, example_chain(3))
    yield "chain3-circle", chain_joint_path(circle, example_chain(3), redundancy="manipulability")


REFERENCES = dict(_references())


@pytest.mark.parametrize("name", list(REFERENCES))
def test_time_indexed_reference_equals_the_pointwise_one(name):
    """Same ``q_d`` to 1e-12 rad and ``dq_d`` to 1e-9 rad/s as before, over three laps.

    Times run past ``t_f`` (whole loops of a closed curve, the rest of an open one) and
    hit the ellipse's boundary touch at t = 10 s exactly (1 ms samples).
    """
    jp = REFERENCES[name]
    t = np.arange(0.0, 3 * jp.curve.t_f, 1e-3)
    new, old = jp.time_indexed(t), _old_time_indexed(jp, t)
    assert np.max(np.abs(new["q_d"] - old["q_d"])) <= 1e-12
    assert np.max(np.abs(new["dq_d"] - old["dq_d"])) <= 1e-9
    assert np.max(np.abs(new["X_d"] - old["X_d"])) <= 1e-15
    assert np.max(np.abs(new["dX_d"] - old["dX_d"])) <= 1e-15
    assert np.array_equal(new["s"], old["s"])


@pytest.mark.parametrize("name", list(REFERENCES))
def test_path_indexed_reference_equals_the_pointwise_one(name):
    """``q(s)`` and ``dq_ds(s)`` (the path-indexed reference and its tables) as before.

    Compared on a vector of parameters: the pointwise chain projection gives results
    that depend on the array's shape by 3e-12 rad (its sums over a 3-d array), so the
    other shapes are compared with the new reference's own vector result.
    """
    jp = REFERENCES[name]
    c = jp.curve
    s = np.linspace(c.s0 - 0.5 * jp.period, c.s1 + 1.5 * jp.period, 20001)
    assert np.max(np.abs(jp.q(s) - _old_q(jp, s))) <= 1e-12
    h = 1e-6 * jp.period
    lo, hi = s - h, s + h
    if not c.closed:
        lo, hi = np.maximum(lo, c.s0), np.minimum(hi, c.s1)
    old_dq = (_old_q(jp, hi) - _old_q(jp, lo)) / (hi - lo)[..., None]
    assert np.max(np.abs(jp.dq_ds(s) - old_dq)) <= 1e-9
    assert np.array_equal(jp.dq_grid, jp.dq_ds(jp.s_grid))
    grid = s[:20000].reshape(100, 2, 100)
    n = jp.q_grid.shape[1]
    assert np.array_equal(jp.q(grid), jp.q(s[:20000]).reshape(100, 2, 100, n))
    assert np.array_equal(jp.dq_ds(grid), jp.dq_ds(s[:20000]).reshape(100, 2, 100, n))
    assert np.array_equal(jp.q(2.0), jp.q(np.array([2.0]))[0])
    assert np.array_equal(jp.dq_ds(2.0), jp.dq_ds(np.array([2.0]))[0])


def test_velocity_at_the_boundary_touch_is_the_central_difference():
    """At the ellipse's touch (``sin q2 = 0``, ``J`` singular) ``dq_d/ds`` stays finite."""
    jp = REFERENCES["ellipse-flip"]
    dq = jp.dq_ds(np.array([10.0]))[0]
    h = 1e-6 * jp.period
    lo, hi = 10.0 - h, 10.0 + h
    cd = (jp.q(hi) - jp.q(lo)) / (hi - lo)
    assert np.all(np.isfinite(dq)) and np.array_equal(dq, cd)
    assert abs(dq[1]) > 0.01  # q2 passes through 0 with non-zero slope (flip)
