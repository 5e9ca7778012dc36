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
    return {
        "s": s,
        "X_d": c.P(s),
        "dX_d": c.dP(s) * sdot[:, None],
        "q_d": _old_q(jp, s),
        "dq_d": _old_dq(jp, s) * sdot[:, None],
        "dq_d_tol": _old_dq_error(jp, s) * sdot[:, None],
    }


def _old_dq(jp, s, h_rel=1e-6):
    """The previous ``dq_d/ds``: the central difference of ``q``, one-sided at the ends."""
    c = jp.curve
    h = h_rel * jp.period
    lo, hi = s - h, s + h
    if not c.closed:
        lo, hi = np.maximum(lo, c.s0), np.minimum(hi, c.s1)
    return (_old_q(jp, hi) - _old_q(jp, lo)) / (hi - lo)[..., None]


def _old_dq_error(jp, s):
    """A bound on the error of :func:`_old_dq` (rad per unit s), from its own step doubling.

    Truncation: a central difference ``D(h)`` is off by ``h^2 q^(3) / 6``, so
    ``|D(2h) - D(h)| = 3 |D(h) - q^(1)|``; one-sided (at the ends of an open curve) it is
    off by ``h q^(2) / 2`` and ``|D(2h) - D(h)| = |D(h) - q^(1)|``: twice the difference
    bounds either. Round-off: ``c2`` is rounded by ~4 eps (``|X|^2 / (L1 L2)`` eps), which
    ``q2 = acos(c2)`` amplifies by ``1 / sqrt(2 m)`` next to the boundary (``m = 1 - |c2|``),
    so each ``q`` is off by up to ~3 eps / sqrt(m) and their difference over ``2 h`` by
    ``3 eps / (h sqrt(m))``: ``8 eps / (h sqrt(m))`` is added (for N = 2; and 1e-9 rad per
    unit s, the previous tolerance, for all).
    """
    err = 2.0 * np.abs(_old_dq(jp, s, 2e-6) - _old_dq(jp, s)) + 1e-9
    if getattr(jp, "spline", None) is None:  # N = 2
        from cobot_design.paths.ik import link_lengths

        L1, L2 = link_lengths(jp.params)
        u = np.clip(s, jp.curve.s0, jp.curve.s1) if not jp.curve.closed else s
        X = jp.curve.P(np.mod(u - jp.curve.s0, jp.period) + jp.curve.s0)
        m = 1.0 - np.abs((np.sum(X**2, axis=-1) - L1**2 - L2**2) / (2 * L1 * L2))
        h = 1e-6 * jp.period
        with np.errstate(divide="ignore"):
            err = err + (8 * np.finfo(float).eps / (h * np.sqrt(np.maximum(m, 0))))[..., None]
    return err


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
    """Same ``q_d`` to 1e-12 rad as before, over three laps; ``dq_d`` (now the closed
    form for N = 2) within the previous central difference's own error.

    Times run past ``t_f`` (whole loops of a closed curve, the rest of an open one) and
    hit the ellipse's boundary touch at t = 10 s exactly (1 ms samples).
    """
    jp = REFERENCES[name]
    t = np.arange(0.0, 3 * jp.curve.t_f, 1e-3)
    new, old = jp.time_indexed(t), _old_time_indexed(jp, t)
    assert np.max(np.abs(new["q_d"] - old["q_d"])) <= 1e-12
    assert np.all(np.abs(new["dq_d"] - old["dq_d"]) <= old["dq_d_tol"])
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
    inside = (s >= c.s0) & (s <= c.s1) if not c.closed else np.ones(s.shape, bool)
    old_dq = np.where(inside[:, None], _old_dq(jp, s), 0.0)  # q_d constant beyond the ends
    assert np.all(np.abs(jp.dq_ds(s) - old_dq) <= _old_dq_error(jp, s))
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


@pytest.mark.parametrize("through_boundary", ["flip", "keep"])
def test_velocity_is_exact_at_the_ends_of_an_open_curve(through_boundary):
    """``J^-1 dP/ds`` (Eq. 3) at ``s0`` and ``s1``: the one-sided difference was 7e-8 off."""
    jp = joint_path(from_experiment("ellipse"), through_boundary=through_boundary)
    s = np.array([jp.curve.s0, jp.curve.s1])
    q, dP = jp.q(s), jp.curve.dP(s)
    dq = np.array([np.linalg.solve(MODEL.jacobian(a), b) for a, b in zip(q, dP, strict=True)])
    assert np.max(np.abs(jp.dq_ds(s) - dq)) <= 1e-12
    ref = jp.time_indexed(np.array([0.0, jp.curve.t_f]))
    assert np.max(np.abs(ref["dq_d"] - dq * jp.curve.rate)) <= 1e-12


def test_time_indexed_reference_solves_each_sample_once(monkeypatch):
    """One curve evaluation and one inverse kinematics per sample (three before)."""
    from cobot_design.paths import reference

    jp = joint_path(from_experiment("circle"))
    sizes = {"points": 0, "ik": 0}
    points, ik = reference.JointPath._points, reference.inverse_kinematics_rate

    def count_points(self, s):
        sizes["points"] += np.size(s)
        return points(self, s)

    def count_ik(X, *a, **k):
        sizes["ik"] += np.shape(X)[0]
        return ik(X, *a, **k)

    monkeypatch.setattr(reference.JointPath, "_points", count_points)
    monkeypatch.setattr(reference, "inverse_kinematics_rate", count_ik)
    jp.time_indexed(np.arange(1000) * 1e-3)
    assert sizes == {"points": 1000, "ik": 1000}


@pytest.mark.parametrize("through_boundary", ["flip", "keep"])
def test_velocity_through_the_touch_is_finite_and_the_difference_only_next_to_it(
    through_boundary,
):
    """Where ``1 - |c2| < RATE_MARGIN`` the central difference, elsewhere the closed form."""
    from cobot_design.paths.ik import inverse_kinematics_rate, link_lengths
    from cobot_design.paths.reference import RATE_MARGIN

    jp = joint_path(from_experiment("ellipse"), through_boundary=through_boundary)
    s = 10.0 + np.r_[-np.logspace(-1, -9, 33), 0.0, np.logspace(-9, -1, 33)]
    dq = jp.dq_ds(s)
    assert np.all(np.isfinite(dq))
    _, rate, margin = inverse_kinematics_rate(
        jp.curve.P(s), jp.curve.dP(s), jp.params, jp.branch(s), tol=1e-9
    )
    near = margin < RATE_MARGIN
    assert 0 < near.sum() < s.size  # the samples within ~h = 2e-5 of the touch:
    assert np.all(np.abs(s[near] - 10.0) <= 2e-5)
    assert np.array_equal(dq[~near], rate[~near])
    h = 1e-6 * jp.period
    lo, hi = s[near] - h, s[near] + h
    cd = (jp.q(hi) - jp.q(lo)) / (hi - lo)[:, None]
    assert np.array_equal(dq[near], cd)
    L1, L2 = link_lengths(jp.params)
    assert L1 + L2 == pytest.approx(np.hypot(*jp.curve.P(10.0)), abs=1e-15)
