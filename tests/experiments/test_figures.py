"""Figures 4-11: the comparison stays readable (issue 11).

Synthetic runs built from one short simulation: ``velocity-ratio`` within the motor
limits on the path, ``cartesian`` on the path with a saturated command spike (the J^-1
baseline at the singular pose), ``classical`` saturated and 190 mm off the path.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_hex

from cobot_design.experiments.figures import (
    CONTROLLER_COLOURS,
    STATUS_WORDS,
    controller_colour,
    gains_caption,
    paper_figures,
    plot_motor_command,
    stayed_on_path,
)
from cobot_design.simulation import simulate

SOURCES = {"velocity-ratio": "retuned", "cartesian": "retuned", "classical": "paper"}


@pytest.fixture(scope="module")
def runs():
    base = simulate("ellipse", "velocity-ratio", "leader", t_f=0.4, backend="vm")
    n = base.t.size
    spike = np.zeros(n, dtype=bool)
    spike[n // 2 : n // 2 + 5] = True
    u = np.array(base.w_s_applied)
    u[spike, 0] = -100.0  # the command at the limit for 5 samples
    cart = dataclasses.replace(
        base,
        w_s_applied=u,
        speed_saturated=spike,
        status="saturated",
        metrics={**base.metrics, "max_path_error_mm": 0.7},
        metadata={**base.metadata, "gain_names": ["k_R"], "gains": [284.9]},
    )
    off = np.linspace(0.0, 3.0, n)[:, None]
    classical = dataclasses.replace(
        base,
        q=base.q - off,
        dq=base.dq + 20 * off,
        X=base.X + 0.19 * np.c_[off, off],
        w_s=np.clip(base.w_s + 90 * off, -100, 100),
        w_s_applied=np.clip(base.w_s_applied + 100 * off, -100, 100),
        speed_saturated=np.ones(n, dtype=bool),
        status="saturated",
        metrics={**base.metrics, "max_path_error_mm": 190.4},
        metadata={**base.metadata, "gain_names": ["G_V1", "G_R1"], "gains": [-7.7523, 0.6063]},
    )
    return {"velocity-ratio": base, "classical": classical, "cartesian": cart}


@pytest.fixture(scope="module")
def figures(runs):
    figs = paper_figures("ellipse", runs, reach=0.55, gain_sources=SOURCES)
    yield figs
    for f in figs.values():
        plt.close(f)


def _lines(ax):
    return {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}


def _run_of(label):
    return label.split(" (")[0]


def test_the_split_is_on_the_path_error_not_the_status(runs):
    assert stayed_on_path(runs["velocity-ratio"]) and stayed_on_path(runs["cartesian"])
    assert not stayed_on_path(runs["classical"])


@pytest.mark.parametrize(
    "stem",
    [
        "fig09_ellipse_angles",
        "fig10_ellipse_velocities",
        "fig08_ellipse_path",
        "fig11_ellipse_motor",
    ],
)
def test_the_run_that_left_the_path_is_not_on_the_comparison_axes(figures, stem):
    fig = figures[stem]
    left = [ax for ax in fig.axes if ax.get_subplotspec().colspan.start == 0]
    right = [ax for ax in fig.axes if ax.get_subplotspec().colspan.start >= 1]
    assert left and right
    for ax in left:
        drawn = {_run_of(k) for k in _lines(ax)}
        assert "classical" not in drawn, stem
        assert {"velocity-ratio", "cartesian"} <= drawn, stem
    for ax in right:
        assert {_run_of(k) for k in _lines(ax)} & {"velocity-ratio", "cartesian"} == set()
        assert "classical" in {_run_of(k) for k in _lines(ax)}


@pytest.mark.parametrize(
    ("stem", "field"), [("fig09_ellipse_angles", "q"), ("fig10_ellipse_velocities", "dq")]
)
def test_comparison_limits_come_from_the_runs_on_the_path(figures, runs, stem, field):
    fig = figures[stem]
    left = [ax for ax in fig.axes if ax.get_subplotspec().colspan.start == 0]
    for j, ax in enumerate(left):
        on = np.concatenate(
            [getattr(runs[k], field)[:, j] for k in ("velocity-ratio", "cartesian")]
        )
        ref = getattr(runs["velocity-ratio"], "q_d" if field == "q" else "dq_d")[:, j]
        lo, hi = min(on.min(), ref.min()), max(on.max(), ref.max())
        y0, y1 = ax.get_ylim()
        assert y0 <= lo and y1 >= hi  # everything on the path is visible
        assert (y1 - y0) <= 1.2 * (hi - lo) + 1e-12  # and nothing else sets the scale
        off = getattr(runs["classical"], field)[:, j]
        assert off.min() < y0 or off.max() > y1  # the classical run would not fit


def test_motor_command_scale_ignores_the_saturated_spike_and_says_so(figures, runs):
    fig = figures["fig11_ellipse_motor"]
    speed, command = (ax for ax in fig.axes if ax.get_subplotspec().colspan.start == 0)
    for ax in fig.axes:
        assert ax.get_yscale() == "linear"  # no mixed linear/log axis
    y0, y1 = command.get_ylim()
    assert y0 > -100.0  # the 100 rad/s spike does not set the command scale
    vr = runs["velocity-ratio"].w_s_applied[:, 0]
    assert y0 <= vr.min() and y1 >= vr.max()
    assert (y1 - y0) <= 1.2 * (vr.max() - vr.min()) + 1e-12
    note = command.get_title(loc="right")
    assert "cartesian" in note and "-100 rad/s" in note and "classical" not in note
    assert speed.get_title(loc="right") == ""  # the speed stays within its scale


def test_every_legend_names_the_gains_and_their_source_and_titles_are_one_line(figures, runs):
    # nine runs once made a nine-line title of gains over the all_paths figure
    for stem, fig in figures.items():
        assert "\n" not in fig._suptitle.get_text(), stem
        texts = " | ".join(t.get_text() for t in fig.legends[0].get_texts())
        assert "velocity-ratio (retuned gains: K11=" in texts, stem
        assert "cartesian (retuned gains: k_R=284.9;" in texts, stem
        assert "classical (paper gains: G_V1=-7.752, G_R1=0.6063;" in texts, stem
    assert "(given gains)" in gains_caption(runs)  # no source known: says so


def test_each_run_off_the_path_has_a_panel_of_its_own(runs):
    # two orange classical runs in one panel were told apart only by their dashes
    from cobot_design.experiments.figures import plot_paths

    second = dataclasses.replace(
        runs["classical"], X=runs["classical"].X[::-1], metrics={"max_path_error_mm": 300.0}
    )
    fig = plot_paths({**runs, "classical-paper-gains": second}, reach=0.55)
    titled = {ax.get_title(loc="left").split(":")[0]: ax for ax in fig.axes}
    for off in ("classical", "classical-paper-gains"):
        drawn = {_run_of(k) for k in _lines(titled[off])}
        assert drawn & set(runs) | drawn & {"classical-paper-gains"} == {off}, (off, drawn)
    plt.close(fig)


def test_the_command_is_drawn_with_its_running_mean(figures, runs):
    # sample by sample the chattering command was a solid block (Fig. 11's classical)
    from cobot_design.simulation.plotting import running_mean

    t = np.arange(0.0, 1.0, 0.001)
    y = np.where(np.arange(t.size) % 2, 100.0, -100.0) + 3.0
    m = running_mean(t, y, 0.1)
    assert np.allclose(m[60:-60], 3.0, atol=2.0)  # +-100 chatter around 3 averages to ~3
    with pytest.raises(ValueError, match="window_s"):
        running_mean(t, y, 0.0)
    fig = figures["fig11_ellipse_motor"]
    command = [ax for ax in fig.axes if ax.get_subplotspec().rowspan.start == 1][0]
    mean = _lines(command)[next(k for k in _lines(command) if k.startswith("velocity-ratio"))]
    r = runs["velocity-ratio"]
    assert np.allclose(mean.get_ydata(), running_mean(r.t, r.w_s_applied[:, 0]))


def test_one_colour_per_controller_in_every_figure(figures, runs):
    seen: dict[str, str] = {}
    for fig in figures.values():
        for ax in fig.axes:
            for label, line in _lines(ax).items():
                run = _run_of(label)
                if run not in runs:
                    continue
                colour = to_hex(line.get_color())
                assert seen.setdefault(run, colour) == colour, (run, label)
                assert colour == CONTROLLER_COLOURS[run].lower()
    assert set(seen) == set(runs)
    assert len(set(seen.values())) == len(seen)
    for colour in CONTROLLER_COLOURS.values():  # no grey: that is the workspace boundary
        r, g, b = (int(colour[i : i + 2], 16) for i in (1, 3, 5))
        assert max(r, g, b) - min(r, g, b) > 40, colour
    assert len(set(CONTROLLER_COLOURS.values())) == len(CONTROLLER_COLOURS)
    assert controller_colour("classical-paper-gains") == CONTROLLER_COLOURS["classical"]


def test_legends_sit_outside_the_axes_and_name_the_status(figures, runs):
    for stem, fig in figures.items():
        assert all(ax.get_legend() is None for ax in fig.axes), stem
        (legend,) = fig.legends
        texts = [t.get_text() for t in legend.get_texts()]
        assert any(
            t.startswith("classical (")
            and t.endswith(f"{STATUS_WORDS['saturated']}; max path error 190 mm)")
            for t in texts
        ), texts
        assert not any("completed" in t for t in texts)
        fig.canvas.draw()
        box = legend.get_window_extent()
        for ax in fig.axes:
            assert not box.overlaps(ax.get_window_extent()), stem
        assert fig.bbox.contains(box.x0, box.y0) and fig.bbox.contains(box.x1, box.y1), stem


def test_without_a_run_off_the_path_there_is_one_column(runs):
    fig = plot_motor_command({k: runs[k] for k in ("velocity-ratio", "cartesian")})
    assert len(fig.axes) == 2
    plt.close(fig)


def test_library_never_selects_a_matplotlib_backend():
    """Importing and plotting leave the backend the user chose (a notebook's inline one)."""
    code = (
        "import matplotlib; matplotlib.use('svg')\n"
        "import cobot_design.experiments.figures, cobot_design.experiments.reproduce\n"
        "import cobot_design.simulation.plotting, cobot_design.analysis.linear_plots\n"
        "import cobot_design.analysis.manipulability_plots\n"
        "assert matplotlib.get_backend() == 'svg', matplotlib.get_backend()\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
