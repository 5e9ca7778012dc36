"""Closed-form inverse kinematics of the 2-link planar arm, pointwise and vectorised.

For a target ``X = (x, y)`` (m) and link lengths ``L1, L2`` (m), with
``c2 = (x^2 + y^2 - L1^2 - L2^2) / (2 L1 L2)`` (law of cosines, the inverse of the
forward kinematics ``X = L1 e(q1) + L2 e(q1 + q2)`` in ``derivations/paper_cobot.md``):

- reachable iff ``|c2| <= 1`` (``|L1 - L2| <= |X| <= L1 + L2``);
- ``q2 = elbow * acos(c2)``, ``elbow = +1`` gives ``q2`` in ``[0, pi]`` (the branch of
  the paper's Tables 2 and 3, written there shifted by ``-2 pi``), ``-1`` in ``[-pi, 0]``;
- ``q1 = atan2(y, x) - atan2(L2 sin q2, L1 + L2 cos q2)``, with ``cos q2 = c2`` and
  ``sin q2 = elbow sqrt(1 - c2^2)``.

Angles are returned in ``(-pi, pi]``; :func:`unwrap_to` shifts them by multiples of
``2 pi`` next to a given pose (e.g. the paper's initial conditions).
:func:`inverse_kinematics_rate` is the exact derivative of this map,
``q' = J(q)^-1 X'`` in closed form (``derivations/ik_rate.md``). Path-level branch
handling (keeping or flipping the elbow through the stretched pose) builds on this in
the reference module.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._validate import real_array
from ..params import ChainParams, CobotParams

__all__ = ["inverse_kinematics", "inverse_kinematics_rate", "unwrap_to", "Elbow"]

Elbow = Literal[1, -1]


def link_lengths(params: CobotParams | ChainParams | None) -> tuple[float, float]:
    """``(L1, L2)`` of a two-link robot, m (the paper's by default); ValueError otherwise."""
    if params is None:
        params = CobotParams()
    if isinstance(params, ChainParams):
        if params.n_links != 2:
            raise ValueError(
                f"closed-form inverse kinematics needs N = 2 links, got N = {params.n_links}"
            )
        return params.links[0].length, params.links[1].length
    return params.L1, params.L2


def _elbow_signs(elbow: Elbow | np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``elbow`` as an array (0-d or of ``shape``); ValueError naming a bad sign or shape."""
    e = np.asarray(elbow)
    if e.ndim == 0:
        if elbow not in (1, -1):
            raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    elif not np.all((e == 1) | (e == -1)):
        bad = e.ravel()[np.argmax(((e != 1) & (e != -1)).ravel())].item()
        raise ValueError(f"elbow must be +1 or -1 at every point, got {bad!r}")
    if e.ndim and e.shape != shape:
        raise ValueError(f"elbow must be one sign or one per point {shape}, got {e.shape}")
    return e


def _angles(
    x: np.ndarray, y: np.ndarray, c2: np.ndarray, sign: float | np.ndarray, L1: float, L2: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``q1``, ``q2`` and ``sin q2`` of the module notes from ``c2`` clipped to ``[-1, 1]``."""
    q2 = sign * np.arccos(c2)
    # sin q2 = elbow sqrt(1 - c2^2) and cos q2 = c2 on the branch: no sin or cos (each
    # costs about as much as the rest of the map)
    s2 = sign * np.sqrt((1.0 - c2) * (1.0 + c2))
    q1 = np.arctan2(y, x) - np.arctan2(L2 * s2, L1 + L2 * c2)
    # q1 is in (-2 pi, 2 pi): wrap to (-pi, pi] by one shift of 2 pi where needed
    q1 = q1 - 2.0 * np.pi * (q1 > np.pi) + 2.0 * np.pi * (q1 <= -np.pi)
    return q1, q2, s2


def inverse_kinematics(
    X: np.ndarray,
    params: CobotParams | ChainParams | None = None,
    elbow: Elbow | np.ndarray = 1,
    *,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles reaching end-effector position(s) ``X``.

    Parameters
    ----------
    X : array_like, shape (2,) or (..., 2)
        Target position(s), m.
    params : CobotParams or ChainParams (N = 2), optional
        Robot; Table 1 by default.
    elbow : {1, -1} or array_like of them, shape (...)
        Branch: ``+1`` for ``q2 in [0, pi]``, ``-1`` for ``q2 in [-pi, 0]``; one for all
        points, or one per point.
    tol : float
        Points with ``|c2| <= 1 + tol`` count as reachable (``c2`` is then clipped to
        ``[-1, 1]``: round-off at the workspace boundary, not a clamp of a real miss).

    Returns
    -------
    q : numpy.ndarray, shape (..., 2)
        Joint angles, rad; NaN where unreachable (see ``reachable``).
    reachable : numpy.ndarray of bool, shape (...)
        Whether each point is inside the annular workspace.

    Raises
    ------
    ValueError
        Non-finite ``X``, a wrong shape or an ``elbow`` other than +1 or -1.
    """
    X = real_array("X", X, unit="m")
    if X.shape[-1:] != (2,):
        raise ValueError(f"X must have shape (2,) or (..., 2), got {X.shape}")
    e = _elbow_signs(elbow, X.shape[:-1])
    L1, L2 = link_lengths(params)
    x, y = X[..., 0], X[..., 1]
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    reachable = np.abs(c2) <= 1.0 + tol
    every = bool(reachable.all())
    if not every:  # only the reachable points: atan2 is most of a map's cost
        x, y, c2 = x[reachable], y[reachable], c2[reachable]
        e = e[reachable] if e.ndim else e
    q1, q2, _ = _angles(x, y, np.clip(c2, -1.0, 1.0), elbow if e.ndim == 0 else e, L1, L2)
    if every:  # no scatter through the mask
        return np.stack([q1, q2], axis=-1), reachable
    q = np.full((*reachable.shape, 2), np.nan)
    q[reachable, 0] = q1
    q[reachable, 1] = q2
    return q, reachable


def inverse_kinematics_rate(
    X: np.ndarray,
    dX: np.ndarray,
    params: CobotParams | ChainParams | None = None,
    elbow: Elbow | np.ndarray = 1,
    *,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`inverse_kinematics` and its joint rates ``q' = J(q)^-1 X'``, in closed form.

    ``q`` is the same (the same operations); ``q'`` is the exact derivative of that map
    (``derivations/ik_rate.md``, Eqs. (1) and (2); Eq. (3) of the paper solved for
    ``q'``), with ``sin q2 = elbow sqrt((1 - c2) (1 + c2))``::

        q2' = -(x x' + y y') / (L1 L2 sin q2)
        q1' = (x y' - y x' - L2 (L2 + L1 c2) q2') / r^2

    Its relative round-off grows like ``eps / margin`` towards the workspace boundary
    (``margin = 1 - |c2|``, 0 where ``det J = L1 L2 sin q2 = 0``), as the rounding of
    ``X`` moves the exact ``q`` there.

    Parameters
    ----------
    X : array_like, shape (..., 2)
        Positions, m.
    dX : array_like, shape (..., 2)
        Their rates, m per unit (of time, or of a curve parameter).
    params : CobotParams or ChainParams (N = 2), optional
        Robot; Table 1 by default.
    elbow : {1, -1} or array_like of them, shape (...)
        Branch, as in :func:`inverse_kinematics`.
    tol : float
        Reachability tolerance, as in :func:`inverse_kinematics`.

    Returns
    -------
    q : numpy.ndarray, shape (..., 2)
        Joint angles, rad (:func:`inverse_kinematics`'s); NaN where unreachable.
    dq : numpy.ndarray, shape (..., 2)
        Joint rates, rad per the unit of ``dX``; NaN where ``margin <= 0`` (on or beyond
        the boundary, where ``J^-1`` does not exist).
    margin : numpy.ndarray, shape (...)
        ``1 - |c2|`` (dimensionless distance from the boundary).

    Raises
    ------
    ValueError
        Non-finite or mis-shaped ``X`` or ``dX``, or a bad ``elbow``.
    """
    X = real_array("X", X, unit="m")
    dX = real_array("dX", dX, unit="m per unit")
    if X.shape[-1:] != (2,) or dX.shape != X.shape:
        raise ValueError(
            f"X and dX must have the same shape (..., 2), got {X.shape} and {dX.shape}"
        )
    e = _elbow_signs(elbow, X.shape[:-1])
    L1, L2 = link_lengths(params)
    x, y, dx, dy = X[..., 0], X[..., 1], dX[..., 0], dX[..., 1]
    r2 = x * x + y * y
    c2 = (r2 - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    margin = 1.0 - np.abs(c2)
    cc = np.clip(c2, -1.0, 1.0)
    q1, q2, s2 = _angles(x, y, cc, elbow if e.ndim == 0 else e, L1, L2)
    with np.errstate(divide="ignore", invalid="ignore"):
        # derivations/ik_rate.md, Eq. (1), then Eq. (2)
        dq2 = -(x * dx + y * dy) / (L1 * L2 * s2)
        dq1 = (x * dy - y * dx - L2 * (L2 + L1 * cc) * dq2) / r2
    q = np.stack([q1, q2], axis=-1)
    dq = np.stack([dq1, dq2], axis=-1)
    if not np.all(margin > 0):
        q[margin < -tol] = np.nan
        dq[margin <= 0] = np.nan
    return q, dq, margin


def unwrap_to(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Shift angles by multiples of 2 pi to lie within pi of ``q_ref``.

    Parameters
    ----------
    q, q_ref : array_like, shape (..., N)
        Angles and the reference pose, rad.

    Returns
    -------
    numpy.ndarray
    """
    q = np.asarray(q, dtype=float)
    q_ref = np.asarray(q_ref, dtype=float)
    return q - 2 * np.pi * np.round((q - q_ref) / (2 * np.pi))
