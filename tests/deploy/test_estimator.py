"""The board's velocity estimator vs independent references, in CasADi and compiled C.

Each check computes the same estimate two ways: the recurrence
``y_k = a y_{k-1} + (1 - a) v_k`` (first-order filter, ``a = exp(-2 pi f_c T_s)``),
python-control's response of the discretised filter (second order), and the
simulation's own closed loop (the exported estimator and controller replay a simulated
run's encoder readings). Tolerance ``|c - b| <= 1e-12 max(1, |b|)`` throughout.
"""

import control
import numpy as np
import pytest

from cobot_design import numeric_model
from cobot_design.deploy import (
    estimator_state_size,
    export_controller_c,
    velocity_estimator_function,
    velocity_estimator_init,
)
from cobot_design.simulation import Sensors, simulate
from tests.codegen._clib import CLib, _compile, needs_cc

RTOL = 1e-12
T_S = 1e-3


def _assert_close(got, want, what):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, what
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert np.all(err <= RTOL), f"{what}: max scaled error {err.max():.3g}"


def _readings(n, seed, resolution=2 * np.pi / 16384):
    """Quantised angles of a random walk: what the encoders give the board."""
    rng = np.random.default_rng(seed)
    dq = np.cumsum(rng.normal(0, 0.05, (n, 2)), axis=0)
    q = np.array([-1.2675, -4.5396]) + np.cumsum(dq, axis=0) * T_S
    return resolution * np.floor(q / resolution + 0.5)


def _run(f, q, state):
    out = []
    for qk in q:
        dq, state = (np.array(v).ravel() for v in f(qk, state))
        out.append(dq)
    return np.array(out), state


def test_first_order_matches_the_recurrence():
    sensors = Sensors.encoder(16384, 30.0)
    f = velocity_estimator_function(sensors, T_S)
    init = velocity_estimator_init(sensors, T_S)
    q = _readings(1000, 1)
    dq0 = np.array([0.2, -0.4])
    got, _ = _run(f, q[1:], np.array(init(q[0], dq0)).ravel())
    a = np.exp(-2 * np.pi * 30.0 * T_S)
    y, want = dq0.copy(), []
    for k in range(1, len(q)):
        y = a * y + (1 - a) * (q[k] - q[k - 1]) / T_S
        want.append(y)
    _assert_close(got, np.array(want), "first-order estimator vs recurrence")
    assert estimator_state_size(sensors) == 4 == f.numel_in("state")


def test_raw_difference_without_filter():
    f = velocity_estimator_function(Sensors(velocity="difference"), T_S)
    q = _readings(50, 2)
    got, _ = _run(f, q[1:], q[0])
    _assert_close(got, np.diff(q, axis=0) / T_S, "raw difference")


def test_second_order_filter_matches_python_control():
    w, zeta = 2 * np.pi * 40.0, 0.7
    lti = control.tf([w * w], [1.0, 2 * zeta * w, w * w])
    sensors = Sensors(counts_per_rev=16384, velocity="difference", filter=lti)
    f = velocity_estimator_function(sensors, T_S)
    init = velocity_estimator_init(sensors, T_S)
    q = _readings(400, 3)
    got, _ = _run(f, q[1:], np.array(init(q[0], np.zeros(2))).ravel())
    # the sampled filter's response to the differences (state updated before the read)
    d = control.c2d(control.ss(lti), T_S, method="zoh")
    v = np.diff(q, axis=0) / T_S
    for j in range(2):
        x, ys = np.zeros(d.nstates), []
        for vk in v[:, j]:
            x = d.A @ x + d.B[:, 0] * vk
            ys.append((d.C @ x)[0])
        _assert_close(got[:, j], np.array(ys), f"second-order estimator, joint {j + 1}")


def test_rejects_ideal_velocity_and_bad_period():
    with pytest.raises(ValueError, match="no velocity estimator"):
        velocity_estimator_function(Sensors.ideal(), T_S)
    with pytest.raises(ValueError, match="T_s"):
        velocity_estimator_function(Sensors.encoder(), -1.0)


@needs_cc
def test_c_estimator_matches_casadi_over_1000_samples(tmp_path):
    out = export_controller_c("velocity-ratio", tmp_path / "o", example=False)
    lib = CLib(_compile(out, tmp_path), out)
    f = out.casadi_functions["velocity_ratio_estimator"]
    q = _readings(1000, 4)
    state0 = lib("velocity_ratio_estimator_init", q[0], np.array([0.3, -0.5]))[0]
    _assert_close(
        state0,
        np.array(out.casadi_functions["velocity_ratio_estimator_init"](q[0], [0.3, -0.5])).ravel(),
        "init",
    )
    want, _ = _run(f, q[1:], state0)
    state, got = state0, []
    for qk in q[1:]:
        dq, state = lib("velocity_ratio_estimator", qk, state)
        got.append(dq)
    _assert_close(np.array(got), want, "C estimator vs CasADi")


@needs_cc
def test_board_loop_in_c_reproduces_the_simulated_controller(tmp_path):
    """Feed a simulated run's encoder readings through the exported C: same dq, same w_s."""
    sensors = Sensors.encoder(16384, 30.0)
    res = simulate(
        "circle", "velocity-ratio", "leader", sensors=sensors, T_s=T_S, t_f=3.0, backend="vm"
    )
    n = min(len(res.t), 300)
    out = export_controller_c(
        "velocity-ratio", tmp_path / "o", sensors=sensors, T_s=T_S, example=False
    )
    lib = CLib(_compile(out, tmp_path), out)
    model = numeric_model()
    A, S = model.gear_matrix()
    state = lib("velocity_ratio_estimator_init", res.q_meas[0], res.dq[0])[0]
    w_s = np.linalg.solve(S, A @ res.dq[0])
    dq_hat, w_cmd = [], []
    for k in range(n):
        dq, state = lib("velocity_ratio_estimator", res.q_meas[k], state)
        u = lib(
            "velocity_ratio_controller",
            res.q_meas[k],
            dq,
            w_s,
            res.q_d[k],
            res.dq_d[k],
            res.X_d[k],
            res.dX_d[k],
            [res.t[k]],
            np.zeros(0),
        )[0]
        dq_hat.append(dq)
        w_cmd.append(u)
        w_s = res.w_s_applied[k]  # held: the simulation's clipped command
    _assert_close(np.array(dq_hat), res.dq_meas[:n], "C estimator vs simulation")
    _assert_close(np.array(w_cmd), res.w_s_cmd[:n], "C controller vs simulation")
    assert np.ptp(res.dq_meas[:n]) > 0.01  # the arm moved: a non-trivial replay
