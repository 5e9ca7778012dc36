"""Figures of the reproduction, matching the paper's Figs. 4-11 (controllers overlaid).

Plotting takes results, never recomputes them. Each function returns the figure; the
caller saves or shows it. The library never selects a Matplotlib backend (a notebook
shows the figures inline; the command line renders to files with Agg). Figure
numbers: circle Figs. 4 (link angles), 5 (link velocities), 6 (end-effector path),
7 (motor command); ellipse Figs. 9, 10, 8, 11.
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ..simulation.result import SimulationResult
from .setup import Experiment

__all__ = [
    "FIGURE_CONTROLLERS",
    "STATUS_WORDS",
    "PAPER_FIGURES",
    "plot_link_angles",
    "plot_link_velocities",
    "plot_paths",
    "plot_motor_command",
    "paper_figures",
]

#: The paper's figure number for each (experiment, quantity).
PAPER_FIGURES = {
    ("circle", "angles"): 4, ("circle", "velocities"): 5, ("circle", "path"): 6,
    ("circle", "motor"): 7, ("ellipse", "path"): 8, ("ellipse", "angles"): 9,
    ("ellipse", "velocities"): 10, ("ellipse", "motor"): 11,
}  # fmt: skip

Results = Mapping[str, SimulationResult]

#: Legend wording of the simulation's ``status``: "completed" there means the run went to
#: its end within the motor limits, not that the task was done (that is the report's
#: ``completed``, which also bounds the path error).
STATUS_WORDS = {
    "completed": "within motor limits",
    "saturated": "motor limit hit",
    "diverged": "diverged",
}


def _styles(n: int):
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(n)]


def _per_joint(results: Results, field: str, ylabel: str, title: str) -> Figure:
    n_j = next(iter(results.values())).q.shape[1]
    fig, axes = plt.subplots(n_j, 1, figsize=(8, 2.6 * n_j), sharex=True, squeeze=False)
    for (label, r), c in zip(results.items(), _styles(len(results)), strict=True):
        data = getattr(r, field)
        for j in range(n_j):
            axes[j, 0].plot(r.t, data[:, j], color=c, lw=1.2, label=label)
    ref = "q_d" if field == "q" else "dq_d"
    first = next(iter(results.values()))
    for j in range(n_j):
        axes[j, 0].plot(first.t, getattr(first, ref)[:, j], "k--", lw=0.8, label="reference")
        axes[j, 0].set_ylabel(ylabel.format(j=j + 1))
        axes[j, 0].grid(alpha=0.3)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7, ncol=2, loc="best")
    fig.tight_layout()
    return fig


def plot_link_angles(results: Results, title: str = "Link angles") -> Figure:
    """Joint angles q_i(t) of every run with the reference (Figs. 4, 9 of the paper).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    return _per_joint(results, "q", "q{j} [rad]", title)


def plot_link_velocities(results: Results, title: str = "Link velocities") -> Figure:
    """Joint velocities dq_i(t) with the reference (Figs. 5, 10 of the paper).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    return _per_joint(results, "dq", "dq{j} [rad/s]", title)


def plot_paths(
    results: Results, title: str = "End-effector path", reach: float | None = None
) -> Figure:
    """End-effector paths against the reference (Figs. 6, 8 of the paper).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title.
    reach : float, optional
        L1 + L2, m: draws the outer workspace boundary, where q2 = 0 and det J = 0.

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    fig, ax = plt.subplots(figsize=(6.5, 6))
    first = next(iter(results.values()))
    ax.plot(first.X_d[:, 0], first.X_d[:, 1], "k--", lw=1.0, label="reference X_d(t)")
    for (label, r), c in zip(results.items(), _styles(len(results)), strict=True):
        status = STATUS_WORDS.get(r.status, r.status)
        ax.plot(r.X[:, 0], r.X[:, 1], color=c, lw=1.2, label=f"{label} ({status})")
        ax.plot(r.X[-1, 0], r.X[-1, 1], "o", color=c, ms=4)
    if reach:
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(reach * np.cos(th), reach * np.sin(th), color="0.6", lw=0.8,
                label="|X| = L1 + L2 (q2 = 0, det J = 0)")  # fmt: skip
        lim = np.r_[first.X_d.min(0) - 0.08, first.X_d.max(0) + 0.08]
        ax.set_xlim(lim[0], lim[2])
        ax.set_ylim(lim[1], lim[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_motor_command(results: Results, title: str = "Motor command") -> Figure:
    """Motor command and motor speed of every run (Figs. 7, 11 of the paper).

    Top: the held command after the speed limit, ``w_s_applied``, which chatters from
    sample to sample with quantised encoders (differentiated angles); bottom: the motor's
    speed ``w_s``, what the 10 ms servo makes of it. Symmetric-log axes (linear within
    +-1 rad/s) show a 1 rad/s command and a saturated 100 rad/s one together; the first
    run (the velocity-ratio law) is drawn on top.

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    runs = list(zip(results.items(), _styles(len(results)), strict=True))
    limit = next(iter(results.values())).metadata.get("motor", {}).get("speed_limit")
    for ax, field, ylabel in ((axes[0], "w_s_applied", "command [rad/s]"),
                              (axes[1], "w_s", "motor speed w_s [rad/s]")):  # fmt: skip
        for z, ((label, r), c) in enumerate(reversed(runs)):
            ax.plot(r.t, getattr(r, field)[:, 0], color=c, lw=0.8, label=label, zorder=z)
        if limit and np.isfinite(limit):
            for sgn in (-1, 1):
                ax.axhline(sgn * limit, color="0.5", ls=":", lw=0.8)
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[1].set_xlabel("t [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    axes[0].legend(handles[::-1], labels[::-1], fontsize=7, ncol=3, loc="best")
    fig.tight_layout()
    return fig


#: Controllers drawn in the paper-style figures (the paper's two and the fair baseline);
#: every controller appears in the ``all_paths`` figure.
FIGURE_CONTROLLERS = ("velocity-ratio", "classical", "cartesian")


def paper_figures(
    experiment: Experiment, results: Results, reach: float | None = None
) -> dict[str, Figure]:
    """The figures of one experiment, keyed by file stem.

    ``fig<N>_<experiment>_<quantity>`` for the paper's four quantities with the
    controllers of :data:`FIGURE_CONTROLLERS`, and ``<experiment>_all_paths`` with every
    controller's path.

    Parameters
    ----------
    experiment : {"circle", "ellipse"}
        Which of the paper's experiments the runs belong to.
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    reach : float, optional
        L1 + L2, m: draws the outer workspace boundary, where q2 = 0 and det J = 0.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        Figures by file stem.
    """
    makers = {"angles": plot_link_angles, "velocities": plot_link_velocities,
              "path": plot_paths, "motor": plot_motor_command}  # fmt: skip
    main = {k: v for k, v in results.items() if k in FIGURE_CONTROLLERS} or dict(results)
    out = {}
    for quantity, make in makers.items():
        num = PAPER_FIGURES[(experiment, quantity)]
        title = f"{experiment}: {quantity} (paper Fig. {num})"
        extra = {"reach": reach} if quantity == "path" else {}
        out[f"fig{num:02d}_{experiment}_{quantity}"] = make(main, title=title, **extra)
    out[f"{experiment}_all_paths"] = plot_paths(
        results, title=f"{experiment}: every controller", reach=reach
    )
    return out
