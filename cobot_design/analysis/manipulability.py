r"""Manipulability measures of planar arms, workspace and joint-space maps, path profiles.

Every measure is a CasADi expression built from the model's own Jacobian ``J(q)``
(2 x N) and mass matrix ``M(q)`` (N x N) Functions, themselves generated from the SymPy
derivation (``derivations/paper_cobot.md``, sections "Jacobian" and "Mass matrix"), so
nothing here is a second hand-typed copy of the kinematics. The measures are those of
the free arm: the gear constraint ``A dq = S w_s`` of Eq. (1) of the paper does not restrict
which joint velocities are possible (the motor speed ``w_s`` is free), it fixes the motor
speed each one needs, so the singularities of the Jacobian-based controller of Eq. (3)
of the paper are those of ``J``.

Measures (:data:`MEASURES`), with :math:`\sigma_1 \ge \sigma_2 \ge 0` the singular values
of the 2 x N Jacobian:

- ``"yoshikawa"``: :math:`w = \sqrt{\det(J J^T)} = \sigma_1 \sigma_2` [2]_, m^2 (per
  rad^2). For N = 2 it is :math:`|\det J| = L_1 L_2 |\sin q_2|` (``derivations/``,
  "Jacobian"); for N > 2 the derivation's Cauchy-Binet sum of squared 2 x 2 minors.
- ``"invcondition"``: the inverse condition number :math:`\sigma_2 / \sigma_1` [3]_,
  dimensionless, in [0, 1] (1: isotropic).
- ``"minsingular"``: the minimum singular value :math:`\sigma_2` [4]_, m (per rad): the
  smallest end-effector speed for a unit joint speed.
- ``"dynamic"``: Yoshikawa's dynamic manipulability [5]_
  :math:`w_d = \sqrt{\det\left(J (M^T M)^{-1} J^T\right)}
  = \sqrt{\det\left(J M^{-1} M^{-T} J^T\right)}`, kg^-2 m^-2: the volume of the
  ellipse of end-effector accelerations :math:`\ddot X = J M^{-1} \tau` reachable
  with joint torques :math:`\|\tau\| \le 1` N m, about zero velocity (no gravity in the
  horizontal plane, Eq. (1) of the paper). For N = 2, :math:`w_d = w / \det M`.

The singular values come in closed form from the 2 x 2 matrix
:math:`G = J J^T = \begin{bmatrix} a & b \\ b & c \end{bmatrix}`, for any N (no 6-dof
assumption): :math:`\sigma_1^2 = \lambda_1 = \tfrac{a + c}{2} + \sqrt{(\tfrac{a - c}{2})^2
+ b^2}`, and, since :math:`\lambda_1 \lambda_2 = \det G = w^2`,
:math:`\sigma_2 = w / \sigma_1` and :math:`\sigma_2 / \sigma_1 = w / \lambda_1` (no
cancellation in :math:`\lambda_2`, so a singular pose gives exactly the derivation's
zero). Where :math:`\lambda_1` divides, it is replaced by :math:`\max(\lambda_1,
\epsilon)` with an explicit ``eps`` (m^2), as SymForce does for functions that can hit a
singularity; for a real arm :math:`\lambda_1 = \|J\|_2^2 > 0`, so ``eps`` only guards
degenerate parameters. The velocity (manipulability) ellipse :math:`\{J \dot q :
\|\dot q\| \le 1\}` has semi-axes :math:`\sigma_1, \sigma_2` and its major axis at the
angle :math:`\tfrac12 \operatorname{atan2}(2b, a - c)` (outputs ``"maxsingular"`` and
``"ellipse_angle"``).

Maps over the workspace and joint space and profiles along paths, which evaluate all
measures vectorised over all points (the parametric CasADi Function's instructions
replayed by numpy, :mod:`cobot_design.codegen._sx_numpy`), are in
:mod:`cobot_design.analysis.manipulability_maps`. The symbolic singular configurations
of ``derive().singular_configurations`` mapped through the forward kinematics give the
singular loci (:func:`singular_loci`; for N = 2, q2 = 0 is the circle
:math:`|X| = L_1 + L_2` and q2 = pi the circle :math:`|X| = |L_1 - L_2|`).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
.. [2] T. Yoshikawa, "Manipulability of robotic mechanisms", The International Journal
   of Robotics Research 4(2), 3-9, 1985.
.. [3] J. K. Salisbury and J. J. Craig, "Articulated hands: force control and kinematic
   issues", The International Journal of Robotics Research 1(1), 4-17, 1982.
.. [4] C. A. Klein and B. E. Blaho, "Dexterity measures for the design and control of
   kinematically redundant manipulators", The International Journal of Robotics
   Research 6(2), 72-83, 1987.
.. [5] T. Yoshikawa, "Dynamic manipulability of robot manipulators", Journal of Robotic
   Systems 2(1), 113-124, 1985 (also Proc. IEEE ICRA 1985, 1033-1038).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._validate import positive
from ..model.numeric import numeric_model
from ..params import ChainParams, CobotParams
from ..symbolic import derive
from ._measures import (
    MEASURES,
    OUTPUTS,
    Measure,
    as_params,
    as_q,
    check_measure,
    check_values,
    evaluate,
    frozen,
    measure_functions,
)

__all__ = [
    "Measure",
    "MEASURES",
    "OUTPUTS",
    "MEASURE_LABELS",
    "MEASURE_UNITS",
    "DEFAULT_EPS",
    "manipulability_function",
    "manipulability",
    "manipulability_measures",
    "SingularLocus",
    "singular_loci",
]


#: Human-readable names.
MEASURE_LABELS: dict[str, str] = {
    "yoshikawa": "Yoshikawa manipulability w",
    "invcondition": "inverse condition number σ_min/σ_max",
    "minsingular": "minimum singular value σ_min",
    "dynamic": "dynamic manipulability w_d",
    "maxsingular": "maximum singular value σ_max",
    "ellipse_angle": "velocity-ellipse major-axis angle",
}
#: SI units (J in m per rad; rad is dimensionless).
MEASURE_UNITS: dict[str, str] = {
    "yoshikawa": "m²",
    "invcondition": "1",
    "minsingular": "m",
    "dynamic": "kg⁻² m⁻²",
    "maxsingular": "m",
    "ellipse_angle": "rad",
}
#: Default guard (m^2) on the largest eigenvalue of J J^T where it divides.
DEFAULT_EPS = 1e-12


def manipulability_function(
    params: CobotParams | ChainParams | None = None,
    *,
    eps: float = DEFAULT_EPS,
    parametric: bool = False,
) -> ca.Function:
    """The manipulability measures as one CasADi Function, built from the derivation.

    Parameters
    ----------
    params : CobotParams or ChainParams, optional
        Robot; Table 1 of the paper by default.
    eps : float
        Guard, m^2, on the largest eigenvalue of ``J J^T`` where it divides.
    parametric : bool
        If true, the Function takes the parameter vector as a second input ``p``
        (ordered as ``numeric_model(params).param_names``), for sensitivities with
        respect to the design; otherwise the parameters are fixed.

    Returns
    -------
    casadi.Function
        ``manipulability(q[, p])`` with named outputs :data:`OUTPUTS`: ``yoshikawa``
        (m^2), ``invcondition`` (1), ``minsingular`` (m), ``dynamic`` (kg^-2 m^-2),
        ``maxsingular`` (m), ``ellipse_angle`` (rad).

    Examples
    --------
    >>> f = manipulability_function()
    >>> round(float(f(q=[0.3, 1.2])["yoshikawa"]), 6)  # L1 L2 sin(1.2)
    0.068598
    """
    _, f_p, f, _ = measure_functions(as_params(params), positive("eps", eps))
    return f_p if parametric else f


def manipulability_measures(
    q: Any, params: CobotParams | ChainParams | None = None, *, eps: float = DEFAULT_EPS
) -> dict[str, np.ndarray]:
    """Every output of :func:`manipulability_function` at one or many configurations.

    Parameters
    ----------
    q : array_like, shape (N,) or (n, N)
        Joint angles, rad.
    params : CobotParams or ChainParams, optional
        Robot; Table 1 of the paper by default.
    eps : float
        See :func:`manipulability_function`.

    Returns
    -------
    dict of str to numpy.ndarray
        Keyed by :data:`OUTPUTS`; 0-d arrays for a single ``q``, shape (n,) otherwise.

    Raises
    ------
    ValueError
        A wrong shape or a non-finite angle (naming the first bad row).
    """
    params = as_params(params)
    eps = positive("eps", eps)
    qq, single = as_q(q, params.n_links)
    values = evaluate(params, eps, qq)
    check_values(values, qq, "configuration")
    if single:
        return {k: np.asarray(v[0]) for k, v in values.items()}
    return values


def manipulability(
    q: Any,
    params: CobotParams | ChainParams | None = None,
    measure: Measure = "yoshikawa",
    *,
    eps: float = DEFAULT_EPS,
) -> float | np.ndarray:
    """One manipulability measure at one or many configurations.

    Parameters
    ----------
    q : array_like, shape (N,) or (n, N)
        Joint angles, rad.
    params : CobotParams or ChainParams, optional
        Robot; Table 1 of the paper by default.
    measure : {"yoshikawa", "invcondition", "minsingular", "dynamic"}
        See the module docstring (also ``"maxsingular"``, ``"ellipse_angle"``).
    eps : float
        See :func:`manipulability_function`.

    Returns
    -------
    float or numpy.ndarray
        A float for a single ``q``, shape (n,) otherwise; units in :data:`MEASURE_UNITS`.

    Examples
    --------
    >>> manipulability([0.0, 0.0])  # stretched arm: singular
    0.0
    """
    check_measure(measure)
    out = manipulability_measures(q, params, eps=eps)[measure]
    return float(out) if out.ndim == 0 else out


# -- singular loci ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SingularLocus:
    """One symbolic singular configuration and its image in the workspace.

    Attributes
    ----------
    label : str
        The condition as the derivation prints it, e.g. ``"q2 = 0"``.
    conditions : dict of int to float
        Joint index (0-based) -> value, rad, e.g. ``{1: 0.0}`` for q2 = 0.
    X : numpy.ndarray, shape (k, 2)
        End-effector positions, m, of the configurations swept over the free joint q1.
    """

    label: str
    conditions: dict[int, float]
    X: np.ndarray


def singular_loci(
    params: CobotParams | ChainParams | None = None, *, n_points: int = 361
) -> tuple[SingularLocus, ...]:
    """Map ``derive().singular_configurations`` through the forward kinematics.

    Each singular configuration fixes joints q2..qN (the derivation's solutions of
    rank J < 2); sweeping the free joint q1 over [-pi, pi] traces its locus. For N = 2
    these are the circles :math:`|X| = L_1 + L_2` (q2 = 0) and :math:`|X| = |L_1 - L_2|`
    (q2 = pi) (``derivations/``, "Singular configurations").

    Parameters
    ----------
    params : CobotParams or ChainParams, optional
        Robot; Table 1 of the paper by default.
    n_points : int
        Samples of q1 per locus (>= 2).

    Returns
    -------
    tuple of SingularLocus
    """
    params = as_params(params)
    n_points = int(n_points)
    if n_points < 2:
        raise ValueError(f"n_points must be at least 2, got {n_points}")
    sym = derive(params)
    fk = numeric_model(params).function("forward_kinematics")
    q_syms = list(sym.q)
    q1 = np.linspace(-np.pi, np.pi, n_points)
    loci = []
    for config in sym.singular_configurations:
        conditions = {q_syms.index(s): float(v) for s, v in config.items()}
        free = set(range(params.n_links)) - set(conditions)
        if free != {0}:
            raise ValueError(
                f"singular configuration {config} leaves joints "
                f"{sorted(i + 1 for i in free)} free; only a sweep over q1 is drawn"
            )
        q = np.zeros((n_points, params.n_links))
        q[:, 0] = q1
        for i, v in conditions.items():
            q[:, i] = v
        X = np.array(fk.map(n_points)(ca.DM(q.T))).T
        label = ", ".join(f"{s} = {v}" for s, v in config.items())
        loci.append(SingularLocus(label=label, conditions=conditions, X=frozen(X)))
    return tuple(loci)
