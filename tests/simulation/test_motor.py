import casadi as ca
import control
import numpy as np
import pytest

from cobot_design.simulation import Motor, first_order_servo, simulate


def test_default_servo_is_first_order_10_ms():
    m = Motor()
    assert m.n_states == 1 and m.dc_gain == pytest.approx(1.0)
    assert np.allclose(np.linalg.eigvals(m.A), [-100.0])
    x, u = m.steady_state(3.0)
    assert (m.C @ x).item() == pytest.approx(3.0) and u == pytest.approx(3.0)


def test_user_servo_second_order():
    servo = control.tf([400.0], [1.0, 28.0, 400.0])  # 20 rad/s, zeta 0.7
    m = Motor(servo)
    assert m.n_states == 2 and m.dc_gain == pytest.approx(1.0)


@pytest.mark.parametrize(
    "servo, match",
    [
        (control.tf([1.0, 0.0], [1.0, 1.0]), "strictly proper"),
        (control.tf([1.0], [1.0, -1.0]), "stable"),
        (control.tf([1.0], [1.0, 1.0], 0.01), "continuous"),
        ("fast", "LTI"),
    ],
)
def test_bad_servo(servo, match):
    with pytest.raises(ValueError, match=match):
        Motor(servo)


def test_bad_limits():
    with pytest.raises(ValueError, match="speed_limit"):
        Motor(speed_limit=0.0)


def test_acceleration_limit_clips_dw():
    m = Motor(accel_limit=50.0)
    x, u, a = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("a")
    dx, dw, lim = m.derivative(x, u, a)
    f = ca.Function("f", [x, u, a], [dx, dw, lim])
    dx_, dw_, lim_ = (float(v) for v in f(0.0, 10.0, 50.0))  # requested 1000 rad/s^2
    assert dw_ == pytest.approx(50.0) and lim_ == 1.0
    dx_, dw_, lim_ = (float(v) for v in f(0.0, 0.1, 50.0))  # requested 10 rad/s^2
    assert dw_ == pytest.approx(10.0) and lim_ == 0.0


def test_motor_in_the_loop_follows_first_order_step():
    # prescribed constant command 1 rad/s from rest: w_s(t) = 1 - exp(-t / 10 ms).
    # RK4 with h = 0.1 ms: local error (h / 10 ms)^5 / 120 ~ 1e-12, 500 steps
    r = simulate(
        "circle", "prescribed-speed", "none", gains=[1.0, 0.0, 0.0], t_f=0.05, substeps=10
    )
    expected = 1 - np.exp(-r.t / 0.01)
    assert np.max(np.abs(r.w_s[:, 0] - expected)) < 1e-10
    assert r.status == "ok"


def test_acceleration_limit_in_the_loop_ramps_and_is_reported():
    r = simulate(
        "circle",
        "prescribed-speed",
        "none",
        gains=[1.0, 0.0, 0.0],
        t_f=0.05,
        motor=Motor(first_order_servo(), accel_limit=20.0),
    )
    # limited: w_s ramps at 20 rad/s^2 while 100 (1 - w) > 20
    k = r.t <= 0.03
    assert np.allclose(r.w_s[k, 0], 20.0 * r.t[k], atol=1e-12)
    assert r.status == "saturated" and "acceleration limit 20" in r.message


def test_speed_limit_is_reported():
    r = simulate("circle", "prescribed-speed", "none", gains=[0.0, 150.0, 2.0], t_f=0.5)
    assert r.status == "saturated" and "speed limit 100" in r.message
    assert np.max(np.abs(r.w_s_applied)) == pytest.approx(100.0)
    assert np.max(np.abs(r.w_s_cmd)) > 140


def test_time_constant_is_the_fastest_mode():
    assert Motor().time_constant == pytest.approx(0.01)
    second = control.tf([1.0], [5e-5, 0.015, 1.0])  # poles at -100 and -200 rad/s
    assert Motor(second).time_constant == pytest.approx(1 / 200)


@pytest.mark.parametrize(
    ("T_s", "substeps", "need"), [(10.0, 1, 1000), (0.02, 1, 2), (0.05, 2, 5)]
)
def test_sample_period_the_motor_cannot_follow_is_refused(T_s, substeps, need):
    """Issue 9 item 12: ``--T-s 10`` ran and "diverged"; it names T_s, tau and the bound."""
    with pytest.raises(
        ValueError,
        match=(
            rf"T_s = {T_s!r} s with substeps = {substeps} .* longer than the motor's time "
            rf"constant 0.01 s: .*bound T_s / substeps <= time constant\); use substeps >= "
            rf"{need}"
        ),
    ):
        Motor().check_step(T_s, substeps)
    with pytest.raises(ValueError, match=rf"T_s = {T_s!r} s with substeps = {substeps}"):
        simulate(
            "circle", "velocity-ratio", "leader", t_f=0.1, T_s=T_s, substeps=substeps, backend="vm"
        )


def test_steps_up_to_the_time_constant_are_accepted():
    Motor().check_step(0.01, 1)  # the stability CLI's largest swept T_s with the 10 ms servo
    Motor().check_step(0.02, 2)
    Motor(first_order_servo(2e-3)).check_step(1e-3, 1)
