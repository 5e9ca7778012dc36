"""Reference paths: the paper's presets (Eqs. 11, 12), curves and inverse kinematics."""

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
]
