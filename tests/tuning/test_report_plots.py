"""The validation figure: labels that do not collide, axes with units (issue 23 item 6)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pytest

from cobot_design.tuning.report_plots import plot_validation_report
from cobot_design.tuning.validation import ValidationReport


def _report(n: int) -> ValidationReport:
    sets = {
        f"candidate number {i}": {
            "test": {
                "aggregate": 40.0 + i,
                "task_completed_rate": i / n,
                "scenarios": [{"cost": 1.0 + i + k} for k in range(5)],
            }
        }
        for i in range(n)
    }
    return ValidationReport(
        names=("K11",), candidates={}, sets=sets, requirements={"aggregate": "cvar"}
    )


@pytest.mark.parametrize("n", [2, 6])
def test_no_two_labels_overlap_and_each_bar_is_labelled(n):
    # six "CVaR ..." labels inside narrow bars ran into each other in notebook 06
    fig = plot_validation_report(_report(n), "velocity-ratio")
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        texts = [t for t in ax.texts + ax.get_xticklabels() if t.get_text()]
        boxes = [t.get_window_extent(renderer) for t in texts]
        for i, a in enumerate(boxes):
            for b in boxes[i + 1 :]:
                assert not a.overlaps(b), [t.get_text() for t in texts]
        assert ax.get_ylabel()
    bars = fig.axes[1]
    assert [t.get_text() for t in bars.texts] == [f"{100 * i / n:.0f}%" for i in range(n)]
    assert "CVaR 40" in bars.get_xticklabels()[0].get_text()
    plt.close(fig)


def test_a_set_no_candidate_has_is_refused():
    with pytest.raises(ValueError, match="set_name"):
        plot_validation_report(_report(2), set_name="validation")
