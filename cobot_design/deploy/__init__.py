"""Deployment: the controller and its velocity estimator as C code for the robot's board."""

from .controller_c import (
    DEFAULT_MOTOR_SPEED_LIMIT,
    DEFAULT_T_S,
    ControllerCExport,
    default_sensors,
    export_controller_c,
)
from .estimator import (
    estimator_state_size,
    velocity_estimator_function,
    velocity_estimator_init,
)

__all__ = [
    "DEFAULT_MOTOR_SPEED_LIMIT",
    "DEFAULT_T_S",
    "ControllerCExport",
    "default_sensors",
    "export_controller_c",
    "estimator_state_size",
    "velocity_estimator_function",
    "velocity_estimator_init",
]
