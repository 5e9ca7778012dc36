"""Sampled-data simulation of the human-cobot system (docs/design-notes.md section 4).

Plant (constrained dynamics of Eq. 1), motor servo, encoders and velocity filter, human
operator models and the sampled controller loop, compiled once per structure; the
settings of a run in one object (:mod:`.settings`).
"""

from .animation import animate, save_animation
from .human import HUMANS, Human, HumanInputs, HumanModel, get_human, human_param, register_human
from .loop import Simulator, clear_cache, get_simulator
from .motor import Motor, first_order_servo
from .result import STATUSES, TASK_MAX_PATH_ERROR_MM, SimulationResult, task_completed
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
