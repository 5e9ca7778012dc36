"""The epigraph form of the gradient method's aggregates, on a synthetic surrogate.

No simulation: ``c_i(u)`` are quadratics and ``g_i(u)`` affine in ``u`` with exact
gradients, so the derivatives of the SLSQP callbacks must equal central differences to
their round-off (the functions are at most quadratic: no truncation error).
"""

import numpy as np
import pytest

from cobot_design.tuning import Requirements
from cobot_design.tuning._epigraph import Epigraph, cvar_k
from cobot_design.tuning.gradient import _penalised_aggregate

RNG = np.random.default_rng(7)
M, N = 5, 3  # scenarios, design variables
A = RNG.uniform(0.5, 2.0, (M, N))
B = RNG.normal(size=(M, N))
C0 = RNG.uniform(1.0, 3.0, M)
GA = RNG.normal(size=(M, N))
GB = RNG.normal(scale=0.3, size=M)


def surrogate(u):
    d = u[None, :] - 0.3
    c = C0 + (A * d**2).sum(axis=1) + (B * d).sum(axis=1)
    dc = 2 * A * d + B
    g = GA @ u + GB
    return c, dc, g, GA.copy()


def _epigraph(aggregate, alpha=0.4):
    return Epigraph(aggregate, alpha, N, M, surrogate)


def _central(f, v, h=1e-6):
    cols = []
    for j in range(v.size):
        vp, vm = v.copy(), v.copy()
        vp[j] += h
        vm[j] -= h
        cols.append((np.atleast_1d(f(vp)) - np.atleast_1d(f(vm))) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("aggregate", ["mean", "worst", "cvar"])
def test_objective_gradient_and_jacobian_are_the_derivatives(aggregate):
    epi = _epigraph(aggregate)
    v0, bounds = epi.start(np.array([0.2, 0.5, 0.9]))
    assert v0.size == len(bounds) == N + {"mean": 0, "worst": 1, "cvar": 1 + M}[aggregate]
    v = v0 + RNG.uniform(-0.05, 0.05, v0.size)  # off the start: no tight constraint
    f, grad = epi.objective(v)
    assert f == epi.objective(v)[0]
    np.testing.assert_allclose(grad, _central(lambda q: epi.objective(q)[0], v)[0], atol=1e-7)
    J = epi.jacobian(v)
    assert J.shape == (epi.constraints(v).size, v.size)
    np.testing.assert_allclose(J, _central(epi.constraints, v), atol=1e-7)


@pytest.mark.parametrize("aggregate", ["mean", "worst", "cvar"])
def test_start_is_feasible_tight_and_worth_the_aggregate(aggregate):
    alpha = 0.4  # k = 2 of 5 scenarios
    epi = _epigraph(aggregate, alpha)
    u0 = np.array([0.2, 0.5, 0.9])
    c, dc, g, _ = surrogate(u0)
    v0, bounds = epi.start(u0)
    assert epi.scale == 10 * np.abs(dc.mean(axis=0)).max()
    np.testing.assert_array_equal(v0[:N], u0)
    assert bounds[:N] == [(0.0, 1.0)] * N
    req = Requirements(aggregate=aggregate, cvar_alpha=alpha)
    # the epigraph objective at the start is the aggregate of the scaled costs
    assert epi.objective(v0)[0] == pytest.approx(req.aggregate_costs(c / epi.scale), rel=1e-14)
    cons = epi.constraints(v0)
    np.testing.assert_array_equal(cons[:M], -g)  # the motor constraints come first
    if aggregate != "mean":
        epi_part = cons[M:]
        assert epi_part.min() >= 0 and np.isclose(epi_part, 0.0, atol=1e-15).sum() >= 1
    if aggregate == "cvar":
        assert bounds[N:] == [(None, None)] + [(0.0, None)] * M
        assert np.all(v0[N + 1 :] >= 0)


@pytest.mark.parametrize("aggregate", ["mean", "worst", "cvar"])
def test_descent_value_is_the_requirements_aggregate_of_the_penalised_costs(aggregate):
    req = Requirements(aggregate=aggregate, cvar_alpha=0.4)
    u = np.array([0.1, 0.6, 0.4])
    c, _, g, _ = surrogate(u)
    assert np.any(g > 0) and np.any(g <= 0)  # the penalty acts on some scenarios only
    f, grad = _penalised_aggregate(surrogate, req, u)
    assert f == pytest.approx(req.aggregate_costs(req.penalised(c, g)), rel=1e-14)
    fd = _central(lambda q: _penalised_aggregate(surrogate, req, q)[0], u)[0]
    np.testing.assert_allclose(grad, fd, atol=1e-6)


def test_cvar_k_is_the_requirements_count():
    # 0.14 * 50 = 7.000000000000001 in floating point: still k = 7
    cases = ((0.2, 5, 1), (0.4, 5, 2), (0.2, 64, 13), (1.0, 7, 7), (0.14, 50, 7), (0.01, 3, 1))
    for alpha, m, k in cases:
        assert cvar_k(alpha, m) == k
        costs = np.arange(m, dtype=float)  # the mean of the k largest
        agg = Requirements(aggregate="cvar", cvar_alpha=alpha).aggregate_costs(costs)
        assert agg == costs[-k:].mean()
