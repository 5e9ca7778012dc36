"""Figures of one run: what is drawn can be seen (issue 23 item 6); a long run is drawn
decimated, its peaks kept (issue 20 item 7)."""

from __future__ import annotations

import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import pytest

from cobot_design.simulation import plotting, simulate
from cobot_design.simulation.plotting import (
    MAX_PLOT_POINTS,
    plot_motor,
    plot_residual,
    plot_result,
    plot_samples,
)


@pytest.fixture(scope="module")
def run():
    return simulate("circle", "velocity-ratio", "leader", t_f=0.5, backend="vm")


def _labelled(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


def test_the_command_is_drawn_over_the_motor_speed_with_its_running_mean(run):
    # the servo follows the command: drawn under the speed, the command was hidden; drawn
    # sample by sample on top, a chattering (encoder) command hid the speed
    fig = plotting.plot_motor(run)
    ax = fig.axes[0]
    lines = {ln.get_label(): (i, ln) for i, ln in enumerate(ax.get_lines())}
    i_speed, speed = lines["$\\omega_{s}$ (motor)"]
    i_every, every = lines["command, every sample"]
    i_mean, mean = lines["command, 0.1 s running mean"]
    assert i_speed < i_every < i_mean  # the command on top
    assert mean.get_linewidth() < speed.get_linewidth() and every.get_alpha() <= 0.5
    t, u = run.t, run.w_s_cmd[:, 0]
    assert np.allclose(mean.get_ydata(), plotting.running_mean(t, u))
    assert ax.get_xlabel() and ax.get_ylabel().endswith("(rad/s)")
    plt.close(fig)


def test_the_reference_is_drawn_over_the_run(run):
    for make in (plotting.plot_path, plotting.plot_joints):
        fig = make(run)
        lines = list(fig.axes[0].get_lines())
        refs = [
            i for i, ln in enumerate(lines) if "_d" in ln.get_label() or "d1" in ln.get_label()
        ]
        runs = [i for i, ln in enumerate(lines) if ln.get_linewidth() >= 3.0]
        assert refs and runs and min(refs) > min(runs), make.__name__
        plt.close(fig)


def test_the_path_marks_where_the_end_was_reached(run):
    # a pushed segment runs on past its end (the duration has 25 % slack) and the arm
    # leaves the path there, under a title giving the RMS error up to the end only
    done = simulate("generated:segment:12", human="pusher", reference="path")
    t_end = done.metrics["end_reached_time_s"]
    assert done.metrics["end_reached"] and t_end < done.t[-1]
    fig = plotting.plot_path(done)
    (mark,) = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("end reached")]
    k = int(np.searchsorted(done.t, t_end))
    assert np.allclose(np.ravel(mark.get_xydata()), done.X[k])
    assert f"t = {t_end:.3g} s" in mark.get_label()
    plt.close(fig)
    fig = plotting.plot_path(run)  # 0.5 s of the circle: the end is not reached
    assert not [ln for ln in fig.axes[0].get_lines() if "end reached" in ln.get_label()]
    plt.close(fig)


def test_an_exact_zero_residual_is_a_gap_not_a_spike_to_a_floor(run):
    # np.maximum(r, 1e-20) drew spikes down to 1e-20 wherever the residual was exactly 0
    res = np.array(run.gear_residual)
    res[::3] = 0.0
    fig = plotting.plot_residual(dataclasses.replace(run, gear_residual=res))
    ax = fig.axes[0]
    (line,) = ax.get_lines()
    y = np.asarray(line.get_ydata(), dtype=float)
    r = np.max(np.abs(res), axis=1)
    assert np.isnan(y[r == 0]).all()
    assert np.array_equal(y[r > 0], r[r > 0])  # every other sample as it is
    assert "exactly 0" in ax.get_title(loc="right")
    assert ax.get_xlabel() == "t (s)" and "(m/s)" in ax.get_ylabel()
    plt.close(fig)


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


def test_the_motor_legend_of_a_chain_sits_above_the_data_one_row_per_motor():
    """With 3 links the 6 entries of the legend sat inside the axes, on the speeds."""
    from cobot_design.params import example_chain

    r = simulate("circle", "velocity-ratio", "leader", t_f=0.3, params=example_chain(3))
    fig = plot_motor(r)
    ax = fig.axes[0]
    fig.canvas.draw()
    legend = ax.get_legend()
    box, frame = legend.get_window_extent(), ax.get_window_extent()
    assert box.y0 >= frame.y1  # wholly above the axes
    assert box.x0 >= fig.bbox.x0 and box.x1 <= fig.bbox.x1  # and inside the figure
    labels = [t.get_text() for t in legend.get_texts()]
    # filled by columns (speed, every sample, running mean): a row per motor
    assert labels[:2] == ["$\\omega_{s,1}$ (motor 1)", "$\\omega_{s,2}$ (motor 2)"]
    assert labels[2:] == ["command, every sample"] * 2 + ["command, 0.1 s running mean"] * 2
    plt.close(fig)
