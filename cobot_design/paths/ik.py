"""Closed-form inverse kinematics of the 2-link planar arm, pointwise and vectorised.

For a target ``X = (x, y)`` (m) and link lengths ``L1, L2`` (m), with
``c2 = (x^2 + y^2 - L1^2 - L2^2) / (2 L1 L2)`` (law of cosines, the inverse of the
forward kinematics ``X = L1 e(q1) + L2 e(q1 + q2)`` in ``derivations/paper_cobot.md``):

- reachable iff ``|c2| <= 1`` (``|L1 - L2| <= |X| <= L1 + L2``);
- ``q2 = elbow * acos(c2)``, ``elbow = +1`` gives ``q2`` in ``[0, pi]`` (the branch of
  the paper's Tables 2 and 3, written there shifted by ``-2 pi``), ``-1`` in ``[-pi, 0]``;
- ``q1 = atan2(y, x) - atan2(L2 sin q2, L1 + L2 cos q2)``.

Angles are returned in ``(-pi, pi]``; :func:`unwrap_to` shifts them by multiples of
``2 pi`` next to a given pose (e.g. the paper's initial conditions). Path-level branch
handling (keeping or flipping the elbow through the stretched pose) builds on this in
the reference module.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._validate import real_array
from ..params import ChainParams, CobotParams

__all__ = ["inverse_kinematics", "unwrap_to", "Elbow"]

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
    e = np.asarray(elbow)
    if e.ndim == 0:
        if elbow not in (1, -1):
            raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    elif not np.all((e == 1) | (e == -1)):
        bad = e.ravel()[np.argmax(((e != 1) & (e != -1)).ravel())].item()
        raise ValueError(f"elbow must be +1 or -1 at every point, got {bad!r}")
    X = real_array("X", X, unit="m")
    if X.shape[-1:] != (2,):
        raise ValueError(f"X must have shape (2,) or (..., 2), got {X.shape}")
    if e.ndim and e.shape != X.shape[:-1]:
        raise ValueError(f"elbow must be one sign or one per point {X.shape[:-1]}, got {e.shape}")
    L1, L2 = link_lengths(params)
    x, y = X[..., 0], X[..., 1]
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    reachable = np.abs(c2) <= 1.0 + tol
    every = bool(reachable.all())
    if not every:  # only the reachable points: atan2 is most of a map's cost
        x, y, c2 = x[reachable], y[reachable], c2[reachable]
        e = e[reachable] if e.ndim else e
    c2 = np.clip(c2, -1.0, 1.0)
    q2 = (elbow if e.ndim == 0 else e) * np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    # q1 is in (-2 pi, 2 pi): wrap to (-pi, pi] by one shift of 2 pi where needed
    q1 = q1 - 2.0 * np.pi * (q1 > np.pi) + 2.0 * np.pi * (q1 <= -np.pi)
    if every:  # no scatter through the mask
        return np.stack([q1, q2], axis=-1), reachable
    q = np.full((*reachable.shape, 2), np.nan)
    q[reachable, 0] = q1
    q[reachable, 1] = q2
    return q, reachable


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
