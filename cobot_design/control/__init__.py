"""Controllers: the classical cobot controller, the velocity-ratio controller, baselines."""

from .base import CONTROLLER_INPUTS, Controller, ControllerIO

__all__ = ["CONTROLLER_INPUTS", "Controller", "ControllerIO"]
