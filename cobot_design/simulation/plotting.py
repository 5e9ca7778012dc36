"""Figures of a :class:`~cobot_design.simulation.SimulationResult` (matplotlib).

Plotting takes results and never recomputes them. Matplotlib is imported on first use.

A figure draws at most :data:`MAX_PLOT_POINTS` buckets per line (:func:`plot_samples`):
a long run is decimated to each bucket's first, smallest and largest sample of every
drawn signal, so its peaks stay visible and the figures' memory does not grow with the
run (``simulate --t-f 8000`` peaked at 6.18 GB with figures of every sample, 3.13 GB
with these, as without figures; ``cobot_design.simulation.budget``'s notes).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._io import atomic_write
from .result import SimulationResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "COMMAND_MEAN_WINDOW_S",
    "running_mean",
    "MAX_PLOT_POINTS",
    "plot_samples",
    "plot_path",
    "plot_motor",
    "plot_joints",
    "plot_residual",
    "plot_result",
    "save_figures",
]


#: Buckets per drawn line; a run with more samples is decimated (:func:`plot_samples`).
MAX_PLOT_POINTS = 2000


def plot_samples(result: SimulationResult, *signals: str, max_points: int | None = None) -> Any:
    """``result`` decimated for drawing: at most ``max_points`` buckets of samples.

    In each bucket of consecutive samples, the first one and, for every column of the
    named ``signals``, the smallest and the largest are kept (a min/max envelope: a
    spike of one sample is still drawn). A run of ``max_points`` samples or fewer is
    returned as it is.

    Parameters
    ----------
    result : SimulationResult
        The run.
    *signals : str
        The per-sample arrays drawn (attribute names, e.g. ``"w_s"``).
    max_points : int, optional
        Buckets per line (positive; default :data:`MAX_PLOT_POINTS`).

    Returns
    -------
    SimulationResult or object
        ``result``, or a view whose per-sample arrays hold the kept samples (every
        other attribute is the result's).
    """
    if max_points is None:
        max_points = MAX_PLOT_POINTS
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
        raise ValueError(f"max_points must be a positive integer, got {max_points!r}")
    n = len(result.t)
    if n <= max_points:
        return result
    size = -(-n // int(max_points))
    starts = np.arange(0, n, size)
    keep: list[np.ndarray] = [starts, np.array([n - 1])]
    pad = starts.size * size - n
    for name in signals:
        a = np.asarray(getattr(result, name), dtype=float).reshape(n, -1)
        for col in a.T:
            b = np.concatenate([col, np.full(pad, np.nan)]).reshape(-1, size)
            b = np.where(np.isfinite(b), b, np.nan)
            finite = np.isfinite(b).any(axis=1)
            lo = np.nanargmin(np.where(finite[:, None], b, 0.0), axis=1)
            hi = np.nanargmax(np.where(finite[:, None], b, 0.0), axis=1)
            keep += [starts + lo, starts + hi]
    idx = np.unique(np.concatenate(keep).astype(np.intp))
    return _Thinned(result, idx[idx < n], n)


class _Thinned:
    """A result's view holding the samples ``idx`` of each per-sample array."""

    def __init__(self, result: SimulationResult, idx: np.ndarray, n: int) -> None:
        self._result, self._idx, self._n = result, idx, n

    def __getattr__(self, name: str) -> Any:
        v = getattr(self._result, name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == self._n:
            return v[self._idx]
        return v


def _axes(ax: Any):
    if ax is not None:
        return ax.figure, ax
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    return fig, ax


#: Window of the running mean drawn over a chattering motor command, s.
COMMAND_MEAN_WINDOW_S = 0.1


def running_mean(
    t: np.ndarray, y: np.ndarray, window_s: float = COMMAND_MEAN_WINDOW_S
) -> np.ndarray:
    """Centred running mean of ``y`` over ``window_s`` seconds (shorter at the ends).

    The command chatters from sample to sample with quantised encoders (and between the
    limits where a law saturates); drawn sample by sample it is a solid block, its mean
    over a tenth of a second shows what the motor is asked to do on average.

    Parameters
    ----------
    t : numpy.ndarray, (n,)
        Uniform sample times, s.
    y : numpy.ndarray, (n,)
        Samples.
    window_s : float
        Window length, s (> 0).

    Returns
    -------
    numpy.ndarray, (n,)
    """
    y = np.asarray(y, dtype=float)
    if not window_s > 0:
        raise ValueError(f"window_s must be > 0, got {window_s!r}")
    if y.size < 2:
        return y.copy()
    half = max(int(round(window_s / (2 * float(t[1] - t[0])))), 0)
    c = np.concatenate(([0.0], np.cumsum(y)))
    i = np.arange(y.size)
    lo, hi = np.maximum(i - half, 0), np.minimum(i + half + 1, y.size)
    return (c[hi] - c[lo]) / (hi - lo)


def plot_path(result: SimulationResult, ax: Any = None) -> Figure:
    """End-effector path X against the reference X_d, m (equal axes).

    Parameters
    ----------
    result : SimulationResult
        The run to plot.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure by default.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the axes.
    """
    result = plot_samples(result, "X", "X_d")  # a few thousand points per line
    fig, ax = _axes(ax)
    # the run broad and pale underneath, the reference thin on top: a run on its path
    # would otherwise hide the reference it follows
    ax.plot(result.X[:, 0], result.X[:, 1], lw=3.0, alpha=0.45, label="end effector $X$")
    ax.plot(result.X_d[:, 0], result.X_d[:, 1], "k--", lw=0.9, label="reference $X_d$")
    ax.plot(*result.X[0], "o", ms=4, label="start")
    t_end = result.metrics.get("end_reached_time_s")
    if t_end is not None and np.isfinite(t_end):  # what follows is not in the metrics
        k = min(int(np.searchsorted(result.t, t_end)), len(result.t) - 1)
        ax.plot(*result.X[k], "s", ms=5, color="C3", label=f"end reached, t = {t_end:.3g} s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title(
        f"{result.metadata.get('path', '')}: "
        f"RMS path error {result.metrics.get('rms_path_error_mm', np.nan):.2f} mm"
    )
    return fig


def plot_motor(result: SimulationResult, ax: Any = None) -> Figure:
    """Motor speed w_s and the controller's command, rad/s, against time, s (every gear).

    Parameters
    ----------
    result : SimulationResult
        The run to plot.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure by default.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the axes.
    """
    result = plot_samples(result, "w_s", "w_s_cmd")  # a few thousand points per line
    fig, ax = _axes(ax)
    g = result.w_s.shape[1]
    for k in range(g):  # one motor per gear (N - 1 of them)
        sub, tag = ("s", "") if g == 1 else (f"s,{k + 1}", f" {k + 1}")
        # the speed broad and pale underneath; over it the command, every sample faint
        # and its running mean dark: drawn under the speed the command was hidden, drawn
        # sample by sample on top a chattering command (encoders) hid the speed
        speed = f"$\\omega_{{{sub}}}$ (motor{tag})"
        (line,) = ax.plot(result.t, result.w_s[:, k], lw=3.0, alpha=0.45, label=speed)
        dark = "black" if g == 1 else line.get_color()
        cmd = result.w_s_cmd[:, k]
        ax.plot(result.t, cmd, lw=0.5, alpha=0.3, color=dark, label="command, every sample")
        ax.plot(
            result.t,
            running_mean(result.t, cmd),
            lw=0.9,
            color=dark,
            ls="--" if g > 1 else "-",
            label=f"command, {COMMAND_MEAN_WINDOW_S:g} s running mean",
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("motor speed (rad/s)")
    # above the axes, one row per motor (its colour): inside, the legend of 3 links (6
    # entries) covered the speeds and commands of the first second
    handles, labels = ax.get_legend_handles_labels()
    order = [3 * k + j for j in range(3) for k in range(g)]  # columns filled first
    ax.legend(
        [handles[i] for i in order],
        [labels[i] for i in order],
        fontsize=8,
        ncol=3,
        loc="lower center",
        bbox_to_anchor=(0.5, 1.01),
        borderaxespad=0.0,
        frameon=False,
    )
    return fig


def plot_joints(result: SimulationResult, ax: Any = None) -> Figure:
    """Joint angles and their references, rad, against time, s.

    Parameters
    ----------
    result : SimulationResult
        The run to plot.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure by default.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the axes.
    """
    result = plot_samples(result, "q", "q_d")  # a few thousand points per line
    fig, ax = _axes(ax)
    for j in range(result.q.shape[1]):
        (line,) = ax.plot(result.t, result.q[:, j], lw=3.0, alpha=0.45, label=f"$q_{j + 1}$")
        ax.plot(  # on top, darker: the joint on its reference would hide it
            result.t,
            result.q_d[:, j],
            "--",
            color=line.get_color(),
            lw=0.9,
            label=f"$q_{{d{j + 1}}}$",
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("joint angle (rad)")
    ax.legend(fontsize=8, ncol=2)
    return fig


def plot_residual(result: SimulationResult, ax: Any = None) -> Figure:
    """Gear-constraint residual |A dq - S w_s| (Eq. 1), m/s, on a log scale.

    With several gears (N > 2 links), the largest entry of the residual at each sample.

    Parameters
    ----------
    result : SimulationResult
        The run to plot.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into; a new figure by default.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding the axes.
    """
    result = plot_samples(result, "gear_residual")  # a few thousand points per line
    fig, ax = _axes(ax)
    r = np.max(np.abs(result.gear_residual), axis=1)
    # a residual of exactly 0 has no place on a log axis: left out (a gap), not raised
    # to a floor (a floor drew spikes down to 1e-20 wherever the residual was exact)
    exact = ~(r > 0)
    ax.semilogy(result.t, np.where(exact, np.nan, r), lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("$|A\\dot q - S\\omega_s|$ (m/s)")
    if exact.any():
        ax.set_title(
            f"exactly 0 (gaps) at {100 * exact.mean():.2g}% of samples", fontsize=8, loc="right"
        )
    return fig


def plot_result(result: SimulationResult) -> Figure:
    """A 2 x 2 overview: path, joint angles, motor speed, gear residual.

    Parameters
    ----------
    result : SimulationResult
        The run to plot.

    Returns
    -------
    matplotlib.figure.Figure
        A new 11 x 8 inch figure.
    """
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(11, 8), layout="constrained")
    plot_path(result, axs[0, 0])
    plot_joints(result, axs[0, 1])
    plot_motor(result, axs[1, 0])
    plot_residual(result, axs[1, 1])
    fig.suptitle(
        f"{result.metadata.get('controller', '')} / "
        f"{result.metadata.get('human', {}).get('name', '')}: {result.status}"
    )
    return fig


def save_figures(result: SimulationResult, folder: str | os.PathLike[str]) -> list[Path]:
    """Write the figures into ``folder`` atomically; return the files.

    The files are ``path.png``, ``joints.png``, ``motor.png``, ``residual.png`` and
    ``overview.png``.

    Parameters
    ----------
    result : SimulationResult
        The run to plot.
    folder : path-like
        Output folder (created if needed); existing files are replaced.

    Returns
    -------
    list of pathlib.Path
        The five files written, in the order above.
    """
    import matplotlib.pyplot as plt

    folder = Path(folder)
    out = []
    for name, make in (
        ("path", plot_path),
        ("joints", plot_joints),
        ("motor", plot_motor),
        ("residual", plot_residual),
        ("overview", plot_result),
    ):
        fig = make(result)
        out.append(
            atomic_write(
                folder / f"{name}.png", functools.partial(fig.savefig, format="png", dpi=120)
            )
        )
        plt.close(fig)
    return out
