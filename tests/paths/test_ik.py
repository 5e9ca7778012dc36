"""Closed-form inverse kinematics: one elbow sign per point."""

import numpy as np
import pytest

from cobot_design.paths.ik import inverse_kinematics


def test_one_elbow_per_point_equals_each_branch_solved_alone():
    rng = np.random.default_rng(3)
    r = rng.uniform(0.05, 0.55, 500)
    th = rng.uniform(-np.pi, np.pi, 500)
    X = np.c_[r * np.cos(th), r * np.sin(th)]
    X[:5] = [[0.7, 0.0], [0.0, 0.0], [0.6, 0.0], [0.3, 0.4], [0.1, 0.0]]  # some unreachable
    elbow = np.where(rng.uniform(size=500) > 0.5, 1.0, -1.0)
    q, ok = inverse_kinematics(X, elbow=elbow)
    q_p, ok_p = inverse_kinematics(X, elbow=1)
    q_m, _ = inverse_kinematics(X, elbow=-1)
    assert np.array_equal(ok, ok_p) and not ok.all()
    expected = np.where(elbow[:, None] > 0, q_p, q_m)
    assert np.array_equal(q, expected, equal_nan=True)
    # every point reachable: the unmasked route gives the same numbers
    q_all, _ = inverse_kinematics(X[ok], elbow=elbow[ok])
    assert np.array_equal(q_all, expected[ok])


def test_bad_elbows_are_refused_naming_the_value():
    X = np.array([[0.4, 0.1], [0.3, -0.2]])
    with pytest.raises(ValueError, match="elbow must be \\+1 or -1 at every point, got 0.0"):
        inverse_kinematics(X, elbow=np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="one per point"):
        inverse_kinematics(X, elbow=np.array([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="elbow must be \\+1 or -1, got 2"):
        inverse_kinematics(X, elbow=2)
