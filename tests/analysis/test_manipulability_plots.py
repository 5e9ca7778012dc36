"""The plots draw results headless (no pyplot) and never recompute."""

import numpy as np
import pytest

from cobot_design.analysis import (
    joint_space_map,
    path_profile,
    plot_joint_space_map,
    plot_manipulability_ellipses,
    plot_profile,
    plot_workspace_map,
    plot_workspace_maps,
    trajectory_profile,
    workspace_map,
)
from cobot_design.paths import get_experiment

from .test_manipulability import chain3


@pytest.fixture(scope="module")
def results():
    wmap = workspace_map(resolution=40)
    ellipse = path_profile(get_experiment("ellipse"), n_points=101)
    circle = path_profile(get_experiment("circle"), n_points=61)
    return wmap, ellipse, circle


def test_workspace_plots_draw_loci_paths_and_minimum(results, tmp_path):
    wmap, ellipse, circle = results
    ax = plot_workspace_map(wmap, "invcondition", paths=[circle, ("raw", ellipse.X)])
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert "singular: q2 = 0 (|X| = 0.55 m)" in labels
    assert "singular: q2 = pi (|X| = 0.09 m)" in labels
    assert "circle" in labels and "raw" in labels
    fig = plot_workspace_maps(wmap, paths=ellipse)
    assert len([a for a in fig.axes if a.get_visible() and a.get_label() != "<colorbar>"]) >= 4
    fig.savefig(tmp_path / "maps.png", dpi=40)
    assert (tmp_path / "maps.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="path overlay 0"):
        plot_workspace_map(wmap, paths=[np.zeros((3, 3))])
    with pytest.raises(ValueError, match="unknown measure"):
        plot_workspace_map(wmap, "asada")


def test_ellipses_along_path_and_trajectory(results):
    wmap, ellipse, _ = results
    ax = plot_manipulability_ellipses(ellipse, loci=wmap.singular_loci, n_ellipses=7)
    assert len(ax.patches) == 7  # the minimum (t = 10 s) is one of the evenly spaced samples
    traj = trajectory_profile(ellipse.q[::10], t=ellipse.t[::10], source="simulated")
    ax = plot_manipulability_ellipses(traj, n_ellipses=3, scale=0.01)
    assert len(ax.patches) == 3
    three = trajectory_profile(np.array([[0.1, 0.5, 0.2], [0.2, 0.4, 0.1]]), chain3())
    assert len(plot_manipulability_ellipses(three).patches) == 2


def test_profile_and_joint_space_plots(results):
    _, ellipse, circle = results
    fig = plot_profile(ellipse)
    assert len(fig.axes) == 4 and fig.axes[-1].get_xlabel() == "t [s]"
    pts = path_profile(circle.X)
    assert plot_profile(pts, ["yoshikawa"]).axes[0].get_xlabel() == "arc length s [m]"
    with pytest.raises(ValueError, match="no time"):
        plot_profile(pts, along="t")
    ax = plot_joint_space_map(joint_space_map(resolution=21), trajectories=[circle, ellipse])
    assert "singular: q2 = 0" in [ln.get_label() for ln in ax.get_lines()]
    ax = plot_joint_space_map(joint_space_map(chain3(), joints=(1, 2), resolution=9))
    assert len(ax.get_lines()) >= 4  # q2, q3 in {0, pi}: points


def test_no_pyplot_figure_is_left_open(results):
    import matplotlib.pyplot as plt

    plot_workspace_map(results[0])  # figures are made without pyplot's registry
    assert plt.get_fignums() == []


def _draw(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()  # a Figure made without pyplot has no renderer of its own


def _inside(box, outer):
    return outer.x0 - 1 <= box.x0 and box.x1 <= outer.x1 + 1 and outer.y0 - 1 <= box.y0


def test_the_legend_of_the_maps_covers_no_map(results):
    # in the first panel's lower left corner, the legend hid part of the map
    wmap, ellipse, _ = results
    for fig in (plot_workspace_maps(wmap, paths=ellipse), plot_workspace_map(wmap).figure):
        _draw(fig)
        boxes = [lg.get_window_extent() for lg in fig.legends]
        boxes += [ax.get_legend().get_window_extent() for ax in fig.axes if ax.get_legend()]
        assert boxes
        for box in boxes:
            for ax in fig.axes:
                assert not box.overlaps(ax.get_window_extent()), ax.get_title()


def test_the_profile_names_each_measure_and_keeps_its_notes_inside(results):
    # code names ("invcondition") on the axes; a note near the right end ran off the edge
    from cobot_design.analysis import MEASURE_LABELS, MEASURE_UNITS, MEASURES

    _, ellipse, circle = results
    late = path_profile(circle.X[: int(0.6 * len(circle.X))][::-1])  # minima at both ends
    for prof in (ellipse, late):
        fig = plot_profile(prof)
        _draw(fig)
        for ax, m in zip(fig.axes, MEASURES, strict=True):
            assert ax.get_title(loc="left") == MEASURE_LABELS[m]
            assert ax.get_ylabel().endswith(f"[{MEASURE_UNITS[m]}]") and m not in ax.get_ylabel()
            (note,) = ax.texts
            assert _inside(note.get_window_extent(), ax.get_window_extent()), note.get_text()


def test_the_joint_space_map_and_the_ellipses_keep_their_legends_off_the_data(results):
    wmap, ellipse, circle = results
    for ax in (
        plot_joint_space_map(joint_space_map(resolution=21), trajectories=[circle, ellipse]),
        plot_manipulability_ellipses(ellipse, loci=wmap.singular_loci, n_ellipses=5),
    ):
        _draw(ax.figure)
        box = ax.get_legend().get_window_extent()
        for other in ax.figure.axes:
            assert not box.overlaps(other.get_window_extent()), ax.get_title()


def test_a_white_trajectory_shows_in_the_joint_space_legend(results):
    # the first trajectory is drawn in white dots of 1.5 pt: its legend entry (on the
    # white page below the map) was an invisible white dot beside the label
    from matplotlib.colors import to_rgba

    _, _, circle = results
    ax = plot_joint_space_map(joint_space_map(resolution=21), trajectories=[circle])
    _draw(ax.figure)
    legend = ax.get_legend()
    (handle,) = [
        h
        for h, t in zip(legend.legend_handles, legend.get_texts(), strict=True)
        if t.get_text() == "circle"
    ]
    assert to_rgba(handle.get_markerfacecolor()) == to_rgba("white")
    assert to_rgba(handle.get_markeredgecolor()) != to_rgba("white")
    assert handle.get_markersize() >= 5.0
