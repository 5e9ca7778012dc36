"""The manipulability measures' CasADi Functions and checks, shared by the analysis modules.

Package-private (``_measures``): the definitions and their references are in
:mod:`cobot_design.analysis.manipulability`'s docstring, which re-exports the constants.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from itertools import combinations
from typing import Any, Literal

import casadi as ca
import numpy as np

from .._validate import finite_array, real_array
from ..codegen._sx_numpy import NumpyEvaluator
from ..model.numeric import NumericModel, numeric_model
from ..params import ChainParams, CobotParams

Measure = Literal["yoshikawa", "invcondition", "minsingular", "dynamic"]
#: The scalar quality measures, in the order maps and plots show them.
MEASURES: tuple[Measure, ...] = ("yoshikawa", "invcondition", "minsingular", "dynamic")
#: Every output of :func:`manipulability_function`: the measures and the velocity
#: ellipse's major semi-axis (m) and orientation (rad).
OUTPUTS: tuple[str, ...] = (*MEASURES, "maxsingular", "ellipse_angle")


# -- parameters and Functions -----------------------------------------------------------
def as_params(params: CobotParams | ChainParams | None) -> CobotParams | ChainParams:
    """The robot's parameters (the paper's by default), checked for type."""
    if params is None:
        return CobotParams()
    if not isinstance(params, (CobotParams, ChainParams)):
        raise ValueError(f"params must be CobotParams or ChainParams, got {params!r}")
    return params


def measure_expressions(model: NumericModel, q: ca.SX, p: ca.SX, eps: float) -> dict[str, ca.SX]:
    """The measures as CasADi expressions of ``q`` and the parameter vector ``p``.

    See :mod:`cobot_design.analysis.manipulability` for the definitions and references.
    """
    fns = model.functions
    n = model.n_links
    J = fns["jacobian"](q, p)  # 2 x N, dX/dq (derivations/ "Jacobian", Eq. (3) of [1])
    M = fns["mass_matrix"](q, p)  # N x N (derivations/ "Mass matrix", Eq. (1) of [1])
    if "jacobian_det" in fns:  # N = 2: w = |det J| = L1 L2 |sin q2| [2]
        w = ca.fabs(fns["jacobian_det"](q, p))
    else:  # w = sqrt(det(J J^T)), det(J J^T) by Cauchy-Binet in the derivation [2]
        w = ca.sqrt(ca.fmax(fns["manipulability_sq"](q, p), 0.0))
    G = J @ J.T  # 2 x 2, symmetric positive semidefinite
    a, b, c = G[0, 0], G[0, 1], G[1, 1]
    lam_max = 0.5 * (a + c) + ca.sqrt(0.25 * (a - c) ** 2 + b**2)  # largest eigenvalue of G
    den = ca.fmax(lam_max, eps)  # explicit guard where lam_max divides
    sigma_max = ca.sqrt(lam_max)
    sigma_min = w / ca.sqrt(den)  # sigma_1 sigma_2 = w  [4]
    inv_cond = w / den  # sigma_2 / sigma_1 = w / sigma_1^2  [3]
    if n == 2:
        # det(J M^-1) = det J / det M, and M is symmetric positive definite [5]
        w_dyn = w / ca.det(M)
    elif n > 2:
        # w_d = sqrt(det(K K^T)), K = J M^-1 (M symmetric), by Cauchy-Binet as the norm of
        # the 2 x 2 minors of K: exact zeros stay zeros, no sqrt of a cancellation [5]
        K = ca.solve(M, J.T).T
        minors = [K[0, j] * K[1, k] - K[0, k] * K[1, j] for j, k in combinations(range(n), 2)]
        w_dyn = ca.norm_2(ca.vertcat(*minors))
    else:  # a single link: J has rank 1 everywhere
        w_dyn = ca.SX(0.0)
    angle = 0.5 * ca.atan2(2.0 * b, a - c)  # major axis of the velocity ellipse
    return {
        "yoshikawa": w,
        "invcondition": inv_cond,
        "minsingular": sigma_min,
        "dynamic": w_dyn,
        "maxsingular": sigma_max,
        "ellipse_angle": angle,
    }


@lru_cache(maxsize=32)
def measure_functions(
    params: CobotParams | ChainParams, eps: float
) -> tuple[NumericModel, ca.Function, ca.Function, ca.Function]:
    """(model, parametric Function, bound Function, bound stacked Function), cached."""
    model = numeric_model(params)
    q = ca.SX.sym("q", model.n_links)
    p = ca.SX.sym("p", model.p.size)
    ex = measure_expressions(model, q, p, eps)
    outs = [ex[k] for k in OUTPUTS]
    f_p = ca.Function("manipulability_p", [q, p], outs, ["q", "p"], list(OUTPUTS))
    bound = f_p.call([q, ca.DM(model.p)])
    f = ca.Function("manipulability", [q], bound, ["q"], list(OUTPUTS))
    f_stacked = ca.Function("manipulability_stacked", [q], [ca.vertcat(*bound)], ["q"], ["m"])
    return model, f_p, f, f_stacked


def as_q(q: Any, n_links: int, name: str = "q") -> tuple[np.ndarray, bool]:
    """Validate joint angles: (N,) or (n, N), finite. Returns (n, N) and whether 1-d."""
    arr = real_array(name, q, finite=False)
    single = arr.ndim == 1
    arr2 = arr.reshape(1, -1) if single else arr
    if arr2.ndim != 2 or arr2.shape[1] != n_links:
        raise ValueError(f"{name} must have shape ({n_links},) or (n, {n_links}), got {arr.shape}")
    if arr2.shape[0] == 0:
        raise ValueError(f"{name} holds no configuration")
    finite_array(name, arr, unit="rad")
    return arr2, single


@lru_cache(maxsize=32)
def _evaluator(
    params: CobotParams | ChainParams, eps: float
) -> Callable[[np.ndarray], list[np.ndarray]]:
    """All outputs at the columns of ``q`` (N, n), one (n,) array per output, cached.

    The parametric Function (``q``, ``p``) replayed by numpy over whole columns
    (:class:`~cobot_design.codegen._sx_numpy.NumpyEvaluator`: the same instructions, no
    ``DM`` conversion, no ``Function.map`` to build), with this robot's parameter vector
    passed at every call. A Function with an operation the replay lacks falls back to
    ``Function.map`` of the bound Function.
    """
    model, f_p, _, f_stacked = measure_functions(params, eps)
    p = np.asarray(model.p, dtype=float).ravel()
    try:
        replay = NumpyEvaluator(f_p)
    except NotImplementedError:
        return lambda q: list(np.asarray(f_stacked.map(q.shape[1])(ca.DM(q)).full()))
    return lambda q: [r[0] for r in replay(q, p)]


def evaluate(
    params: CobotParams | ChainParams, eps: float, q: np.ndarray
) -> dict[str, np.ndarray]:
    """All outputs at the rows of ``q`` (n, N), vectorised over the rows.

    The measures are 2 pi-periodic in every joint (J and M hold only sines and cosines
    of sums of joint angles), so angles outside [-pi, pi] are evaluated wrapped to
    [-pi, pi): a stretched arm given as q2 = -2 pi then gets the derivation's exact zero
    instead of L1 L2 sin(-2 pi) = 1.8e-17 of round-off. Angles already in [-pi, pi]
    (e.g. from the inverse kinematics) are used as they are.
    """
    qt = q.T
    if qt.size and (qt.max() > np.pi or qt.min() < -np.pi):
        qt = np.remainder(qt + np.pi, 2.0 * np.pi) - np.pi
    out = _evaluator(params, eps)(qt)
    return {name: out[i] for i, name in enumerate(OUTPUTS)}


def check_values(values: dict[str, np.ndarray], q: np.ndarray, what: str) -> None:
    """Raise on the first point where an output is not finite."""
    for name in OUTPUTS:
        bad = ~np.isfinite(values[name])
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(
                f"non-finite {name} = {values[name][i]!r} at {what} {i}, "
                f"q = {np.round(q[i], 6).tolist()} rad"
            )


def frozen(a: np.ndarray) -> np.ndarray:
    """A read-only copy of ``a`` (the arrays of the analysis results)."""
    a = np.array(a)
    a.setflags(write=False)
    return a


def check_measure(measure: str) -> None:
    """Raise ValueError unless ``measure`` is one of :data:`OUTPUTS`."""
    if measure not in OUTPUTS:
        raise ValueError(f"unknown measure {measure!r}; choose one of {list(OUTPUTS)}")


def link_lengths(params: CobotParams | ChainParams) -> tuple[float, float]:
    """The two link lengths, m, of a two-link robot (a ValueError for any other N).

    Parameters
    ----------
    params : CobotParams or ChainParams

    Returns
    -------
    (float, float)
        ``L1, L2``.
    """
    if params.n_links != 2:
        raise ValueError(
            f"workspace maps need N = 2 links (closed-form inverse kinematics) or N = 3 "
            f"(best posture over the self-motion), got N = {params.n_links}; use "
            f"joint_space_map (a slice, the other joints fixed) or trajectory_profile"
        )
    if isinstance(params, CobotParams):
        return params.L1, params.L2
    return params.links[0].length, params.links[1].length
