"""The start-up option of the velocity-ratio law (derivations/velocity_ratio_startup.md)."""

import numpy as np
import pytest

import cobot_design as cd
from cobot_design import numeric_model
from cobot_design.control import VelocityRatioController
from cobot_design.control.registry import get_controller
from cobot_design.params import example_chain
from cobot_design.paths.curves import waypoint_spline
from cobot_design.simulation.human import Human
from cobot_design.simulation.sensors import Sensors

from .conftest import evaluate, random_states

STARTUP_NAMES = ["velocity-ratio-startup", "velocity-ratio-no-omega-startup"]


def _paper_twin(ctrl: VelocityRatioController) -> VelocityRatioController:
    """The same law without the start-up term (same form, Omega, gains, N)."""
    return VelocityRatioController(
        ctrl.gains, form=ctrl.form, use_omega=ctrl.use_omega, n_links=ctrl.n_links, name="twin"
    )


@pytest.mark.parametrize("name", STARTUP_NAMES)
def test_equal_to_the_paper_law_above_the_start_up_speed(name, model):
    ctrl = get_controller(name)
    inputs = random_states(model, 4000, seed=5)
    dq = np.random.default_rng(6).normal(0, 1, (4000, 2))
    speed = np.linalg.norm(dq, axis=1, keepdims=True)
    # joint speeds from v_start to 100 v_start: the term must be exactly zero there (Eq. S9)
    inputs["dq"] = dq / speed * ctrl.v_start * np.geomspace(1.0, 100.0, 4000)[:, None]
    got = evaluate(ctrl, model, inputs)
    want = evaluate(_paper_twin(ctrl), model, inputs)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", STARTUP_NAMES)
def test_start_up_term_acts_below_the_start_up_speed_and_not_at_rest(name, model):
    ctrl = get_controller(name)
    inputs = random_states(model, 2000, seed=8)
    rng = np.random.default_rng(9)
    inputs["dq"] = rng.normal(0, 0.2 * ctrl.v_start, (2000, 2))
    inputs["dq_d"] = rng.normal(0, 0.05, (2000, 2))
    got = evaluate(ctrl, model, inputs)
    want = evaluate(_paper_twin(ctrl), model, inputs)
    assert np.median(np.abs(got - want)) > 1e-4  # redirection at low speed (Eq. S8)
    inputs["dq"][:] = 0.0
    np.testing.assert_array_equal(evaluate(ctrl, model, inputs), 0.0)


def test_start_up_redirects_the_motion_onto_the_desired_direction(model):
    """With k_s = 1 the command is alpha (dq - h R_d dq) (Eq. S8); R_d dq is dq across dq_d."""
    ctrl = VelocityRatioController(use_omega=False, startup=True, k_s=1.0, v_start=1.0)
    ctrl0 = VelocityRatioController(use_omega=False, gains=np.zeros(4))
    dq, dq_d = np.array([[1e-3, -2e-3]]), np.array([[0.3, 0.1]])
    q = np.array([[0.2, 1.5]])
    inputs = dict(
        q=q,
        dq=dq,
        w_s=np.zeros((1, 1)),
        q_d=q,
        dq_d=dq_d,
        X_d=np.zeros((1, 2)),
        dX_d=np.zeros((1, 2)),
        t=np.zeros((1, 1)),
    )
    ctrl.gains = np.zeros(4)  # the paper's correction off: only the start-up term remains
    got = evaluate(ctrl, model, inputs)[0, 0]
    A, S = model.gear_matrix()
    alpha = (A / S[0, 0]).ravel()
    d_sq = np.sum(dq_d**2)
    u = dq_d[0] / np.sqrt(d_sq)
    h = (1 - np.sum(dq**2)) ** 2
    across = (dq[0] - u * (u @ dq[0])) * d_sq / (d_sq + ctrl.eps_u**2)
    want = alpha @ (dq[0] - h * across)
    assert got == pytest.approx(want, rel=1e-12)
    assert evaluate(ctrl0, model, inputs)[0, 0] == pytest.approx(alpha @ dq[0], rel=1e-12)


def _stall_segment():
    """A 120 mm segment at 60 deg whose joint tangent is 87 deg from the motor-stopped
    direction at its start (derivation, Eq. S4): the push moves the arm at ~0.8 mm/s."""
    c, a = np.array([0.3, 0.2]), np.deg2rad(60.0)
    d = 0.06 * np.array([np.cos(a), np.sin(a)])
    return waypoint_spline(np.array([c - d, c + d]), t_f=10.0, name="stall_segment")


@pytest.mark.parametrize(
    ("name", "paper_name"),
    [
        ("velocity-ratio-startup", "velocity-ratio"),
        ("velocity-ratio-no-omega-startup", "velocity-ratio-no-omega"),
    ],
)
def test_pusher_leaves_the_stall_fixed_point(name, paper_name):
    curve = _stall_segment()
    ctrl = get_controller(name)
    kw = dict(sensors=Sensors.encoder(16384), t_f=3.0, reference="path")
    old = cd.simulate(curve, paper_name, "pusher", gains=ctrl.gains, **kw)
    new = cd.simulate(curve, ctrl, "pusher", **kw)
    assert old.metrics["progress"] < 0.05  # the paper's law: stalled
    assert new.metrics["progress"] > 0.15  # the start-up option: under way
    assert new.metrics["max_path_error_mm"] < 2.0


def test_bad_start_up_settings_are_refused():
    for key in ("k_s", "v_start", "eps_u"):
        with pytest.raises(ValueError, match=key):
            VelocityRatioController(startup=True, **{key: 0.0})


@pytest.mark.parametrize("name", STARTUP_NAMES)
def test_n3_layout(name):
    model = numeric_model(example_chain(3))
    ctrl = get_controller(name, n_links=3)
    assert ctrl.name == name and len(ctrl.gains) == 6 and ctrl.startup
    rng = np.random.default_rng(3)
    n = 500
    q = rng.uniform(-np.pi, np.pi, (n, 3))
    inputs = dict(
        q=q,
        dq=rng.normal(0, 0.03, (n, 3)),
        w_s=rng.normal(0, 1, (n, 2)),
        q_d=q + rng.normal(0, 0.1, (n, 3)),
        dq_d=rng.normal(0, 0.05, (n, 3)),
        X_d=np.zeros((n, 2)),
        dX_d=np.zeros((n, 2)),
        t=np.zeros((n, 1)),
    )
    w = evaluate(ctrl, model, inputs)
    assert w.shape == (n, 2) and np.all(np.isfinite(w))
    assert np.max(np.abs(w - evaluate(_paper_twin(ctrl), model, inputs))) > 1e-4
    inputs["dq"][:] = 0.0
    np.testing.assert_array_equal(evaluate(ctrl, model, inputs), 0.0)


def test_n3_simulation_runs_with_the_start_up_option():
    r = cd.simulate(
        "circle", "velocity-ratio-no-omega-startup", "pusher", params=example_chain(3), t_f=2.0
    )
    assert r.status == "ok"
    assert r.metrics["progress"] > 0.03 and r.metrics["max_path_error_mm"] < 5.0


def _stretch_start():
    """Start pose, unit tangent T, joint tangent t = J^-1 T and null direction n of the
    seed-11 pusher that stalled (generated:stretch:149671, Table 1 robot): kappa = 0.009,
    and the joint-metric projection of a forward creep onto t points backward."""
    from cobot_design.paths.generate import generated_path
    from cobot_design.paths.ik import inverse_kinematics

    robot = cd.CobotParams()
    gp = generated_path("generated:stretch:149671")
    q0, ok = inverse_kinematics(gp.points[0], robot)
    assert bool(ok)
    L1, L2 = robot.to_chain().links[0].length, robot.to_chain().links[1].length
    a, b = q0[0], q0[0] + q0[1]
    J = np.array(
        [
            [-L1 * np.sin(a) - L2 * np.sin(b), -L2 * np.sin(b)],
            [L1 * np.cos(a) + L2 * np.cos(b), L2 * np.cos(b)],
        ]
    )
    T = gp.points[1] - gp.points[0]
    T = T / np.linalg.norm(T)
    gear = robot.to_chain().gears[0]
    n = np.array([gear.ring_radius, gear.ring_radius + gear.sun_radius])
    return np.asarray(q0, float), J, T, np.linalg.solve(J, T), n / np.linalg.norm(n)


def _command(ctrl, model, q, dq, dq_d, tangent):
    import casadi as ca

    from cobot_design.control.base import ControllerIO

    sx = lambda x: ca.SX(ca.DM(np.asarray(x, dtype=float)))  # noqa: E731
    io = ControllerIO(
        q=sx(q),
        dq=sx(dq),
        w_s=sx([0.0]),
        q_d=sx(q),
        dq_d=sx(dq_d),
        X_d=sx([0.0, 0.0]),
        dX_d=sx([0.0, 0.0]),
        t=sx(0.0),
        tangent=None if tangent is None else sx(tangent),
    )
    w, _ = ctrl.law(model, io, sx(ctrl.gains), ca.SX(0, 1))
    return float(ca.evalf(w))


def test_forward_start_turns_a_forward_creep_forward(model):
    """Section 7 of the derivation (Eq. S14): at a stretch start with kappa = 0.009 the
    motor-stopped creep that the push causes is forward in the Cartesian metric, its
    joint-metric projection onto the tangent (Eq. S8) backward; the recommended law turns
    it forward, at its Cartesian speed."""
    q0, J, T, t, n = _stretch_start()
    kappa = (J @ n) @ T / np.linalg.norm(J @ n)
    assert abs(kappa) < 0.01
    dq = 1e-3 * np.sign(kappa) * n  # the creep the push along T causes (Eq. S4)
    assert (J @ dq) @ T > 0 and t @ dq < 0  # forward, but backward in the joint metric
    sdot = max((J @ dq) @ T, 0.0)  # Eq. (S13), |dP/ds| = 1
    A, S = model.gear_matrix()
    alpha = (A / S[0, 0]).ravel()
    ctrl = get_controller("velocity-ratio-no-omega-startup")
    assert ctrl.forward_start
    w = _command(ctrl, model, q0, dq, t * sdot, t)
    # the motor moves the arm along sigma t with alpha (sigma t) = w: sigma > 0 is forward
    sigma = w / (alpha @ t)
    h = (1 - np.sum(dq**2) / ctrl.v_start**2) ** 2
    assert sigma > 0
    assert sigma * np.linalg.norm(J @ t) == pytest.approx(
        h * np.linalg.norm(J @ dq), rel=0.05
    )  # the creep's Cartesian speed, turned forward (the gated terms are ~1e-3 of it)
    # the projection of Eq. (S8) (no tangent given: time-indexed reference, C export)
    w_proj = _command(ctrl, model, q0, dq, t * sdot, None)
    assert w_proj / (alpha @ t) < 0


def test_forward_start_needs_the_start_up_term():
    with pytest.raises(ValueError, match="forward_start"):
        VelocityRatioController(forward_start=True)
    assert VelocityRatioController(startup=True, forward_start=True).name == (
        "velocity-ratio-startup-forward"
    )


def test_pusher_starts_on_a_stretch_start_with_kappa_0_009():
    """The seed-11 pusher of the derivation's section 7, without force noise and with a
    fine encoder: with the projection (Eq. S8) the motor turns backward and the arm
    creeps off the path at its start; with the forward start (Eq. S14) it is under way."""
    ctrl = get_controller("velocity-ratio-no-omega-startup")
    proj = VelocityRatioController(ctrl.gains, use_omega=False, startup=True, name="projection")
    kw = dict(
        human=Human("pusher", stiffness=0.0, damping=0.0, hand_damping=30.0, push_force=1.36),
        sensors=Sensors.encoder(2**20),
        t_f=3.0,
        reference="path",
    )
    old = cd.simulate("generated:stretch:149671", proj, **kw)
    new = cd.simulate("generated:stretch:149671", ctrl, **kw)
    assert old.metrics["progress"] < 0.002
    assert new.metrics["progress"] > 0.02
    assert new.metrics["max_path_error_mm"] < 5.0
