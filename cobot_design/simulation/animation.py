r"""An animation of a run: the arm following its path, the gear's state, the human's force.

:func:`animate` draws, for a :class:`~cobot_design.simulation.SimulationResult` of any
number of links, one frame per ``1 / fps`` s of played time:

- left: the links (forward kinematics of the logged joint angles ``q``, the absolute
  link angles :math:`\phi_i = q_1 + \dots + q_i`, derivations/paper_cobot.md), the
  reference path, the end effector's trail and the human's force ``F`` at the end
  effector as an arrow (a typical force of the run, its 90th percentile, is a fifth of
  the reach; no arrow is longer than 0.35 of it) with ``|F|`` printed;
- right: the motor (sun) speed ``w_s`` and its command against time, rad/s, with the
  played time marked: with the motor at rest the gear lets the joints move only along
  one direction (Eq. 1 of the paper: ``a . dq = r_s w_s``), so this is the gear's state.

:func:`save_animation` writes it as a GIF (Pillow, a Matplotlib dependency) or MP4
(``ffmpeg`` on ``PATH``), atomically. Animations take results and never recompute them.

Units: s, rad, rad/s, m, N.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import positive
from .result import SimulationResult

if TYPE_CHECKING:
    from matplotlib.animation import FuncAnimation

    from ..paths.curves import Curve

__all__ = ["animate", "save_animation", "joint_positions", "link_lengths", "MAX_FRAMES"]

#: Most frames one animation may hold (a 2 min run at 20 fps and speed 1 is 2400).
MAX_FRAMES = 3000


def link_lengths(result: SimulationResult) -> np.ndarray:
    """The link lengths of the run's robot, m (from its metadata).

    Parameters
    ----------
    result : SimulationResult

    Returns
    -------
    numpy.ndarray, (N,)

    Raises
    ------
    ValueError
        The metadata holds no robot parameters with ``L1 .. LN`` for the ``N`` joints
        the run logged.
    """
    n = int(np.shape(result.q)[1])
    values = (result.metadata.get("params") or {}).get("values") or {}
    try:
        return np.array([float(values[f"L{i}"]) for i in range(1, n + 1)])
    except (KeyError, TypeError, ValueError):
        raise ValueError(
            f"the result's metadata has no link lengths L1..L{n} (params: "
            f"{sorted(values)!r}); it cannot be animated"
        ) from None


def joint_positions(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Base, joint and end-effector positions of a planar chain, m.

    Parameters
    ----------
    q : numpy.ndarray, (k, N)
        Joint angles, rad: ``q1`` from the x axis, ``q_i`` relative to link ``i - 1``.
    lengths : numpy.ndarray, (N,)
        Link lengths, m.

    Returns
    -------
    numpy.ndarray, (k, N + 1, 2)
        ``[:, 0]`` is the base (origin), ``[:, -1]`` the end effector.

    Examples
    --------
    >>> p = joint_positions(np.array([[0.0, np.pi / 2]]), np.array([0.32, 0.23]))
    >>> np.round(p[0, -1], 12).tolist()
    [0.32, 0.23]
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    phi = np.cumsum(q, axis=1)  # absolute link angles
    steps = np.stack([np.cos(phi), np.sin(phi)], axis=-1) * np.asarray(lengths)[None, :, None]
    out = np.zeros((q.shape[0], q.shape[1] + 1, 2))
    out[:, 1:] = np.cumsum(steps, axis=1)
    return out


def _curve_of(result: SimulationResult) -> Curve | None:
    """The run's path, if it can still be resolved (a preset, a spec, an existing file)."""
    from .run import resolve_path

    name = result.metadata.get("path")
    try:
        return resolve_path(name) if isinstance(name, str) else None
    except ValueError:  # a waypoint file moved away since: draw the logged reference
        return None


def _frames(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """Indices of the logged samples shown, one per ``1 / fps`` s of played time."""
    n = int(np.floor((t[-1] - t[0]) * fps / speed)) + 1
    if n > MAX_FRAMES:
        raise ValueError(
            f"the animation would hold {n} frames (t_f = {t[-1] - t[0]:g} s at fps = "
            f"{fps:g}, speed = {speed:g}); at most {MAX_FRAMES}: raise speed or lower fps"
        )
    times = t[0] + np.arange(n) * speed / fps
    return np.minimum(np.searchsorted(t, times), t.size - 1)


def _force_arrows(F: np.ndarray, f_norm: np.ndarray, reach: float) -> np.ndarray:
    """The human force as drawn arrows, m: scaled to the reach, long ones shortened."""
    # a typical force (the 90th percentile of |F|) is a fifth of the reach, and none is
    # drawn longer than 0.35 of it (a pusher's start-up transient); |F| is printed
    f_typ = float(np.nanpercentile(f_norm, 90)) if F.size else 0.0
    f_scale = 0.2 * reach / f_typ if f_typ > 0 else 0.0
    arrows = F * f_scale
    arrows *= np.minimum(1.0, 0.35 * reach / np.maximum(np.linalg.norm(arrows, axis=1), 1e-300))[
        :, None
    ]
    return arrows


def _arm_axes(
    ax: Any,
    result: SimulationResult,
    curve: Curve | None,
    P: np.ndarray,
    X: np.ndarray,
    reach: float,
    f_max: float,
    arrows: np.ndarray,
) -> tuple[Any, Any, Any, Any]:
    """The workspace axes: path and reach, and the artists a frame moves (arm, trail, ...)."""
    import matplotlib.pyplot as plt

    if curve is not None:  # the whole path, also where a run that stopped never went
        _, path_xy = curve.dense(801)
        ax.plot(path_xy[:, 0], path_xy[:, 1], "k--", lw=1, label="path")
    else:
        path_xy = np.asarray(result.X_d, dtype=float)
        ax.plot(path_xy[:, 0], path_xy[:, 1], "k--", lw=1, label="reference $X_d$")
    ax.add_patch(plt.Circle((0, 0), reach, fill=False, color="0.8", lw=0.8))
    ax.plot([], [], color="0.8", lw=0.8, label="reach")
    (arm,) = ax.plot([], [], "-o", color="#0072B2", lw=3, ms=5, label="links")
    (trail,) = ax.plot([], [], color="#E69F00", lw=1.5, label="end effector $X$")
    force = ax.quiver(
        [0.0], [0.0], [0.0], [0.0], color="#D55E00", angles="xy", scale_units="xy", scale=1.0
    )
    force.set_UVC([0.0], [0.0])
    ax.plot([], [], color="#D55E00", lw=2, label=f"human force F (max {f_max:.2g} N)")
    # framed: the whole path drawn, every pose of the arm and the force arrows' tips (the
    # logged reference framed only the part of the path a run that stopped had reached)
    pts = np.concatenate([P.reshape(-1, 2), X + arrows, np.asarray(result.X_d), path_xy])
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    pad = 0.08 * float(np.max(hi - lo)) + 0.01
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=3, frameon=False)
    title = ax.set_title("")
    return arm, trail, force, title


def _motor_axes(am: Any, result: SimulationResult, t: np.ndarray, k: int) -> Any:
    """The motor-speed axes (every ``k``-th sample) and the time cursor a frame moves."""
    am.plot(t[::k], result.w_s[::k], lw=1.2, color="#009E73", label=r"motor speed $\omega_s$")
    am.plot(
        t[::k],
        result.w_s_cmd[::k],
        lw=0.8,
        color="0.4",
        alpha=0.7,
        label=r"command $\omega_{s,cmd}$",
    )
    cursor = am.axvline(t[0], color="k", lw=0.8)
    am.set_xlabel("t (s)")
    am.set_ylabel("rad/s")
    am.set_title("the gear's state: motor (sun) speed")
    am.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.14), ncol=2, frameon=False)
    return cursor


def _build(result: SimulationResult, fps: float, speed: float) -> tuple[Any, Any, int]:
    """The figure, the function drawing frame ``j``, and the number of frames."""
    import matplotlib.pyplot as plt

    fps = positive("fps", fps)
    speed = positive("speed", speed)
    t = np.asarray(result.t, dtype=float)
    if t.size < 2:
        raise ValueError(f"the result has {t.size} logged sample(s); nothing to animate")
    lengths = link_lengths(result)
    frames = _frames(t, fps, speed)
    P = joint_positions(result.q, lengths)
    X = np.asarray(result.X, dtype=float)
    F = np.asarray(result.F, dtype=float)
    reach = float(lengths.sum())
    f_norm = np.linalg.norm(F, axis=1)
    f_max = float(np.nanmax(f_norm)) if F.size else 0.0
    arrows = _force_arrows(F, f_norm, reach)

    curve = _curve_of(result)
    fig, (ax, am) = plt.subplots(
        1, 2, figsize=(10.5, 4.6), layout="constrained", gridspec_kw={"width_ratios": [1.1, 1]}
    )
    arm, trail, force, title = _arm_axes(ax, result, curve, P, X, reach, f_max, arrows)
    k = max(1, t.size // 2000)  # lines of at most ~2000 points: redrawn every frame
    cursor = _motor_axes(am, result, t, k)
    meta = result.metadata
    fig.suptitle(
        f"{meta.get('path', '')}, {meta.get('controller', '')}, "
        f"human {(meta.get('human') or {}).get('name', '')}: status {result.status}",
        fontsize=10,
    )
    s_path = np.asarray(result.progress, dtype=float)  # the curve parameter
    span = None if curve is None else curve.s1 - curve.s0
    err = np.asarray(result.path_error, dtype=float) * 1e3

    def draw(j: int) -> tuple[Any, ...]:
        i = int(frames[j])
        arm.set_data(P[i, :, 0], P[i, :, 1])
        trail.set_data(np.r_[X[:i:k, 0], X[i, 0]], np.r_[X[:i:k, 1], X[i, 1]])
        force.set_offsets([X[i]])
        force.set_UVC([arrows[i, 0]], [arrows[i, 1]])
        cursor.set_xdata([t[i], t[i]])
        where = (
            f"progress {100 * (s_path[i] - s_path[0]) / span:5.1f} %"
            if span
            else f"path parameter {s_path[i]:.3g}"
        )
        title.set_text(  # two lines: one ran off the figure's left edge
            f"t = {t[i]:5.2f} s   {where}\npath error {err[i]:5.2f} mm   |F| = {f_norm[i]:.2g} N"
        )
        return arm, trail, force, cursor, title

    draw(0)
    fig.canvas.draw()  # lay the figure out once, then keep it: the layout engine
    fig.set_layout_engine("none")  # otherwise runs on every frame (40 % of the time)
    return fig, draw, len(frames)


def animate(result: SimulationResult, *, fps: float = 15.0, speed: float = 1.0) -> FuncAnimation:
    """The animation of a run (module notes).

    In a notebook, ``IPython.display.HTML(animate(result).to_jshtml())`` plays it.

    Parameters
    ----------
    result : SimulationResult
        A run of any number of links; a diverged run is shown up to where it stopped.
    fps : float
        Frames per second of the played animation.
    speed : float
        Simulated seconds per played second (2 plays twice as fast).

    Returns
    -------
    matplotlib.animation.FuncAnimation
        Its figure stays open (``plt.close`` it when done); :func:`save_animation`
        writes a file directly.

    Raises
    ------
    ValueError
        A bad ``fps`` or ``speed``, more than :data:`MAX_FRAMES` frames, or a result
        without link lengths or samples.
    """
    from matplotlib.animation import FuncAnimation

    fig, draw, n = _build(result, fps, speed)
    return FuncAnimation(fig, draw, frames=n, interval=1000 / fps, blit=False)


def save_animation(
    result: SimulationResult,
    path: str | os.PathLike[str],
    *,
    fps: float = 15.0,
    speed: float = 1.0,
    dpi: int = 80,
) -> Path:
    """Write the animation of a run to ``path`` (``.gif`` or ``.mp4``), atomically.

    Parameters
    ----------
    result : SimulationResult
    path : path-like
        ``.gif`` (Pillow) or ``.mp4`` (needs ``ffmpeg`` on ``PATH``).
    fps, speed
        As :func:`animate`.
    dpi : int
        Resolution of the frames (the figure is 10.5 x 4.6 in).

    Returns
    -------
    pathlib.Path
        The file written; an existing one is replaced only once the new one is whole.

    Raises
    ------
    ValueError
        Another suffix, ``.mp4`` without ffmpeg, or any error of :func:`animate`.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, PillowWriter

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation file {str(path)!r} must end in .gif or .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(
            f"animation file {str(path)!r}: MP4 needs ffmpeg on PATH (not found); "
            f"write a .gif instead"
        )
    rate = max(1, round(positive("fps", fps)))  # the writers take whole frames per second
    fig, draw, n = _build(result, rate, positive("speed", speed))
    writer = PillowWriter(fps=rate) if suffix == ".gif" else FFMpegWriter(fps=rate)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:  # one draw per frame (FuncAnimation.save draws each frame twice)
        with writer.saving(fig, tmp, int(dpi)):
            for j in range(n):
                draw(j)
                writer.grab_frame()
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return path
