"""The sensitivity figure draws only slopes of the function it plots (issue 23 item 6)."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

from cobot_design.tuning.cost_profile import CostProfiles, plot_cost_profiles, profile_slope


def _profiles(kind: str, slopes) -> CostProfiles:
    k = np.geomspace(0.5, 2.0, 7)  # log-scaled K11 around 1
    t = np.linspace(0.0, 1.0, 7)  # linear K21 around 0.5
    return CostProfiles(
        names=("K11", "K21"),
        scales=("log", "linear"),
        x=np.array([1.0, 0.5]),
        fun=3.0,
        values=[k, t],
        costs=[3.0 + 2.0 * np.log(k), 3.0 + (t - 0.5) ** 2],
        slopes=np.asarray(slopes, dtype=float),
        gradient_kind=kind,
        n_simulations=15,
    )


def test_the_profiles_own_slope_is_its_central_difference():
    p = _profiles("fd", [2.0, 0.0])
    assert profile_slope(p, 0) == pytest.approx(2.0)  # d f / d ln K11
    assert profile_slope(p, 1) == pytest.approx(0.0, abs=1e-12)


def test_an_ad_slope_of_the_surrogate_is_written_not_drawn_over_the_objective():
    # the surrogate's slope drawn as the objective's tangent was a near-vertical line
    fig = plot_cost_profiles(_profiles("ad", [400.0, -900.0]))
    for ax in fig.axes:
        labels = [ln.get_label() for ln in ax.get_lines()]
        assert labels == ["training objective", "design"], labels
        assert "AD of the smooth surrogate" in ax.get_title(loc="left")
        assert ax.get_xlabel() and "(mm-equivalent)" in ax.get_ylabel()
    assert "400" in fig.axes[0].get_title(loc="left")
    plt.close(fig)


def test_a_finite_difference_slope_is_a_short_tangent_inside_the_axes():
    fig = plot_cost_profiles(_profiles("fd", [2.0, 0.0]))
    ax = fig.axes[0]
    (tangent,) = [ln for ln in ax.get_lines() if ln.get_label() == "finite-difference slope"]
    x, y = (np.asarray(v, dtype=float) for v in tangent.get_data())
    assert np.ptp(np.log(x)) < 0.5 * np.log(4.0)  # a short piece through the design
    assert np.allclose(np.diff(y) / np.diff(np.log(x)), 2.0)
    y0, y1 = ax.get_ylim()
    assert y0 <= y.min() and y.max() <= y1
    plt.close(fig)


def test_every_axis_is_readable_a_log_axis_within_a_decade_and_a_flat_objective():
    # K21 over 0.05-0.5 had no tick label at all (the minor labels were switched off),
    # and an objective varying in its fifth digit was drawn as offsets from "+1.133e2"
    k = np.geomspace(0.05, 0.5, 7)
    p = CostProfiles(
        names=("K21",),
        scales=("log",),
        x=np.array([0.2]),
        fun=113.381,
        values=[k],
        costs=[113.381 + 1e-3 * np.log(k / 0.2) ** 2],
        slopes=np.array([0.0]),
        gradient_kind="ad",
        n_simulations=7,
    )
    fig = plot_cost_profiles(p)
    fig.canvas.draw()
    ax = fig.axes[0]
    lo, hi = ax.get_xlim()
    shown = [
        t.get_text()
        for t in [*ax.get_xticklabels(), *ax.get_xticklabels(minor=True)]
        if t.get_text() and lo <= t.get_position()[0] <= hi
    ]
    assert len(shown) >= 2, shown
    assert ax.yaxis.get_offset_text().get_text() == ""
    assert any(t.get_text().startswith("113.38") for t in ax.get_yticklabels())
    plt.close(fig)


@pytest.mark.parametrize("span", [(0.15, 2.0), (0.005, 0.12), (0.5, 20.0)])
def test_log_axis_labels_are_plain_numbers_not_powers_beside_them(span):
    """K22 over 0.15-2 read "0.2", "0.5", "$10^0$", "2": two notations on one axis."""
    k = np.geomspace(*span, 7)
    p = CostProfiles(
        names=("K22",),
        scales=("log",),
        x=np.array([k[3]]),
        fun=3.0,
        values=[k],
        costs=[3.0 + np.log(k / k[3]) ** 2],
        slopes=np.array([0.0]),
        gradient_kind="ad",
        n_simulations=7,
    )
    fig = plot_cost_profiles(p)
    fig.canvas.draw()
    ax = fig.axes[0]
    lo, hi = ax.get_xlim()
    shown = {
        t.get_text(): t.get_position()[0]
        for t in [*ax.get_xticklabels(), *ax.get_xticklabels(minor=True)]
        if t.get_text() and lo <= t.get_position()[0] <= hi
    }
    assert len(shown) >= 2, shown
    for text, value in shown.items():  # each label is the number at its tick
        assert float(text) == pytest.approx(value), (text, value)
    plt.close(fig)


class _NanAD:
    """A thread engine whose AD results (gradient tasks) carry a NaN derivative."""

    def __init__(self):
        from cobot_design.tuning import ThreadEngine

        self.inner = ThreadEngine(1)
        self.workers = 1

    def map(self, fn, items):
        if items and "mode" in items[0]:
            d = len(items[0]["x"])
            nan = {"n": 10, "n_done": 10, "progress": 1.0, "cost": 1.0, "constraint": 0.0}
            return [{**nan, "dcost": [math.nan] * d, "dconstraint": [0.0] * d} for _ in items]
        return self.inner.map(fn, items)

    def close(self):
        self.inner.close()


def test_a_nan_ad_derivative_gives_the_sweeps_slopes_under_auto_and_an_error_under_ad():
    # the shipped example's racing result hit one: tune exited 2 after its whole search
    from cobot_design.tuning import (
        Requirements,
        Scenario,
        ScenarioSet,
        TuningProblem,
        gain_variables,
    )
    from cobot_design.tuning.cost_profile import cost_profiles

    train = ScenarioSet([Scenario("t", "circle", human="noisy-leader", t_f=0.5)])
    req = Requirements(w_uncovered=0.0, w_incomplete=0.0)
    problem = TuningProblem(
        "velocity-ratio",
        gain_variables(("K11", "K21"), [0.0752, 0.005], [(1e-3, 20.0), (1e-4, 2.0)]),
        train,
        requirements=req,
    )
    eng = _NanAD()
    try:
        prof = cost_profiles(problem, problem.x0, n_points=3, engine=eng)
        assert prof.gradient_kind == "fd"
        assert [prof.slopes[i] for i in range(2)] == [profile_slope(prof, i) for i in range(2)]
        with pytest.raises(ValueError, match="dcost must be a finite number"):
            cost_profiles(problem, problem.x0, n_points=3, engine=eng, gradient="ad")
    finally:
        eng.close()


class _OneBlownUp:
    """A thread engine whose first gradient task's derivative blew up (uninformative)."""

    def __init__(self):
        from cobot_design.tuning import ThreadEngine

        self.inner = ThreadEngine(1)
        self.workers = 1

    def map(self, fn, items):
        if items and "mode" in items[0]:
            assert all(t.get("check") is True for t in items)  # the check is asked for
            base = {"n": 10, "n_done": 10, "progress": 1.0, "cost": 1.0, "constraint": 0.0}
            return [
                {**base, "dcost": [5e9, -5e9], "dconstraint": [0.0, 0.0], "informative": False},
                {**base, "dcost": [2.0, -3.0], "dconstraint": [0.0, 0.0], "informative": True},
            ]
        return self.inner.map(fn, items)

    def close(self):
        self.inner.close()


def test_an_uninformative_ad_gradient_is_left_out_and_counted():
    # derivations/smooth_run_cost.md section 10: one scenario's 1e9 swamped the figure
    from cobot_design.tuning import (
        Requirements,
        Scenario,
        ScenarioSet,
        TuningProblem,
        gain_variables,
    )
    from cobot_design.tuning.cost_profile import cost_profiles

    train = ScenarioSet(
        [
            Scenario(n, "circle", human="noisy-leader", t_f=0.5, seed=s)
            for n, s in (("a", 1), ("b", 2))
        ]
    )
    req = Requirements(w_uncovered=0.0, w_incomplete=0.0, aggregate="mean")
    problem = TuningProblem(
        "velocity-ratio",
        gain_variables(("K11", "K21"), [0.0752, 0.005], [(1e-3, 20.0), (1e-4, 2.0)]),
        train,
        requirements=req,
    )
    eng = _OneBlownUp()
    try:
        prof = cost_profiles(problem, problem.x0, n_points=3, engine=eng, gradient="ad")
    finally:
        eng.close()
    assert prof.gradient_kind == "ad"
    assert (prof.ad_excluded, prof.ad_scenarios) == (1, 2)
    np.testing.assert_allclose(prof.slopes, np.array([2.0, -3.0]) * problem.x0)  # per ln K
    assert prof.to_dict()["ad_excluded"] == 1
    fig = plot_cost_profiles(prof)
    assert "AD leaves out 1 of 2 scenarios" in fig.axes[0].get_title(loc="left")
    plt.close(fig)
