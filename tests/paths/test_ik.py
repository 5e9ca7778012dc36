"""Closed-form inverse kinematics: one elbow sign per point."""

import numpy as np
import pytest

from cobot_design.paths.ik import inverse_kinematics, inverse_kinematics_rate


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


def _points(n, seed):
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.12, 0.53, n)  # inside the annulus 0.09 <= |X| <= 0.55 m, off its edge
    th = rng.uniform(-np.pi, np.pi, n)
    return np.c_[r * np.cos(th), r * np.sin(th)], rng.normal(0.0, 0.1, (n, 2))


@pytest.mark.parametrize("elbow", [1, -1])
def test_rate_is_the_jacobian_solve_of_eq_3(elbow):
    """``q' = J(q)^-1 X'`` with ``J`` from the model's forward kinematics (Eq. 3), and
    the angles those of :func:`inverse_kinematics`."""
    from cobot_design import numeric_model

    model = numeric_model()
    X, dX = _points(200, 5)
    q, ok = inverse_kinematics(X, elbow=elbow)
    q_r, dq, margin = inverse_kinematics_rate(X, dX, elbow=elbow)
    assert ok.all() and np.all(margin > 0.01)
    assert np.array_equal(q_r, q)  # the same angles, by the same operations
    expected = np.array(
        [np.linalg.solve(model.jacobian(a), b) for a, b in zip(q, dX, strict=True)]
    )
    # J^-1 has a condition number up to 1 / margin ~ 100 here: 1e-13 relative of 1e-2 rad
    assert np.max(np.abs(dq - expected) / (1e-3 + np.abs(expected))) <= 1e-11


def test_rate_is_the_derivative_of_the_map_within_the_central_differences_error():
    """Against ``(q(X + h X') - q(X - h X')) / 2 h`` of :func:`inverse_kinematics` itself.

    The central difference is off by ``h^2 q^(3) / 6``; halving the step quarters that,
    so ``|D(h) - q'| ~ |D(2h) - D(h)| / 3``: twice the step-halving difference (plus its
    round-off, 1e-16 rad over 2 h) bounds it.
    """
    X, dX = _points(300, 6)
    e = np.where(np.arange(300) % 2 == 0, 1, -1)

    def D(h):
        d = inverse_kinematics(X + h * dX, elbow=e)[0] - inverse_kinematics(X - h * dX, elbow=e)[0]
        return (np.mod(d + np.pi, 2 * np.pi) - np.pi) / (2 * h)  # across q1's wrap at pi

    _, dq, _ = inverse_kinematics_rate(X, dX, elbow=e)
    h = 1e-4
    D1, D2 = D(h), D(2 * h)
    assert np.all(np.abs(D1 - dq) <= 2 * np.abs(D2 - D1) + 1e-11)
    assert np.max(np.abs(D1 - dq)) > 1e-10  # the difference's truncation, not round-off


def test_rate_at_the_boundary_is_nan_and_bad_input_is_refused():
    X = np.array([[0.55, 0.0], [0.09, 0.0], [0.4, 0.1], [0.6, 0.0]])  # stretched, folded,
    q, dq, margin = inverse_kinematics_rate(X, np.full((4, 2), 0.1))  # inside, out of reach
    assert np.array_equal(q, inverse_kinematics(X)[0], equal_nan=True)
    assert np.all(np.isfinite(q[:3])) and np.all(np.isnan(q[3]))
    assert np.all(np.isnan(dq[[0, 1, 3]])) and np.all(np.isfinite(dq[2]))
    assert margin[:2] == pytest.approx([0.0, 0.0], abs=1e-15) and margin[2] > 0 > margin[3]
    X = X[:3]
    with pytest.raises(ValueError, match="X and dX must have the same shape"):
        inverse_kinematics_rate(X, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="elbow must be \\+1 or -1, got 2"):
        inverse_kinematics_rate(X, np.zeros((3, 2)), elbow=2)
    with pytest.raises(ValueError, match="dX"):
        inverse_kinematics_rate(X, np.array([[np.nan, 0.0]] * 3))
