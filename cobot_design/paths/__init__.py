"""Reference paths: the paper's presets (Eqs. 11, 12), curves, generated paths and IK."""

from .durations import start_allowance, start_stall_index, traversal_duration
from .generate import FAMILIES, generate_path, generated_curve, make_spec
from .ik import Elbow, inverse_kinematics, unwrap_to
from .presets import PAPER_EXPERIMENTS, PaperExperiment, circle, ellipse, get_experiment

__all__ = [
    "Elbow",
    "inverse_kinematics",
    "unwrap_to",
    "PAPER_EXPERIMENTS",
    "PaperExperiment",
    "circle",
    "ellipse",
    "get_experiment",
    "FAMILIES",
    "generate_path",
    "generated_curve",
    "make_spec",
    "start_allowance",
    "start_stall_index",
    "traversal_duration",
]
