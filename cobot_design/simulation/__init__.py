"""Sampled-data simulation of the human-cobot system (docs/design-notes.md section 4).

Plant (constrained dynamics of Eq. 1), motor servo, encoders and velocity filter, human
operator models and the sampled controller loop, compiled once per structure; the
settings of a run in one object (:mod:`.settings`); the words for a run's outcome
(status, end reached, task completed) in :mod:`.vocabulary`.
"""

from .animation import animate, save_animation
from .human import HUMANS, Human, HumanInputs, HumanModel, get_human, human_param, register_human
from .loop import Simulator, clear_cache, get_simulator
from .motor import Motor, first_order_servo
from .result import STATUSES, SimulationResult, task_completed
from .run import (
    PreparedRun,
    prepare,
    resolve_settings,
    rollout_function,
    simulate,
    simulate_batch,
)
from .sensors import Sensors
from .settings import (
    DEFAULT_PRESET,
    PRESETS,
    SENSING_PRESETS,
    RunSettings,
    SensingSettings,
    load_settings,
    preset,
    register_sensing,
    save_settings,
    settings_of,
)
from .vocabulary import END_TOL_M, TASK_MAX_PATH_ERROR_MM, RenamedWarning

__all__ = [
    "HUMANS",
    "Human",
    "HumanModel",
    "HumanInputs",
    "human_param",
    "register_human",
    "get_human",
    "Motor",
    "first_order_servo",
    "Sensors",
    "SimulationResult",
    "STATUSES",
    "TASK_MAX_PATH_ERROR_MM",
    "END_TOL_M",
    "RenamedWarning",
    "task_completed",
    "Simulator",
    "get_simulator",
    "clear_cache",
    "simulate",
    "simulate_batch",
    "prepare",
    "PreparedRun",
    "rollout_function",
    "RunSettings",
    "PRESETS",
    "DEFAULT_PRESET",
    "preset",
    "SENSING_PRESETS",
    "SensingSettings",
    "register_sensing",
    "resolve_settings",
    "load_settings",
    "save_settings",
    "settings_of",
    "animate",
    "save_animation",
]
