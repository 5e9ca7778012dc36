"""Controllers of N-link chains (N = 3, 4): finite everywhere, incremental, N = 2 unchanged."""

import casadi as ca
import numpy as np
import pytest

from cobot_design import numeric_model
from cobot_design.control import (
    CartesianBaseline,
    ClassicalController,
    DampedLeastSquaresBaseline,
    VelocityRatioController,
)
from cobot_design.control.classical import _regularised_inverse
from cobot_design.control.hold_ratio import HoldRatio
from cobot_design.control.registry import CONTROLLERS as REGISTERED
from cobot_design.control.registry import get_controller
from cobot_design.params import example_chain

from .conftest import evaluate

#: Every registered controller, a newly registered one included, without being listed.
NAMES = sorted(REGISTERED)


@pytest.fixture(scope="module", params=[3, 4], ids=["N3", "N4"])
def chain_model(request):
    return numeric_model(example_chain(request.param))


def chain_states(model, n, seed):
    """n random inputs of an N-link chain with collinear (stretched/folded) poses mixed in."""
    rng = np.random.default_rng(seed)
    N = model.n_links
    q = rng.uniform(-2 * np.pi, 2 * np.pi, (n, N))
    dq = rng.normal(0, 2, (n, N))
    q_d = q + rng.normal(0, 0.2, (n, N))
    dq_d = rng.normal(0, 2, (n, N))
    k = n // 8
    q[:k, 1:] = rng.choice([0.0, np.pi, -np.pi, 2 * np.pi], (k, N - 1))  # collinear: singular
    q[k : 2 * k, 1:] = 0.0  # stretched
    dq[k : 2 * k] = 0.0  # ... and at rest
    dq_d[2 * k : 3 * k] = 0.0
    dq[3 * k : 4 * k, 0] = 0.0
    q_d[4 * k : 5 * k, 1:] = 0.0  # desired pose stretched
    dq[5 * k : 6 * k] *= 1e6  # huge speeds
    X_d = np.array([model.forward_kinematics(x) for x in q_d[:: max(1, n // 200)]])
    X_d = np.repeat(X_d, max(1, n // 200), axis=0)[:n] + rng.normal(0, 0.01, (n, 2))
    dX_d = rng.normal(0, 0.05, (n, 2))
    dX_d[2 * k : 3 * k] = 0.0
    w_s = rng.normal(0, 5, (n, N - 1))
    return dict(q=q, dq=dq, w_s=w_s, q_d=q_d, dq_d=dq_d, X_d=X_d, dX_d=dX_d, t=np.zeros((n, 1)))


@pytest.mark.parametrize("name", NAMES)
def test_finite_for_10000_random_states_including_collinear_poses(name, chain_model):
    controller = get_controller(name, n_links=chain_model.n_links)
    inputs = chain_states(chain_model, 10_000, seed=7)
    w = evaluate(controller, chain_model, inputs)
    assert w.shape == (10_000, chain_model.n_gears)  # one command per gear
    assert np.all(np.isfinite(w)), f"{np.sum(~np.isfinite(w))} non-finite commands"


# not incremental, and why: hold-ratio holds w_s; prescribed-speed commands a given
# speed; classical's G_V tan(T_d - T) is not zero at V = dX_d unless T_d = T exactly,
# which its eps_v regularisation of the unit vectors does not give
NOT_INCREMENTAL = ("hold-ratio", "prescribed-speed", "classical")


@pytest.mark.parametrize("name", [n for n in NAMES if n not in NOT_INCREMENTAL])
def test_incremental_commands_the_gear_speed_at_zero_error(name, chain_model):
    """With the reference at the measured state, each gear's command is alpha dq (Eq. 4)."""
    controller = get_controller(name, n_links=chain_model.n_links)
    inputs = chain_states(chain_model, 500, seed=11)
    q, dq = inputs["q"], inputs["dq"]
    keep = np.all(np.abs(np.sin(q[:, 1:])) > 0.2, axis=1) & (np.abs(dq).max(axis=1) < 100)
    for k in ("q", "dq", "w_s", "q_d", "dq_d", "X_d", "dX_d", "t"):
        inputs[k] = inputs[k][keep]
    inputs["q_d"], inputs["dq_d"] = inputs["q"], inputs["dq"]
    inputs["X_d"] = np.array([chain_model.forward_kinematics(x) for x in inputs["q"]])
    inputs["dX_d"] = np.einsum(
        "kij,kj->ki", np.array([chain_model.jacobian(x) for x in inputs["q"]]), inputs["dq"]
    )
    w = evaluate(controller, chain_model, inputs)
    A, S = chain_model.gear_matrix()
    expected = inputs["dq"] @ np.linalg.solve(S, A).T
    if name == "cartesian" or name == "cartesian-dls":
        # |V| (T_d + k_R 0) = V up to eps_v: the correction V_s - V vanishes
        np.testing.assert_allclose(w, expected, rtol=1e-6, atol=1e-9)
    else:
        np.testing.assert_allclose(w, expected, rtol=1e-12, atol=1e-12)


def test_pseudo_inverse_is_the_moore_penrose_inverse_away_from_singularities(chain_model):
    rng = np.random.default_rng(0)
    Js = ca.SX.sym("J", 2, chain_model.n_links)
    f = ca.Function("pinv", [Js], [_regularised_inverse(Js, 1e-9)])
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, chain_model.n_links)
        J = chain_model.jacobian(q)
        if np.linalg.svd(J, compute_uv=False)[-1] < 0.02:
            continue
        np.testing.assert_allclose(np.array(f(J)), np.linalg.pinv(J), rtol=1e-9, atol=1e-12)
    stretched = chain_model.jacobian(np.r_[0.3, np.zeros(chain_model.n_links - 1)])
    assert np.all(np.isfinite(np.array(f(stretched))))


def test_sized_factories_lay_out_gains_per_joint():
    vr = get_controller("velocity-ratio", n_links=3)
    assert isinstance(vr, VelocityRatioController) and len(vr.gain_names) == 6
    assert get_controller("velocity-ratio-no-omega", n_links=4).use_omega is False
    two = get_controller("velocity-ratio")
    assert two.gain_names == ("K11", "K12", "K21", "K22")
    np.testing.assert_array_equal(two.gains, VelocityRatioController().gains)
    for name, cls in (
        ("hold-ratio", HoldRatio),
        ("classical", ClassicalController),
        ("cartesian", CartesianBaseline),
        ("cartesian-dls", DampedLeastSquaresBaseline),
    ):
        assert type(get_controller(name, n_links=3)) is cls  # one law for every N
