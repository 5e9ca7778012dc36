"""The convergence figure: its legend covers no step (tuning/convergence.py)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pytest

from cobot_design.tuning.convergence import plot_convergence


def _history(scale: float) -> list[dict]:
    return [
        {"n_simulations": n, "best_fun": scale * 100.0 / n, "elapsed_s": 0.1 * n}
        for n in (1, 7, 13, 19)
    ]


def test_one_legend_below_both_panels_covering_no_data():
    """Inside each panel ("best") the legend sat on the steps of the first runs."""
    fig = plot_convergence(
        {"cma": _history(1.0), "racing": _history(2.0)}, title="t", wall_time=True
    )
    fig.canvas.draw()
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["cma", "racing"]
    box = legend.get_window_extent()
    assert all(box.y1 <= ax.get_window_extent().y0 for ax in fig.axes)  # under the panels
    assert box.y0 >= fig.bbox.y0  # and inside the figure
    plt.close(fig)


def test_an_empty_history_is_refused():
    with pytest.raises(ValueError, match="history 'cma' is empty"):
        plot_convergence({"cma": []})
