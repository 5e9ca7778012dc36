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

Joint velocities follow by the chain rule, ``dq_d/dt = (dq_d/ds) ds/dt``. ``dq_d/ds`` is
the exact derivative of the branch-consistent closed-form IK,
``J(q_d)^-1 dP/ds`` (Eq. (3) of [1]_) in closed form
(:func:`~cobot_design.paths.ik.inverse_kinematics_rate`, ``derivations/ik_rate.md``),
except within about ``h`` of a boundary touch (``1 - |c2| <`` :data:`RATE_MARGIN`,
where ``J^-1`` does not exist): there it is the central difference of ``q_d`` with step
``h = 1e-6 (s1 - s0)`` (one-sided at the ends of an open curve), which stays finite
and is the more accurate there. The two agree to the central difference's truncation
(``O(h^2)``, 3e-11 rad/s on the circle) away from the boundary.

A reference is evaluated over a whole vector of parameters at once: the curve at the
parameters in one call of :mod:`._batch_eval` (numpy, from the curve's own Functions),
each point's IK once on its branch and its rate in closed form; so a long run's
time-indexed reference costs well under 0.1 us per sample, not 1.8 us.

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
from ._batch_eval import curve_evaluator
from .curves import Curve
from .ik import Elbow, inverse_kinematics, inverse_kinematics_rate, link_lengths, unwrap_to

__all__ = ["JointPath", "joint_path", "check_workspace", "Boundary"]

Boundary = Literal["flip", "keep"]

DENSE_SAMPLES = 4001

#: Smallest ``1 - |c2|`` at which ``dq_d/ds`` is the closed form; below it (within
#: about ``h`` of a boundary touch) the central difference, the more accurate there
#: (``derivations/ik_rate.md``).
RATE_MARGIN = 1e-12


def check_workspace(
    curve: Curve, params: CobotParams | ChainParams | None = None, n: int = DENSE_SAMPLES
) -> None:
    """Raise ``ValueError`` naming the first point of ``curve`` outside the workspace.

    The radius ``|P(s)|`` is sampled at ``n`` parameters, then its extremes are located
    exactly: in the cells of the grid that may hold the largest (or smallest) radius
    (:func:`radius_extremes`), a zero of the radial rate ``P . dP/ds`` is bisected to
    round-off. So a smooth excursion narrower than the grid (an 18 um overshoot of a
    sharp bend between two samples) is found; only a spike that leaves no trace in the
    samples at all (narrower than a sixteenth of a cell, or between two cells whose
    radius and radial rate both look ordinary) can escape, and a finer ``n`` resolves it.

    Parameters
    ----------
    curve : Curve
    params : CobotParams or ChainParams (N = 2), optional
    n : int
        Number of parameter samples, uniformly over ``[s0, s1]``, before refinement.

    Raises
    ------
    ValueError
        Naming the first excursion out of the workspace by its farthest point: the
        parameter ``s``, the point ``X`` (m), its radius (9 digits), how far it
        lies beyond the workspace (um or mm) and the reachable radii ``|L1 - L2|`` and
        ``L1 + L2``.
    """
    L1, L2 = link_lengths(params)
    s, X = radius_extremes(curve, (L1 - L2) ** 2, (L1 + L2) ** 2, n)
    _, ok = inverse_kinematics(X, params)
    if not np.all(ok):
        i0 = int(np.argmin(ok))  # the first excursion, reported at its farthest point
        n_bad = int(np.argmax(ok[i0:])) if ok[i0:].any() else ok.size - i0
        radius = np.hypot(X[i0 : i0 + n_bad, 0], X[i0 : i0 + n_bad, 1])
        out = radius[0] > L1 + L2
        i = i0 + int(np.argmax(radius) if out else np.argmin(radius))
        r = float(np.hypot(*X[i]))
        excess = r - (L1 + L2) if out else abs(L1 - L2) - r
        beyond = f"{excess * 1e6:.3g} um" if excess < 1e-3 else f"{excess * 1e3:.4g} mm"
        side = "outside" if out else "inside"
        raise ValueError(
            f"path {curve.name!r} leaves the reachable workspace: first unreachable point "
            f"at s = {s[i0]:.9g}, farthest at s = {s[i]:.9g}: X = ({X[i, 0]:.9g}, "
            f"{X[i, 1]:.9g}) m, |X| = {r:.9g} m, {beyond} {side} the reachable "
            f"{abs(L1 - L2):.6g} m <= |X| <= {L1 + L2:.6g} m"
        )


def radius_extremes(
    curve: Curve, r2_in: float, r2_out: float, n: int, top: int = 32, sub: int = 16
) -> tuple[np.ndarray, np.ndarray]:
    """Parameters and points of ``curve`` that include its extreme radii, sorted by ``s``.

    The grid of :meth:`Curve.dense` is complemented, in the cells that may reach
    ``|P|^2 >= r2_out`` or ``<= r2_in`` (and the ``top`` cells of largest and of smallest
    estimated extreme), by ``sub`` sub-samples and by the local extremes of ``|P|^2``
    between them: the zeros of the radial rate ``g = P . dP/ds`` (``d|P|^2/ds = 2 g``)
    bisected to round-off. A cell's extreme is estimated from its ends by the tangent
    bound ``max(f0, f1) + h max(|f0'|, |f1'|)`` (exact for a concave peak, doubled).
    """
    s, X = curve.dense(n)
    if s.size < 2:
        return s, X
    h = float(s[1] - s[0])
    f = np.sum(X**2, axis=1)
    df = 2.0 * np.sum(X * curve.dP(s), axis=1)
    slope = h * np.maximum(np.abs(df[:-1]), np.abs(df[1:]))
    hi = np.maximum(f[:-1], f[1:]) + slope
    lo = np.minimum(f[:-1], f[1:]) - slope
    k = min(top, hi.size)
    cells = np.sort(
        np.concatenate(
            [
                np.flatnonzero(hi >= r2_out),
                np.flatnonzero(lo <= r2_in),
                np.argpartition(-hi, k - 1)[:k],
                np.argpartition(lo, k - 1)[:k],
            ]
        )
    )
    # np.unique's indices, without the import of numpy.ma it makes (~15 ms a process)
    first = np.ones(cells.size, dtype=bool)
    first[1:] = cells[1:] != cells[:-1]
    cells = cells[first]
    u = s[cells][:, None] + h * np.linspace(0.0, 1.0, sub + 1)[None, :]
    U = u.ravel()
    P = curve.P(U)
    g = np.sum(P * curve.dP(U), axis=1).reshape(u.shape)
    # sign changes of the radial rate between sub-samples: + to - is a local maximum
    # of the radius, - to + a minimum; bisect each to round-off
    a_idx = np.nonzero(((g[:, :-1] > 0) & (g[:, 1:] <= 0)) | ((g[:, :-1] < 0) & (g[:, 1:] >= 0)))
    a, b = u[:, :-1][a_idx], u[:, 1:][a_idx]
    ga = g[:, :-1][a_idx]
    for _ in range(60):
        if a.size == 0:
            break
        m = 0.5 * (a + b)
        gm = np.sum(curve.P(m) * curve.dP(m), axis=1)
        same = np.sign(gm) == np.sign(ga)
        a, ga = np.where(same, m, a), np.where(same, gm, ga)
        b = np.where(same, b, m)
    roots = 0.5 * (a + b)
    s_all = np.concatenate([s, U, roots])
    X_all = np.concatenate([X, P, curve.P(roots) if roots.size else np.zeros((0, 2))])
    order = np.argsort(s_all, kind="stable")
    return s_all[order], X_all[order]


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
        Dense tables (``DENSE_SAMPLES`` samples) of ``q_d`` and ``dq_d/ds``, used for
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
        n = np.searchsorted(self.boundary_s, s, side="left")  # touches passed, s > s_touch
        return self.elbow * (1.0 - 2.0 * (n & 1))

    def _points(self, s: np.ndarray) -> np.ndarray:
        """``[P(s), dP/ds(s)]`` (n, 4) at parameters ``s`` (n,), one vector evaluation."""
        return curve_evaluator(self.curve)(s)

    def _raw(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        flat = s.ravel()
        q = self._raw_at(flat, self._points(flat)[:, :2])
        return q.reshape(*s.shape, q.shape[-1])

    def _raw_at(self, s: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Joint angles (n, 2) of the points ``X = P(s)`` (n, 2) on the branch at ``s``.

        Each point is solved once, on its own branch (:meth:`branch`), in ``(-pi, pi]``;
        NaN where unreachable.
        """
        return inverse_kinematics(X, self.params, self._elbows(s), tol=1e-9)[0]

    def _elbows(self, s: np.ndarray) -> Elbow | np.ndarray:
        """:meth:`branch` at ``s`` (n,), as one sign when it does not change along the curve."""
        if self.through_boundary == "keep" or self.boundary_s.size == 0:
            return self.elbow
        return self.branch(s)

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
        u, loops = self._fold(np.asarray(s, dtype=float))
        return self._continued(u, loops, self._raw(u))

    def _continued(self, u: np.ndarray, loops: np.ndarray, raw: np.ndarray) -> np.ndarray:
        """``raw`` (at folded ``u``) unwrapped next to the dense table, plus whole loops."""
        lap = self.q_grid[-1] - self.q_grid[0]
        if raw.ndim < 2:  # one parameter
            guide = np.array([np.interp(u, self.s_grid, g) for g in self.q_grid.T])
            return unwrap_to(raw, guide) + loops * lap
        # unwrap_to(raw, guide) + loops lap, column by column with fewer temporaries
        two_pi = 2 * np.pi
        out = np.empty(raw.shape)
        for j in range(raw.shape[-1]):
            k = raw[..., j] - np.interp(u, self.s_grid, self.q_grid[:, j])  # - guide
            k /= two_pi
            np.round(k, out=k)
            k *= two_pi
            col = np.subtract(raw[..., j], k, out=k)
            if self.curve.closed:  # loops are 0 on an open curve
                col += loops * lap[j]
            out[..., j] = col
        return out

    def _q_dq(
        self, s: np.ndarray, needed: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q_d``, ``dq_d/ds`` (n, n_joints) and ``[P, dP/ds]`` (n, 4) at ``s`` (n,).

        One vector evaluation of the curve (:mod:`._batch_eval`) over ``s``, each point
        solved once on its branch with ``dq_d/ds`` (:meth:`_raw_rate_at`, closed form);
        the central difference (:meth:`_central_difference`) only where that is
        ill-conditioned. Where not ``needed`` (bool, (n,); everywhere by default) the
        derivative is only wanted times a zero parameter speed, and beyond the ends of
        an open curve ``q_d`` is constant: it is 0 there.
        """
        u, loops = self._fold(s)
        PdP = self._points(u)
        raw, dq, ok = self._raw_rate_at(u, PdP)
        q = self._continued(u, loops, raw)
        if not self.curve.closed:  # q_d is constant beyond the ends (clipped): 0 there
            inside = (s >= self.curve.s0) & (s <= self.curve.s1)
            needed = inside if needed is None else needed & inside
        if needed is not None and not needed.all():
            dq[~needed] = 0.0
            ok = ok | ~needed
        if not ok.all():
            dq[~ok] = self._central_difference(s[~ok])
        return q, dq, PdP

    def _raw_rate_at(
        self, s: np.ndarray, PdP: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_raw_at` of ``P``, ``dq_d/ds`` and where that holds, at folded ``s`` (n,).

        From ``[P, dP/ds]`` (n, 4): the angles and the exact derivative of the inverse
        kinematics (:func:`~cobot_design.paths.ik.inverse_kinematics_rate`,
        ``derivations/ik_rate.md``) in one pass, the derivative trusted (bool, (n,))
        where ``1 - |c2| >=`` :data:`RATE_MARGIN`.
        """
        q, dq, margin = inverse_kinematics_rate(
            PdP[:, :2], PdP[:, 2:], self.params, self._elbows(s), tol=1e-9
        )
        return q, dq, margin >= RATE_MARGIN

    def _central_difference(self, s: np.ndarray) -> np.ndarray:
        """``(q_d(s + h) - q_d(s - h)) / 2 h`` (n, n_joints) at unfolded ``s`` (n,).

        ``h = 1e-6 (s1 - s0)``, one-sided at the ends of an open curve; the points
        continued as :meth:`q` does (module docstring).
        """
        h = 1e-6 * self.period
        lo, hi = s - h, s + h
        if not self.curve.closed:  # one-sided at the ends
            lo = np.maximum(lo, self.curve.s0)
            hi = np.minimum(hi, self.curve.s1)
        u, loops = self._fold(np.concatenate([lo, hi]))
        q = self._continued(u, loops, self._raw_at(u, self._points(u)[:, :2]))
        m = s.size
        return (q[m:] - q[:m]) / (hi - lo)[:, None]

    def dq_ds(self, s: float | np.ndarray) -> np.ndarray:
        """Parameter derivative ``dq_d/ds`` (closed form, module docstring).

        Parameters
        ----------
        s : float or array_like
            Curve parameter(s), any shape (0 beyond the ends of an open curve, where
            ``q_d`` stays at the end's value).

        Returns
        -------
        numpy.ndarray
            Derivatives, rad per unit of ``s``: shape ``s.shape + (n_joints,)``.
        """
        s = np.asarray(s, dtype=float)
        _, dq, _ = self._q_dq(s.ravel())
        return dq.reshape(*s.shape, dq.shape[-1])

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
            with one row per time. Open curves stop at ``s1`` (zero velocity after). On a
            closed curve ``X_d`` and ``dX_d`` are evaluated at ``s`` folded into the
            first loop, where ``q_d`` is solved.
        """
        t = np.asarray(t, dtype=float)
        rate = self.curve.rate * pace
        s = self.curve.s0 + rate * t
        if self.curve.closed:
            q, dq, PdP = self._q_dq(s)
            sdot: float | np.ndarray = rate
        else:
            moving = ((s >= self.curve.s0) & (s <= self.curve.s1)).astype(float)
            s = np.clip(s, self.curve.s0, self.curve.s1)
            sdot = (rate * moving)[:, None]
            q, dq, PdP = self._q_dq(s, needed=moving != 0)
        return {
            "s": s,
            "X_d": PdP[:, :2],
            "dX_d": PdP[:, 2:] * sdot,
            "q_d": q,
            "dq_d": dq * sdot,
        }


def _boundary_touches(curve: Curve, params, s: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """Parameters where ``|c2(s)|`` reaches 1 (the curve touches the boundary), one per contact.

    Candidates are local maxima of ``|c2|`` on the dense grid within 1e-4 of 1; each is
    refined as the zero of the radial rate ``P . dP/ds`` (``d|P|^2/ds = 0`` at a touch)
    and kept if ``1 - |c2| <= 1e-9`` there. Where the curve runs *along* the boundary
    (two or more neighbouring samples with ``1 - |c2| <= 1e-9``: an arc of the outer or
    inner circle), round-off makes ``|c2|`` wiggle and every wiggle would count as a
    touch (about 600 on a 0.6 rad arc of the outer circle, which made the branch after
    the arc depend on their parity); such a contact interval counts as one touch, at its
    middle, and the candidates inside it are dropped. Touches closer than 1e-9 of the
    parameter span are merged.
    """
    L1, L2 = link_lengths(params)
    a = np.abs(c2)
    on = 1 - a <= 1e-9
    touches = []
    # contact intervals: runs of >= 2 neighbouring samples on the boundary
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # [start, stop)
    runs = [(i, j) for i, j in zip(starts, stops, strict=True) if j - i >= 2]
    if curve.closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == a.size:
        runs = runs[1:]  # one contact across the closing point: counted once
    in_run = np.zeros(a.size, dtype=bool)
    for i, j in runs:
        in_run[max(i - 1, 0) : j + 1] = True
        if i > 0 or j < a.size:  # a curve entirely on the boundary is never left
            touches.append(0.5 * float(s[i] + s[j - 1]))
    idx = np.where((a[1:-1] >= a[:-2]) & (a[1:-1] > a[2:]))[0] + 1
    for i in idx:
        if a[i] < 1 - 1e-4 or in_run[i]:
            continue
        lo, hi = float(s[i - 1]), float(s[i + 1])

        def radial(x: float) -> float:
            return float(curve.P(x) @ curve.dP(x))

        if radial(lo) * radial(hi) < 0:
            from scipy.optimize import brentq  # here only: importing scipy costs 0.4 s

            x = brentq(radial, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        else:
            x = float(s[i])
        if 1 - abs(_c2(curve.P(x), L1, L2)) <= 1e-9:
            touches.append(float(x))
    touches.sort()
    merged: list[float] = []
    for x in touches:
        if not merged or x - merged[-1] > 1e-9 * (curve.s1 - curve.s0):
            merged.append(x)
    return np.array(merged)


def joint_path(
    curve: Curve,
    params: CobotParams | ChainParams | None = None,
    *,
    elbow: int | None = None,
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
    branch: Elbow = 1 if elbow == 1 else -1
    L1, L2 = link_lengths(params)
    s = np.linspace(curve.s0, curve.s1, DENSE_SAMPLES)
    X = curve.P(s)
    touches = _boundary_touches(curve, params, s, _c2(X, L1, L2))
    tmp = JointPath(
        curve,
        params,
        branch,
        through_boundary,
        touches,
        s,
        np.zeros((s.size, 2)),
        np.zeros((s.size, 2)),
    )
    raw = tmp._raw(s)
    q_grid = np.unwrap(raw, axis=0)
    if q_start is not None:
        q_grid = q_grid + (unwrap_to(q_grid[0], q_start) - q_grid[0])
    jp = JointPath(
        curve, params, branch, through_boundary, touches, s, q_grid, np.zeros_like(q_grid)
    )
    dq_grid = jp.dq_ds(s)
    return JointPath(curve, params, branch, through_boundary, touches, s, q_grid, dq_grid)
