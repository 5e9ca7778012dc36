"""The on-board step (CasADi) is the simulator's controller half with the reference inside."""

import casadi as ca
import numpy as np
import pytest

from cobot_design.deploy import onboard_step
from cobot_design.params import example_chain
from cobot_design.paths.curves import waypoint_spline


def _waypoints(closed):
    th = np.linspace(0.0, 2 * np.pi, 11)[:-1]
    pts = np.c_[0.36 + 0.09 * np.cos(th), -0.15 + 0.07 * np.sin(2 * th) + 0.05 * np.sin(th)]
    return waypoint_spline(pts, t_f=5.0, closed=closed, name="wp")


CASES = [
    ("circle", "time", 2),
    ("ellipse", "path", 2),
    ("spline-closed", "path", 2),
    ("spline-open", "time", 3),
    ("ellipse", "path", 3),
]


def _path(name):
    return _waypoints(name == "spline-closed") if name.startswith("spline") else name


@pytest.mark.parametrize(("path", "reference", "links"), CASES)
def test_step_is_the_controller_function_with_its_reference(path, reference, links):
    params = example_chain(3) if links == 3 else None
    step = onboard_step(_path(path), "velocity-ratio", reference=reference, params=params, t_f=0.3)
    prep = step.prepared
    sim = prep.sim
    z0, c, seq = prep.initial_vectors()
    xp, xc = sim.split_state(z0)
    c_dm = ca.DM(c)
    q_meas0 = np.array(sim.measure_function(xp, c_dm)[0]).ravel()
    # the board's initialisation from the first reading is the simulator's initial state
    np.testing.assert_array_equal(np.array(step.init(q_meas0, prep.dq0)).ravel(), xc)
    np.testing.assert_array_equal(step.state0, xc)
    x = step.state0
    worst = 0.0
    for row in seq[:300]:
        q_meas, _, dq, _ = sim.measure_function(xp, c_dm)
        u, xc, _ = sim.controller_function(q_meas, dq, xc, c_dm, row)
        w, x = step.function(q_meas, row[0], x)
        worst = max(worst, float(np.max(np.abs(np.array(w) - np.array(u)))))
        worst = max(worst, float(np.max(np.abs(np.array(x) - np.array(xc)))))
        xp, _ = sim.plant_function(xp, u, c_dm, row)
    # path-indexed: the same graph, bit for bit; time-indexed: the reference computed on
    # board from t differs from the simulator's table by round-off (dq_d ~1e-11 rad/s)
    assert worst == 0.0 if reference == "path" else worst <= 1e-9
    assert step.function.name() == "velocity_ratio_step"
    assert step.state_size == sim.xc.size


def test_init_finds_the_nearest_point_from_any_reading():
    """Path-indexed: s_r of the first reading is Curve.nearest of its end effector."""
    step = onboard_step("ellipse", "velocity-ratio", reference="path", t_f=0.3)
    prep = step.prepared
    rng = np.random.default_rng(7)
    for s in rng.uniform(0.0, 20.0, 5):
        q = prep.jp.q(s) + rng.normal(0, 0.02, 2)
        x = np.array(step.init(q, np.zeros(2))).ravel()
        X = prep.model.forward_kinematics(q)
        assert x[step.state["s_r"]][0] == pytest.approx(prep.curve.nearest(X), abs=1e-12)


def test_ideal_velocity_sensing_takes_the_velocities():
    step = onboard_step("circle", "velocity-ratio", settings="ideal", reference="path", t_f=0.3)
    assert step.ideal_velocity
    assert step.function.name_in() == ["q_meas", "dq_meas", "t", "state"]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"chain_ik": "fast"}, "chain_ik must be 'exact' or 'table', got 'fast'"),
        ({"name": "my step"}, "name"),
        ({"gains": [1.0]}, "gains"),
    ],
)
def test_bad_options_are_refused_naming_them(kwargs, message):
    with pytest.raises(ValueError, match=message):
        onboard_step("circle", "velocity-ratio", t_f=0.1, backend="vm", **kwargs)


def test_the_step_needs_a_prepared_run():
    from cobot_design.deploy import onboard_step_for

    with pytest.raises(ValueError, match="prep must be a PreparedRun"):
        onboard_step_for("circle")
