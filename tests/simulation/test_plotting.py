"""Figures of a result: a long run is drawn decimated, its peaks kept."""

import numpy as np
import pytest

pytest.importorskip("matplotlib")
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cobot_design.simulation import simulate  # noqa: E402
from cobot_design.simulation.plotting import (  # noqa: E402
    MAX_PLOT_POINTS,
    plot_motor,
    plot_residual,
    plot_result,
    plot_samples,
)


@pytest.fixture(scope="module")
def result():
    return simulate("circle", "velocity-ratio", t_f=6.0)  # 6001 samples


def test_a_short_run_is_drawn_whole(result):
    assert plot_samples(result, "w_s", max_points=len(result.t)) is result


def test_a_long_run_is_decimated_with_its_extremes(result):
    n = len(result.t)
    thin = plot_samples(result, "w_s", "w_s_cmd", max_points=500)
    m = len(thin.t)
    assert 500 < m <= 500 * (1 + 2 * 2) + 1 < n
    assert np.all(np.diff(thin.t) > 0) and thin.t[0] == result.t[0] and thin.t[-1] == result.t[-1]
    for name in ("w_s", "w_s_cmd"):  # the envelope: every bucket's extremes are drawn
        full, drawn = getattr(result, name), getattr(thin, name)
        assert drawn.max() == full.max() and drawn.min() == full.min()
    assert thin.metadata is result.metadata and thin.status == result.status


def test_the_figures_draw_at_most_a_few_thousand_points_per_line(result, monkeypatch):
    """simulate --t-f 8000 peaked at 6.18 GB with figures of every sample (3.16 without)."""
    import cobot_design.simulation.plotting as plotting

    monkeypatch.setattr(plotting, "MAX_PLOT_POINTS", 200)
    n = len(result.t)
    bound = 200 * (1 + 2 * 4) + 1  # the first sample and 4 signals' extremes per bucket
    w = result.w_s.copy()
    for make in (plot_motor, plot_residual, plot_result):
        fig = make(result)
        for ax in fig.axes:
            for line in ax.get_lines():
                if len(line.get_xdata()) > 1:  # not the start marker
                    assert len(line.get_xdata()) <= bound < n, (make.__name__, line.get_label())
        plt.close(fig)
    assert np.array_equal(result.w_s, w)  # the result is not changed
    fig = plot_motor(result)
    lines = [ln for ln in fig.axes[0].get_lines() if "omega" in ln.get_label()]
    assert max(np.max(ln.get_ydata()) for ln in lines) == result.w_s.max()
    plt.close(fig)
    assert MAX_PLOT_POINTS >= 1000  # the default draws a few thousand points


def test_bad_max_points_is_refused(result):
    with pytest.raises(ValueError, match="max_points must be a positive integer"):
        plot_samples(result, "w_s", max_points=0)
