"""One vocabulary for a run's outcome: status, end reached, task completed, bounds.

Every metric, report, JSON file, document and command-line message uses these words
with these meanings only (docs/simulation.md, "Vocabulary", holds the table):

``status``
    The run's physical outcome, one of ``"ok"`` (ran to its end within the motor
    limits), ``"saturated"`` (ran to its end, a motor limit was active) or
    ``"diverged"`` (stopped early). Says nothing about the task.
``end_reached``
    The metric: the end effector came within ``end_tol`` of the path's end point with
    its progress within ``end_tol`` (as arc length) of the path's end
    (``end_reached_time_s``: when). Says nothing about the path error on the way.
``end_tol``
    That distance, m (:data:`END_TOL_M`, 5 mm; ``LimitSettings.end_tol``, the
    ``simulate(end_tol=...)`` keyword).
``task_completed``
    The task: ``end_reached`` *and* the path error within :data:`TASK_MAX_PATH_ERROR_MM`
    throughout, and not diverged (:func:`~cobot_design.simulation.result.task_completed`).
    The status line says ", task NOT completed" when it is false.
``task_completed_rate``
    The fraction of runs (scenarios) with ``task_completed``
    (``task_completed_rate_by_path`` per path).
``task_max_path_error_mm``
    The task's path-error bound as a setting (``Requirements.task_max_path_error_mm``),
    default :data:`TASK_MAX_PATH_ERROR_MM`.
``w_uncovered``
    The tuning cost's weight of the uncovered fraction of the path ``1 - progress``
    (``Requirements.w_uncovered``); ``w_incomplete`` weighs the task not completed.

The word "completed" alone, ``completion_tol``, ``completion_rate``,
``completion_max_path_error_mm`` and ``w_completion`` are the old names
(:data:`RENAMED`). A saved file or
a configuration that still uses one is read with a :class:`RenamedWarning` naming the
old and the new name (:func:`read_renamed`); giving both is an error.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

__all__ = [
    "END_TOL_M",
    "TASK_MAX_PATH_ERROR_MM",
    "RENAMED",
    "RenamedWarning",
    "read_renamed",
]

#: A run completes the task only if it reached the end of the path *and* its distance to
#: the path stayed within this bound, mm (half the ellipse's 40 mm semi-minor axis, a
#: quarter of the circle's radius). The leader pulls the end effector toward X_d(t)
#: whatever the controller does, so reaching the end point alone says little: without
#: this bound a run that left the path by 580 mm counted as done.
TASK_MAX_PATH_ERROR_MM = 20.0

#: Distance to the path's end counted as reaching it (``end_reached``), m.
END_TOL_M = 5e-3

#: Old names of settings, requirements and report keys, and their new names.
RENAMED: dict[str, str] = {
    "completion_tol": "end_tol",
    "completion_max_path_error_mm": "task_max_path_error_mm",
    "completion_rate": "task_completed_rate",
    "completion_rate_by_path": "task_completed_rate_by_path",
    "w_completion": "w_uncovered",
}


class RenamedWarning(FutureWarning):
    """An old name read from a file or a configuration (shown to users by default)."""


def read_renamed(
    data: Mapping[str, Any], source: str, renamed: Mapping[str, str] = RENAMED
) -> dict[str, Any]:
    """``data`` with its old key names replaced by the new ones, warning for each.

    Parameters
    ----------
    data : mapping
        A table read from a file (a settings or configuration table, a saved record).
    source : str
        Where it came from, for the messages (``"tune.toml [requirements]"``).
    renamed : mapping of str to str
        Old name to new name (default :data:`RENAMED`).

    Returns
    -------
    dict
        A new dict, in the order of ``data``; ``data`` itself is not modified.

    Raises
    ------
    ValueError
        Both an old name and its new name are given.

    Warns
    -----
    RenamedWarning
        ``"{source}: 'completion_tol' is the old name of 'end_tol'; read as 'end_tol'
        (rename it)"``, once per old name found.

    Examples
    --------
    >>> read_renamed({"max_joint_speed": 50.0}, "limits")
    {'max_joint_speed': 50.0}
    """
    out: dict[str, Any] = {}
    for key, value in data.items():
        new = renamed.get(key) if isinstance(key, str) else None
        if new is None:
            out[key] = value
            continue
        if new in data:
            raise ValueError(
                f"{source}: {key!r} is the old name of {new!r}; give {new!r} only, not both"
            )
        warnings.warn(
            f"{source}: {key!r} is the old name of {new!r}; read as {new!r} (rename it)",
            RenamedWarning,
            stacklevel=3,
        )
        out[new] = value
    return out
