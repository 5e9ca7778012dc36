r"""The best posture over the self-motion of a three-link chain at many tip positions.

Package-private: the definition is in :func:`cobot_design.analysis.workspace_map`'s
docstring. A planar chain of N = 3 links (``q1`` absolute, ``q2``, ``q3`` relative,
``derivations/chain3.md``) reaching a point ``X`` has a one-dimensional family of
postures (its self-motion). It is parametrised exactly by the absolute angle
``psi = q1 + q2 + q3`` of the last link: the wrist ``W = X - L3 e(psi)`` is then
reached by the first two links in closed form (the law of cosines of
:func:`cobot_design.paths.ik.inverse_kinematics`, both elbow branches), so every
(``psi``, branch) with ``|L1 - L2| <= |W| <= L1 + L2`` is one posture of the family and
every posture is one such pair.

The feasible ``psi`` form arcs symmetric about the direction ``atan2(X)`` of the
point, known in closed form (:func:`_arcs`), so the family is sampled exactly where it
exists, however short it is near the workspace boundary. The best value of a measure
over the family is found by sampling each arc (its ends, where the two branches meet,
included; evenly in ``t``, ``alpha = alpha_lo + (alpha_hi - alpha_lo)(1 - cos t)/2``,
which keeps the posture smooth at the ends, where ``q2`` goes as the square root of
the distance in ``alpha``), then refining the best sample by golden-section search
over its two neighbouring intervals. Everything is vectorised over points and samples
through :func:`._measures.evaluate`.
"""

from __future__ import annotations

import numpy as np

from ..params import ChainParams, CobotParams
from ._measures import Measure, evaluate

_TOL = 1e-12  # |cos q2| <= 1 + tol counts as reachable, as paths.ik.inverse_kinematics
_CHUNK = 300_000  # configurations evaluated at once (memory)
_GOLDEN_ITER = 48  # bracket shrinks by 0.618^48 ~ 1e-10
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(a + np.pi, 2.0 * np.pi) - np.pi


def _postures(
    X: np.ndarray, psi: np.ndarray, elbow: np.ndarray, L: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Postures (..., 3) with tip ``X`` (..., 2) and last-link angle ``psi`` (...).

    Also whether each exists. ``elbow`` (...) is +1 (q2 in [0, pi]) or -1.
    """
    L1, L2, L3 = L
    wx = X[..., 0] - L3 * np.cos(psi)
    wy = X[..., 1] - L3 * np.sin(psi)
    c2 = (wx * wx + wy * wy - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    ok = np.abs(c2) <= 1.0 + _TOL
    q2 = elbow * np.arccos(np.clip(c2, -1.0, 1.0))
    q1 = np.arctan2(wy, wx) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    q = np.stack([_wrap(q1), q2, _wrap(psi - q1 - q2)], axis=-1)
    return q, ok


def _measure_at(
    params: CobotParams | ChainParams, eps: float, best_for: Measure, q: np.ndarray, ok: np.ndarray
) -> np.ndarray:
    """``best_for`` at the feasible postures, ``-inf`` elsewhere (shape of ``ok``)."""
    f = np.full(ok.shape, -np.inf)
    qs = q[ok]
    if qs.shape[0]:
        parts = [
            evaluate(params, eps, qs[lo : lo + _CHUNK])[best_for]
            for lo in range(0, qs.shape[0], _CHUNK)
        ]
        f[ok] = np.concatenate(parts)
    return f


def _arcs(X: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``theta`` and the feasible range ``[alpha_lo, alpha_hi]`` of ``|psi - theta|``.

    With ``d = |X|`` and ``theta = atan2(X)``, the wrist distance obeys
    ``|W|^2 = d^2 + L3^2 - 2 d L3 cos(psi - theta)`` (law of cosines), and the first two
    links reach it iff ``|L1 - L2| <= |W| <= L1 + L2``: so ``cos(psi - theta)`` lies in
    ``[c(L1 + L2), c(|L1 - L2|)]``, ``c(w) = (d^2 + L3^2 - w^2) / (2 d L3)``. At
    ``d = 0`` every ``psi`` is feasible (if any is).
    """
    L1, L2, L3 = L
    d = np.hypot(X[:, 0], X[:, 1])
    theta = np.arctan2(X[:, 1], X[:, 0])
    dd = np.where(d > 0.0, d, 1.0)
    c_far = (d * d + L3 * L3 - (L1 + L2) ** 2) / (2.0 * dd * L3)
    c_near = (d * d + L3 * L3 - (L1 - L2) ** 2) / (2.0 * dd * L3)
    lo = np.arccos(np.clip(c_near, -1.0, 1.0))
    hi = np.arccos(np.clip(c_far, -1.0, 1.0))
    lo = np.where(d > 0.0, lo, 0.0)
    hi = np.where(d > 0.0, hi, np.pi)
    return theta, lo, hi


def best_postures(
    params: CobotParams | ChainParams,
    eps: float,
    X: np.ndarray,
    samples: int,
    best_for: Measure,
) -> tuple[np.ndarray, np.ndarray]:
    """The posture maximising ``best_for`` over the self-motion at each tip ``X`` (n, 2).

    The self-motion is four arcs ``psi = theta +- alpha``, ``alpha`` in
    ``[alpha_lo, alpha_hi]`` (:func:`_arcs`), each on both elbow branches; each arc is
    sampled at ``samples`` values of ``alpha`` (ends included, evenly spaced in ``t``,
    ``alpha = alpha_lo + (alpha_hi - alpha_lo)(1 - cos t)/2``), and the best
    sample refined by golden-section search over its neighbouring intervals. Returns
    the postures (n, 3) and whether one was found (n,); the measure at a found posture
    is at least its largest value over the samples.
    """
    L = np.array([link.length for link in params.to_chain().links], dtype=float)
    n = X.shape[0]
    q_best = np.full((n, 3), np.nan)
    found = np.zeros(n, dtype=bool)
    # alpha = alpha_lo + (alpha_hi - alpha_lo) (1 - cos t) / 2, t in [0, pi]: at an arc's
    # end q2 goes as sqrt(alpha - alpha_end) (the wrist at a two-link boundary), so in t
    # it is smooth and even steps of t do not squeeze a maximum there
    t_grid = np.linspace(0.0, np.pi, samples)
    h = np.pi / (samples - 1)
    step = max(1, _CHUNK // (4 * samples))
    for lo in range(0, n, step):
        Xc = X[lo : lo + step]
        m = Xc.shape[0]
        theta, a_lo, a_hi = _arcs(Xc, L)
        width = a_hi - a_lo  # negative: no posture
        half = 0.5 * np.maximum(width, 0.0)

        def alpha_of(
            t: np.ndarray, a_lo: np.ndarray = a_lo, half: np.ndarray = half
        ) -> np.ndarray:
            return a_lo + half * (1.0 - np.cos(t))

        alpha = alpha_of(t_grid[None, :], a_lo[:, None], half[:, None])  # (m, S)
        sign = np.array([1.0, 1.0, -1.0, -1.0])[None, :, None]
        elbow = np.broadcast_to(np.array([1.0, -1.0, 1.0, -1.0])[None, :, None], (m, 4, samples))
        psi = theta[:, None, None] + sign * alpha[:, None, :]  # (m, 4 arcs, S)
        Xb = np.broadcast_to(Xc[:, None, None, :], (*psi.shape, 2))
        q, ok = _postures(Xb, psi, elbow, L)
        f = _measure_at(params, eps, best_for, q, ok).reshape(m, -1)
        k = np.argmax(f, axis=1)
        rows = np.arange(m)
        f0 = f[rows, k]
        has = np.isfinite(f0)
        arc, j = np.divmod(k, samples)
        s0 = sign[0, arc, 0]
        e0 = elbow[rows, arc, 0]
        q0 = q.reshape(m, -1, 3)[rows, k]

        def g(
            t: np.ndarray,
            s0: np.ndarray = s0,
            e0: np.ndarray = e0,
            Xc: np.ndarray = Xc,
            theta: np.ndarray = theta,
        ) -> np.ndarray:
            qq, okk = _postures(Xc, theta + s0 * alpha_of(t), e0, L)
            return _measure_at(params, eps, best_for, qq, okk)

        # golden section in t over the sample's neighbouring intervals (maximisation)
        a = np.maximum(t_grid[j] - h, 0.0)
        b = np.minimum(t_grid[j] + h, np.pi)
        c = b - _INV_PHI * (b - a)
        d = a + _INV_PHI * (b - a)
        fc, fd = g(c), g(d)
        for _ in range(_GOLDEN_ITER):
            left = fc >= fd  # the maximum is in [a, d], else in [c, b]
            a, b = np.where(left, a, c), np.where(left, d, b)
            c_old, d_old, fc_old, fd_old = c, d, fc, fd
            c = np.where(left, b - _INV_PHI * (b - a), d_old)
            d = np.where(left, c_old, a + _INV_PHI * (b - a))
            f_new = g(np.where(left, c, d))  # one interior point reused, one evaluated
            fc = np.where(left, f_new, fd_old)
            fd = np.where(left, fc_old, f_new)
        q_ref, ok_ref = _postures(Xc, theta + s0 * alpha_of(0.5 * (a + b)), e0, L)
        f_ref = _measure_at(params, eps, best_for, q_ref, ok_ref)
        better = ok_ref & (f_ref >= f0)
        q_best[lo : lo + m] = np.where(better[:, None], q_ref, q0)
        found[lo : lo + m] = has
    return q_best, found
