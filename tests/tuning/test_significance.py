"""The paired bootstrap that decides whether a candidate beats the start."""

import numpy as np
import pytest

from cobot_design.tuning import Requirements
from cobot_design.tuning.significance import improvement_p_value


def _mean(c):
    return np.asarray(c).mean(axis=-1)


def test_a_uniformly_better_design_has_p_zero_and_an_equal_one_p_one():
    r = np.linspace(1.0, 5.0, 12)
    assert improvement_p_value(r - 0.1, r, _mean) == 0.0
    assert improvement_p_value(r, r, _mean) == 1.0  # ties count as not better
    assert improvement_p_value(r + 0.1, r, _mean) == 1.0


def test_p_matches_the_known_sampling_distribution_of_a_mean_difference():
    # differences d_j = +-1 with 8 of 12 favourable: p ~ P(bootstrap mean of d >= 0)
    d = np.array([-1.0] * 8 + [1.0] * 4)
    r = np.full(12, 10.0)
    p = improvement_p_value(r + d, r, _mean, n_boot=20000, seed=3)
    # the number of favourable draws in 12 is Binomial(12, 2/3); not better when <= 6
    from math import comb

    exact = sum(comb(12, k) * (2 / 3) ** k * (1 / 3) ** (12 - k) for k in range(0, 7))
    assert abs(p - exact) < 0.01
    # the same seed, the same resamples
    assert improvement_p_value(r + d, r, _mean, n_boot=500, seed=3) == improvement_p_value(
        r + d, r, _mean, n_boot=500, seed=3
    )


def test_the_cvar_aggregate_is_resampled_as_a_whole():
    req = Requirements()  # CVaR of the worst quarter
    r = np.array([10.0, 10.0, 1, 1, 1, 1, 1, 1, 1, 1])
    c = np.array([1.0, 1.0, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5])
    assert req.aggregate_costs(c) < req.aggregate_costs(r)
    p = improvement_p_value(c, r, req.aggregate_costs)
    assert 0.05 < p < 0.5


def test_bad_inputs_are_refused():
    r = np.ones(3)
    with pytest.raises(ValueError, match="1-D of one non-zero length"):
        improvement_p_value(np.ones(4), r, _mean)
    with pytest.raises(ValueError, match="1-D of one non-zero length"):
        improvement_p_value(np.ones(0), np.ones(0), _mean)
    with pytest.raises(ValueError, match="finite"):
        improvement_p_value(np.array([1.0, np.nan, 1.0]), r, _mean)
    with pytest.raises(ValueError, match="n_boot"):
        improvement_p_value(r, r, _mean, n_boot=0)
