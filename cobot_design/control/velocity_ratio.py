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

Start-up option (``startup=True``, ``derivations/velocity_ratio_startup.md``). At rest the
gear admits only joint velocities in the null space of :math:`\alpha` (Eq. 1 with
:math:`\omega_s = 0`); when the path's joint tangent is far from it, the push moves the arm
slowly along that null direction, below ``v_on``, and the gate keeps the correction at
:math:`g \approx |\dot q|^2 / v_{on}^2`: the stall fixed point (derivation, Eqs. S1-S6).
The option adds a redirection term active only at low joint speed,

.. math:: \omega_s \mathrel{+}= -h(\dot q)\, k_s\, \alpha\, R_d \dot q, \qquad
          R_d = \frac{|\dot q_d|^2 I - \dot q_d \dot q_d^T}{|\dot q_d|^2 + \epsilon_u^2}, \qquad
          h = \bigl(1 - \min(|\dot q|^2 / v_s^2, 1)\bigr)^2

(derivation Eqs. S7-S9): the part of the measured motion across the desired joint
direction (:math:`R_d \dot q`) is turned onto it, its projected speed kept. It is zero at
rest (:math:`\dot q = 0`: the motor is still not driven), homogeneous of degree one in
:math:`\dot q` (so it does not vanish faster than the motion, as the gated correction
does), zero when the motion is along :math:`\dot q_d` or no motion is desired, and
exactly zero for :math:`|\dot q| \ge v_s` (there the command equals the paper's law).

Forward start (``forward_start=True``, with ``startup``; derivation section 7, Eq. S14).
On a path-indexed reference, which gives the path's forward joint tangent :math:`t`
(:attr:`ControllerIO.tangent`), the start-up term turns the measured motion onto the
forward tangent at its Cartesian speed instead of projecting it:

.. math:: \omega_s \mathrel{+}= -h(\dot q)\, k_s\, \alpha
          \Bigl(\dot q - t\,\frac{|J\dot q|}{|J t|}\Bigr)

The projection keeps the sign and size of the motion's along-path part; at a start
where the gear admits a motion nearly across the path (stall index :math:`\kappa \ll 1`)
that part is a fraction :math:`\kappa` of the creep in the Cartesian metric the
reference measures, and in the joint metric of :math:`R_d` it can even point backward.
Without a tangent (time-indexed reference, C export) the term is that of Eq. (S8).

The law is written for N links and N - 1 gears (:math:`\omega_s = S^{-1}A(\dots)`),
which for the paper's N = 2 is exactly the above.

Units: rad, rad/s, m; ``K1`` in 1/s, ``K2`` and ``k_s`` dimensionless, ``eps``, ``v_on``,
``v_start`` and ``eps_u`` in rad/s.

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

__all__ = [
    "VelocityRatioController",
    "PAPER_GAINS_VELOCITY_RATIO",
    "PROVISIONAL_GAINS_STARTUP",
]

_EPS_C = 1e-12  # normalisation regularisation of C_in (dimensionless)
_EPS_V = 1e-15  # regularisation of |J dq| (m/s) and |J t| (m per unit s) in Eq. (S14)

#: The paper's gains (K11, K12, K21, K22): Sect. 3.1.1 (circle) and 3.1.2 (ellipse).
PAPER_GAINS_VELOCITY_RATIO = {
    "circle": np.array([0.0752, 0.0862, 0.0050, 0.0050]),
    "ellipse": np.array([0.0700, 0.0800, 0.0050, 0.0030]),
}

#: Provisional gains (K11, K12, K21, K22) of the registered ``velocity-ratio-no-omega-startup``
#: (N = 2): K1 from a coarse grid (0.075, 0.38, 1.25, 3 1/s) on 18 straight segments with
#: pushing humans, K2 near the shipped no-Omega circle retune (0.073); measured by
#: ``benchmarks/study_velocity_ratio.py``. To be replaced by a path-diverse tuning run.
PROVISIONAL_GAINS_STARTUP = np.array([3.0, 3.0, 0.07, 0.07])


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
    startup : bool
        Add the low-speed redirection term of ``derivations/velocity_ratio_startup.md``
        (Eq. S8) that leaves the stall fixed point; ``False`` (default) is the paper's law.
    k_s : float
        Gain of the start-up term (> 0, dimensionless: the fraction of the motion off the
        desired joint direction redirected per sample).
    v_start : float
        Joint speed, rad/s, at and above which the start-up term is exactly zero (> 0).
    eps_u : float
        Regularisation, rad/s, of the desired joint direction in the start-up term (> 0).
    forward_start : bool
        With ``startup``, turn the low-speed motion onto the path's forward tangent at its
        Cartesian speed where the reference gives the tangent (path-indexed; derivation
        Eq. S14) instead of projecting it onto the desired direction (Eq. S8).
    name : str, optional
        Identifier; default ``"velocity-ratio"`` (consistent form with Omega), with
        ``-as-printed``, ``-no-omega`` and ``-startup`` appended for the options.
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
        startup: bool = False,
        k_s: float = 1.0,
        v_start: float = 0.1,
        eps_u: float = 1e-4,
        forward_start: bool = False,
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
        self.startup = bool(startup)
        self.k_s = positive("k_s", k_s)
        self.v_start = positive("v_start", v_start)
        self.eps_u = positive("eps_u", eps_u)
        self.forward_start = bool(forward_start)
        if self.forward_start and not self.startup:
            raise ValueError("forward_start=True needs startup=True")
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
            if startup:
                name += "-startup"
            if forward_start:
                name += "-forward"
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

    def startup_term(self, dq: ca.SX, dq_d: ca.SX) -> ca.SX:
        """Joint-space start-up correction (``derivations/velocity_ratio_startup.md``, Eq. S8).

        Parameters
        ----------
        dq, dq_d : casadi.SX, (N,)
            Measured and desired joint velocities, rad/s.

        Returns
        -------
        casadi.SX, (N,)
            ``-h(dq) k_s R_d dq``, rad/s: zero at rest, for ``dq`` along ``dq_d``, for
            ``dq_d = 0`` and for ``|dq| >= v_start``.
        """
        speed_sq = ca.sumsqr(dq)
        h = (1 - ca.fmin(speed_sq / self.v_start**2, 1)) ** 2  # Eq. (S9)
        d_sq = ca.sumsqr(dq_d)
        across = (d_sq * dq - dq_d * ca.dot(dq_d, dq)) / (d_sq + self.eps_u**2)  # R_d dq, (S7)
        return -h * self.k_s * across

    def forward_start_term(self, J: ca.SX, dq: ca.SX, tangent: ca.SX) -> ca.SX:
        """Start-up correction toward the forward tangent (derivation section 7, Eq. S14).

        Parameters
        ----------
        J : casadi.SX, (2, N)
            Jacobian at the measured angles, m/rad.
        dq : casadi.SX, (N,)
            Measured joint velocities, rad/s.
        tangent : casadi.SX, (N,)
            The path's forward joint tangent ``dq_d/ds``, rad per unit path parameter.

        Returns
        -------
        casadi.SX, (N,)
            ``-h(dq) k_s (dq - tangent |J dq| / |J tangent|)``, rad/s: zero at rest, for
            ``dq`` along the forward tangent and for ``|dq| >= v_start``.
        """
        h = (1 - ca.fmin(ca.sumsqr(dq) / self.v_start**2, 1)) ** 2  # Eq. (S9)
        # |J dq| and |J t| regularised far below any motion (finite AD gradient at rest)
        speed = ca.sqrt(ca.sumsqr(ca.mtimes(J, dq)) + _EPS_V**2)
        scale = ca.sqrt(ca.sumsqr(ca.mtimes(J, tangent)) + _EPS_V**2)
        return -h * self.k_s * (dq - tangent * (speed / scale))  # Eq. (S14)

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
        if self.startup and self.forward_start and io.tangent is not None:
            J = self.model_function(model, io, "jacobian")(io.q)  # Eq. (S14) of
            start = self.forward_start_term(J, io.dq, io.tangent)  # the derivation
            w_cmd = w_cmd + ca.mtimes(alpha, start)
        elif self.startup:  # Eq. (S8) of derivations/velocity_ratio_startup.md
            w_cmd = w_cmd + ca.mtimes(alpha, self.startup_term(io.dq, io.dq_d))
        return w_cmd, memory
