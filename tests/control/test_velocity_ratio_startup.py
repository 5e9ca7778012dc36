"""The start-up option of the velocity-ratio law (derivations/velocity_ratio_startup.md)."""

import numpy as np
import pytest

import cobot_design as cd
from cobot_design import numeric_model
from cobot_design.control import VelocityRatioController
from cobot_design.control.registry import get_controller
from cobot_design.params import example_chain
from cobot_design.paths.curves import waypoint_spline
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
