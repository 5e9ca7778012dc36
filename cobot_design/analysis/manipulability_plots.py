r"""Plots of manipulability results: workspace and joint-space maps, ellipses, profiles.

Every function takes results of :mod:`cobot_design.analysis.manipulability_maps` and
draws them; nothing is recomputed. Without an ``ax`` (or ``fig``) a new
:class:`matplotlib.figure.Figure` is created without pyplot, so the functions work
headless (Agg) and in scripts; in a notebook pass axes from ``plt.subplots``.

The velocity (manipulability) ellipse at a pose is :math:`\{J \dot q : \|\dot q\| \le 1
\text{ rad/s}\}` (Yoshikawa [1]_): semi-axes the singular values of J (m/s per rad/s),
major axis at the stored ``ellipse_angle``. Drawn over the path it is scaled by a time
``scale`` (s) to become a length; at a singular pose it collapses to a segment along the
only direction the end effector can move.

References
----------
.. [1] T. Yoshikawa, "Manipulability of robotic mechanisms", The International Journal
   of Robotics Research 4(2), 3-9, 1985.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse

from .manipulability import MEASURE_LABELS, MEASURE_UNITS, MEASURES, Measure, SingularLocus
from .manipulability_maps import JointSpaceMap, ManipulabilityProfile, WorkspaceMap

__all__ = [
    "plot_workspace_map",
    "plot_workspace_maps",
    "plot_joint_space_map",
    "plot_manipulability_ellipses",
    "plot_profile",
]

_LOCUS_STYLES: tuple[dict[str, Any], ...] = (  # four: a 3-link chain has four loci
    {"color": "crimson", "ls": "--"},
    {"color": "darkorange", "ls": ":"},
    {"color": "magenta", "ls": "-."},
    {"color": "black", "ls": (0, (1, 1))},
)
_PATH_COLORS = ("white", "black", "magenta", "cyan", "yellow")


def _new_ax(ax: Axes | None, figsize: tuple[float, float] = (5.5, 4.5)) -> Axes:
    if ax is not None:
        return ax
    return Figure(figsize=figsize, layout="constrained").subplots()


def _label(measure: str) -> str:
    return f"{MEASURE_LABELS[measure]} [{MEASURE_UNITS[measure]}]"


def _paths(paths: Any) -> list[tuple[str, np.ndarray, int | None]]:
    """Normalise overlays to (label, X (n, 2), index of minimum w or None)."""
    if isinstance(paths, (ManipulabilityProfile, np.ndarray)) or (
        isinstance(paths, tuple) and len(paths) == 2 and isinstance(paths[0], str)
    ):
        paths = [paths]
    out: list[tuple[str, np.ndarray, int | None]] = []
    for i, p in enumerate(paths):
        if isinstance(p, ManipulabilityProfile):
            out.append((p.source, np.asarray(p.X), p.minimum("yoshikawa").index))
        elif isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str):
            out.append((p[0], np.asarray(p[1], dtype=float), None))
        else:
            X = np.asarray(p, dtype=float)
            if X.ndim != 2 or X.shape[1] != 2:
                raise ValueError(f"path overlay {i} must have shape (n, 2), got {X.shape}")
            out.append((f"path {i + 1}", X, None))
    return out


def _draw_loci(ax: Axes, loci: Sequence[SingularLocus]) -> None:
    for k, locus in enumerate(loci):
        r = float(np.mean(np.hypot(locus.X[:, 0], locus.X[:, 1])))
        style = _LOCUS_STYLES[k % len(_LOCUS_STYLES)]
        ax.plot(*locus.X.T, lw=1.2, label=f"singular: {locus.label} (|X| = {r:.3g} m)", **style)


def _draw_paths(ax: Axes, paths: Any) -> None:
    for k, (label, X, i_min) in enumerate(_paths(paths)):
        color = _PATH_COLORS[k % len(_PATH_COLORS)]
        outline = [patheffects.Stroke(linewidth=3.4, foreground="black"), patheffects.Normal()]
        # outlined: a white path is seen on a bright map and in the legend
        ax.plot(X[:, 0], X[:, 1], color=color, lw=2.0, label=label, path_effects=outline)
        ax.plot(X[0, 0], X[0, 1], "o", color=color, ms=5, mec="k")
        if i_min is not None:
            ax.plot(X[i_min, 0], X[i_min, 1], "X", color=color, ms=9, mec="k")


def plot_workspace_map(
    wmap: WorkspaceMap,
    measure: Measure = "yoshikawa",
    *,
    ax: Axes | None = None,
    paths: Any = (),
    loci: bool = True,
    cmap: str = "viridis",
    colorbar: bool = True,
    legend: bool = True,
) -> Axes:
    """Draw one measure over the workspace, with singular loci and paths.

    Parameters
    ----------
    wmap : WorkspaceMap
        From :func:`~cobot_design.analysis.workspace_map`.
    measure : str
        One of :data:`~cobot_design.analysis.MEASURES` (or ``"maxsingular"``).
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.
    paths : ManipulabilityProfile, (label, array) or array_like (n, 2), or a sequence
        Paths to overlay (m); a profile also marks its minimum of w with an ``X``.
    loci : bool
        Draw the symbolic singular loci stored in the map.
    cmap : str
        Matplotlib colormap; unreachable points are left blank.
    colorbar, legend : bool
        Add a colour bar and a legend.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _new_ax(ax)
    data = wmap.masked(measure)
    mesh = ax.pcolormesh(wmap.x, wmap.y, data, cmap=cmap, shading="nearest", rasterized=True)
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label=_label(measure), shrink=0.85)
    if loci:
        _draw_loci(ax, wmap.singular_loci)
    _draw_paths(ax, paths)
    ax.set_aspect("equal")
    ax.set_xlim(wmap.x[0], wmap.x[-1])
    ax.set_ylim(wmap.y[0], wmap.y[-1])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    how = f"elbow {wmap.elbow:+d}" if wmap.best_for is None else f"best for {wmap.best_for}"
    ax.set_title(f"{MEASURE_LABELS[measure]} ({how})", fontsize=9)
    if legend and (loci or _paths(paths)):  # below the axes: inside, it covered the map
        ax.legend(
            loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, ncol=2, frameon=False
        )
    return ax


def plot_workspace_maps(
    wmap: WorkspaceMap,
    measures: Sequence[Measure] = MEASURES,
    *,
    paths: Any = (),
    fig: Figure | None = None,
) -> Figure:
    """Draw several measures over the workspace, one panel each (2 columns).

    Parameters
    ----------
    wmap : WorkspaceMap
        From :func:`~cobot_design.analysis.workspace_map`.
    measures : sequence of str
        Measures to draw.
    paths : see :func:`plot_workspace_map`
        Paths to overlay.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into; a new one by default.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(measures)
    rows = (n + 1) // 2
    fig = fig or Figure(figsize=(10, 4.3 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, 2 if n > 1 else 1)).ravel()
    for ax, m in zip(axes, measures, strict=False):
        plot_workspace_map(wmap, m, ax=ax, paths=paths, legend=False)
    for ax in axes[n:]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:  # one legend for every panel, below them all (it covered the first map)
        fig.legend(handles, labels, loc="outside lower center", fontsize=8, ncol=2, frameon=False)
    return fig


def plot_joint_space_map(
    jmap: JointSpaceMap,
    measure: Measure = "yoshikawa",
    *,
    ax: Axes | None = None,
    trajectories: Any = (),
    loci: bool = True,
    cmap: str = "viridis",
    colorbar: bool = True,
) -> Axes:
    """Draw one measure over a grid of two joint angles.

    Parameters
    ----------
    jmap : JointSpaceMap
        From :func:`~cobot_design.analysis.joint_space_map`.
    measure : str
        One of :data:`~cobot_design.analysis.MEASURES` (or ``"maxsingular"``).
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.
    trajectories : ManipulabilityProfile or sequence of them
        Joint trajectories to overlay (their two mapped joints, wrapped into the range).
    loci : bool
        Draw the singular configurations as lines (one condition on a mapped joint) or
        points (two), shifted by multiples of 2 pi into the range.
    cmap : str
        Matplotlib colormap.
    colorbar : bool
        Add a colour bar.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _new_ax(ax)
    i, j = jmap.joints
    mesh = ax.pcolormesh(
        jmap.a, jmap.b, jmap.values[measure], cmap=cmap, shading="nearest", rasterized=True
    )
    if colorbar:
        ax.figure.colorbar(mesh, ax=ax, label=_label(measure), shrink=0.85)
    lo_a, hi_a, lo_b, hi_b = jmap.a[0], jmap.a[-1], jmap.b[0], jmap.b[-1]

    def shifts(v: float, lo: float, hi: float) -> list[float]:
        k0, k1 = int(np.ceil((lo - v) / (2 * np.pi))), int(np.floor((hi - v) / (2 * np.pi)))
        return [v + 2 * np.pi * k for k in range(k0, k1 + 1)]

    if loci:
        for k, locus in enumerate(jmap.singular_loci):
            style = _LOCUS_STYLES[k % len(_LOCUS_STYLES)]
            others = {jj: v for jj, v in locus.conditions.items() if jj not in (i, j)}
            if any(not np.isclose(np.cos(jmap.q_fixed[jj] - v), 1.0) for jj, v in others.items()):
                continue  # this singular set does not cross the map's slice
            cond_a, cond_b = locus.conditions.get(i), locus.conditions.get(j)
            label: str | None = f"singular: {locus.label}"
            if cond_a is not None and cond_b is not None:
                for va in shifts(cond_a, lo_a, hi_a):
                    for vb in shifts(cond_b, lo_b, hi_b):
                        ax.plot(va, vb, "o", color=style["color"], ms=6, label=label)
                        label = None
            elif cond_b is not None:
                for vb in shifts(cond_b, lo_b, hi_b):
                    ax.axhline(vb, lw=1.2, label=label, **style)
                    label = None
            elif cond_a is not None:
                for va in shifts(cond_a, lo_a, hi_a):
                    ax.axvline(va, lw=1.2, label=label, **style)
                    label = None
    if isinstance(trajectories, ManipulabilityProfile):
        trajectories = [trajectories]
    for k, tr in enumerate(trajectories):
        qa = np.remainder(tr.q[:, i] - lo_a, 2 * np.pi) + lo_a
        qb = np.remainder(tr.q[:, j] - lo_b, 2 * np.pi) + lo_b
        color = _PATH_COLORS[k % len(_PATH_COLORS)]
        # a thin dark edge: a white trajectory is seen in the legend on the white page
        ax.plot(qa, qb, ".", color=color, ms=2.0, mec="k", mew=0.2, label=tr.source)
    ax.set_xlim(lo_a, hi_a)
    ax.set_ylim(lo_b, hi_b)
    ax.set_xlabel(f"q{i + 1} [rad]")
    ax.set_ylabel(f"q{j + 1} [rad]")
    ax.set_title(MEASURE_LABELS[measure], fontsize=9)
    if ax.get_legend_handles_labels()[0]:  # below the axes: inside, it covered the map
        legend = ax.legend(
            loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, ncol=2, frameon=False
        )
        sources = {tr.source for tr in trajectories}
        for handle, text in zip(legend.legend_handles, legend.get_texts(), strict=True):
            # the trajectories' 2 pt dots, legible
            if text.get_text() in sources and isinstance(handle, Line2D):
                handle.set_markersize(6.0)
    return ax


def plot_manipulability_ellipses(
    profile: ManipulabilityProfile,
    *,
    ax: Axes | None = None,
    n_ellipses: int = 15,
    scale: float | None = None,
    loci: Sequence[SingularLocus] = (),
    color: str = "tab:blue",
) -> Axes:
    """Draw velocity ellipses along a path or a joint trajectory.

    Parameters
    ----------
    profile : ManipulabilityProfile
        From :func:`~cobot_design.analysis.path_profile` or
        :func:`~cobot_design.analysis.trajectory_profile` (e.g. a simulation's ``q``).
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.
    n_ellipses : int
        Ellipses at evenly spaced samples; the sample of minimum w is always added.
    scale : float, optional
        Time, s, turning the ellipse of end-effector speeds (m/s per rad/s of joint
        speed) into lengths; default: the largest ellipse spans a tenth of the path.
    loci : sequence of SingularLocus
        Singular loci to draw (e.g. ``wmap.singular_loci``).
    color : str
        Colour of the ellipses.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _new_ax(ax)
    X = np.asarray(profile.X)
    smax, smin = profile.values["maxsingular"], profile.values["minsingular"]
    ang = profile.values["ellipse_angle"]
    span = float(np.max(np.ptp(X, axis=0))) or 0.1
    if scale is None:
        scale = 0.1 * span / float(np.max(smax))
    i_min = profile.minimum("yoshikawa").index
    idx = np.unique(np.r_[np.linspace(0, len(X) - 1, max(int(n_ellipses), 1)).round(), i_min])
    _draw_loci(ax, loci)
    ax.plot(X[:, 0], X[:, 1], color="0.3", lw=1.0, label=profile.source)
    for k in idx.astype(int):
        e = Ellipse(
            (X[k, 0], X[k, 1]),
            width=2 * smax[k] * scale,
            height=max(2 * smin[k] * scale, 1e-9),
            angle=float(np.degrees(ang[k])),
            fill=False,
            lw=1.0 if k != i_min else 2.0,
            ec=color if k != i_min else "crimson",
        )
        ax.add_patch(e)
    w = profile.values["yoshikawa"][i_min]
    ax.plot(
        *X[i_min], "X", color="crimson", ms=8, label=f"min w = {w:.3g} m² at {_where(profile)}"
    )
    ax.set_aspect("equal")
    pad = 0.15 * span + float(np.max(smax)) * scale
    ax.set_xlim(X[:, 0].min() - pad, X[:, 0].max() + pad)
    ax.set_ylim(X[:, 1].min() - pad, X[:, 1].max() + pad)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"velocity ellipses J·{{|dq| ≤ 1 rad/s}} × {scale:.3g} s", fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), fontsize=7, frameon=False)
    return ax


def _where(profile: ManipulabilityProfile) -> str:
    m = profile.minimum("yoshikawa")
    pos = f"({m.X[0]:.3f}, {m.X[1]:.3f}) m"
    return f"t = {m.t:.3g} s, {pos}" if m.t is not None else pos


def plot_profile(
    profile: ManipulabilityProfile,
    measures: Sequence[Measure] = MEASURES,
    *,
    fig: Figure | None = None,
    along: str = "auto",
) -> Figure:
    """Plot measures along a profile, one panel each, minimum marked.

    Parameters
    ----------
    profile : ManipulabilityProfile
        From :func:`~cobot_design.analysis.path_profile` or
        :func:`~cobot_design.analysis.trajectory_profile`.
    measures : sequence of str
        Measures to plot.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into; a new one by default.
    along : {"auto", "t", "s"}
        Horizontal axis: time (s) or arc length (m); ``"auto"`` uses time if known.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if along not in ("auto", "t", "s"):
        raise ValueError(f"along must be 'auto', 't' or 's', got {along!r}")
    use_t = profile.t is not None and along in ("auto", "t")
    if along == "t" and profile.t is None:
        raise ValueError("this profile has no time: use along='s'")
    x = profile.t if use_t and profile.t is not None else profile.s
    fig = fig or Figure(figsize=(7, 1.9 * len(measures) + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(measures), 1, sharex=True))
    mid = 0.5 * (float(np.min(x)) + float(np.max(x)))
    for ax, m in zip(axes, measures, strict=True):
        ax.plot(x, profile.values[m], lw=1.2)
        mn = profile.minimum(m)
        ax.plot(x[mn.index], mn.value, "X", color="crimson", ms=7)
        right = x[mn.index] <= mid  # the note on the side with room: it ran off the edge
        ax.annotate(
            f"min {mn.value:.3g} {MEASURE_UNITS[m]} at X = ({mn.X[0]:.3f}, {mn.X[1]:.3f}) m",
            (x[mn.index], mn.value),
            textcoords="offset points",
            xytext=(8 if right else -8, 6),
            ha="left" if right else "right",
            fontsize=7,
        )
        ax.margins(y=0.15)
        # the measure's name as the panel's title, its symbol and unit on the axis (the
        # code names, "invcondition", once stood there)
        ax.set_title(MEASURE_LABELS[m], fontsize=8, loc="left")
        ax.set_ylabel(f"{_symbol(m)} [{MEASURE_UNITS[m]}]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]" if use_t else "arc length s [m]")
    fig.suptitle(f"manipulability along {profile.source}", fontsize=9)
    return fig


def _symbol(measure: str) -> str:
    """The symbol ending a measure's label: ``"σ_min/σ_max"``, ``"w_d"``."""
    return MEASURE_LABELS[measure].rsplit(" ", 1)[-1]
