"""Convergence plot: best training objective against simulated runs, per method."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["plot_convergence"]


def plot_convergence(
    histories: Mapping[str, Sequence[Mapping[str, Any]]],
    title: str = "",
    wall_time: bool = False,
) -> Any:
    """Best objective so far against the number of simulations, one line per method.

    Parameters
    ----------
    histories : mapping of str to sequence of dict
        Per label (a method), :attr:`TuningResult.history`: dicts with
        ``n_simulations``, ``best_fun`` and ``elapsed_s``.
    title : str
        Axes title.
    wall_time : bool
        Also a second panel against the wall time, s.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        No histories, or an empty one.
    """
    import matplotlib.pyplot as plt

    if not histories:
        raise ValueError("no histories to plot")
    ncols = 2 if wall_time else 1
    fig, axs = plt.subplots(
        1, ncols, figsize=(6.5 * ncols, 4), squeeze=False, layout="constrained"
    )
    lo, hi = float("inf"), 0.0
    for label, hist in histories.items():
        if not hist:
            raise ValueError(f"history {label!r} is empty")
        n = [h["n_simulations"] for h in hist]
        best = [h["best_fun"] for h in hist]
        lo, hi = min(lo, *best), max(hi, *best)
        axs[0][0].step(n, best, where="post", marker=".", label=label)
        if wall_time:
            axs[0][1].step(
                [h["elapsed_s"] for h in hist], best, where="post", marker=".", label=label
            )
    axs[0][0].set_xlabel("simulated runs")
    if wall_time:
        axs[0][1].set_xlabel("wall time, s")
    for ax in axs[0]:
        ax.set_ylabel("best training objective (mm-equivalent)")
        if lo > 0 and hi / lo > 10:  # log scale only where the costs span decades
            ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    # one legend for both panels, below them: inside ("best"), it sat on the steps
    handles, labels = axs[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4))
    if title:
        axs[0][0].set_title(title)
    return fig
