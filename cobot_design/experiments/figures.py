"""Figures of the reproduction, matching the paper's Figs. 4-11 (controllers overlaid).

Plotting takes results, never recomputes them. Each function returns the figure; the
caller saves or shows it. The library never selects a Matplotlib backend (a notebook
shows the figures inline; the command line renders to files with Agg). Figure
numbers: circle Figs. 4 (link angles), 5 (link velocities), 6 (end-effector path),
7 (motor command); ellipse Figs. 9, 10, 8, 11.

How the comparison stays readable:

- runs that stayed on the path (:func:`stayed_on_path`: did not diverge, path error
  within :data:`~cobot_design.simulation.result.TASK_MAX_PATH_ERROR_MM` throughout)
  share the left-hand axes, whose limits are set from them alone; runs that left the
  path or diverged (with the paper's gains, or Eqs. 2-3 as printed, the classical law
  saturates and leaves the path) get their own right-hand panels, on their own scale;
  in the path figures each such run has a panel of its own, drawn solid until its path
  error first exceeds the bound (marked x) and faint after;
- the motor command chatters from sample to sample (quantised encoders; between the
  limits where a law saturates): it is drawn faint sample by sample under its running
  mean over :data:`~cobot_design.simulation.plotting.COMMAND_MEAN_WINDOW_S`;
- the motor speed and command are drawn on linear axes; the command's limits come
  from the on-path runs' commands away from (more than :data:`LIMIT_EPISODE_PAD_S`
  from) any sample where that run hit a motor limit, and a command that goes beyond
  them (the Cartesian baseline's J^-1 at the ellipse's singular pose reaches the
  100 rad/s limit) is clipped, marked at the edge, and how far it went is written above
  the axes;
- one colour per controller in every figure (:data:`CONTROLLER_COLOURS`, Okabe-Ito,
  colour-blind safe); a run with the paper's gains is dash-dotted in its controller's
  colour; the reference is black dashed, the motor limit black dotted, the workspace
  boundary the only grey;
- one legend per figure, below the axes, outside the data; each run's entry names its
  gains and where they come from (retuned, paper, gains file); titles are one line.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..simulation.plotting import COMMAND_MEAN_WINDOW_S, running_mean
from ..simulation.result import TASK_MAX_PATH_ERROR_MM, SimulationResult
from .setup import Experiment

__all__ = [
    "CONTROLLER_COLOURS",
    "FIGURE_CONTROLLERS",
    "STATUS_WORDS",
    "PAPER_FIGURES",
    "controller_colour",
    "stayed_on_path",
    "gains_caption",
    "plot_link_angles",
    "plot_link_velocities",
    "plot_paths",
    "plot_motor_command",
    "paper_figures",
]

#: The paper's figure number for each (experiment, quantity).
PAPER_FIGURES = {
    ("circle", "angles"): 4,
    ("circle", "velocities"): 5,
    ("circle", "path"): 6,
    ("circle", "motor"): 7,
    ("ellipse", "path"): 8,
    ("ellipse", "angles"): 9,
    ("ellipse", "velocities"): 10,
    ("ellipse", "motor"): 11,
}

Results = Mapping[str, SimulationResult]

#: Legend wording of the run's ``status`` (its physical outcome; the task is a
#: different question, :func:`~cobot_design.simulation.result.task_completed`).
STATUS_WORDS = {
    "ok": "within motor limits",
    "saturated": "motor limit hit",
    "diverged": "diverged",
}

#: One colour per controller in every figure: the Okabe-Ito palette (Okabe and Ito,
#: "Color Universal Design", 2008), distinguishable with the common colour-vision
#: deficiencies. Variants with the paper's gains share their controller's colour.
CONTROLLER_COLOURS: dict[str, str] = {
    "velocity-ratio": "#0072B2",  # blue
    "classical": "#D55E00",  # vermillion
    "cartesian": "#009E73",  # bluish green
    "velocity-ratio-as-printed": "#CC79A7",  # reddish purple
    "velocity-ratio-no-omega": "#56B4E9",  # sky blue
    "cartesian-dls": "#E69F00",  # orange
}
#: Colours of controllers not listed above (cycled), none of them grey or black.
_OTHER_COLOURS = ("#8C564B", "#BCBD22", "#17BECF", "#9467BD")
_PAPER_SUFFIX = "-paper-gains"
_REFERENCE: dict[str, Any] = {"color": "black", "ls": "--", "lw": 0.9}
_LIMIT = {"color": "black", "ls": ":", "lw": 0.9}
_BOUNDARY = "0.6"  # the only grey: the workspace boundary |X| = L1 + L2
_ON_TITLE = f"on the path (error <= {TASK_MAX_PATH_ERROR_MM:g} mm): shared scale"
_OFF_TITLE = "left the path or diverged: own scale"
_AFTER_LEAVING = f"faint: after the path error first exceeded {TASK_MAX_PATH_ERROR_MM:g} mm"
_LEFT_MARK = f"x: where the path error first exceeded {TASK_MAX_PATH_ERROR_MM:g} mm"


def controller_colour(label: str) -> str:
    """The colour of a run's controller (:data:`CONTROLLER_COLOURS`).

    Parameters
    ----------
    label : str
        Run label, e.g. ``"classical"`` or ``"classical-paper-gains"``.

    Returns
    -------
    str
        A hex colour; the same for a controller and its paper-gains variant.
    """
    base = label.removesuffix(_PAPER_SUFFIX)
    if base in CONTROLLER_COLOURS:
        return CONTROLLER_COLOURS[base]
    return _OTHER_COLOURS[sum(map(ord, base)) % len(_OTHER_COLOURS)]


def _linestyle(label: str, source: str | None) -> str:
    return "-." if (source == "paper" or label.endswith(_PAPER_SUFFIX)) else "-"


def stayed_on_path(r: SimulationResult, max_path_error_mm: float = TASK_MAX_PATH_ERROR_MM) -> bool:
    """Whether a run belongs on the comparison axes: not diverged, and on the path.

    The path-error half of the task (:func:`~cobot_design.simulation.result.task_completed`)
    without the end-reached half, so that a shortened run is judged the same way.

    Parameters
    ----------
    r : SimulationResult
        The run.
    max_path_error_mm : float
        Largest path error allowed over the run, mm.

    Returns
    -------
    bool
    """
    err = r.metrics.get("max_path_error_mm")
    if r.status == "diverged" or not isinstance(err, (int, float)):
        return False
    return bool(np.isfinite(err) and err <= max_path_error_mm)


def _split(results: Results) -> tuple[dict[str, SimulationResult], dict[str, SimulationResult]]:
    on = {k: r for k, r in results.items() if stayed_on_path(r)}
    off = {k: r for k, r in results.items() if k not in on}
    return on, off


def gains_caption(results: Results, gain_sources: Mapping[str, str] | None = None) -> str:
    """One line per run: its label, where its gains come from, and their values.

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label (the gains are read from each run's metadata).
    gain_sources : mapping of str to str, optional
        Where each run's gains come from (``"retuned"``, ``"paper"``, ``"gains-file"``,
        as :attr:`~.setup.ControllerSpec.gain_source`); a run without an entry is
        marked ``"given"``.

    Returns
    -------
    str
        E.g. ``"classical (retuned gains): G_V1=-0.5023, ..."``.
    """
    lines = []
    for label, r in results.items():
        names = r.metadata.get("gain_names", [])
        values = r.metadata.get("gains", [])
        src = (gain_sources or {}).get(label, "given")
        vals = ", ".join(f"{n}={float(v):.4g}" for n, v in zip(names, values, strict=False))
        lines.append(f"{label} ({src} gains): {vals or 'none'}")
    return "\n".join(lines)


def _title(fig: Figure, title: str) -> None:
    fig.suptitle(title, fontsize=10)


def _gains_of(label: str, r: SimulationResult, gain_sources: Mapping[str, str] | None) -> str:
    """``"retuned gains: K11=1.25, ..."``: where the run's gains come from, their values."""
    names = r.metadata.get("gain_names", [])
    values = r.metadata.get("gains", [])
    src = (gain_sources or {}).get(label, "given")
    vals = ", ".join(f"{n}={float(v):.4g}" for n, v in zip(names, values, strict=False))
    return f"{src} gains: {vals or 'none'}"


def _label(label: str, r: SimulationResult, gain_sources: Mapping[str, str] | None = None) -> str:
    status = STATUS_WORDS.get(r.status, r.status)
    err = r.metrics.get("max_path_error_mm", np.nan)
    return f"{label} ({_gains_of(label, r, gain_sources)}; {status}; max path error {err:.3g} mm)"


def _draw_order(runs: Mapping[str, SimulationResult]) -> list[tuple[int, str, SimulationResult]]:
    """(zorder, label, run): the first run (the velocity-ratio law) is drawn on top."""
    n = len(runs)
    return [(n - i + 2, k, r) for i, (k, r) in enumerate(runs.items())]


def _span(arrays: Sequence[np.ndarray], margin: float = 0.06) -> tuple[float, float]:
    """Limits holding every value of ``arrays``, with a relative margin."""
    lo = min(float(np.min(a)) for a in arrays if a.size)
    hi = max(float(np.max(a)) for a in arrays if a.size)
    pad = margin * max(hi - lo, 1e-9)
    return lo - pad, hi + pad


def _clip(
    ax: Axes, runs: Mapping[str, SimulationResult], field: str, lim: tuple[float, float], unit: str
) -> list[str]:
    """Mark the runs that go beyond ``lim`` at the edge; say how far, above ``ax``."""
    notes = []
    for label, r in runs.items():
        y = getattr(r, field)[:, 0]
        out = np.flatnonzero((y < lim[0]) | (y > lim[1]))
        if not out.size:
            continue
        k = int(np.argmax(np.abs(y)))
        shown = out[:: max(1, out.size // 150)]  # a marker per stretch, not per sample
        for sign, marker in ((1, "^"), (-1, "v")):
            pick = shown[np.sign(y[shown]) == sign]
            ax.plot(
                r.t[pick],
                np.clip(y[pick], *lim),
                ls="none",
                marker=marker,
                ms=3.5,
                color=controller_colour(label),
                clip_on=False,
                zorder=10,
            )
        notes.append(
            f"{label}: beyond this scale for {100 * out.size / y.size:.2g}% of samples "
            f"(t = {r.t[out[0]]:.2f}-{r.t[out[-1]]:.2f} s), reaching {y[k]:.3g} {unit} "
            f"at t = {r.t[k]:.2f} s (markers at the edge)"
        )
    if notes:
        ax.set_title("\n".join(notes), fontsize=7, loc="right")
    return notes


#: A command sample within this time of a sample where a motor limit was active does
#: not set the command axis' scale, s (25 servo time constants of 10 ms).
LIMIT_EPISODE_PAD_S = 0.25


def _away_from_limits(r: SimulationResult, pad_s: float = LIMIT_EPISODE_PAD_S) -> np.ndarray:
    """Samples further than ``pad_s`` from any sample where a motor limit was active."""
    limited = np.asarray(r.speed_saturated | r.accel_limited, dtype=float)
    if r.t.size < 2 or not limited.any():
        return np.ones(r.t.size, dtype=bool)
    n, w = r.t.size, int(round(pad_s / float(r.t[1] - r.t[0])))
    count = np.concatenate(([0.0], np.cumsum(limited)))  # limited samples before each index
    i = np.arange(n)
    near = count[np.minimum(n, i + w + 1)] - count[np.maximum(0, i - w)] > 0
    return ~near


def _finish(fig: Figure, axes: Sequence[Axes]) -> None:
    """One legend for the figure, below the axes (outside the data).

    Two columns while the entries are short, one when they name gains; the figure grows
    by the legend's height, so the axes keep theirs.
    """
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    ncol = 1 if max(map(len, seen), default=0) > 70 else (2 if len(seen) > 3 else len(seen))
    fig.legend(
        list(seen.values()),
        list(seen),
        loc="outside lower center",
        fontsize=7.5,
        ncol=max(ncol, 1),
        frameon=False,
    )
    fig.set_figheight(fig.get_figheight() + 0.15 * -(-len(seen) // max(ncol, 1)))


def _columns(off: Mapping[str, SimulationResult]) -> int:
    return 2 if off else 1


def _per_joint(
    results: Results, field: str, ylabel: str, title: str, gain_sources: Mapping[str, str] | None
) -> Figure:
    first = next(iter(results.values()))
    n_j = first.q.shape[1]
    on, off = _split(results)
    ncol = _columns(off)
    fig, axes = plt.subplots(
        n_j,
        ncol,
        figsize=(6.0 * ncol + 1.0, 2.4 * n_j + 2.4),
        sharex=True,
        squeeze=False,
        layout="constrained",
    )
    ref = "q_d" if field == "q" else "dq_d"
    for col, runs in enumerate((on, off)[:ncol]):
        for j in range(n_j):
            ax = axes[j, col]
            for z, label, r in _draw_order(runs):
                ax.plot(
                    r.t,
                    getattr(r, field)[:, j],
                    color=controller_colour(label),
                    lw=1.2,
                    ls=_linestyle(label, (gain_sources or {}).get(label)),
                    zorder=z,
                    label=_label(label, r, gain_sources),
                )
            ax.plot(
                first.t, getattr(first, ref)[:, j], **_REFERENCE, zorder=100, label="reference"
            )
            data = [getattr(r, field)[:, j] for r in runs.values()]
            ax.set_ylim(*_span([*data, getattr(first, ref)[:, j]]))
            ax.set_ylabel(ylabel.format(j=j + 1))
            ax.grid(alpha=0.3)
        axes[0, col].set_title(
            _ON_TITLE if col == 0 and on else _OFF_TITLE, fontsize=8, loc="left"
        )
        axes[-1, col].set_xlabel("t [s]")
    _title(fig, title)
    _finish(fig, list(axes.ravel()))
    return fig


def plot_link_angles(
    results: Results, title: str = "Link angles", gain_sources: Mapping[str, str] | None = None
) -> Figure:
    """Joint angles q_i(t) of every run with the reference (Figs. 4, 9 of the paper).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title (the legend names the gains of every run).
    gain_sources : mapping of str to str, optional
        Where each run's gains come from (:func:`gains_caption`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    return _per_joint(results, "q", "q{j} [rad]", title, gain_sources)


def plot_link_velocities(
    results: Results,
    title: str = "Link velocities",
    gain_sources: Mapping[str, str] | None = None,
) -> Figure:
    """Joint velocities dq_i(t) with the reference (Figs. 5, 10 of the paper).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title (the legend names the gains of every run).
    gain_sources : mapping of str to str, optional
        Where each run's gains come from (:func:`gains_caption`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    return _per_joint(results, "dq", "dq{j} [rad/s]", title, gain_sources)


def plot_paths(
    results: Results,
    title: str = "End-effector path",
    reach: float | None = None,
    gain_sources: Mapping[str, str] | None = None,
) -> Figure:
    """End-effector paths against the reference (Figs. 6, 8 of the paper).

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title (the legend names the gains of every run).
    reach : float, optional
        L1 + L2, m: draws the outer workspace boundary, where q2 = 0 and det J = 0.
    gain_sources : mapping of str to str, optional
        Where each run's gains come from (:func:`gains_caption`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    first = next(iter(results.values()))
    on, off = _split(results)
    # the runs on the path share one large panel; each run off the path gets a panel of
    # its own (two off-path runs of one colour were told apart only by their dashes)
    n_off = len(off)
    off_cols = 2 if n_off > 2 else (1 if n_off else 0)
    off_rows = -(-n_off // off_cols) if n_off else 1
    fig = plt.figure(
        figsize=(5.6 * (1 + (off_cols > 0)) + 0.8, 7.2 if off_rows < 2 else 7.8),
        layout="constrained",
    )
    grid = fig.add_gridspec(off_rows, 1 + off_cols, width_ratios=[off_cols or 1] + [1] * off_cols)
    panels: list[tuple[Axes, dict[str, SimulationResult], str]] = []
    if on or not off:
        panels.append((fig.add_subplot(grid[:, 0]), dict(on), _ON_TITLE))
    for k, (label, r) in enumerate(off.items()):
        ax = fig.add_subplot(grid[k // off_cols, 1 + k % off_cols])
        panels.append((ax, {label: r}, f"{label}: left the path, own scale"))
    for ax, runs, head in panels:
        ax.plot(
            first.X_d[:, 0], first.X_d[:, 1], **_REFERENCE, zorder=100, label="reference X_d(t)"
        )
        for z, label, r in _draw_order(runs):
            c = controller_colour(label)
            ls = _linestyle(label, (gain_sources or {}).get(label))
            if label in off:  # solid until it leaves the path, faint after
                err = np.asarray(r.path_error, dtype=float) * 1e3
                gone = np.flatnonzero(~(err <= TASK_MAX_PATH_ERROR_MM))
                k0 = int(gone[0]) if gone.size else r.X.shape[0]
                ax.plot(r.X[k0:, 0], r.X[k0:, 1], color=c, lw=0.6, alpha=0.35, ls=ls, zorder=z)
                if gone.size:
                    ax.plot(*r.X[k0], "x", color="black", ms=6, zorder=z + 1)
                ax.plot(
                    r.X[: k0 + 1, 0],
                    r.X[: k0 + 1, 1],
                    color=c,
                    lw=1.4,
                    ls=ls,
                    zorder=z,
                    label=_label(label, r, gain_sources),
                )
            else:
                ax.plot(
                    r.X[:, 0],
                    r.X[:, 1],
                    color=c,
                    lw=1.2,
                    zorder=z,
                    label=_label(label, r, gain_sources),
                    ls=ls,
                )
            ax.plot(r.X[-1, 0], r.X[-1, 1], "o", color=c, ms=4, zorder=z)
        pts = [first.X_d, *(r.X for r in runs.values())]
        lo = np.min([p.min(0) for p in pts], axis=0)
        hi = np.max([p.max(0) for p in pts], axis=0)
        centre, half = (lo + hi) / 2, 0.58 * float(np.max(hi - lo)) + 0.01  # square view
        if reach:
            th = np.linspace(0, 2 * np.pi, 400)
            ax.plot(
                reach * np.cos(th),
                reach * np.sin(th),
                color=_BOUNDARY,
                lw=0.8,
                label="|X| = L1 + L2 (q2 = 0, det J = 0)",
            )
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal")  # square views
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(head, fontsize=8, loc="left")
        ax.grid(alpha=0.3)
    if off:  # the faint part and the cross, in words
        ax.plot([], [], color="0.4", lw=0.6, alpha=0.5, label=_AFTER_LEAVING)
        ax.plot([], [], "x", color="black", ms=6, label=_LEFT_MARK)
    _title(fig, title)
    _finish(fig, fig.axes)
    return fig


_EVERY_SAMPLE = "command, faint: every sample"
_MEAN_LABEL = f"command, bold: running mean over {COMMAND_MEAN_WINDOW_S:g} s"


def plot_motor_command(
    results: Results, title: str = "Motor command", gain_sources: Mapping[str, str] | None = None
) -> Figure:
    """Motor speed and motor command of every run (Figs. 7, 11 of the paper).

    Top: the motor's speed ``w_s``, what the 10 ms servo makes of the command; bottom:
    the held command after the speed limit, ``w_s_applied``, which chatters from sample
    to sample with quantised encoders (differentiated angles). Linear axes. On the
    left (runs on the path) the speed's limits come from those runs, the command's from
    their samples away from motor-limit episodes (module notes); a command beyond them
    is clipped, marked at the edge, and how far it went is written above the axes. On
    the right (runs off the path), the motor limit is dotted. The first
    run (the velocity-ratio law) is drawn on top.

    Parameters
    ----------
    results : dict of str to SimulationResult
        Runs by label, as in :attr:`Reproduction.results`.
    title : str
        Figure title (the legend names the gains of every run).
    gain_sources : mapping of str to str, optional
        Where each run's gains come from (:func:`gains_caption`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure; close it when done.
    """
    on, off = _split(results)
    ncol = _columns(off)
    fig, axes = plt.subplots(
        2, ncol, figsize=(6.0 * ncol + 1.0, 7.6), sharex=True, squeeze=False, layout="constrained"
    )
    limit = next(iter(results.values())).metadata.get("motor", {}).get("speed_limit")
    rows = (("w_s", "motor speed w_s [rad/s]"), ("w_s_applied", "command w_s_applied [rad/s]"))
    for col, runs in enumerate((on, off)[:ncol]):
        for row, (field, ylabel) in enumerate(rows):
            ax = axes[row, col]
            for z, label, r in _draw_order(runs):
                y = getattr(r, field)[:, 0]
                style = {
                    "color": controller_colour(label),
                    "ls": _linestyle(label, (gain_sources or {}).get(label)),
                    "zorder": z,
                }
                if field == "w_s_applied":  # every sample faint, the running mean bold
                    ax.plot(r.t, y, lw=0.5, alpha=0.3, **style)
                    y = running_mean(r.t, y)
                ax.plot(r.t, y, lw=1.1, label=_label(label, r, gain_sources), **style)
            if field == "w_s_applied":
                ax.plot([], [], color="0.4", lw=0.5, alpha=0.5, label=_EVERY_SAMPLE)
                ax.plot([], [], color="0.4", lw=1.1, label=_MEAN_LABEL)
            if col == 0 and on:
                data = [getattr(r, field)[:, 0] for r in runs.values()]
                if field == "w_s_applied":  # a command at its limit sets no scale
                    data = [
                        d[_away_from_limits(r)] for d, r in zip(data, runs.values(), strict=True)
                    ]
                lim = _span(data)
                ax.set_ylim(*lim)
                _clip(ax, runs, field, lim, "rad/s")
            elif limit and np.isfinite(limit):
                for sgn in (-1, 1):
                    ax.axhline(sgn * limit, **_LIMIT, label="motor speed limit")
                ax.set_ylim(-1.1 * limit, 1.1 * limit)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        head = _ON_TITLE if col == 0 and on else _OFF_TITLE
        axes[0, col].set_title(head, fontsize=8, loc="left")
        axes[-1, col].set_xlabel("t [s]")
    _title(fig, title)
    _finish(fig, list(axes.ravel()))
    return fig


#: Controllers drawn in the paper-style figures (the paper's two and the fair baseline);
#: every controller appears in the ``all_paths`` figure.
FIGURE_CONTROLLERS = ("velocity-ratio", "classical", "cartesian")
_QUANTITY_WORDS = {
    "angles": "link angles",
    "velocities": "link velocities",
    "path": "end-effector path",
    "motor": "motor speed and command",
}


def paper_figures(
    experiment: Experiment,
    results: Results,
    reach: float | None = None,
    gain_sources: Mapping[str, str] | None = None,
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
    gain_sources : mapping of str to str, optional
        Where each run's gains come from, by label (``{s.label: s.gain_source}`` of
        :attr:`Reproduction.specs`); named in every title.

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        Figures by file stem.
    """
    makers: dict[str, Callable[..., Figure]] = {
        "angles": plot_link_angles,
        "velocities": plot_link_velocities,
        "path": plot_paths,
        "motor": plot_motor_command,
    }
    main = {k: v for k, v in results.items() if k in FIGURE_CONTROLLERS} or dict(results)
    out = {}
    for quantity, make in makers.items():
        num = PAPER_FIGURES[(experiment, quantity)]
        title = f"{experiment}: {_QUANTITY_WORDS[quantity]} (paper Fig. {num})"
        extra: dict[str, Any] = {"reach": reach} if quantity == "path" else {}
        out[f"fig{num:02d}_{experiment}_{quantity}"] = make(
            main, title=title, gain_sources=gain_sources, **extra
        )
    out[f"{experiment}_all_paths"] = plot_paths(
        results, title=f"{experiment}: every controller", reach=reach, gain_sources=gain_sources
    )
    return out
