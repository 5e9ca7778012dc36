"""cobot_design: controller design for differential-gear (CVT) cobots.

Layers, imports pointing down only: ``params`` -> ``symbolic`` -> ``codegen`` ->
``model`` -> ``paths``/``control`` -> ``simulation`` -> ``analysis``/``tuning`` -> ``cli``.

The public names below are imported on first use (PEP 562), so ``import cobot_design``
and ``cobot-design --help`` cost what they use: SymPy, CasADi, python-control and
Matplotlib load only when a name that needs them is touched.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__

#: Public name -> the subpackage that defines it.
_LAZY = {
    "JointSpaceMap": "analysis",
    "LinearisedLoop": "analysis",
    "ManipulabilityProfile": "analysis",
    "StabilityMap": "analysis",
    "TimingSweep": "analysis",
    "WorkspaceMap": "analysis",
    "joint_space_map": "analysis",
    "linearise_loop": "analysis",
    "manipulability": "analysis",
    "manipulability_function": "analysis",
    "manipulability_measures": "analysis",
    "path_profile": "analysis",
    "stability_map": "analysis",
    "timing_sweep": "analysis",
    "trajectory_profile": "analysis",
    "workspace_map": "analysis",
    "CExport": "codegen",
    "export_c": "codegen",
    "sympy_to_casadi": "codegen",
    "NumericModel": "model",
    "numeric_model": "model",
    "ChainParams": "params",
    "CobotParams": "params",
    "GearParams": "params",
    "LinkParams": "params",
    "load_params": "params",
    "save_params": "params",
    "RunSettings": "simulation",
    "SimulationResult": "simulation",
    "simulate": "simulation",
    "simulate_batch": "simulation",
    "SymbolicModel": "symbolic",
    "derive": "symbolic",
}

if TYPE_CHECKING:  # for type checkers and editors: the eager imports
    # the function analysis.manipulability shadows the submodule of that name (mypy: no-redef)
    from .analysis import (  # type: ignore[no-redef]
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
    from .params import ChainParams, CobotParams, GearParams, LinkParams, load_params, save_params
    from .simulation import RunSettings, SimulationResult, simulate, simulate_batch
    from .symbolic import SymbolicModel, derive


#: Subpackages, importable as attributes (``cobot_design.simulation``) on first use.
_SUBPACKAGES = frozenset(
    {
        "analysis",
        "cli",
        "codegen",
        "control",
        "deploy",
        "experiments",
        "model",
        "params",
        "paths",
        "simulation",
        "symbolic",
        "tuning",
    }
)


def __getattr__(name: str) -> Any:
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | _SUBPACKAGES)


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
    "RunSettings",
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
