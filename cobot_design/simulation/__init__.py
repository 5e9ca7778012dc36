"""Sampled-data simulation of the human-cobot system (docs/design-notes.md section 4).

Plant (constrained dynamics of Eq. 1), motor servo, encoders and velocity filter, human
operator models and the sampled controller loop, compiled once per structure.
"""

from .human import HUMANS, Human, get_human
from .loop import Simulator, clear_cache, get_simulator
from .motor import Motor, first_order_servo
from .result import STATUSES, TASK_MAX_PATH_ERROR_MM, SimulationResult, task_completed
from .sensors import Sensors
from .simulate import PreparedRun, prepare, rollout_function, simulate, simulate_batch

__all__ = [
    "HUMANS",
    "Human",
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
]
