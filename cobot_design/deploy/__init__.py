"""Deployment: the controller as C code for the robot's board, and software in the loop.

- :mod:`~cobot_design.deploy.controller_c`: the law and the velocity estimator as
  separate C functions (the board brings its own reference);
- :mod:`~cobot_design.deploy.onboard` and :mod:`~cobot_design.deploy.onboard_c`: the
  whole on-board step (reference, estimator, law, motor limit) as one C function;
- :mod:`~cobot_design.deploy.sil`: that C step compiled and run against the simulated
  plant (software in the loop).
"""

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
from .onboard import OnboardStep, onboard_step, onboard_step_for
from .onboard_c import OnboardCExport, export_onboard_c
from .sil import CompiledStep, compile_onboard, run_sil, run_sil_for

__all__ = [
    "DEFAULT_MOTOR_SPEED_LIMIT",
    "DEFAULT_T_S",
    "ControllerCExport",
    "default_sensors",
    "export_controller_c",
    "estimator_state_size",
    "velocity_estimator_function",
    "velocity_estimator_init",
    "OnboardStep",
    "onboard_step",
    "onboard_step_for",
    "OnboardCExport",
    "export_onboard_c",
    "CompiledStep",
    "compile_onboard",
    "run_sil",
    "run_sil_for",
]
