"""The "hold ratio" controller: keep the motor speed, hence the gear ratio, constant.

With the sun gear held at ``w_s`` the gear constraint of Eq. (1) of [1]_,
``(r_r + r_s) dq1 - r_r dq2 = r_s w_s``, is a fixed affine relation between the joint
velocities; at ``w_s = 0`` (the usual start, the paper's Tables 2 and 3 have zero
initial velocities) the joints keep the fixed ratio ``dq2 / dq1 = (r_r + r_s) / r_r``
and the cobot is a one-degree-of-freedom mechanism (Sect. 1 of [1]_: "if the drive
motor is not active, the transmission rate ... is fixed").

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model.numeric import NumericModel
from .base import Controller, ControllerIO

__all__ = ["HoldRatio"]


class HoldRatio(Controller):
    """Command the speed already held: ``w_s_cmd = w_s`` (no gains, no memory).

    Examples
    --------
    >>> from cobot_design import numeric_model
    >>> f = HoldRatio().function(numeric_model())
    >>> float(f(q=[0, 1], dq=[0, 0], w_s=2.5, q_d=[0, 0], dq_d=[0, 0], X_d=[0, 0],
    ...         dX_d=[0, 0], t=0, gains=[], memory=[])["w_s_cmd"])
    2.5
    """

    name = "hold-ratio"
    gain_names = ()
    gains = np.zeros(0)
    n_memory = 0
    runtime_params = True  # reads no robot parameter

    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Return ``(io.w_s, memory)``."""
        return io.w_s, memory
