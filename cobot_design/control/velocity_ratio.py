r"""The paper's singularity-free velocity-ratio controller (Eqs. 4-10 of [1]_).

The law works in joint space and never inverts the Jacobian. With the gear row
:math:`\alpha = A / r_s` (Eq. 5), the joint errors :math:`e_p = q_d - q` (Eq. 6) and
:math:`e_v = \dot q_d - \dot q` (Eq. 7), the velocity ratios (Eq. 9)

.. math:: C_i = |\dot q_{d,i}| / |\dot q_i|, \qquad C_{in} = C_i / \max_j C_j,
          \qquad \Omega = \mathrm{diag}(1 - C_{in}),

the paper prints (Eq. 10)

.. math:: \dot\theta_m = A\dot q - \Omega (K_1 e_p + K_2 e_v),

whose second row has no actuator. This module offers two readings:

``form="consistent"`` (default)
    :math:`\omega_s = \alpha\,[\dot q + g(\dot q)\,\Omega (K_1 e_p + K_2 e_v)]`: the
    joint-space correction is mapped to the motor through the gear row (Eq. 4), with a
    plus sign so that :math:`e = q_d - q` is driven to zero.
``form="as-printed"``
    :math:`\omega_s = \alpha\dot q - g(\dot q)\,[\Omega (K_1 e_p + K_2 e_v)]_1`: the
    first row of Eq. 10 taken literally as the motor command.

Both are incremental (velocity form, docs/design-notes.md 4.1): with zero error they
return the motor speed the gear already has, :math:`\alpha\dot q` (Eq. 4).

Regularisation (docs/design-notes.md 4.3). :math:`C_i` is undefined where
:math:`\dot q_i = 0` and :math:`\Omega` is 0/0 when both are; here

.. math:: C_i = |\dot q_{d,i}| / \sqrt{\dot q_i^2 + \epsilon^2}, \qquad
          C_{in} = C_i / \sqrt{\max_j C_j^2 + \epsilon_C^2},

with :math:`\epsilon_C = 10^{-12}` so that :math:`C_{in} = 0` (not 0/0) when every
desired joint velocity vanishes.

The paper wants the controller "switched off when there is no human interaction"; the
ratio alone does not achieve it (with :math:`\dot q = 0`, :math:`\Omega` keeps the entry
:math:`1 - C_{in}` of the slower joint), so the correction is gated by
:math:`g(\dot q) = |\dot q|^2 / (|\dot q|^2 + v_{on}^2)`, which is 0 at rest and
approaches 1 once the human moves faster than ``v_on``. With ``use_omega=False``,
:math:`\Omega = I` (the ablation of docs/design-notes.md 4.7).

The law is written for N links and N - 1 gears (:math:`\omega_s = S^{-1}A(\dots)`),
which for the paper's N = 2 is exactly the above.

Units: rad, rad/s; ``K1`` in 1/s, ``K2`` dimensionless, ``eps`` and ``v_on`` in rad/s.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot",
   Eqs. (4)-(10), gains of Sects. 3.1.1 and 3.1.2.
"""

from __future__ import annotations

from typing import Literal

import casadi as ca
import numpy as np

from .._validate import positive
from ..model.numeric import NumericModel
from .base import Controller, ControllerIO

__all__ = ["VelocityRatioController", "PAPER_GAINS_VELOCITY_RATIO"]

_EPS_C = 1e-12  # normalisation regularisation of C_in (dimensionless)

#: The paper's gains (K11, K12, K21, K22): Sect. 3.1.1 (circle) and 3.1.2 (ellipse).
PAPER_GAINS_VELOCITY_RATIO = {
    "circle": np.array([0.0752, 0.0862, 0.0050, 0.0050]),
    "ellipse": np.array([0.0700, 0.0800, 0.0050, 0.0030]),
}


class VelocityRatioController(Controller):
    """Velocity-ratio controller of Eq. (10) (2 links; N links by the same formula).

    Parameters
    ----------
    gains : array_like of 4 floats, optional
        ``(K11, K12, K21, K22)``: diagonals of ``K1`` (1/s) and ``K2`` (-) for N = 2;
        for N links ``2 N`` values ``(K1_1..K1_N, K2_1..K2_N)``. Default: the paper's
        circle gains (Sect. 3.1.1).
    form : {"consistent", "as-printed"}
        Reading of Eq. (10), see the module notes.
    use_omega : bool
        Multiply the correction by the velocity-ratio matrix Omega (Eq. 10); ``False``
        uses the identity (ablation).
    eps : float
        Velocity regularisation of Eq. (9), rad/s (> 0).
    v_on : float
        Joint speed, rad/s, above which the correction is fully on (> 0; gate g).
    n_links : int
        Number of links N the gain vector is laid out for.
    name : str, optional
        Identifier; default ``"velocity-ratio"`` (consistent form with Omega).
    """

    runtime_params = True

    def __init__(
        self,
        gains: np.ndarray | None = None,
        *,
        form: Literal["consistent", "as-printed"] = "consistent",
        use_omega: bool = True,
        eps: float = 1e-3,
        v_on: float = 0.02,
        n_links: int = 2,
        name: str | None = None,
    ) -> None:
        if form not in ("consistent", "as-printed"):
            raise ValueError(f"form must be 'consistent' or 'as-printed', got {form!r}")
        if not isinstance(n_links, int) or n_links < 2:
            raise ValueError(f"n_links must be an integer >= 2, got {n_links!r}")
        self.form = form
        self.use_omega = bool(use_omega)
        self.eps = positive("eps", eps)
        self.v_on = positive("v_on", v_on)
        self.n_links = n_links
        self.gain_names = tuple(f"K1{i}" for i in range(1, n_links + 1)) + tuple(
            f"K2{i}" for i in range(1, n_links + 1)
        )
        default = (
            PAPER_GAINS_VELOCITY_RATIO["circle"]
            if n_links == 2
            else np.r_[np.full(n_links, 0.08), np.full(n_links, 0.005)]
        )
        if name is None:
            name = "velocity-ratio"
            if form == "as-printed":
                name += "-as-printed"
            if not use_omega:
                name += "-no-omega"
        self.name = name  # before the gains, so that their errors name this controller
        self.gains = default
        self.gains = self.gain_vector(default if gains is None else gains)

    def omega(self, dq: ca.SX, dq_d: ca.SX) -> ca.SX:
        """Diagonal of Omega (Eq. 9 and the definition above Eq. 10), regularised.

        Parameters
        ----------
        dq, dq_d : casadi.SX, (N,)
            Measured and desired joint velocities, rad/s.

        Returns
        -------
        casadi.SX, (N,)
            ``1 - C_i / max_j C_j`` with ``C_i = |dq_d,i| / sqrt(dq_i^2 + eps^2)``.
        """
        n = dq.numel()
        C = ca.fabs(dq_d) / ca.sqrt(dq * dq + self.eps**2)
        c_max_sq = C[0] * C[0]
        for i in range(1, n):
            c_max_sq = ca.fmax(c_max_sq, C[i] * C[i])
        Cn = C / ca.sqrt(c_max_sq + _EPS_C**2)
        return 1 - Cn

    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Motor command of Eq. (10) (see the module notes for the two forms)."""
        n = model.n_links
        if n != self.n_links:
            raise ValueError(
                f"controller gains are laid out for N = {self.n_links} links, the model "
                f"has N = {n}"
            )
        alpha = self.gear_ratio(model, io)  # Eq. (5): alpha = A / r_s
        K1, K2 = gains[:n], gains[n:]
        e_p = io.q_d - io.q  # Eq. (6)
        e_v = io.dq_d - io.dq  # Eq. (7)
        correction = K1 * e_p + K2 * e_v
        if self.use_omega:
            correction = self.omega(io.dq, io.dq_d) * correction
        speed_sq = ca.sumsqr(io.dq)
        gate = speed_sq / (speed_sq + self.v_on**2)
        w_gear = ca.mtimes(alpha, io.dq)  # Eq. (4): the gear's current speed
        if self.form == "consistent":
            w_cmd = w_gear + gate * ca.mtimes(alpha, correction)
        else:
            w_cmd = w_gear - gate * correction[: model.n_gears]
        return w_cmd, memory
