"""Properties every controller must have: finite everywhere, incremental, off at rest."""

import numpy as np
import pytest

from cobot_design.control import (
    CartesianBaseline,
    ClassicalController,
    DampedLeastSquaresBaseline,
    VelocityRatioController,
)
from cobot_design.control.registry import CONTROLLERS as REGISTERED
from cobot_design.control.registry import get_controller

from .conftest import evaluate, random_states

#: Registered controllers the feedback contract (off at rest, incremental on the
#: reference) does not describe, and why; every other one, a newly registered law
#: included, is tested without being listed. Finiteness holds for every one.
EXEMPT = {
    "hold-ratio": "a test stimulus: holds its transmission ratio whatever the error",
    "prescribed-speed": "a test stimulus: a prescribed motor speed, not a feedback law",
}
EVERY = [get_controller(name) for name in sorted(REGISTERED)]
CONTROLLERS = [c for c in EVERY if c.name not in EXEMPT]
IDS = [c.name for c in CONTROLLERS]


def test_every_exemption_names_a_registered_controller():
    assert set(EXEMPT) <= set(REGISTERED)


@pytest.mark.parametrize("controller", EVERY, ids=[c.name for c in EVERY])
def test_finite_for_10000_random_states_including_singular(controller, model):
    inputs = random_states(model, 10_000, seed=42)
    w = evaluate(controller, model, inputs)
    assert w.shape == (10_000, 1)
    assert np.all(np.isfinite(w)), f"{np.sum(~np.isfinite(w))} non-finite commands"


@pytest.mark.parametrize("controller", CONTROLLERS, ids=IDS)
def test_switched_off_when_human_does_not_move(controller, model):
    inputs = random_states(model, 2000, seed=3)
    inputs["dq"][:] = 0.0  # nobody pushes: joints at rest, errors arbitrary
    w = evaluate(controller, model, inputs)
    np.testing.assert_allclose(w, 0.0, atol=1e-12)


def _on_reference(model, q, dq):
    """Controller inputs with zero error: q = q_d, dq = dq_d, X = X_d, V = dX_d."""
    n = q.shape[0]
    X = np.array([model.forward_kinematics(x) for x in q])
    V = np.array([model.jacobian(x) @ v for x, v in zip(q, dq, strict=True)])
    w_s = np.random.default_rng(0).normal(0, 5, (n, 1))
    return dict(q=q, dq=dq, w_s=w_s, q_d=q, dq_d=dq, X_d=X, dX_d=V, t=np.zeros((n, 1)))


@pytest.mark.parametrize("controller", CONTROLLERS, ids=IDS)
def test_zero_error_returns_current_gear_speed(controller, model):
    """On the reference (q = q_d, dq = dq_d, V along T_d), the command is Eq. 4's alpha dq."""
    rng = np.random.default_rng(11)
    n = 500
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    q[:, 1] = rng.uniform(0.3, 2.8, n)  # away from singular poses
    dq = rng.normal(0, 1, (n, 2))
    w = evaluate(controller, model, _on_reference(model, q, dq))
    A, S = model.gear_matrix()
    expected = dq @ (A / S[0, 0]).T
    np.testing.assert_allclose(w, expected, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("controller", CONTROLLERS, ids=IDS)
def test_zero_error_returns_current_gear_speed_at_and_near_singular_poses(controller, model):
    """No correction, no change: also where J is (nearly) singular (velocity form, DESIGN 4.1).

    The Jacobian controllers apply their (regularised) inverse to the correction only,
    dtheta_c = dq + J^-1 (V_s - V), which is Eq. 3 wherever J is invertible; applied to
    the whole V_s the regularisation would scale the gear's own speed by
    det^2 / (det^2 + eps_J^2) (0 at det J = 0), and DLS would shrink it everywhere.
    """
    rng = np.random.default_rng(12)
    q2 = np.array([0.0, np.pi, -np.pi, 2 * np.pi, 1e-12, 1e-9, 1e-6, 1e-3, np.pi - 1e-7])
    n = q2.size * 20
    q = np.c_[rng.uniform(-np.pi, np.pi, n), np.repeat(q2, 20)]
    dq = rng.normal(0, 1, (n, 2))
    w = evaluate(controller, model, _on_reference(model, q, dq))
    A, S = model.gear_matrix()
    # tolerance: the inputs' rounding (~1e-16) is amplified by at most 1 / (2 eps_J) =
    # 5e8 where |det J| ~ eps_J; before the velocity form the error was O(1) rad/s
    np.testing.assert_allclose(w, dq @ (A / S[0, 0]).T, rtol=1e-8, atol=1e-6)


def test_dls_close_to_inverse_away_from_singularity(model):
    rng = np.random.default_rng(5)
    n = 200
    q = np.c_[rng.uniform(-np.pi, np.pi, n), rng.uniform(1.0, 2.0, n)]
    dq = rng.normal(0, 1, (n, 2))
    X = np.array([model.forward_kinematics(x) for x in q])
    V = np.array([model.jacobian(x) @ v for x, v in zip(q, dq, strict=True)])
    inputs = dict(
        q=q, dq=dq, w_s=np.zeros((n, 1)), q_d=q, dq_d=dq, X_d=X, dX_d=V, t=np.zeros((n, 1))
    )
    w_inv = evaluate(CartesianBaseline(), model, inputs)
    w_dls = evaluate(DampedLeastSquaresBaseline(mu=1e-4), model, inputs)
    np.testing.assert_allclose(w_dls, w_inv, rtol=1e-3, atol=1e-6)


@pytest.mark.parametrize("cls", [ClassicalController, CartesianBaseline])
def test_jacobian_controllers_blow_up_near_singularity_but_stay_finite(cls, model):
    """Approaching q2 = 0 the J^-1 command grows like 1/det J; at q2 = 0 it is finite."""
    ctrl = cls()
    q2 = np.array([1e-2, 1e-4, 1e-6, 0.0])
    n = q2.size
    q = np.c_[np.full(n, 0.2), q2]
    dq = np.tile([0.1, 0.05], (n, 1))
    X = np.array([model.forward_kinematics(x) for x in q])
    inputs = dict(
        q=q,
        dq=dq,
        w_s=np.zeros((n, 1)),
        q_d=q,
        dq_d=dq,
        X_d=X + [0.0, 0.01],
        dX_d=np.tile([0.0, 0.05], (n, 1)),
        t=np.zeros((n, 1)),
    )
    w = evaluate(ctrl, model, inputs).ravel()
    assert np.all(np.isfinite(w))
    assert abs(w[1]) > 10 * abs(w[0])


def test_velocity_ratio_consistent_sign_reduces_error(model):
    """The consistent form adds alpha K1 e_p: positive joint-1 error raises w_s."""
    ctrl = VelocityRatioController(use_omega=False)
    q = np.array([[0.2, 1.0]])
    dq = np.array([[0.5, 0.5]])
    base = dict(
        q=q,
        dq=dq,
        w_s=np.zeros((1, 1)),
        dq_d=dq,
        X_d=np.zeros((1, 2)),
        dX_d=np.zeros((1, 2)),
        t=np.zeros((1, 1)),
    )
    w0 = evaluate(ctrl, model, {**base, "q_d": q})[0, 0]
    w1 = evaluate(ctrl, model, {**base, "q_d": q + [0.1, 0.0]})[0, 0]
    A, S = model.gear_matrix()
    gate = 0.5 / (0.5 + ctrl.v_on**2)
    assert w1 - w0 == pytest.approx(gate * A[0, 0] / S[0, 0] * ctrl.gains[0] * 0.1, rel=1e-9)


def test_omega_is_paper_normalisation(model):
    """Omega = 1 - C_n with C_i = |dq_d,i / dq_i| normalised by the max (Eq. 9, 10)."""
    import casadi as ca

    ctrl = VelocityRatioController(eps=1e-9)
    dq, dq_d = np.array([0.4, -0.2]), np.array([0.2, 0.3])
    om = np.array(ctrl.omega(ca.DM(dq), ca.DM(dq_d))).ravel()
    C = np.abs(dq_d / dq)
    np.testing.assert_allclose(om, 1 - C / C.max(), rtol=1e-9)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: VelocityRatioController(form="printed"), "form must be"),
        (lambda: VelocityRatioController(eps=0.0), "eps must be positive"),
        (lambda: VelocityRatioController(v_on=np.nan), "v_on must be positive"),
        (lambda: VelocityRatioController(gains=[1, 2, 3]), "must have 4 entries"),
        (lambda: VelocityRatioController(gains=[1, 2, np.inf, 3]), "gain K21 .* finite"),
        (lambda: ClassicalController(gains={"G_X": 1.0}), "unknown gain 'G_X'"),
        (lambda: DampedLeastSquaresBaseline(mu=-1.0), "mu must be positive"),
        # issue 9 item 12: numpy turned the string "1" into the gain 1.0, silently
        (
            lambda: VelocityRatioController().gain_vector({"K11": "1"}),
            r"gain K11 of 'velocity-ratio' must be a real number, got '1'",
        ),
        (lambda: VelocityRatioController().gain_vector({"K12": True}), "gain K12 .* got True"),
        (lambda: VelocityRatioController().gain_vector(["1", "2", "3", "4"]), "must be numeric"),
        (lambda: VelocityRatioController(gains={"K21": None}), "gain K21 .* got None"),
        (  # was flattened into 4 gains, silently
            lambda: VelocityRatioController().gain_vector(np.ones((2, 2))),
            r"gains of 'velocity-ratio' must be one-dimensional .* got an array of shape \(2, 2\)",
        ),
    ],
)
def test_bad_settings_raise(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_velocity_ratio_as_printed_is_eq10_first_row(model):
    """form="as-printed": w_s = alpha dq - g [Omega (K1 e_p + K2 e_v)]_1, Eq. 10 literally
    (the printed A's first row gives Eq. 4's alpha dq; the correction enters unscaled)."""
    ctrl = VelocityRatioController(form="as-printed", use_omega=False)
    q = np.array([[0.2, 1.0]])
    dq = np.array([[0.5, 0.5]])
    base = dict(
        q=q,
        dq=dq,
        w_s=np.zeros((1, 1)),
        dq_d=dq,
        X_d=np.zeros((1, 2)),
        dX_d=np.zeros((1, 2)),
        t=np.zeros((1, 1)),
    )
    w0 = evaluate(ctrl, model, {**base, "q_d": q})[0, 0]
    w1 = evaluate(ctrl, model, {**base, "q_d": q + [0.1, 0.0]})[0, 0]
    w2 = evaluate(ctrl, model, {**base, "q_d": q + [0.0, 0.1]})[0, 0]
    gate = 0.5 / (0.5 + ctrl.v_on**2)
    A, S = model.gear_matrix()
    assert w0 == pytest.approx((dq @ (A / S[0, 0]).T).item(), rel=1e-12)
    assert w1 - w0 == pytest.approx(-gate * ctrl.gains[0] * 0.1, rel=1e-9)
    assert w2 == pytest.approx(w0, abs=1e-15)  # the second row has no actuator


@pytest.mark.parametrize(
    "command, memory, match",
    [
        (
            (1.0, 2.0, 3.0),
            (),
            r"law returns a command w_s_cmd of 3x1, expected N - 1 = 1 entries$",
        ),
        ((1.0,), (1.0,), r"law returns a memory_next of 1x1, expected n_memory = 0 entries$"),
    ],
)
def test_a_law_of_the_wrong_size_is_refused_naming_the_controller(command, memory, match):
    # a 3-vector command failed building the loop, a reshape assertion inside CasADi
    import casadi as ca

    from cobot_design.control import Controller
    from cobot_design.model import numeric_model
    from cobot_design.simulation import simulate

    class Wrong(Controller):
        name = "toy-wrong"
        gain_names = ("k",)
        gains = np.array([1.0])
        n_memory = 0
        runtime_params = True

        def law(self, model, io, gains, memory_):
            return ca.vertcat(*command), ca.vertcat(*memory)

    with pytest.raises(ValueError, match=r"^controller 'toy-wrong': " + match):
        simulate("circle", Wrong(), t_f=0.01, backend="vm")
    with pytest.raises(ValueError, match=r"^controller 'toy-wrong': " + match):
        Wrong().function(numeric_model())
