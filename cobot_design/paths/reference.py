r"""Joint-space references along a curve: inverse kinematics with explicit branches.

A :class:`JointPath` turns an end-effector :class:`~cobot_design.paths.curves.Curve`
``P(s)`` into joint angles ``q_d(s)`` and their parameter derivative ``dq_d/ds`` by the
closed-form inverse kinematics of :mod:`cobot_design.paths.ik`, with

- a **workspace check**: a curve leaving the annulus ``|L1 - L2| <= |X| <= L1 + L2`` is
  rejected with an error naming the first unreachable point;
- an **explicit elbow branch** ``elbow = +1`` (``q2 in [0, pi]``, the paper's Tables 2
  and 3 up to ``-2 pi``) or ``-1``;
- an explicit choice at **boundary singularities**, points where the curve touches the
  workspace boundary (``|cos q2| = 1``, ``det J = L1 L2 sin q2 = 0``, e.g. the ellipse's
  rightmost point (0.55, 0) m of Eq. (12) of [1]_):
  ``through_boundary="flip"`` changes the elbow branch there, so that ``q_d(s)`` is
  smooth (``q2`` passes through 0 with non-zero slope); ``"keep"`` stays on the branch,
  so ``q2`` has a kink (``dq_d`` jumps sign);
- **continuity across 2 pi**: angles are unwrapped along the curve and shifted by a
  multiple of ``2 pi`` next to ``q_start`` (e.g. the paper's initial pose).

Joint velocities follow by the chain rule, ``dq_d/dt = (dq_d/ds) ds/dt``. ``dq_d/ds`` is a
central difference of the branch-consistent closed-form IK with step ``h = 1e-6 (s1 -
s0)`` (truncation ``O(h^2)``, about 1e-10 rad per unit s here), which agrees with
``J(q_d)^-1 dP/ds`` (Eq. (3) of [1]_) away from singular poses and stays finite at a
boundary touch, where ``J^-1`` does not exist.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .._validate import real_array
from ..params import ChainParams, CobotParams
from .curves import Curve
from .ik import Elbow, _lengths, inverse_kinematics, unwrap_to

__all__ = ["JointPath", "joint_path", "check_workspace", "Boundary"]

Boundary = Literal["flip", "keep"]

_DENSE = 4001


def check_workspace(
    curve: Curve, params: CobotParams | ChainParams | None = None, n: int = _DENSE
) -> None:
    """Raise ``ValueError`` naming the first point of ``curve`` outside the workspace.

    Parameters
    ----------
    curve : Curve
    params : CobotParams or ChainParams (N = 2), optional
    n : int
        Number of parameter samples checked, uniformly over ``[s0, s1]``.

    Raises
    ------
    ValueError
        With the parameter ``s``, the point ``X`` (m), its radius and the reachable
        radii ``|L1 - L2|`` and ``L1 + L2``.
    """
    L1, L2 = _lengths(params)
    s, X = curve.dense(n)
    _, ok = inverse_kinematics(X, params)
    if not np.all(ok):
        i = int(np.argmin(ok))
        r = float(np.hypot(*X[i]))
        raise ValueError(
            f"path {curve.name!r} leaves the reachable workspace: first unreachable point "
            f"at s = {s[i]:.6g}: X = ({X[i, 0]:.6g}, {X[i, 1]:.6g}) m, |X| = {r:.6g} m, "
            f"reachable {abs(L1 - L2):.6g} m <= |X| <= {L1 + L2:.6g} m"
        )


def _c2(X: np.ndarray, L1: float, L2: float) -> np.ndarray:
    return (np.sum(X**2, axis=-1) - L1**2 - L2**2) / (2 * L1 * L2)


@dataclass(frozen=True)
class JointPath:
    """Joint references ``q_d(s)`` along a curve, with an explicit branch schedule.

    Build with :func:`joint_path`. Angles in rad, derivatives in rad per unit ``s``.

    Attributes
    ----------
    curve : Curve
    params : CobotParams or ChainParams
    elbow : {1, -1}
        Branch at ``s0``.
    through_boundary : {"flip", "keep"}
        What happens where the curve touches the workspace boundary (module docstring).
    boundary_s : numpy.ndarray
        Parameters of the boundary touches (stretched or folded arm, ``det J = 0``).
    s_grid, q_grid, dq_grid : numpy.ndarray
        Dense tables (``_DENSE`` samples) of ``q_d`` and ``dq_d/ds``, used for
        unwrapping and by the path-indexed reference's interpolation.
    """

    curve: Curve
    params: CobotParams | ChainParams
    elbow: Elbow
    through_boundary: Boundary
    boundary_s: np.ndarray
    s_grid: np.ndarray = field(repr=False)
    q_grid: np.ndarray = field(repr=False)
    dq_grid: np.ndarray = field(repr=False)

    @property
    def period(self) -> float:
        """Parameter period ``s1 - s0``."""
        return self.curve.s1 - self.curve.s0

    def branch(self, s: np.ndarray) -> np.ndarray:
        """Elbow sign at parameter(s) ``s``.

        Parameters
        ----------
        s : array_like
            Curve parameter(s), any shape.

        Returns
        -------
        numpy.ndarray
            ``+1.0`` or ``-1.0`` per parameter, same shape as ``s``: ``elbow``, flipped
            at every boundary touch passed when ``through_boundary="flip"``.
        """
        s = np.asarray(s, dtype=float)
        if self.through_boundary == "keep" or self.boundary_s.size == 0:
            return np.full(s.shape, self.elbow, dtype=float)
        n = np.sum(s[..., None] > self.boundary_s, axis=-1)
        return self.elbow * (-1.0) ** n

    def _raw(self, s: np.ndarray) -> np.ndarray:
        X = self.curve.P(s)
        br = self.branch(s)
        q_p, _ = inverse_kinematics(X, self.params, 1, tol=1e-9)
        q_m, _ = inverse_kinematics(X, self.params, -1, tol=1e-9)
        return np.where(br[..., None] > 0, q_p, q_m)

    def _fold(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map ``s`` into ``[s0, s1]`` (closed curves) and count whole loops."""
        s = np.asarray(s, dtype=float)
        if not self.curve.closed:
            return np.clip(s, self.curve.s0, self.curve.s1), np.zeros(s.shape)
        n = np.floor((s - self.curve.s0) / self.period)
        return s - n * self.period, n

    def q(self, s: float | np.ndarray) -> np.ndarray:
        """Joint reference ``q_d(s)``, continuous along the curve.

        Parameters
        ----------
        s : float or array_like
            Curve parameter(s), any shape; closed curves wrap (whole loops add the
            per-loop joint increment), open ones clip to ``[s0, s1]``.

        Returns
        -------
        numpy.ndarray
            Joint angles, rad: shape ``s.shape + (n_joints,)``.
        """
        s_in = np.asarray(s, dtype=float)
        u, loops = self._fold(s_in)
        raw = self._raw(u)
        guide = np.stack([np.interp(u, self.s_grid, self.q_grid[:, j])
                          for j in range(self.q_grid.shape[1])], axis=-1)  # fmt: skip
        out = unwrap_to(raw, guide)
        lap = self.q_grid[-1] - self.q_grid[0]
        return out + loops[..., None] * lap

    def dq_ds(self, s: float | np.ndarray) -> np.ndarray:
        """Parameter derivative ``dq_d/ds`` (central difference, module docstring).

        Parameters
        ----------
        s : float or array_like
            Curve parameter(s), any shape (one-sided at the ends of an open curve).

        Returns
        -------
        numpy.ndarray
            Derivatives, rad per unit of ``s``: shape ``s.shape + (n_joints,)``.
        """
        s = np.asarray(s, dtype=float)
        h = 1e-6 * self.period
        lo, hi = s - h, s + h
        if not self.curve.closed:
            lo = np.maximum(lo, self.curve.s0)
            hi = np.minimum(hi, self.curve.s1)
        return (self.q(hi) - self.q(lo)) / (hi - lo)[..., None]

    def time_indexed(self, t: np.ndarray, pace: float = 1.0) -> dict[str, np.ndarray]:
        """Reference at times ``t`` for the traversal ``s(t) = s0 + pace rate t``.

        Parameters
        ----------
        t : array_like, shape (n,)
            Times, s.
        pace : float
            Multiplier of the curve's default parameter speed :attr:`Curve.rate`
            (1 traverses the curve in ``t_f``).

        Returns
        -------
        dict
            ``s``, ``X_d`` (m), ``dX_d`` (m/s), ``q_d`` (rad), ``dq_d`` (rad/s), each
            with one row per time. Open curves stop at ``s1`` (zero velocity after).
        """
        t = np.asarray(t, dtype=float)
        rate = self.curve.rate * pace
        s = self.curve.s0 + rate * t
        moving = np.ones(t.shape)
        if not self.curve.closed:
            moving = ((s >= self.curve.s0) & (s <= self.curve.s1)).astype(float)
            s = np.clip(s, self.curve.s0, self.curve.s1)
        sdot = rate * moving
        return {
            "s": s,
            "X_d": self.curve.P(s),
            "dX_d": self.curve.dP(s) * sdot[:, None],
            "q_d": self.q(s),
            "dq_d": self.dq_ds(s) * sdot[:, None],
        }


def _boundary_touches(curve: Curve, params, s: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """Parameters where ``|c2(s)|`` reaches 1 (the curve touches the boundary).

    Candidates are local maxima of ``|c2|`` on the dense grid within 1e-4 of 1; each is
    refined as the zero of the radial rate ``P . dP/ds`` (``d|P|^2/ds = 0`` at a touch)
    and kept if ``1 - |c2| <= 1e-9`` there.
    """
    from scipy.optimize import brentq

    L1, L2 = _lengths(params)
    a = np.abs(c2)
    touches = []
    idx = np.where((a[1:-1] >= a[:-2]) & (a[1:-1] > a[2:]))[0] + 1
    for i in idx:
        if a[i] < 1 - 1e-4:
            continue
        lo, hi = float(s[i - 1]), float(s[i + 1])

        def radial(x: float) -> float:
            return float(curve.P(x) @ curve.dP(x))

        if radial(lo) * radial(hi) < 0:
            x = brentq(radial, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        else:
            x = float(s[i])
        if 1 - abs(_c2(curve.P(x), L1, L2)) <= 1e-9:
            touches.append(float(x))
    return np.array(touches)


def joint_path(
    curve: Curve,
    params: CobotParams | ChainParams | None = None,
    *,
    elbow: Elbow | None = None,
    through_boundary: Boundary = "flip",
    q_start: np.ndarray | None = None,
) -> JointPath:
    """Build the joint reference of ``curve`` with an explicit branch schedule.

    Parameters
    ----------
    curve : Curve
        The end-effector path.
    params : CobotParams or ChainParams (N = 2), optional
        Table 1 by default.
    elbow : {1, -1}, optional
        Elbow branch at ``s0``. Default: the branch of ``q_start`` (sign of
        ``sin q2``), else of ``curve.q0``, else ``+1`` (the paper's).
    through_boundary : {"flip", "keep"}
        At a boundary touch: flip the branch (smooth ``q_d``) or keep it (kink).
    q_start : array_like, optional
        Pose the reference is unwrapped next to (multiples of ``2 pi``); default
        ``curve.q0``.

    Returns
    -------
    JointPath

    Raises
    ------
    ValueError
        If the curve leaves the workspace (naming the first unreachable point), or on a
        bad ``elbow`` or ``through_boundary``.
    """
    if params is None:
        params = CobotParams()
    if through_boundary not in ("flip", "keep"):
        raise ValueError(f"through_boundary must be 'flip' or 'keep', got {through_boundary!r}")
    check_workspace(curve, params)
    if q_start is None and curve.q0 is not None:
        q_start = curve.q0
    if q_start is not None:
        q_start = real_array("q_start", q_start, (2,), unit="rad")
    if elbow is None:
        elbow = 1 if q_start is None or np.sin(q_start[1]) >= 0 else -1
    if elbow not in (1, -1):
        raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    L1, L2 = _lengths(params)
    s = np.linspace(curve.s0, curve.s1, _DENSE)
    X = curve.P(s)
    touches = _boundary_touches(curve, params, s, _c2(X, L1, L2))
    tmp = JointPath(curve, params, elbow, through_boundary, touches, s, np.zeros((s.size, 2)),
                    np.zeros((s.size, 2)))  # fmt: skip
    raw = tmp._raw(s)
    q_grid = np.unwrap(raw, axis=0)
    if q_start is not None:
        q_grid = q_grid + (unwrap_to(q_grid[0], q_start) - q_grid[0])
    jp = JointPath(curve, params, elbow, through_boundary, touches, s, q_grid,
                   np.zeros_like(q_grid))  # fmt: skip
    dq_grid = jp.dq_ds(s)
    return JointPath(curve, params, elbow, through_boundary, touches, s, q_grid, dq_grid)
