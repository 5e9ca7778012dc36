"""Joint references of redundant chains: exact on the path, continuous, redundancy honoured."""

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from cobot_design import numeric_model
from cobot_design.params import example_chain
from cobot_design.paths.curves import from_experiment, parametric_curve
from cobot_design.paths.ik_chain import (
    chain_forward_kinematics,
    chain_joint_path,
    chain_workspace,
    project_to_point,
)


def _lengths(p):
    return np.array([link.length for link in p.links])


@pytest.fixture(scope="module")
def ellipse():
    return from_experiment("ellipse")


@pytest.mark.parametrize("n", [3, 4])
@pytest.mark.parametrize("redundancy", ["nominal", "manipulability"])
def test_references_reproduce_the_path_through_forward_kinematics(n, redundancy, ellipse):
    p = example_chain(n)
    jp = chain_joint_path(ellipse, p, redundancy=redundancy)
    s = np.linspace(ellipse.s0, ellipse.s1, 20001)
    q = jp.q(s)
    err = np.max(np.linalg.norm(chain_forward_kinematics(q, _lengths(p)) - ellipse.P(s), axis=1))
    assert err < 1e-9
    m = numeric_model(p)  # the derived model's forward kinematics agrees
    for i in range(0, s.size, 997):
        assert np.linalg.norm(m.forward_kinematics(q[i]) - ellipse.P(s[i])) < 1e-9
    # the time-indexed reference the simulation uses is the same function
    r = jp.time_indexed(np.linspace(0, ellipse.t_f, 501))
    assert (
        np.max(np.linalg.norm(chain_forward_kinematics(r["q_d"], _lengths(p)) - r["X_d"], axis=1))
        < 1e-9
    )
    # its velocity maps to the path velocity, J dq_d = dX_d (Eq. 3), away from the touch
    J = np.array([m.jacobian(x) for x in r["q_d"]])
    ok = np.abs(r["s"] - ellipse.s0 - 0.5 * (ellipse.s1 - ellipse.s0)) > 0.5
    dX = np.einsum("kij,kj->ki", J, r["dq_d"])
    assert np.max(np.abs(dX - r["dX_d"])[ok]) < 1e-6 * np.max(np.abs(r["dX_d"]))


@pytest.mark.parametrize("n", [3, 4])
def test_references_are_continuous(n, ellipse):
    jp = chain_joint_path(ellipse, example_chain(n))
    s = np.linspace(ellipse.s0, ellipse.s1, 40001)
    q = jp.q(s)
    step = np.max(np.abs(np.diff(q, axis=0)))
    assert step < 1e-3  # samples 5e-4 s apart: no jump anywhere
    assert step < 20 * np.max(np.abs(jp.dq_grid)) * (s[1] - s[0])


def test_closed_curve_reference_closes_up():
    c = from_experiment("circle")
    jp = chain_joint_path(c, example_chain(3))
    assert np.allclose(jp.q(c.s1), jp.q(c.s0), atol=1e-9)
    assert np.allclose(jp.q(c.s0 + 0.3 + (c.s1 - c.s0)), jp.q(c.s0 + 0.3), atol=1e-9)


def test_manipulability_resolution_keeps_manipulability_higher():
    c = from_experiment("circle")
    p = example_chain(3)
    m = numeric_model(p)
    s = np.linspace(c.s0, c.s1, 101)
    # an awkward nominal shape: bent mostly at the third joint
    nominal = chain_joint_path(c, p, redundancy="nominal", nominal=[0.0, 0.3, 2.0])
    best = chain_joint_path(c, p, redundancy="manipulability")

    def manip(jp):
        return np.array([m.manipulability_sq(x) for x in jp.q(s)])

    assert manip(best).mean() > 1.2 * manip(nominal).mean()
    assert np.all(manip(best) > manip(nominal))
    # and no other continuous posture family found by perturbing the optimum does better
    jp = chain_joint_path(c, p, redundancy="nominal", nominal=best.q(c.s0) + [0, 0.2, -0.2])
    assert manip(best).mean() >= manip(jp).mean()


def test_nominal_resolution_stays_near_the_nominal_shape():
    c = from_experiment("circle")
    p = example_chain(3)
    shape = np.array([0.0, 1.2, 0.9])
    near = chain_joint_path(c, p, redundancy="nominal", nominal=shape)
    other = chain_joint_path(c, p, redundancy="manipulability")
    s = np.linspace(c.s0, c.s1, 101)
    d_near = np.abs(near.q(s)[:, 1:] - shape[1:]).sum(axis=1).mean()
    d_other = np.abs(other.q(s)[:, 1:] - shape[1:]).sum(axis=1).mean()
    assert d_near < d_other


def test_elbow_selects_the_branch(ellipse):
    p = example_chain(3)
    up = chain_joint_path(ellipse, p)
    down = chain_joint_path(ellipse, p, elbow=-1)
    assert up.elbow == 1 and down.elbow == -1
    assert np.all(up.q_grid[0, 1:] > 0) and np.all(down.q_grid[0, 1:] < 0)
    # the branch holds along the path (away from the stretched pose at s = 10)
    away = np.abs(up.s_grid - 10.0) > 1.0
    assert np.all(up.q_grid[away, 1] > 0) and np.all(down.q_grid[away, 1] < 0)
    assert up.boundary_s == pytest.approx([10.0])


def test_unreachable_path_is_refused_naming_the_first_point():
    p = example_chain(3)
    r_out = chain_workspace(p)[1]
    # a line from inside to far outside the reach: first out where |X| = r_out
    c = parametric_curve(lambda s: ca.vertcat(0.1 + 0.8 * s, 0.05 + 0 * s), 0.0, 1.0, name="line")
    s_first = brentq(lambda s: np.hypot(0.1 + 0.8 * s, 0.05) - r_out, 0, 1)
    with pytest.raises(ValueError, match="first unreachable point at s = ") as e:
        chain_joint_path(c, p)
    s_said = float(str(e.value).split("first unreachable point at s = ")[1].split(":")[0])
    assert s_said == pytest.approx(s_first, abs=2e-3)
    assert "'line'" in str(e.value)


def test_bad_options_are_refused(ellipse):
    p = example_chain(3)
    with pytest.raises(ValueError, match="redundancy must be one of"):
        chain_joint_path(ellipse, p, redundancy="posture")
    with pytest.raises(ValueError, match="nodes must be"):
        chain_joint_path(ellipse, p, nodes=3)
    with pytest.raises(ValueError, match="q_start"):
        chain_joint_path(ellipse, p, q_start=[0.0, 1.0])
    with pytest.raises(ValueError, match="elbow"):
        chain_joint_path(ellipse, p, elbow=2)


def test_projection_reaches_the_stretched_pose():
    L = np.array([0.3, 0.2, 0.1])
    q = project_to_point(np.array([0.1, 0.2, -0.1]), np.array([0.6, 0.0]), L)
    assert np.linalg.norm(chain_forward_kinematics(q, L) - [0.6, 0.0]) < 1e-12
    assert np.allclose(q, 0.0, atol=1e-5)  # the only pose there: straight
