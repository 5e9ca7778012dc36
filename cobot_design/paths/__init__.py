"""Reference paths: the paper's presets (Eqs. 11, 12), curves, generated paths, the registry, IK.

A path is a :class:`Curve` (:func:`parametric_curve`, :func:`waypoint_spline`,
:func:`load_curve`); a named path is one of :data:`PATHS` (:func:`register_path` adds
one, :func:`get_path` reads it) or a generated-path spec (:func:`generated_curve`).
"""

from .curves import Curve, from_experiment, load_curve, parametric_curve, waypoint_spline
from .durations import start_allowance, start_stall_index, traversal_duration
from .generate import FAMILIES, generate_path, generated_curve, make_spec
from .ik import Elbow, inverse_kinematics, unwrap_to
from .presets import PAPER_EXPERIMENTS, PaperExperiment, circle, ellipse, get_experiment
from .registry import PATHS, get_path, is_path_name, path_names, register_path

__all__ = [
    "Curve",
    "parametric_curve",
    "waypoint_spline",
    "load_curve",
    "from_experiment",
    "PATHS",
    "register_path",
    "get_path",
    "is_path_name",
    "path_names",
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
