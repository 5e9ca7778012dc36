"""Linear analysis of the sampled loop of a three-link chain (two gears, two motors).

Same criteria as tests/analysis/test_linear.py: Jacobians equal central finite
differences of the step to 1e-6, and each gear's invariant is masked as structural.
"""

import casadi as ca
import numpy as np
import pytest

from cobot_design.analysis.linear import linearise_loop
from cobot_design.params import example_chain
from cobot_design.simulation import simulate
from cobot_design.simulation.human import get_human
from cobot_design.simulation.run import prepare

from .test_linear import _fd_jacobian

SETTINGS = {"t_f": 1.0, "backend": "vm", "params": example_chain(3), "settings": "ideal"}


@pytest.fixture(scope="module")
def lin3():
    return linearise_loop("ellipse", "velocity-ratio", times=[0.3, 0.6], **SETTINGS)


def test_jacobians_of_a_three_link_loop_match_finite_differences(lin3):
    prep = prepare("ellipse", "velocity-ratio", **SETTINGS)
    sim = prep.sim
    z0, c, _ = prep.initial_vectors(None, get_human("leader"))
    i = lin3.t.size - 1
    k = int(lin3.k[i])
    zs, _ = sim.step.mapaccum(k)(z0, ca.repmat(ca.DM(c), 1, k), prep.seq_ref[:k].T)
    zk = np.asarray(zs[:, -1]).ravel()
    seq = prep.seq_ref[k].copy()

    def f_z(z):
        # the carried curve points follow the progresses (Simulator.carried)
        return np.asarray(sim.step(sim.fill_carried(z, c), c, seq)[0]).ravel()

    def f_u(u):
        s = seq.copy()
        s[sim.seq["noise"]] = u
        return np.asarray(sim.step(zk, c, s)[0]).ravel()

    np.testing.assert_allclose(lin3.A[i], _fd_jacobian(f_z, zk), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(
        lin3.B[i], _fd_jacobian(f_u, seq[sim.seq["noise"]]), rtol=1e-6, atol=1e-6
    )
    r = simulate("ellipse", "velocity-ratio", "leader", **SETTINGS)
    np.testing.assert_allclose(lin3.X, r.X[lin3.k], rtol=0, atol=1e-12)


def test_every_gear_invariant_is_structural(lin3):
    gears = [s for s in lin3.structural if s["state"].startswith("A dq - S w_s")]
    assert [s["state"] for s in gears] == ["A dq - S w_s[0]", "A dq - S w_s[1]"]
    assert all(s["eigenvalue"] == 1.0 for s in gears)
    assert lin3.A_r.shape[1] == lin3.keep.size - 2  # one constraint direction per gear
    assert np.allclose(lin3.V.T @ lin3.V, np.eye(lin3.V.shape[1]), atol=1e-12)
    assert np.all(np.isfinite(lin3.eigenvalues))
