import numpy as np
import pytest

from cobot_design.tuning import coordinate_search


def _quadratic_log(X):
    # minimum at (0.3, 20) on log scale, a linear coordinate with minimum at -2
    X = np.atleast_2d(X)
    return (np.log(X[:, 0] / 0.3)) ** 2 + (np.log(X[:, 1] / 20.0)) ** 2 + (X[:, 2] + 2) ** 2


def test_finds_minimum_of_separable_cost():
    res = coordinate_search(
        _quadratic_log,
        [1.0, 1.0, 0.0],
        [(1e-3, 10), (1e-2, 1e3), (-5, 5)],
        names=["a", "b", "c"],
        n_rounds=8,
        n_grid=9,
    )
    assert res.success
    assert res.fun < res.fun0
    np.testing.assert_allclose(res.x, [0.3, 20.0, -2.0], rtol=0.05, atol=0.05)
    assert res.nfev > 1 and res.history[-1][3] == pytest.approx(res.fun)


def test_inf_and_nan_costs_are_failures_not_crashes():
    def cost(X):
        c = _quadratic_log(X)
        c[X[:, 0] > 0.5] = np.nan  # "diverged" runs
        c[X[:, 1] > 100] = np.inf
        return c

    res = coordinate_search(cost, [0.4, 50.0, 0.0], [(1e-3, 10), (1e-2, 1e3), (-5, 5)])
    assert np.isfinite(res.fun) and res.x[0] <= 0.5 and res.x[1] <= 100


def test_never_worse_than_start():
    res = coordinate_search(_quadratic_log, [0.3, 20.0, -2.0], [(1e-3, 10), (1e-2, 1e3), (-5, 5)])
    assert res.fun == res.fun0 == pytest.approx(0.0)


def test_all_infinite_reports_failure():
    res = coordinate_search(lambda X: np.full(len(X), np.inf), [1.0], [(0.1, 10)])
    assert not res.success and "no gain vector" in res.message


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"x0": [np.nan], "bounds": [(0.1, 1)]}, r"x0\[x0\] must be finite"),
        ({"x0": [5.0], "bounds": [(0.1, 1)]}, "outside its bounds"),
        ({"x0": [0.5], "bounds": [(1, 0.1)]}, "low < high"),
        ({"x0": [0.5, 1], "bounds": [(0.1, 1)]}, "x0 has 2 gains"),
        ({"x0": [0.5], "bounds": [(0.1, 1)], "n_grid": 2}, "n_grid must be >= 3"),
        ({"x0": [0.5], "bounds": [(0.1, 1)], "n_grid": 10**9}, "n_grid must be >= 3 and <= 10000"),
        ({"x0": [0.5], "bounds": [(0.1, 1)], "shrink": 1.0}, "shrink must lie"),
        # a TypeError naming nothing ("'float' object cannot be interpreted as an integer")
        ({"x0": [0.5], "bounds": [(0.1, 1)], "n_grid": 3.5}, "n_grid must be a positive"),
        ({"x0": [0.5], "bounds": [(0.1, 1)], "n_rounds": 1.5}, "n_rounds must be a positive"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        coordinate_search(_quadratic_log, **kwargs)


def test_cost_with_wrong_length_is_an_error():
    # 7 log-spaced points around 0.5, the top three clipped to 1: 6 distinct values, the
    # centre (the current point, its cost known) not re-evaluated: 5 candidates
    with pytest.raises(ValueError, match="cost returned 1 values for 5"):
        coordinate_search(lambda X: np.zeros(1), [0.5], [(0.1, 1)], n_grid=7)


@pytest.mark.parametrize("centre", [0.5, 0.3, 1e-3, 7.7, 123.456, 0.1 + 0.2])
def test_the_centre_is_a_candidate_once(centre):
    """exp(log(c)) is a rounding off c for some c: the grid must not hold both."""
    from cobot_design.tuning.search import _grid

    for lo, hi, width in ((centre / 10, centre * 10, 1.5), (-centre, 2 * centre, 0.5)):
        vals = _grid(lo, hi, centre, width, 7)  # no point clipped: 7 distinct values
        assert np.count_nonzero(np.isclose(vals, centre, rtol=1e-9, atol=0)) == 1
        assert centre in vals and len(vals) == 7


def test_max_evals_is_spent_exactly_and_no_point_is_evaluated_twice():
    seen = []

    def cost(X):
        seen.extend(map(tuple, X))
        return _quadratic_log(X)

    x0, bounds = [0.4, 50.0, 0.0], [(1e-3, 10), (1e-2, 1e3), (-5, 5)]
    # one round is 6 + 6 + 4 new values (the linear grid clipped at +-5), the centre's
    # cost known: 30 evaluations are the start, a round and most of a second one
    res = coordinate_search(cost, x0, bounds, n_rounds=1, max_evals=30)
    assert res.nfev == len(seen) == 30 and res.nit == 2
    assert len(set(seen)) == len(seen)  # the current point is never simulated again
    short = coordinate_search(_quadratic_log, x0, bounds, n_rounds=5, max_evals=10)
    assert short.nfev == 10 and short.nit == 1  # rounds cut short by the cap
    with pytest.raises(ValueError, match="max_evals must be a positive integer, got 2.5"):
        coordinate_search(_quadratic_log, x0, bounds, max_evals=2.5)


@pytest.mark.parametrize("width", [float("nan"), -2.0, 0.0])
def test_a_width_that_makes_no_sense_is_refused(width):
    """width = nan reported success, width = -2 searched anyway."""
    with pytest.raises(ValueError, match="width must be"):
        coordinate_search(
            lambda X: np.sum(np.asarray(X) ** 2, axis=1),
            np.array([1.0]),
            [(0.1, 10.0)],
            n_rounds=1,
            width=width,
        )
