"""cobot_design: controller design for differential-gear (CVT) cobots.

Layers, imports pointing down only: ``params`` -> ``symbolic`` -> ``codegen`` ->
``model`` -> ``paths``/``control`` -> ``simulation`` -> ``analysis``/``tuning`` -> ``cli``.
"""

from ._version import __version__
from .analysis import (
    JointSpaceMap,
    LinearisedLoop,
    ManipulabilityProfile,
    StabilityMap,
    TimingSweep,
    WorkspaceMap,
    joint_space_map,
    linearise_loop,
    manipulability,
    manipulability_function,
    manipulability_measures,
    path_profile,
    stability_map,
    timing_sweep,
    trajectory_profile,
    workspace_map,
)
from .codegen import CExport, export_c, sympy_to_casadi
from .model import NumericModel, numeric_model
from .params import (
    ChainParams,
    CobotParams,
    GearParams,
    LinkParams,
    load_params,
    save_params,
)
from .simulation import SimulationResult, simulate, simulate_batch
from .symbolic import SymbolicModel, derive

__all__ = [
    "__version__",
    "ChainParams",
    "CobotParams",
    "GearParams",
    "LinkParams",
    "load_params",
    "save_params",
    "SymbolicModel",
    "derive",
    "sympy_to_casadi",
    "CExport",
    "export_c",
    "NumericModel",
    "numeric_model",
    "simulate",
    "simulate_batch",
    "SimulationResult",
    "JointSpaceMap",
    "ManipulabilityProfile",
    "WorkspaceMap",
    "joint_space_map",
    "manipulability",
    "manipulability_function",
    "manipulability_measures",
    "path_profile",
    "trajectory_profile",
    "workspace_map",
    "LinearisedLoop",
    "StabilityMap",
    "TimingSweep",
    "linearise_loop",
    "stability_map",
    "timing_sweep",
]
