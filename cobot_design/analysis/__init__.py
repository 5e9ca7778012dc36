"""Analysis: manipulability and singularity maps, linear analysis of the closed loop."""

from .linear import (
    INPUTS,
    OUTPUTS_LINEAR,
    STABILITY_TOL,
    LinearisedLoop,
    continuous_poles,
    damping_ratio,
    linearise_loop,
)
from .linear_maps import GROWTH_TOL, StabilityMap, TimingSweep, stability_map, timing_sweep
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

# The plots import matplotlib, so they load on first use (PEP 562): ``import
# cobot_design`` stays light for scripts and the CLI that never plot.
_PLOTS = (
    "plot_joint_space_map",
    "plot_manipulability_ellipses",
    "plot_profile",
    "plot_workspace_map",
    "plot_workspace_maps",
)
_LINEAR_PLOTS = (
    "plot_eigenvalues",
    "plot_path_stability",
    "plot_stability_map",
    "plot_timing_sweep",
)


def __getattr__(name: str):
    """Load the plotting functions of :mod:`.manipulability_plots` on first access."""
    if name in _PLOTS:
        from . import manipulability_plots

        return getattr(manipulability_plots, name)
    if name in _LINEAR_PLOTS:
        from . import linear_plots

        return getattr(linear_plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    "GROWTH_TOL",
    "INPUTS",
    "OUTPUTS_LINEAR",
    "STABILITY_TOL",
    "LinearisedLoop",
    "StabilityMap",
    "TimingSweep",
    "continuous_poles",
    "damping_ratio",
    "linearise_loop",
    "stability_map",
    "timing_sweep",
    "plot_eigenvalues",
    "plot_path_stability",
    "plot_stability_map",
    "plot_timing_sweep",
]
