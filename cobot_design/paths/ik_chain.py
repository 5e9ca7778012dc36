r"""Joint references of a redundant N-link chain along a path, with explicit redundancy.

A planar chain of N >= 3 links (:class:`~cobot_design.params.ChainParams`, ``q1`` from
the x axis, ``q_i`` relative to link i - 1) reaching a point ``X`` (2 equations) has
``N - 2`` free directions in joint space. :func:`chain_joint_path` chooses them along a
whole curve ``P(s)`` at once, as one small optimisation (CasADi + IPOPT) over ``M``
nodes ``s_k`` of the path:

.. math::

    \min_{q_0..q_{M-1}} \; w_s\,M \sum_k |q_{k+1} - q_k|^2 \;+\; \frac1M \sum_k r(q_k)
    \quad\text{s.t.}\quad X(q_k) = P(s_k),

where ``X(q) = sum_i L_i e(q_1 + ... + q_i)`` is the forward kinematics of
``derivations/chain3.md`` (for N = 2 that of ``derivations/paper_cobot.md``), the first
sum is the discrete ``int_0^1 |dq/du|^2 du`` over the normalised parameter ``u``
(smoothness: continuity of the posture along the path), and ``r`` is the **redundancy
resolution**, chosen per run:

- ``"nominal"``: ``r(q) = sum_i w_i (q_i - q_nom,i)^2``, the posture closest to a
  nominal one. By default ``w = (0, 1, ..., 1)``: the *shape* of the arm (the relative
  angles ``q_2..q_N``) is held near the nominal shape, the base angle ``q_1`` follows the
  path; the default nominal posture is the start pose below.
- ``"manipulability"``: ``r(q) = -det(J J^T) / (sum_i L_i)^4``, the squared Yoshikawa
  manipulability (``J = dX/dq``, Eq. (3) of [1]_) made dimensionless, kept as high as
  possible along the path. (``det`` rather than ``-log det``: the latter is infinite at a
  stretched pose, which a path touching the outer boundary must pass.)

For a closed curve the nodes cover ``[s0, s1)`` and the smoothness term closes the loop,
``q_M = q_0 + lap`` with ``lap = (2 pi w, 0, ..., 0)`` for a curve winding ``w`` times
around the base.

**Branch (start) choice**, the analogue of the elbow of N = 2
(:mod:`cobot_design.paths.reference`): the optimisation is local, and the posture family
it lands in is that of its initial guess. The guess starts at ``q_start`` if given, else
at the *uniform-bend* pose: every joint after the first bent by the same angle
``elbow * beta`` (``elbow = +1`` by default, as the paper's ``q2 in [0, pi]``), ``beta``
the smallest angle in ``[0, pi]`` that puts the tip at ``|P(s0)|``, and ``q_1`` turning
the arm onto ``P(s0)``. It is continued along the path node by node by the
minimum-norm correction below. So ``elbow`` (or the signs of ``q_start``) selects the
branch, and the optimum is continuous along the path.

**Exactness.** Between and at the nodes, ``q_d(s)`` is a cubic spline of the optimal
nodes (periodic for a closed curve) projected onto ``X(q) = P(s)`` by a damped
Gauss-Newton (Levenberg-Marquardt) iteration with minimum-norm steps
``dq = J^T (J J^T + mu^2 I)^{-1} (P - X)``, ``mu^2 = |P - X| sum_i L_i``, run to
``|P - X| <= 1e-13 sum_i L_i``; so the reference reproduces the path through the forward
kinematics to round-off. ``dq_d/ds`` is the central difference of :class:`JointPath`.

**Workspace.** Reachable is the annulus ``r_in <= |X| <= r_out``, ``r_out = sum L_i``,
``r_in = max(0, 2 max_i L_i - sum L_i)``; a curve leaving it is refused naming its
first unreachable point. Where it touches the outer boundary (stretched arm, all
``q_i = 0`` for i >= 2, ``det J J^T = 0``) the posture is unique, and the optimisation
decides whether the shape comes back bent the same way (a kink of ``q_d``) or the
other way; the touches are listed in :attr:`JointPath.boundary_s`.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._validate import real_array
from ..params import ChainParams, CobotParams
from .curves import Curve
from .ik import Elbow
from .reference import DENSE_SAMPLES, JointPath, radius_extremes

__all__ = [
    "Redundancy",
    "REDUNDANCY",
    "ChainJointPath",
    "chain_joint_path",
    "chain_forward_kinematics",
    "chain_workspace",
    "check_chain_workspace",
    "project_to_point",
]

Redundancy = Literal["nominal", "manipulability"]
#: The redundancy resolutions :func:`chain_joint_path` offers (module notes).
REDUNDANCY: tuple[str, ...] = ("nominal", "manipulability")

_PROJ_TOL = 1e-13  # projection residual, relative to the arm's reach sum L_i
_PROJ_ITER = 200


def _link_lengths(params: CobotParams | ChainParams) -> np.ndarray:
    return np.array([link.length for link in params.to_chain().links], dtype=float)


def chain_forward_kinematics(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Tip position ``X = sum_i L_i (cos phi_i, sin phi_i)``, ``phi_i = q_1 + ... + q_i``.

    Parameters
    ----------
    q : array_like, shape (..., N)
        Joint angles, rad (``q_1`` absolute, the others relative).
    lengths : array_like, shape (N,)
        Link lengths, m.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        Tip positions, m (``derivations/chain3.md``).
    """
    phi = np.cumsum(np.asarray(q, dtype=float), axis=-1)
    L = np.asarray(lengths, dtype=float)
    return np.stack([np.cos(phi) @ L, np.sin(phi) @ L], axis=-1)


def _jacobian(q: np.ndarray, L: np.ndarray) -> np.ndarray:
    """``dX/dq``, shape (..., 2, N): column j is ``sum_{i >= j} L_i e'(phi_i)``."""
    phi = np.cumsum(q, axis=-1)
    c = np.cumsum((L * np.cos(phi))[..., ::-1], axis=-1)[..., ::-1]
    s = np.cumsum((L * np.sin(phi))[..., ::-1], axis=-1)[..., ::-1]
    return np.stack([-s, c], axis=-2)


def chain_workspace(params: CobotParams | ChainParams) -> tuple[float, float]:
    """Reachable radii ``(r_in, r_out)`` of the chain's tip, m (module notes).

    Parameters
    ----------
    params : CobotParams or ChainParams

    Returns
    -------
    tuple of float
        ``r_in = max(0, 2 max L_i - sum L_i)``, ``r_out = sum L_i``.
    """
    L = _link_lengths(params)
    return max(0.0, 2.0 * float(L.max()) - float(L.sum())), float(L.sum())


def check_chain_workspace(
    curve: Curve, params: CobotParams | ChainParams, n: int = DENSE_SAMPLES
) -> None:
    """Raise ``ValueError`` naming the first point of ``curve`` outside the workspace.

    The radius is sampled and its extremes located as for N = 2
    (:func:`cobot_design.paths.reference.check_workspace`).

    Parameters
    ----------
    curve : Curve
    params : CobotParams or ChainParams
    n : int
        Parameter samples before refinement.

    Raises
    ------
    ValueError
        Naming the first unreachable parameter, the farthest point of that excursion
        (m), its radius and the reachable radii.
    """
    r_in, r_out = chain_workspace(params)
    s, X = radius_extremes(curve, r_in**2, r_out**2, n)
    r = np.hypot(X[:, 0], X[:, 1])
    tol = 1e-9 * r_out
    bad = (r > r_out + tol) | (r < r_in - tol)
    if not bad.any():
        return
    i0 = int(np.argmax(bad))
    n_bad = int(np.argmax(~bad[i0:])) if (~bad[i0:]).any() else bad.size - i0
    out = r[i0] > r_out
    seg = r[i0 : i0 + n_bad]
    i = i0 + int(np.argmax(seg) if out else np.argmin(seg))
    excess = r[i] - r_out if out else r_in - r[i]
    beyond = f"{excess * 1e6:.3g} um" if excess < 1e-3 else f"{excess * 1e3:.4g} mm"
    raise ValueError(
        f"path {curve.name!r} leaves the reachable workspace of the {len(_link_lengths(params))}"
        f"-link chain: first unreachable point at s = {s[i0]:.9g}: X = ({X[i0, 0]:.9g}, "
        f"{X[i0, 1]:.9g}) m; farthest at s = {s[i]:.9g}, |X| = {r[i]:.9g} m, {beyond} "
        f"{'outside' if out else 'inside'} the reachable {r_in:.6g} m <= |X| <= {r_out:.6g} m"
    )


def project_to_point(q: np.ndarray, X: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The pose reaching ``X`` found from ``q`` by minimum-norm damped Gauss-Newton steps.

    Parameters
    ----------
    q : array_like, shape (..., N)
        Starting poses, rad.
    X : array_like, shape (..., 2)
        Targets, m (reachable).
    lengths : array_like, shape (N,)
        Link lengths, m.

    Returns
    -------
    numpy.ndarray, shape (..., N)
        Poses with ``|X(q) - X| <= 1e-13 sum L_i`` (module notes).

    Raises
    ------
    ValueError
        A target the iteration does not reach (naming it and the residual).
    """
    L = np.asarray(lengths, dtype=float)
    q = np.array(q, dtype=float)
    X = np.broadcast_to(np.asarray(X, dtype=float), q.shape[:-1] + (2,))
    reach = float(L.sum())
    tol = _PROJ_TOL * reach
    for _ in range(_PROJ_ITER):
        r = X - chain_forward_kinematics(q, L)
        err = np.hypot(r[..., 0], r[..., 1])
        todo = err > tol
        if not todo.any():
            return q
        J = _jacobian(q[todo], L)
        rr = r[todo]
        mu2 = err[todo] * reach
        a = J[:, 0, :]  # rows of J
        b = J[:, 1, :]
        m00 = np.sum(a * a, axis=-1) + mu2
        m11 = np.sum(b * b, axis=-1) + mu2
        m01 = np.sum(a * b, axis=-1)
        det = m00 * m11 - m01 * m01
        y0 = (m11 * rr[:, 0] - m01 * rr[:, 1]) / det
        y1 = (m00 * rr[:, 1] - m01 * rr[:, 0]) / det
        q[todo] = q[todo] + a * y0[:, None] + b * y1[:, None]
    r = X - chain_forward_kinematics(q, L)
    err = np.hypot(r[..., 0], r[..., 1])
    if np.all(err <= tol):
        return q
    k = np.unravel_index(int(np.argmax(err)), err.shape)
    raise ValueError(
        f"inverse kinematics did not reach X = ({X[k][0]:.9g}, {X[k][1]:.9g}) m: residual "
        f"{float(err[k]):.3g} m after {_PROJ_ITER} iterations"
    )


def _uniform_bend(X: np.ndarray, L: np.ndarray, elbow: int) -> np.ndarray:
    """The start pose of the module notes: joints 2..N bent by ``elbow * beta``."""
    from scipy.optimize import brentq

    n = L.size
    r = float(np.hypot(*X))

    def radius(beta: float) -> float:
        q = np.r_[0.0, np.full(n - 1, beta)]
        return float(np.hypot(*chain_forward_kinematics(q, L)))

    betas = np.linspace(0.0, np.pi, 2001)
    rad = np.array([radius(b) for b in betas])
    below = np.flatnonzero(rad <= r)
    if r >= rad[0]:
        beta = 0.0
    elif below.size:
        j = int(below[0])
        beta = brentq(lambda b: radius(b) - r, betas[j - 1], betas[j], xtol=1e-15)
    else:  # not reachable by a uniform bend: start bent by 1 rad and project
        beta = 1.0
    q = np.r_[0.0, np.full(n - 1, elbow * beta)]
    tip = chain_forward_kinematics(q, L)
    q[0] = np.arctan2(X[1], X[0]) - np.arctan2(tip[1], tip[0])
    return project_to_point(q, X, L)


def _winding(curve: Curve) -> int:
    """How many times a closed curve turns around the base (origin)."""
    _, X = curve.dense(DENSE_SAMPLES)
    ang = np.unwrap(np.arctan2(X[:, 1], X[:, 0]))
    return int(np.round((ang[-1] - ang[0]) / (2 * np.pi)))


@dataclass(frozen=True)
class ChainJointPath(JointPath):
    """Joint references of a redundant chain (:func:`chain_joint_path`).

    A :class:`JointPath` (same tables and methods, used the same way by the
    simulation), whose ``q_d(s)`` comes from the optimised nodes instead of a
    closed-form inverse kinematics. ``elbow`` is the branch of the start pose and
    ``through_boundary`` is not used (module notes).

    Attributes
    ----------
    curve, params, elbow, through_boundary, boundary_s, s_grid, q_grid, dq_grid
        As in :class:`JointPath`.
    redundancy : {"nominal", "manipulability"}
        The redundancy resolution.
    nominal : numpy.ndarray, (N,)
        Nominal posture, rad (used by ``"nominal"``).
    s_nodes, q_nodes : numpy.ndarray
        Parameters (M,) and optimal poses (M, N) of the optimisation's nodes.
    spline : callable
        ``s -> q`` (..., N): the cubic spline of the nodes, before the projection.
    """

    redundancy: str = "nominal"
    nominal: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    s_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    q_nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    spline: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False)

    def _raw_at(self, s: np.ndarray, X: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        assert self.spline is not None
        guide = np.asarray(self.spline(s))
        return project_to_point(guide, X, _link_lengths(self.params))

    def _raw_rate_at(
        self, s: np.ndarray, PdP: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # the projection has no closed-form derivative here: the central difference
        # everywhere (module notes)
        q = self._raw_at(s, PdP[:, :2])
        return q, np.zeros(q.shape), np.zeros(q.shape[0], dtype=bool)


def _solve_nodes(
    s: np.ndarray,
    X: np.ndarray,
    q_guess: np.ndarray,
    L: np.ndarray,
    redundancy: str,
    nominal: np.ndarray,
    weights: np.ndarray,
    smoothness: float,
    lap: np.ndarray | None,
) -> np.ndarray:
    """The optimisation of the module notes, solved by IPOPT from ``q_guess``."""
    import casadi as ca

    M, n = q_guess.shape
    # nodes where the arm is (within 1e-4 of) stretched or folded have a unique posture
    # and a rank-deficient constraint Jacobian (no multipliers exist there, IPOPT fails):
    # they keep the continuation's pose and are not variables
    sv = np.linalg.svd(_jacobian(q_guess, L), compute_uv=False)
    fixed = sv[:, -1] < 1e-4 * float(L.sum())
    free = np.flatnonzero(~fixed)
    Qf = ca.SX.sym("Q", n, free.size)
    cols = []
    j = 0
    for k in range(M):
        if fixed[k]:
            cols.append(ca.SX(ca.DM(q_guess[k])))
        else:
            cols.append(Qf[:, j])
            j += 1
    Q = ca.horzcat(*cols)
    phi = ca.SX(n, M)
    acc = ca.SX.zeros(1, M)
    for i in range(n):
        acc = acc + Q[i, :]
        phi[i, :] = acc
    Lc = ca.DM(L)
    fx = ca.mtimes(Lc.T, ca.cos(phi))
    fy = ca.mtimes(Lc.T, ca.sin(phi))
    g = ca.vertcat(fx - ca.DM(X[:, 0]).T, fy - ca.DM(X[:, 1]).T)[:, free.tolist()]
    dQ = Q[:, 1:] - Q[:, :-1]
    smooth = ca.sumsqr(dQ)
    if lap is not None:  # closed curve: q_M = q_0 + lap
        smooth = smooth + ca.sumsqr(Q[:, 0] + ca.DM(lap) - Q[:, -1])
    cost = smoothness * M * smooth
    if redundancy == "nominal":
        W = ca.DM(np.sqrt(weights))
        cost = cost + ca.sumsqr((Q - ca.repmat(ca.DM(nominal), 1, M)) * ca.repmat(W, 1, M)) / M
    else:  # det(J J^T) with J's rows a = dX/dq, b = dY/dq (suffix sums)
        c_suf = [ca.SX.zeros(1, M)] * (n + 1)
        s_suf = [ca.SX.zeros(1, M)] * (n + 1)
        for i in range(n - 1, -1, -1):
            c_suf[i] = c_suf[i + 1] + L[i] * ca.cos(phi[i, :])
            s_suf[i] = s_suf[i + 1] + L[i] * ca.sin(phi[i, :])
        aa = sum(s_suf[i] * s_suf[i] for i in range(n))
        bb = sum(c_suf[i] * c_suf[i] for i in range(n))
        ab = sum(s_suf[i] * c_suf[i] for i in range(n))
        det = aa * bb - ab * ab
        cost = cost - ca.sum2(det) / (float(L.sum()) ** 4 * M)
    nlp = {"x": ca.vec(Qf), "f": cost, "g": ca.vec(g)}
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.tol": 1e-12,
        "ipopt.constr_viol_tol": 1e-12,
        "ipopt.max_iter": 500,
    }
    solver = ca.nlpsol("chain_ik", "ipopt", nlp, opts)
    sol = solver(x0=ca.DM(q_guess[free].ravel()), lbg=0, ubg=0)  # vec(Qf): q_k in turn
    stats = solver.stats()
    if not stats["success"]:
        raise ValueError(
            f"the redundancy optimisation ({redundancy!r}) did not converge: "
            f"{stats['return_status']}"
        )
    out = q_guess.copy()
    out[free] = np.array(sol["x"]).reshape(free.size, n)
    return out


def chain_joint_path(
    curve: Curve,
    params: CobotParams | ChainParams,
    *,
    redundancy: Redundancy = "nominal",
    nominal: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    elbow: int | None = None,
    q_start: np.ndarray | None = None,
    nodes: int = 201,
    smoothness: float = 1e-3,
) -> ChainJointPath:
    """Joint references of an N-link chain along ``curve`` (module notes).

    Parameters
    ----------
    curve : Curve
        The end-effector path.
    params : CobotParams or ChainParams
        The robot (any N >= 2; for N = 2 use :func:`~cobot_design.paths.reference.joint_path`,
        the closed form, which the simulation does).
    redundancy : {"nominal", "manipulability"}
        The redundancy resolution.
    nominal : array_like, (N,), optional
        Nominal posture, rad; default the start pose.
    weights : array_like, (N,), optional
        Weights of the nominal posture's joints (>= 0); default ``(0, 1, ..., 1)``.
    elbow : {1, -1}, optional
        Bend of the uniform-bend start pose (default: the sign of ``q_start[1]``, else +1).
    q_start : array_like, (N,), optional
        Start of the initial guess at ``P(s0)`` (projected onto it), rad.
    nodes : int
        Nodes ``M`` of the optimisation (>= 8).
    smoothness : float
        Weight ``w_s`` of the smoothness term (> 0).

    Returns
    -------
    ChainJointPath

    Raises
    ------
    ValueError
        A curve leaving the workspace (naming its first unreachable point), a bad
        option (naming it), or an optimisation that fails.
    """
    if redundancy not in REDUNDANCY:
        raise ValueError(f"redundancy must be one of {list(REDUNDANCY)}, got {redundancy!r}")
    L = _link_lengths(params)
    n = L.size
    if isinstance(nodes, bool) or not float(nodes).is_integer() or nodes < 8:
        raise ValueError(f"nodes must be an integer >= 8, got {nodes!r}")
    nodes = int(nodes)
    if not (np.isfinite(smoothness) and smoothness > 0):
        raise ValueError(f"smoothness must be positive and finite, got {smoothness!r}")
    if q_start is not None:
        q_start = real_array("q_start", q_start, (n,), unit="rad")
    if elbow is None:
        elbow = 1 if q_start is None or np.sin(q_start[1]) >= 0 else -1
    if elbow not in (1, -1):
        raise ValueError(f"elbow must be +1 or -1, got {elbow!r}")
    w = np.r_[0.0, np.ones(n - 1)] if weights is None else real_array("weights", weights, (n,))
    if np.any(w < 0):
        raise ValueError(f"weights must be >= 0, got {w.tolist()!r}")
    check_chain_workspace(curve, params)

    closed = curve.closed
    s_nodes = np.linspace(curve.s0, curve.s1, nodes + 1 if closed else nodes)
    if closed:
        s_nodes = s_nodes[:-1]
    X = curve.P(s_nodes)
    q0 = _uniform_bend(X[0], L, elbow) if q_start is None else project_to_point(q_start, X[0], L)
    guess = np.empty((s_nodes.size, n))
    guess[0] = q0
    for k in range(1, s_nodes.size):  # continuation: the branch of the start pose
        guess[k] = project_to_point(guess[k - 1], X[k], L)
    nom = q0 if nominal is None else real_array("nominal", nominal, (n,), unit="rad")
    lap = None
    if closed:
        lap = np.zeros(n)
        lap[0] = 2 * np.pi * _winding(curve)
    q_nodes = _solve_nodes(s_nodes, X, guess, L, redundancy, nom, w, float(smoothness), lap)
    q_nodes = project_to_point(q_nodes, X, L)
    spline = _spline(s_nodes, q_nodes, curve, lap)

    s = np.linspace(curve.s0, curve.s1, DENSE_SAMPLES)
    r_out = float(L.sum())
    rad = np.hypot(*curve.P(s).T)
    touches = s[
        (rad >= r_out * (1 - 1e-9)) & (np.r_[0, np.diff(rad)] >= 0) & (np.r_[np.diff(rad), 0] <= 0)
    ]
    branch: Elbow = 1 if elbow == 1 else -1

    def make(q_grid: np.ndarray, dq_grid: np.ndarray) -> ChainJointPath:
        return ChainJointPath(
            curve,
            params,
            branch,
            "keep",
            touches,
            s,
            q_grid,
            dq_grid,
            redundancy,
            nom,
            s_nodes,
            q_nodes,
            spline,
        )

    q_grid = make(np.zeros((s.size, n)), np.zeros((s.size, n)))._raw(s)
    return make(q_grid, make(q_grid, np.zeros_like(q_grid)).dq_ds(s))


def _spline(
    s: np.ndarray, q: np.ndarray, curve: Curve, lap: np.ndarray | None
) -> Callable[[np.ndarray], np.ndarray]:
    """Cubic spline of the nodes: periodic (after removing the lap's trend) when closed."""
    from scipy.interpolate import CubicSpline

    if lap is None:
        return CubicSpline(s, q, axis=0, bc_type="not-a-knot")
    period = curve.s1 - curve.s0
    s_ext = np.r_[s, curve.s1]
    trend = np.outer((s_ext - curve.s0) / period, lap)
    q_ext = np.vstack([q, q[:1] + lap]) - trend
    cs = CubicSpline(s_ext, q_ext, axis=0, bc_type="periodic")

    def f(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return cs(x) + ((x - curve.s0) / period)[..., None] * lap

    return f
