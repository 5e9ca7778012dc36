"""Figure of a validation report: each candidate's run costs and task completion on a set.

Plotting takes a :class:`~cobot_design.tuning.validation.ValidationReport` and never
recomputes it. Left, the distribution of the per-run cost of every candidate (box: the
quartiles, whiskers 1.5 IQR, triangle the mean; log axis); right, the share of runs that
did their task, the share written on each bar and the set's aggregate cost (the
requirements' aggregate, e.g. CVaR) under each candidate's name, where it cannot
collide with its neighbours'.
"""

from __future__ import annotations

import textwrap
from typing import Any

import numpy as np

from .validation import ValidationReport

__all__ = ["plot_validation_report"]


def plot_validation_report(
    report: ValidationReport, title: str = "", set_name: str = "test"
) -> Any:
    """Per-run costs and task completion of every candidate on one set.

    Parameters
    ----------
    report : ValidationReport
        From :func:`~cobot_design.tuning.validate`.
    title : str
        Title of the figure.
    set_name : {"test", "validation", "train"}
        The set shown.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        No candidate has the set.
    """
    import matplotlib.pyplot as plt

    labels = [k for k, sets in report.sets.items() if set_name in sets]
    if not labels:
        raise ValueError(f"set_name: no candidate of the report has a {set_name!r} set")
    rows = [report.sets[k][set_name] for k in labels]
    aggregate = str(report.requirements.get("aggregate", "aggregate"))
    aggregate = "CVaR" if aggregate == "cvar" else aggregate
    ticks = [  # wrapped, not rotated: rotated labels overlapped their neighbours
        f"{textwrap.fill(k, 13, break_long_words=False)}\n{aggregate} {s['aggregate']:.3g}"
        for k, s in zip(labels, rows, strict=True)
    ]
    fig, (ax1, ax2) = plt.subplots(
        1, 2, figsize=(min(16.0, 1.5 * len(labels) + 5.0), 4.8), layout="constrained"
    )
    costs = [[float(r["cost"]) for r in s["scenarios"]] for s in rows]
    ax1.boxplot(costs, showmeans=True)
    ax1.set_xticks(range(1, len(labels) + 1), ticks, fontsize=7.5)
    if min(min(c) for c in costs if c) > 0:
        ax1.set_yscale("log")
    ax1.set_ylabel(f"{set_name} run cost (mm-equivalent)")
    ax1.grid(True, axis="y", which="both", alpha=0.3)
    rate = np.array([float(s["task_completed_rate"]) for s in rows])
    x = np.arange(len(labels))
    bars = ax2.bar(x, 100 * rate, color="#0072B2")
    ax2.bar_label(bars, labels=[f"{100 * r:.0f}%" for r in rate], padding=2, fontsize=8)
    ax2.set_xticks(x, ticks, fontsize=7.5)
    ax2.set_ylim(0, 112)
    ax2.set_ylabel(f"{set_name} runs that did their task (%)")
    ax2.grid(True, axis="y", alpha=0.3)
    if title:
        fig.suptitle(f"{title}: {set_name} set")
    return fig
