import numpy as np
import pytest

from cobot_design import numeric_model


@pytest.fixture(scope="session")
def model():
    return numeric_model()


def random_states(model, n, seed):
    """n random controller inputs with exact singular poses, zero and huge velocities mixed in."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-2 * np.pi, 2 * np.pi, (n, 2))
    dq = rng.normal(0, 2, (n, 2))
    q_d = q + rng.normal(0, 0.2, (n, 2))
    dq_d = rng.normal(0, 2, (n, 2))
    k = n // 8
    q[:k, 1] = rng.choice([0.0, np.pi, -np.pi, 2 * np.pi], k)  # exact singular poses
    dq[k : 2 * k] = 0.0  # human at rest
    dq_d[2 * k : 3 * k] = 0.0  # desired at rest
    dq[3 * k : 4 * k, 0] = 0.0  # one joint at rest
    dq_d[4 * k : 5 * k] = 0.0
    dq[4 * k : 5 * k] = 0.0  # both at rest
    q_d[5 * k : 6 * k, 1] = 0.0  # desired pose singular
    dq[6 * k : 7 * k] *= 1e6  # huge speeds
    X_d = np.array([model.forward_kinematics(x) for x in q_d[:: max(1, n // 200)]])
    X_d = np.repeat(X_d, max(1, n // 200), axis=0)[:n] + rng.normal(0, 0.01, (n, 2))
    dX_d = rng.normal(0, 0.05, (n, 2))
    dX_d[2 * k : 3 * k] = 0.0
    w_s = rng.normal(0, 5, (n, 1))
    return dict(q=q, dq=dq, w_s=w_s, q_d=q_d, dq_d=dq_d, X_d=X_d, dX_d=dX_d, t=np.zeros((n, 1)))


def evaluate(controller, model, inputs):
    """Evaluate the controller Function on a batch (rows are samples) in one mapped call."""
    f = controller.function(model)
    n = inputs["q"].shape[0]
    F = f.map(n)
    args = {k: np.asarray(v, dtype=float).T for k, v in inputs.items()}
    args["gains"] = np.tile(controller.gains.reshape(-1, 1), (1, n))
    args["memory"] = np.zeros((controller.n_memory, n))
    return np.array(F(**args)["w_s_cmd"]).T
