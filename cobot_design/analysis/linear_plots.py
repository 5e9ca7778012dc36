r"""Plots of the linear analysis: eigenvalues, stability along a path, gain maps, sweeps.

Every function takes results of :mod:`cobot_design.analysis.linear` and
:mod:`cobot_design.analysis.linear_maps` and draws them; nothing is recomputed. Without
an ``ax`` (or ``fig``) a new :class:`matplotlib.figure.Figure` is created without
pyplot (headless); in a notebook pass axes from ``plt.subplots``.

Growth rates are in 1/s: ``ln(rho) / T_s`` for frozen-time eigenvalues (``rho`` the
spectral radius per sample), or the largest finite-time Lyapunov exponent over a window.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import SymLogNorm
from matplotlib.figure import Figure

from .linear import LinearisedLoop
from .linear_maps import StabilityMap, TimingSweep

__all__ = ["plot_eigenvalues", "plot_path_stability", "plot_stability_map", "plot_timing_sweep"]


def _ax(ax: Axes | None, size=(5.0, 4.2)) -> Axes:
    if ax is not None:
        return ax
    return Figure(figsize=size, layout="constrained").subplots()


def plot_eigenvalues(
    lin: LinearisedLoop,
    *,
    ax: Axes | None = None,
    plane: str = "z",
    zoom: float | None = None,
    colorbar: bool = True,
) -> Axes:
    """Draw the reduced model's eigenvalues at every point, coloured by time.

    Parameters
    ----------
    lin : LinearisedLoop
        From :func:`~cobot_design.analysis.linearise_loop`.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.
    plane : {"z", "s"}
        Discrete eigenvalues with the unit circle, or the equivalent continuous poles
        ``ln(z) / T_s`` (1/s) with the imaginary axis.
    zoom : float, optional
        Half-width of the view around ``z = 1`` (``"z"``) or ``s = 0`` (``"s"``).
    colorbar : bool
        Add a colour bar of the time.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if plane not in ("z", "s"):
        raise ValueError(f"plane must be 'z' or 's', got {plane!r}")
    ax = _ax(ax)
    vals = lin.eigenvalues if plane == "z" else lin.continuous_poles
    t = np.repeat(lin.t[:, None], vals.shape[1], axis=1)
    ok = np.isfinite(vals)
    sc = ax.scatter(vals.real[ok], vals.imag[ok], c=t[ok], s=12, cmap="viridis")
    if plane == "z":
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(th), np.sin(th), color="0.4", lw=0.8)
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        c0 = 1.0
    else:
        ax.axvline(0.0, color="0.4", lw=0.8)
        ax.set_xlabel("Re s (1/s)")
        ax.set_ylabel("Im s (rad/s)")
        c0 = 0.0
    if zoom is not None:
        ax.set_xlim(c0 - zoom, c0 + zoom)
        ax.set_ylim(-zoom, zoom)
    if plane == "z" and zoom is None:
        ax.set_aspect("equal")
    # two lines: one ran off the figure and under the colour bar for long names
    ax.set_title(
        f"{lin.metadata.get('controller', '')} on {lin.metadata.get('path', '')}\n"
        f"eigenvalues ({plane})",
        fontsize=10,
    )
    if colorbar:
        ax.figure.colorbar(sc, ax=ax, label="t (s)")
    return ax


def plot_path_stability(lin: LinearisedLoop, *, fig: Figure | None = None) -> Figure:
    """Growth rate, dominant damping and the path coloured by growth rate.

    Parameters
    ----------
    lin : LinearisedLoop
        From :func:`~cobot_design.analysis.linearise_loop`.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into; a new one by default.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = fig or Figure(figsize=(10, 3.8), layout="constrained")
    a1, a2, a3 = fig.subplots(1, 3)
    g = lin.growth_rate
    a1.plot(lin.t, g, ".-", lw=1, label="frozen ln(rho)/T_s")
    if np.isfinite(lin.exponents).any():
        win = lin.metadata.get("window")
        a1.plot(
            lin.t,
            lin.exponents[:, 0],
            "s--",
            ms=3,
            lw=1,
            label=f"finite-time exponent ({win:g} s window)",
        )
        a1.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    a1.axhline(0.0, color="0.4", lw=0.8)
    sat = lin.saturated
    if sat.any():
        a1.plot(lin.t[sat], g[sat], "x", color="crimson", label="saturated")
        a1.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    a1.set_xlabel("t (s)")
    a1.set_ylabel("growth rate (1/s)")
    a1.set_title("largest growth rate along the path", fontsize=10)
    s = lin.continuous_poles
    for j in range(s.shape[1]):
        a2.semilogy(lin.t, np.abs(s[:, j]), ".", ms=3, label=f"mode {j + 1}")
    a2.set_xlabel("t (s)")
    a2.set_ylabel("|s| (1/s)")
    a2.set_title("mode speeds (by |z|, slowest first)", fontsize=10)
    a2.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    sc = a3.scatter(
        lin.X[:, 0],
        lin.X[:, 1],
        c=g,
        cmap="coolwarm",
        norm=SymLogNorm(0.1, vmin=-max(abs(g).max(), 0.2), vmax=max(abs(g).max(), 0.2)),
    )
    a3.set_aspect("equal")
    a3.set_xlabel("x (m)")
    a3.set_ylabel("y (m)")
    a3.set_title("growth rate along the path", fontsize=10)
    fig.colorbar(sc, ax=a3, label="1/s")
    return fig


def plot_stability_map(
    smap: StabilityMap,
    *,
    ax: Axes | None = None,
    log: bool | None = None,
    mark: tuple[float, float] | None = None,
    colorbar: bool = True,
) -> Axes:
    """Draw the growth rate over the gain grid with the ``growth_tol`` contour.

    Parameters
    ----------
    smap : StabilityMap
        From :func:`~cobot_design.analysis.stability_map`.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.
    log : bool, optional
        Logarithmic gain axes (default: when all values are positive and span more
        than a decade).
    mark : (float, float), optional
        A gain pair to mark (e.g. the paper's).
    colorbar : bool
        Add a colour bar.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _ax(ax)
    x, y, g = smap.x, smap.y, smap.growth_rate
    if log is None:
        log = bool(
            np.all(x > 0) and np.all(y > 0) and x.max() / x.min() > 10 and y.max() / y.min() > 10
        )
    lim = float(np.nanmax(np.abs(g))) if np.isfinite(g).any() else 1.0
    lim = max(lim, 2 * smap.growth_tol, 1.0)
    norm = SymLogNorm(linthresh=max(smap.growth_tol, 1e-3), vmin=-lim, vmax=lim)
    mesh = ax.pcolormesh(
        x, y, np.ma.masked_invalid(g), cmap="coolwarm", norm=norm, shading="nearest"
    )
    if x.size > 1 and y.size > 1 and np.isfinite(g).sum() > 3:
        ax.contour(
            x, y, np.nan_to_num(g, nan=lim), levels=[smap.growth_tol], colors="k", linewidths=1.2
        )
    XX, YY = np.meshgrid(x, y)
    un = smap.unstable
    ax.plot(XX[un], YY[un], "x", color="k", ms=4, lw=0.6, label=f"> {smap.growth_tol:g} 1/s")
    if (~smap.reached).any():
        ax.plot(
            XX[~smap.reached],
            YY[~smap.reached],
            "s",
            mfc="none",
            color="0.2",
            ms=6,
            label="run did not reach t",
        )
    if smap.saturated.any():
        ax.plot(
            XX[smap.saturated],
            YY[smap.saturated],
            "o",
            mfc="none",
            color="purple",
            ms=7,
            label="motor saturated at t",
        )
    if mark is not None:
        ax.plot(*mark, "*", color="gold", mec="k", ms=13, label="marked gains")
    if log:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel(smap.names[0])
    ax.set_ylabel(smap.names[1])
    kind = (
        "finite-time exponent over the window"
        if smap.metric == "window"
        else "frozen-time ln(rho)/T_s"
    )
    ax.set_title(f"{smap.metadata.get('controller', '')}, t = {smap.t:g} s\n{kind}", fontsize=9)
    # below the axes: in the lower left corner it covered cells of the map
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, frameon=False)
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label="growth rate (1/s)")
    return ax


def plot_timing_sweep(sweep: TimingSweep, *, ax: Axes | None = None) -> Axes:
    """Growth rates (frozen and windowed) and dominant poles against ``T_s`` or ``tau``.

    Parameters
    ----------
    sweep : TimingSweep
        From :func:`~cobot_design.analysis.timing_sweep`.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _ax(ax)
    v = sweep.values * 1e3
    ax.semilogx(v, sweep.growth_rate, "o-", label="frozen ln(rho)/T_s")
    if np.isfinite(sweep.exponent).any():
        ax.semilogx(v, sweep.exponent, "s--", label="finite-time exponent")
    for j in range(min(4, sweep.poles.shape[1])):
        ax.semilogx(v, sweep.poles[:, j].real, ":", lw=1, color="0.5")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_yscale("symlog", linthresh=1.0)
    name = "T_s" if sweep.parameter == "T_s" else "motor time constant tau"
    ax.set_xlabel(f"{name} (ms)")
    ax.set_ylabel("1/s (dotted: Re s of each mode)")
    ax.set_title(f"effect of {name} at t = {sweep.t:g} s", fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    return ax
