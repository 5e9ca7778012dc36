"""Controllers: the classical cobot controller, the velocity-ratio controller, baselines."""

from .base import CONTROLLER_INPUTS, Controller, ControllerIO
from .classical import (
    PAPER_GAINS_CLASSICAL,
    CartesianBaseline,
    ClassicalController,
    DampedLeastSquaresBaseline,
)
from .defaults import DEFAULT_GAINS, RECOMMENDED_CONTROLLER
from .velocity_ratio import PAPER_GAINS_VELOCITY_RATIO, VelocityRatioController

__all__ = [
    "CONTROLLER_INPUTS",
    "Controller",
    "ControllerIO",
    "PAPER_GAINS_CLASSICAL",
    "CartesianBaseline",
    "ClassicalController",
    "DampedLeastSquaresBaseline",
    "PAPER_GAINS_VELOCITY_RATIO",
    "VelocityRatioController",
    "RECOMMENDED_CONTROLLER",
    "DEFAULT_GAINS",
]
