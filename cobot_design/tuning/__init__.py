"""Tuning: robust design of controller gains (and robot parameters) over simulated runs.

- :mod:`.scenarios`: :class:`Scenario` (everything a run takes but the gains) and
  :class:`ScenarioSet` (grids, seeded samples, seed-disjoint train/held-out splits);
- :mod:`.requirements`: :class:`Requirements`, the cost and constraint of a run and the
  aggregate over scenarios;
- :mod:`.variables`: :class:`DesignVariable`, bounds and log/linear scaling;
- :mod:`.engines`: where the runs go (threads, Dask);
- :mod:`.problem`: :class:`TuningProblem` and its batched :meth:`~TuningProblem.evaluate`;
- :mod:`.methods`: :func:`tune` (CMA-ES, coordinate search, gradient) and
  :class:`TuningResult`; :mod:`.method_registry`: :func:`register_method`, the one list
  of methods;
- :mod:`.validation`: :func:`validate` candidates on training and held-out sets;
- :mod:`.search`: the batched coordinate search.
"""

# racing and gradient register their methods on import (method_registry notes)
from . import gradient, racing  # noqa: F401
from ._resume import ResumeStateWarning
from .engines import DaskEngine, Engine, ThreadEngine, get_engine
from .method_registry import METHODS, register_method
from .methods import TuningResult, tune
from .problem import Evaluation, TuningProblem, run_scenario
from .requirements import Requirements, task_completed
from .scenarios import SENSING_PRESETS, Scenario, ScenarioSet
from .search import SearchResult, coordinate_search
from .validation import ValidationReport, validate
from .variables import DesignVariable, check_variables, from_unit, gain_variables, to_unit

__all__ = [
    "DaskEngine",
    "DesignVariable",
    "Engine",
    "Evaluation",
    "METHODS",
    "Requirements",
    "ResumeStateWarning",
    "SENSING_PRESETS",
    "Scenario",
    "ScenarioSet",
    "SearchResult",
    "ThreadEngine",
    "TuningProblem",
    "TuningResult",
    "ValidationReport",
    "check_variables",
    "coordinate_search",
    "from_unit",
    "gain_variables",
    "get_engine",
    "register_method",
    "run_scenario",
    "task_completed",
    "to_unit",
    "tune",
    "validate",
]
