r"""Controllers for testing the simulator: a prescribed motor speed and a toy joint law.

Neither is from the paper. :class:`PrescribedSpeed` is a stimulus (it drives the
mechanism through the gear even without a human); :class:`ProportionalRatio` is a
minimal incremental joint-space law in the spirit of Eqs. (4) and (8) of [1]_ that
switches off when the joints are at rest.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model.numeric import NumericModel
from .base import Controller, ControllerIO

__all__ = ["PrescribedSpeed", "ProportionalRatio"]


class PrescribedSpeed(Controller):
    r"""Command a smooth, prescribed motor speed (a test stimulus).

    .. math:: \omega_{s,cmd}(t) = w_0 + a \sin(2 \pi f t)

    Gains: ``offset`` ``w_0`` (rad/s), ``amplitude`` ``a`` (rad/s), ``frequency``
    ``f`` (Hz). With ``a = w_0 = 0`` it stops the motor.
    """

    name = "prescribed-speed"
    gain_names = ("offset", "amplitude", "frequency")
    gains = np.array([0.0, 1.0, 0.5])
    n_memory = 0
    runtime_params = True  # reads no robot parameter

    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Return the prescribed speed at ``io.t`` for every gear."""
        w = gains[0] + gains[1] * ca.sin(2 * np.pi * gains[2] * io.t)
        return ca.repmat(w, model.n_gears, 1), memory


class ProportionalRatio(Controller):
    r"""A toy incremental joint-space law that vanishes at rest.

    .. math::

        \omega_{s,cmd} = S^{-1} A \left(\dot q + k_p \,\|\dot q\|_\epsilon (q_d - q)\right),
        \qquad \|\dot q\|_\epsilon = \sqrt{\dot q^T \dot q + \epsilon^2} - \epsilon

    ``S^{-1} A dq`` is the speed the gear already has (Eq. (4) of [1]_); the correction
    toward the joint reference is scaled by the joint speed, so the command equals the
    current gear speed when the human does not move. Gain ``k_p`` in 1/rad;
    ``epsilon = 1e-6 rad/s`` keeps the norm differentiable at rest.
    """

    name = "proportional-ratio"
    gain_names = ("k_p",)
    gains = np.array([2.0])
    n_memory = 0
    runtime_params = True
    epsilon = 1e-6

    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Return the command of the class docstring."""
        speed = ca.sqrt(ca.dot(io.dq, io.dq) + self.epsilon**2) - self.epsilon
        dq_c = io.dq + gains[0] * speed * (io.q_d - io.q)
        return ca.mtimes(self.gear_ratio(model, io), dq_c), memory
