"""Physics of the sampled-data loop: invariants, and agreement with an independent solver."""

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cobot_design import CobotParams, numeric_model
from cobot_design.control.registry import get_controller
from cobot_design.paths.curves import from_experiment
from cobot_design.simulation import Sensors, get_human, rollout_function, simulate

P0 = CobotParams(b1=0.0, b2=0.0)


def _null_velocity(p: CobotParams, speed: float) -> np.ndarray:
    """A joint velocity with A dq = 0 (the gear at w_s = 0), of norm ``speed``."""
    v = np.array([p.r_r, p.r_r + p.r_s])
    return speed * v / np.linalg.norm(v)


def test_energy_is_conserved_without_friction_force_or_motor():
    # w_s held at 0, b = 0, F = 0: nothing does work; RK4 at h = 1 ms over 10 s
    r = simulate("circle", "hold-ratio", "none", params=P0, dq0=_null_velocity(P0, 1.0), t_f=10.0)
    T = r.kinetic_energy
    assert r.status == "ok" and T[0] > 0.01
    assert np.max(np.abs(T / T[0] - 1)) < 1e-8
    assert np.max(np.abs(r.w_s)) < 1e-15
    assert np.ptp(r.q[:, 0]) > 1.0  # the arm really moved


def test_energy_decreases_monotonically_with_friction():
    p = CobotParams(b1=2e-3, b2=1e-3)
    r = simulate("circle", "hold-ratio", "none", params=p, dq0=_null_velocity(p, 1.0), t_f=10.0)
    T = r.kinetic_energy
    assert np.all(np.diff(T) < 0)
    assert T[-1] < 0.9 * T[0]
    # energy balance: T - T0 = E_human + E_motor - E_friction
    E = r.energy
    assert np.max(np.abs(T - T[0] - (E[:, 0] + E[:, 1] - E[:, 2]))) < 1e-12 * T[0] + 1e-15


def test_energy_balance_with_human_and_motor_converges_at_fourth_order():
    def balance_error(substeps):
        r = simulate(  # exact sensing: quantised angles would break the 4th-order balance
            "circle", "proportional-ratio", "leader", t_f=5.0, substeps=substeps, settings="ideal"
        )
        T, E = r.kinetic_energy, r.energy
        assert abs(E[-1, 0]) > 1e-4 and abs(E[-1, 1]) > 1e-4  # both do work
        return np.max(np.abs(T - T[0] - (E[:, 0] + E[:, 1] - E[:, 2]))), np.max(np.abs(E))

    e1, scale = balance_error(1)
    e2, _ = balance_error(2)
    # T is not linear in the state, so the balance holds to the RK4 truncation error
    assert e1 < 1e-7 * scale
    assert e2 < e1 / 8  # halving h divides a 4th-order error by ~16


@pytest.mark.parametrize(
    "controller, sensors",
    [
        ("proportional-ratio", Sensors.encoder(16384, 30.0)),
        ("prescribed-speed", Sensors.ideal()),
    ],
)
def test_gear_residual_stays_at_round_off(controller, sensors):
    r = simulate("circle", controller, "leader", sensors=sensors)
    assert np.max(np.abs(r.w_s)) > 0.1  # the motor really moves
    assert r.metrics["max_gear_residual"] < 1e-8
    assert r.metrics["max_gear_residual"] == np.max(np.abs(r.gear_residual))


def test_motor_stopped_keeps_the_fixed_ratio():
    p = CobotParams()
    r = simulate("circle", "hold-ratio", "leader")
    assert np.all(r.w_s == 0.0)
    moving = np.abs(r.dq[:, 0]) > 1e-3
    assert moving.sum() > 1000
    ratio = r.dq[moving, 1] / r.dq[moving, 0]
    assert np.allclose(ratio, (p.r_r + p.r_s) / p.r_r, rtol=1e-12)


@pytest.mark.parametrize("controller", ["hold-ratio", "proportional-ratio"])
@pytest.mark.parametrize(
    "sensors", [Sensors.ideal(), Sensors.encoder(16384, 30.0)], ids=["ideal", "encoder"]
)
def test_no_human_force_no_motion(controller, sensors):
    r = simulate("circle", controller, "none", sensors=sensors, t_f=5.0)
    assert np.all(r.q == r.q[0]) and np.all(r.dq == 0.0) and np.all(r.w_s == 0.0)


def test_agreement_with_solve_ivp():
    """Same plant, integrated independently: numpy model + scipy DOP853 per sample."""
    t_f, T_s = 0.5, 1e-3
    gains = np.array([0.5, 2.0, 3.0])  # smooth command w(t) = 0.5 + 2 sin(6 pi t)
    r = simulate("circle", "prescribed-speed", "leader", gains=gains, t_f=t_f, T_s=T_s, substeps=2)
    m = numeric_model()
    c = from_experiment("circle")
    A, S = m.gear_matrix()
    h = get_human("leader")
    tau = 0.01

    def rhs(t, x, u):
        q, dq, w = x[:2], x[2:4], x[4]
        dw = (u - w) / tau  # 1 / (0.01 s + 1)
        X = m.forward_kinematics(q)
        V = m.jacobian(q) @ dq
        F = h.stiffness * (c.P(t) - X) + h.damping * (c.dP(t) - V)  # exact aimed point
        ddq, _ = m.constrained_dynamics(q, dq, [w], [dw], F)
        return np.concatenate([dq, ddq, [dw]])

    x = np.concatenate([r.q[0], r.dq[0], [0.0]])
    X_ref = [m.forward_kinematics(x[:2])]
    for k in range(r.t.size - 1):
        t = k * T_s
        u = gains[0] + gains[1] * np.sin(2 * np.pi * gains[2] * t)
        sol = solve_ivp(rhs, (t, t + T_s), x, method="DOP853", rtol=1e-12, atol=1e-13, args=(u,))
        x = sol.y[:, -1]
        X_ref.append(m.forward_kinematics(x[:2]))
    X_ref = np.array(X_ref)
    assert np.max(np.abs(r.w_s)) > 1.0
    err = np.max(np.linalg.norm(r.X - X_ref, axis=1))
    assert err < 1e-6, err


def test_compiled_and_vm_backends_agree():
    kw = dict(
        path="ellipse",
        controller="proportional-ratio",
        human="noisy-leader",
        t_f=0.3,
        sensors=Sensors.encoder(16384, 30.0),
    )
    a = simulate(**kw)
    b = simulate(**kw, backend="vm")
    assert a.metadata["backend"] == "compiled" and b.metadata["backend"] == "vm"
    assert np.allclose(a.X, b.X, rtol=0, atol=1e-13)
    assert np.allclose(a.w_s, b.w_s, rtol=0, atol=1e-12)


def test_divergence_is_a_status_not_an_exception():
    r = simulate("circle", "hold-ratio", "leader", max_joint_speed=0.01)
    assert r.status == "diverged" and not r.success
    assert "joint speed above 0.01 rad/s" in r.message
    assert 0 < r.t_diverged < 30 and r.t[-1] < r.t_diverged
    assert np.max(np.abs(r.dq)) <= 0.01


def test_rollout_is_differentiable_with_respect_to_gains():
    f, rows = rollout_function("circle", "proportional-ratio", "leader", t_f=0.3)
    g = ca.MX.sym("g", 1)
    y, _ = f(g)
    err = y[rows["path_error"], :]
    obj = ca.sumsqr(err)
    J = ca.Function("J", [g], [obj, ca.gradient(obj, g)])
    val, grad = (float(v) for v in J(2.0))
    eps = 1e-4
    fd = (float(J(2.0 + eps)[0]) - float(J(2.0 - eps)[0])) / (2 * eps)
    assert grad != 0.0 and grad == pytest.approx(fd, rel=1e-5)
    # the rollout is the simulation
    r = simulate("circle", "proportional-ratio", "leader", t_f=0.3, gains=[2.0])
    assert np.allclose(
        np.array(f(2.0)[0])[rows["path_error"], :].ravel(), r.path_error, atol=1e-14
    )


@pytest.mark.parametrize("mode", ["time", "path"])
def test_rollout_rows_and_final_state_are_as_documented(mode):
    """The rows are the logged signals (a time-indexed reference is an input, not a
    row), each column the log of a sample, and ``z_final`` the state one step past the
    last logged sample: the ``q`` of a run one sample longer."""
    f, rows = rollout_function("ellipse", "velocity-ratio", t_f=0.05, reference=mode)
    reference_rows = {"X_d", "dX_d", "q_d", "dq_d", "s_r"}
    assert reference_rows <= set(rows) if mode == "path" else not reference_rows & set(rows)
    g = get_controller("velocity-ratio").gain_vector(None)
    y, z_f = (np.array(v) for v in f(g))
    r = simulate("ellipse", "velocity-ratio", t_f=0.05, reference=mode)
    assert np.array_equal(y[rows["q"], :].T, r.q)
    longer = simulate("ellipse", "velocity-ratio", t_f=0.051, reference=mode)
    assert np.array_equal(z_f.ravel()[:2], longer.q[-1])


@pytest.mark.parametrize(
    "points",
    [
        [(0.30, -0.10), (0.40, -0.10)],  # y constant
        [(0.35, -0.20), (0.35, -0.05)],
    ],
)  # x constant
def test_path_indexed_run_on_a_line_with_a_constant_coordinate(points):
    """A constant coordinate makes dP/ds structurally zero there; the log stays dense.

    The compiled loop sized its log by the step's structural non-zeros and Python by the
    full size, so this run failed with "y must be C-contiguous float (34, >= N)".
    """
    from cobot_design.paths.curves import waypoint_spline

    line = waypoint_spline(np.array(points), t_f=4.0, name="line")
    runs = {
        b: simulate(line, "proportional-ratio", "pusher", reference="path", t_f=0.3, backend=b)
        for b in ("compiled", "vm")
    }
    assert runs["compiled"].metadata["backend"] == "compiled"
    for r in runs.values():
        assert r.status != "diverged" and r.t.size == 301
        const = 1 if points[0][1] == points[1][1] else 0
        assert np.all(r.dX_d[:, const] == 0.0)
        assert np.ptp(r.dX_d[:, 1 - const]) > 0 or np.any(r.dX_d[:, 1 - const] != 0)
    assert np.allclose(runs["compiled"].q, runs["vm"].q, atol=1e-12, rtol=0)


def test_a_vm_run_builds_no_chunk_longer_than_itself():
    """The VM runs whole chunks of one mapaccum: a 0.3 s run builds 301 steps, not 1000.

    (A 1000-step mapaccum of the path-indexed line above took 22 s to build; 301, 0.9 s.)
    """
    from cobot_design.simulation import prepare

    short = prepare("circle", "proportional-ratio", t_f=0.3, backend="vm")
    assert short.sim.chunk == short.n_samples == 301
    assert prepare("circle", "proportional-ratio", t_f=2.0, backend="vm").sim.chunk == 1000
    assert prepare("circle", "proportional-ratio", t_f=0.3).sim.chunk == 1000  # compiled


def _arc_spline():
    from cobot_design.paths.curves import waypoint_spline

    th = np.linspace(-0.5, 2.5, 20)
    return waypoint_spline(np.c_[0.3 + 0.1 * np.cos(th), -0.1 + 0.1 * np.sin(th)], t_f=1.0)


@pytest.mark.parametrize("reference", ["time", "path"])
@pytest.mark.parametrize("path", ["circle", "spline"])
def test_carried_curve_point_is_the_curve_at_the_progress(path, reference):
    """The state carries ``(P, P', P'')`` at ``s_h`` (and ``s_r``): the curve's own values."""
    from cobot_design.simulation import prepare

    curve = _arc_spline() if path == "spline" else path
    prep = prepare(curve, "velocity-ratio", t_f=1.0, reference=reference)
    sim = prep.sim
    assert set(sim.carried) == ({"P_h", "P_r"} if reference == "path" else {"P_h"})
    z, c, seq = prep.initial_vectors(None, "leader")
    for k in (0, 137, 640):  # the initial state, and after k samples of the loop
        zk = prep.advance(z, c, seq[:k])
        for block, progress in sim.carried.items():
            s = zk[sim.z[progress]][0]
            want = np.r_[prep.curve.P(s), prep.curve.dP(s), prep.curve.ddP(s)]
            np.testing.assert_allclose(zk[sim.z[block]], want, rtol=0, atol=1e-12)
    # the step with the curve point carried is the step that evaluates it: the logged
    # path error is the distance to the curve at the logged progress
    r = simulate(curve, "velocity-ratio", "leader", t_f=1.0, reference=reference)
    d = np.linalg.norm(r.X - prep.curve.P(r.progress), axis=1)
    np.testing.assert_allclose(r.path_error, d, rtol=0, atol=1e-13)


def _split_run(sim, z0, c, seq):
    """The loop run sample by sample as the board and the world: measure, control, plant."""
    xp, xc = sim.split_state(z0)
    c_dm = ca.DM(c)
    for row in seq:
        q_meas, _, dq, _ = sim.measure_function(xp, c_dm)
        u, xc, _ = sim.controller_function(q_meas, dq, xc, c_dm, row)
        xp, _ = sim.plant_function(xp, u, c_dm, row)
    return sim.join_state(np.asarray(xp).ravel(), np.asarray(xc).ravel())


@pytest.mark.parametrize(
    ("path", "reference", "links", "human"),
    [
        ("circle", "time", 2, "leader"),
        ("ellipse", "path", 2, "pusher"),
        ("generated:segment:7", "path", 2, "pusher"),
        ("ellipse", "time", 3, "leader"),
        ("ellipse", "path", 3, "leader"),
    ],
)
def test_controller_and_plant_halves_make_the_step(path, reference, links, human):
    from cobot_design.params import example_chain
    from cobot_design.simulation.run import prepare

    params = example_chain(3) if links == 3 else None
    prep = prepare(path, reference=reference, params=params, settings="prototype", t_f=0.3)
    sim = prep.sim
    z0, c, seq = prep.initial_vectors(human=human)
    z_split = _split_run(sim, z0, c, seq[:200])
    z_step = prep.advance(z0, c, seq[:200])
    assert np.max(np.abs(z_step - z0)) > 1e-4  # the arm and the controller moved
    np.testing.assert_allclose(z_split, z_step, rtol=0, atol=1e-12)
    # every block of the state belongs to exactly one half
    assert sim.xp.size + sim.xc.size == sim.z.size
    np.testing.assert_array_equal(sim.join_state(*sim.split_state(z0)), z0)


def test_a_path_indexed_reference_moves_forward_only():
    # derivations/velocity_ratio_startup.md, Eq. (S13): ds_r/dt is the forward part of the
    # measured motion. A leader on a loop whose start is nearly across the motion the
    # motor-stopped gear admits (a task of the development seed 7 of
    # benchmarks/bench_generalisation.py): with the signed ds_r/dt the law took the force
    # across the path for the direction and drove the arm round backwards (progress
    # -0.073 after 2 s); with the forward part it starts forward
    from cobot_design.tuning import Scenario

    sc = Scenario(
        "u94",
        "generated:loop:966028",
        human="noisy-leader",
        human_params={
            "damping": 38.458802953106655,
            "noise_std": 0.40085037267116097,
            "pace": 1.3145115677946275,
            "stiffness": 429.85874217213075,
        },
        sensing={"counts_per_rev": 16384, "cutoff_hz": 30.0},
        reference="path",
        params={
            "b1": 0.0010940311907403188,
            "b2": 0.0009405446405258333,
            "m1": 0.7004726327622983,
            "m2": 0.4228869793322515,
        },
        seed=1889241,
        t_f=2.0,
    )
    r = simulate(controller="velocity-ratio-no-omega-startup", **sc.simulate_kwargs())
    progress = np.asarray(r.progress)
    assert r.status == "ok"
    assert progress.min() > -0.005 and progress[-1] > 0.01, (progress.min(), progress[-1])


def test_path_error_has_finite_derivatives_on_the_path():
    # generated:arc:3 starts exactly on its curve (path error 0.0): norm_2's derivative
    # there is 0/0, and the tuner's forward sensitivities of every run on an arc were NaN
    # (`tune` failed at its sensitivity profile after the search: "dcost must be a finite
    # number, got nan"); with sqrt(|.|^2 + 1e-300) the derivative there is 0
    from cobot_design.simulation import prepare

    prep = prepare("generated:arc:3", settings="ideal", t_f=0.01)
    z0, c, seq = prep.initial_vectors(None, "none")
    sim = prep.sim
    z = ca.SX.sym("z", sim.z.size)
    _, y = sim.step(z, c, seq[0])
    e = y[sim.y["path_error"]]
    f = ca.Function("f", [z], [e, ca.jacobian(e, z)])
    value, jac = (np.array(a) for a in f(z0))
    assert value.item() <= 1e-150  # on the path (the case this test is about): 1e-300 ** 0.5
    assert np.isfinite(jac).all()
