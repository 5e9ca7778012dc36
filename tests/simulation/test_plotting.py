"""Figures of one run: what is drawn can be seen (issue 23 item 6)."""

from __future__ import annotations

import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import pytest

from cobot_design.simulation import plotting, simulate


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
