"""Reference paths: the paper's presets (Eqs. 11, 12), curves and inverse kinematics."""

from .presets import PAPER_EXPERIMENTS, PaperExperiment, circle, ellipse, get_experiment

__all__ = ["PAPER_EXPERIMENTS", "PaperExperiment", "circle", "ellipse", "get_experiment"]
