"""Blocked, threaded evaluation of a CasADi Function into numpy (``analysis._batched``).

Exact comparisons: every point is evaluated by the same Function, whether one call per
point, a serial map or a thread map, so the numbers are bitwise equal.
"""

import casadi as ca
import numpy as np
import pytest

from cobot_design.analysis._batched import dense, evaluate


@pytest.fixture(scope="module")
def fn():
    x, p, s = ca.SX.sym("x", 3), ca.SX.sym("p", 2), ca.SX.sym("s")
    y = ca.vertcat(ca.sin(x[0]) * p[0] + s, x[1] * x[2] - p[1])
    return ca.Function("f", [x, p, s], [y, ca.jacobian(y, x)])


@pytest.mark.parametrize("workers, block", [(1, 4096), (2, 4096), (2, 3), (1, 1)])
def test_rows_equal_one_call_per_point(fn, workers, block):
    # 7 distinct points: with block 3 the last block is padded (7 = 3 + 3 + 1)
    rng = np.random.default_rng(0)
    X, P, S = rng.normal(size=(7, 3)), rng.normal(size=(7, 2)), rng.normal(size=7)
    Y, J = evaluate({}, fn, [X, P, S], workers, block)
    for i in range(7):
        y, j = fn(X[i], P[i], S[i])
        np.testing.assert_array_equal(Y[i], np.asarray(y).ravel())
        np.testing.assert_array_equal(dense(J[i : i + 1], fn.sparsity_out(1))[0], np.asarray(j))


def test_map_is_built_once_per_block_and_workers(fn):
    cache: dict = {}
    X, P, S = np.ones((5, 3)), np.ones((5, 2)), np.ones(5)
    for _ in range(3):
        evaluate(cache, fn, [X, P, S], 2, 2)
    assert len(cache) == 1
    evaluate(cache, fn, [X, P, S], 1, 2)
    assert len(cache) == 2


def test_bad_input_shape(fn):
    with pytest.raises(ValueError, match="input 1 of f must be dense"):
        evaluate({}, fn, [np.ones((4, 3)), np.ones((4, 3)), np.ones(4)])
    empty = evaluate({}, fn, [np.ones((0, 3)), np.ones((0, 2)), np.ones(0)])
    assert [a.shape for a in empty] == [(0, 2), (0, fn.nnz_out(1))]
