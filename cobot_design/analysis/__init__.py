"""Analysis: manipulability and singularity maps (linear analysis to follow)."""

from .manipulability import (
    DEFAULT_EPS,
    MEASURE_LABELS,
    MEASURE_UNITS,
    MEASURES,
    OUTPUTS,
    Measure,
    SingularLocus,
    manipulability,
    manipulability_function,
    manipulability_measures,
    singular_loci,
)
from .manipulability_maps import (
    JointSpaceMap,
    ManipulabilityProfile,
    ProfileMinimum,
    WorkspaceMap,
    joint_space_map,
    path_profile,
    trajectory_profile,
    workspace_map,
)
from .manipulability_plots import (
    plot_joint_space_map,
    plot_manipulability_ellipses,
    plot_profile,
    plot_workspace_map,
    plot_workspace_maps,
)

__all__ = [
    "DEFAULT_EPS",
    "MEASURE_LABELS",
    "MEASURE_UNITS",
    "MEASURES",
    "OUTPUTS",
    "JointSpaceMap",
    "ManipulabilityProfile",
    "Measure",
    "ProfileMinimum",
    "SingularLocus",
    "WorkspaceMap",
    "joint_space_map",
    "manipulability",
    "manipulability_function",
    "manipulability_measures",
    "path_profile",
    "singular_loci",
    "trajectory_profile",
    "workspace_map",
    "plot_joint_space_map",
    "plot_manipulability_ellipses",
    "plot_profile",
    "plot_workspace_map",
    "plot_workspace_maps",
]
