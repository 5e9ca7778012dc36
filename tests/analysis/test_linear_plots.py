"""The linear-analysis plots draw results headless (no pyplot) and never recompute."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from cobot_design.analysis import (
    linearise_loop,
    plot_eigenvalues,
    plot_path_stability,
    plot_stability_map,
    plot_timing_sweep,
    stability_map,
    timing_sweep,
)

SHORT = {"t_f": 0.6, "backend": "vm"}


@pytest.fixture(scope="module")
def results():
    lin = linearise_loop("circle", "velocity-ratio", n_points=4, **SHORT)
    smap = stability_map(
        "circle",
        "velocity-ratio",
        names=("K12", "K22"),
        x_values=[1.0, 10.0, 1000.0],
        y_values=[1e-3, 1e-1],
        t=0.2,
        window=0.1,
        gains=(1000.0, 1000.0, 1e-3, 1e-3),
        **SHORT,
    )
    sweep = timing_sweep(
        "circle", "velocity-ratio", values=[5e-4, 1e-3], t=0.2, window=0.05, **SHORT
    )
    return lin, smap, sweep


def test_plots_draw(results, tmp_path):
    lin, smap, sweep = results
    ax = plot_eigenvalues(lin)
    assert ax.get_xlabel() == "Re z" and len(ax.collections) == 1
    ax = plot_eigenvalues(lin, plane="s", zoom=5.0)
    assert ax.get_xlim() == (-5.0, 5.0)
    fig = plot_path_stability(lin)
    assert isinstance(fig, Figure) and len(fig.axes) == 4  # three panels and a colour bar
    ax = plot_stability_map(smap, mark=(10.0, 1e-3))
    assert ax.get_xscale() == "log" and ax.get_xlabel() == "K12"
    ax = plot_timing_sweep(sweep)
    assert "T_s" in ax.get_xlabel()
    ax.figure.savefig(tmp_path / "sweep.png")
    assert (tmp_path / "sweep.png").stat().st_size > 0
    with pytest.raises(ValueError, match="plane"):
        plot_eigenvalues(lin, plane="w")
    assert np.isfinite(smap.growth_rate).all()


def test_the_legends_cover_no_data(results):
    # the stability map's legend sat in its lower left corner, over cells of the map
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    lin, smap, sweep = results
    for fig in (
        plot_stability_map(smap, mark=(10.0, 1e-3)).figure,
        plot_path_stability(lin),
        plot_timing_sweep(sweep).figure,
    ):
        FigureCanvasAgg(fig).draw()
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert legends
        for legend in legends:
            box = legend.get_window_extent()
            for ax in fig.axes:
                assert not box.overlaps(ax.get_window_extent()), ax.get_title()


def test_titles_stay_inside_the_figure_and_off_the_colour_bar(results):
    # with the recommended law's name the map's title ran off the figure's left edge
    # ("city-ratio-no-omega-startup, t = 1.5 s: ...") and the eigenvalue plot's title ran
    # under its colour bar
    import dataclasses

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    lin, smap, _ = results
    name = {"controller": "velocity-ratio-no-omega-startup", "path": "generated:segment:12"}
    lin = dataclasses.replace(lin, metadata={**lin.metadata, **name})
    smap = dataclasses.replace(smap, metadata={**smap.metadata, **name})
    for ax in (plot_eigenvalues(lin), plot_stability_map(smap, mark=(10.0, 1e-3))):
        fig = ax.figure
        FigureCanvasAgg(fig).draw()
        box = ax.title.get_window_extent()
        page = fig.bbox
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and box.y1 <= page.y1, ax.get_title()
        for other in fig.axes:
            if other is not ax:
                assert not box.overlaps(other.get_window_extent()), ax.get_title()
