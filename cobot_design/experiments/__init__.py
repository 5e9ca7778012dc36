"""The paper's experiments (Sect. 3), reproduced: presets, runs, figures and report."""

from .beyond import BeyondStudy, study_beyond, write_beyond
from .gains import RETUNED_GAINS, retune, tuning_cost
from .reproduce import Reproduction, reproduce, write_reproduction
from .setup import (
    EXPERIMENTS,
    ControllerSpec,
    make_controller,
    reproduction_controllers,
    sensing_preset,
)

__all__ = [
    "BeyondStudy",
    "study_beyond",
    "write_beyond",
    "RETUNED_GAINS",
    "retune",
    "tuning_cost",
    "Reproduction",
    "reproduce",
    "write_reproduction",
    "EXPERIMENTS",
    "ControllerSpec",
    "make_controller",
    "reproduction_controllers",
    "sensing_preset",
]
