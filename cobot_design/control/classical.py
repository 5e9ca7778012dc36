r"""Cartesian cobot controllers that need the Jacobian: the paper's and fair baselines.

All three compute a Cartesian control velocity :math:`V_s`, map it to joint velocities
through the Jacobian (Eq. 3 of [1]_), and to the motor through the gear row (Eq. 4):
:math:`\omega_s = \alpha \dot\theta_c`, :math:`\alpha = A / r_s` (Eq. 5). With
:math:`V = J\dot q` (measured), :math:`X` = forward kinematics of the measured
:math:`q`, :math:`T = V/|V|`, :math:`T_d = \dot X_d / |\dot X_d|`,
:math:`\Delta T = T_d - T`, :math:`\Delta R = X_d - X`:

``ClassicalController`` (Eqs. 2-3 as printed)
    :math:`V_s = V \circ (1 + G_V \tan(\Delta T) + G_R \Delta R)`, element by element
    (docs/design-notes.md 4.4: the gains then depend on the direction of travel),
    :math:`\dot\theta_c = J^{-1} V_s`.
``CartesianBaseline`` (well-posed)
    :math:`V_s = |V| (T_d + k_R \Delta R)`: the human's speed along the desired
    direction plus a position correction scaled by that speed (so nothing moves when the
    human does not), :math:`\dot\theta_c = J^{-1} V_s`; for a redundant chain
    (N > 2, ``J`` is 2 x N) :math:`J^{-1}` is the right pseudo-inverse
    :math:`J^T (J J^T)^{-1}` (minimum-norm joint velocity), regularised alike.
``DampedLeastSquaresBaseline``
    The same :math:`V_s` with :math:`J^{-1}` replaced by the damped least-squares
    inverse :math:`J^T (J J^T + \mu^2 I)^{-1}`.

All three are evaluated in velocity form (docs/design-notes.md 4.1): with the measured
:math:`V = J\dot q`, :math:`\dot\theta_c = \dot q + J^{-1}(V_s - V)`, which is Eq. 3
exactly wherever :math:`J` is invertible, and returns the gear's own speed
:math:`\alpha\dot q` (Eq. 4) whenever the correction :math:`V_s - V` vanishes, also at a
singular pose. (Applied to the whole :math:`V_s`, the regularised inverse below would
scale the gear's own speed by :math:`\det J^2/(\det J^2 + \epsilon_J^2)`, i.e. command
0 at :math:`\det J = 0`, and the damped least-squares inverse would shrink it
everywhere.)

None of them raises or returns NaN at a singular pose: unit vectors use
:math:`v / \sqrt{|v|^2 + \epsilon_v^2}` and the inverse uses
:math:`J^{-1} \approx \mathrm{adj}(J)\, \det J / (\det J^2 + \epsilon_J^2)`, which is
the exact inverse wherever :math:`|\det J| \gg \epsilon_J` and finite at
:math:`\det J = 0`. What happens near the singularity (huge motor commands, motor
saturation) is the simulation's to report, as the paper's Fig. 11 does.

Units: m, m/s, rad, rad/s. :math:`G_V` is dimensionless, :math:`G_R` in 1/m,
:math:`k_R` in 1/m, :math:`\mu` in m.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot",
   Eqs. (2)-(5), gains of Sects. 3.1.1 and 3.1.2.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._validate import positive
from ..model.numeric import NumericModel
from .base import Controller, ControllerIO

__all__ = [
    "ClassicalController",
    "CartesianBaseline",
    "DampedLeastSquaresBaseline",
    "PAPER_GAINS_CLASSICAL",
]

#: The paper's gains (G_V1, G_V2, G_R1, G_R2): Sect. 3.1.1 (circle), 3.1.2 (ellipse).
PAPER_GAINS_CLASSICAL = {
    "circle": np.array([-6.7523, 8.6286, 0.0630, -0.0843]),
    "ellipse": np.array([-7.7523, 9.6286, 0.6063, -0.0843]),
}


def _unit(v: ca.SX, eps: float) -> ca.SX:
    return v / ca.sqrt(ca.sumsqr(v) + eps**2)


def _regularised_inverse(J: ca.SX, eps_J: float) -> ca.SX:
    """Adjugate form of the 2 x 2 inverse with a regularised 1/det (module notes).

    For a redundant chain (J is 2 x N, N > 2) the regularised right pseudo-inverse
    :func:`_regularised_pseudo_inverse`.
    """
    if J.shape[1] != 2:
        return _regularised_pseudo_inverse(J, eps_J)
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    adj = ca.vertcat(ca.horzcat(J[1, 1], -J[0, 1]), ca.horzcat(-J[1, 0], J[0, 0]))
    return adj * (det / (det * det + eps_J**2))


def _regularised_pseudo_inverse(J: ca.SX, eps_J: float) -> ca.SX:
    r"""Right pseudo-inverse ``J^T (J J^T)^-1`` of a 2 x N Jacobian with a regularised 1/det.

    With :math:`G = J J^T` (2 x 2, m^2) and :math:`D = \det G` (the squared
    manipulability, m^4): :math:`J^+ \approx J^T \mathrm{adj}(G)\, D / (D^2 + \epsilon_J^4)`,
    the minimum-norm joint velocity of a Cartesian velocity where
    :math:`D \gg \epsilon_J^2` (the N = 2 rule with :math:`\det J` replaced by
    :math:`\sqrt D`; for N = 2, :math:`D = \det J^2`), and finite where the chain is
    stretched or folded (:math:`D = 0`).
    """
    G = ca.mtimes(J, J.T)
    D = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    adj = ca.vertcat(ca.horzcat(G[1, 1], -G[0, 1]), ca.horzcat(-G[1, 0], G[0, 0]))
    return ca.mtimes(J.T, adj) * (D / (D * D + eps_J**4))


class _CartesianBase(Controller):
    """Shared plumbing: measured X, V, T, desired T_d, and the map to the motor."""

    def __init__(self, eps_v: float, eps_J: float) -> None:
        self.eps_v = positive("eps_v", eps_v)
        self.eps_J = positive("eps_J", eps_J)

    runtime_params = True

    def _signals(self, model: NumericModel, io: ControllerIO):
        J = self.model_function(model, io, "jacobian")(io.q)
        X = self.model_function(model, io, "forward_kinematics")(io.q)
        V = ca.mtimes(J, io.dq)
        return J, X, V, _unit(V, self.eps_v), _unit(io.dX_d, self.eps_v)

    def _to_motor(self, model: NumericModel, io: ControllerIO, dtheta_c: ca.SX) -> ca.SX:
        return ca.mtimes(self.gear_ratio(model, io), dtheta_c)  # Eqs. (4)-(5)


class ClassicalController(_CartesianBase):
    """The paper's classical cobot controller, Eqs. (2)-(3) as printed.

    Parameters
    ----------
    gains : array_like of 4 floats, optional
        ``(G_V1, G_V2, G_R1, G_R2)``; default: the paper's circle gains (Sect. 3.1.1).
    eps_v : float
        Regularisation of unit vectors, m/s.
    eps_J : float
        Regularisation of 1/det J, m^2.
    name : str
        Identifier, default ``"classical"``.
    """

    def __init__(
        self,
        gains: np.ndarray | None = None,
        *,
        eps_v: float = 1e-9,
        eps_J: float = 1e-9,
        name: str = "classical",
    ) -> None:
        super().__init__(eps_v, eps_J)
        self.name = name
        self.gain_names = ("G_V1", "G_V2", "G_R1", "G_R2")
        self.gains = PAPER_GAINS_CLASSICAL["circle"]
        self.gains = self.gain_vector(gains)

    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Motor command of Eqs. (2)-(4)."""
        J, X, V, T, T_d = self._signals(model, io)
        G_V, G_R = gains[:2], gains[2:]
        # Eq. (2): V_s = V (1 + G_V tan(dT) + G_R dR), written as V + (V_s - V)
        dV = V * (G_V * ca.tan(T_d - T) + G_R * (io.X_d - X))
        # Eq. (3) in velocity form: J^-1 V_s = dq + J^-1 (V_s - V) (module notes)
        dtheta_c = io.dq + ca.mtimes(_regularised_inverse(J, self.eps_J), dV)
        return self._to_motor(model, io, dtheta_c), memory


class CartesianBaseline(_CartesianBase):
    """Well-posed Cartesian baseline with the Jacobian inverse (module notes).

    Parameters
    ----------
    gains : array_like of 1 float, optional
        ``(k_R,)``, position correction per unit speed, 1/m (default 20).
    eps_v, eps_J : float
        Regularisations, m/s and m^2.
    name : str
        Identifier, default ``"cartesian"``.
    """

    def __init__(
        self,
        gains: np.ndarray | None = None,
        *,
        eps_v: float = 1e-9,
        eps_J: float = 1e-9,
        name: str = "cartesian",
    ) -> None:
        super().__init__(eps_v, eps_J)
        self.name = name
        self.gain_names = ("k_R",)
        self.gains = np.array([20.0])
        self.gains = self.gain_vector(gains)

    def cartesian_command(self, io: ControllerIO, X: ca.SX, V: ca.SX, gains: ca.SX) -> ca.SX:
        """``V_s = |V| (T_d + k_R (X_d - X))``.

        Parameters
        ----------
        io : ControllerIO
            Signals at this sample (``X_d``, ``dX_d`` are used).
        X, V : casadi.SX, (2,)
            Measured end-effector position, m, and velocity, m/s.
        gains : casadi.SX, (1,)
            ``k_R``, 1/m.

        Returns
        -------
        casadi.SX, (2,)
            The commanded Cartesian velocity ``V_s``, m/s; zero when the human does not move.
        """
        v_sq = ca.sumsqr(V)
        speed = v_sq / ca.sqrt(v_sq + self.eps_v**2)  # |V|, smooth and 0 at rest
        return speed * (_unit(io.dX_d, self.eps_v) + gains[0] * (io.X_d - X))

    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Motor command through J^-1 (Eq. 3) and the gear row (Eq. 4)."""
        J, X, V, _, _ = self._signals(model, io)
        dV = self.cartesian_command(io, X, V, gains) - V
        dtheta_c = io.dq + ca.mtimes(_regularised_inverse(J, self.eps_J), dV)
        return self._to_motor(model, io, dtheta_c), memory


class DampedLeastSquaresBaseline(CartesianBaseline):
    """Cartesian baseline with the damped least-squares inverse (any N).

    Parameters
    ----------
    gains : array_like of 1 float, optional
        ``(k_R,)``, 1/m (default 20).
    mu : float
        Damping, m (> 0); ``J^T (J J^T + mu^2 I)^-1`` replaces ``J^-1``.
    eps_v : float
        Unit-vector regularisation, m/s.
    name : str
        Identifier, default ``"cartesian-dls"``.
    """

    def __init__(
        self,
        gains: np.ndarray | None = None,
        *,
        mu: float = 0.01,
        eps_v: float = 1e-9,
        name: str = "cartesian-dls",
    ) -> None:
        super().__init__(gains, eps_v=eps_v, name=name)
        self.mu = positive("mu", mu)

    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Motor command through the damped least-squares inverse."""
        J, X, V, _, _ = self._signals(model, io)
        dV = self.cartesian_command(io, X, V, gains) - V
        JJt = ca.mtimes(J, J.T) + self.mu**2 * ca.SX.eye(2)
        dtheta_c = io.dq + ca.mtimes(J.T, ca.solve(JJt, dV))  # velocity form
        return self._to_motor(model, io, dtheta_c), memory
