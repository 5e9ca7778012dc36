"""Checks of what an engine's workers return, before it enters a cost.

A worker is another process (a Dask worker, possibly on another machine): what comes
back is data to check, not a trusted figure. A rogue worker fabricated cost 0.22 and
100 % completion into ``gains.json`` (real: 118.9 and 0 %). Every run's metrics are
checked here (:func:`check_run_metrics`): a dict of plain JSON values (``None``,
``bool``, ``int``, ``float``, ``str``; no other type, so nothing that runs code when
compared or converted), a known status, errors, speeds, durations and residuals
``>= 0``, fractions in ``[0, 1]``, a progress ``>= 0`` (it may pass 1 slightly on a closed
path: 1.007 measured on the circle), and as many results as runs asked
(:func:`check_batch`). A bad one is a one-line ``ValueError`` naming the scenario, the
design (its index in the batch), the field and value, and the worker when the engine
knows it (:attr:`DaskEngine.last_workers <cobot_design.tuning.engines.DaskEngine>`).

Connecting to a Dask scheduler runs the code it sends (its workers unpickle what the
client sends, the client unpickles what they return): these checks stop forged
numbers, not a scheduler that attacks the client. Use only schedulers you trust, over
TLS for a remote one (docs/tuning.md, engines).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..simulation.result import STATUSES  # the run statuses a worker may report

__all__ = ["check_run_metrics", "check_batch", "check_gradient_result", "STATUSES"]

#: Metrics that cannot be negative (``None`` allowed: a non-finite figure).
_NONNEGATIVE = (
    "rms_path_error_mm",
    "max_path_error_mm",
    "peak_motor_speed_rad_s",
    "rms_motor_speed_rad_s",
    "peak_motor_command_rad_s",
    "max_gear_residual",
    "min_abs_det_J",
    "duration_s",
    "end_reached_time_s",
    "progress",
)
#: Metrics that are fractions of a run, in [0, 1].
_FRACTIONS = ("speed_saturated_fraction", "accel_limited_fraction")
_PLAIN = (type(None), bool, int, float, str)
#: Number types accepted in a gradient task's answer (numpy's scalars included).
_NUMBERS = (int, float, np.float64, np.float32, np.int64, np.int32)


def _show(v: Any) -> str:
    text = repr(v) if type(v) in (*_PLAIN, *_NUMBERS) else f"an object of type {type(v).__name__}"
    return text if len(text) <= 60 else text[:57] + "..."


def check_run_metrics(m: Any, where: str) -> Mapping[str, Any]:
    """Check one run's metrics as a worker returned them.

    Parameters
    ----------
    m : object
        What the worker returned for one run.
    where : str
        The run, for messages (``"scenario 'train-3', design 2 (worker tcp://...)"``).

    Returns
    -------
    mapping
        ``m``, checked.

    Raises
    ------
    ValueError
        Naming ``where``, the field and its value.
    """
    if type(m) is not dict:
        raise ValueError(f"engine result for {where} is {_show(m)}, not a dict of metrics")
    for k, v in m.items():
        if type(k) is not str or type(v) not in _PLAIN:
            raise ValueError(
                f"engine result for {where}: field {_show(k)} holds {_show(v)}; only "
                f"plain numbers, strings, booleans and null are accepted"
            )
        if type(v) is float and not math.isfinite(v):
            raise ValueError(f"engine result for {where}: {k} = {v!r} (non-finite as a number)")
    status = m.get("status")
    if status not in STATUSES:
        raise ValueError(
            f"engine result for {where}: status must be one of {list(STATUSES)}, got "
            f"{_show(status)}"
        )
    for k in (*_NONNEGATIVE, *_FRACTIONS):
        v = m.get(k)
        if v is None:
            continue
        if type(v) not in (int, float):
            raise ValueError(f"engine result for {where}: {k} must be a number, got {_show(v)}")
        if v < 0 or (k in _FRACTIONS and v > 1):
            bound = "lie in [0, 1]" if k in _FRACTIONS else "be >= 0"
            raise ValueError(f"engine result for {where}: {k} must {bound}, got {v!r}")
    if "end_reached" in m and type(m["end_reached"]) is not bool:
        raise ValueError(
            f"engine result for {where}: end_reached must be a boolean, got "
            f"{_show(m['end_reached'])}"
        )
    return m


def _worker(engine: Any, i: int) -> str:
    workers = getattr(engine, "last_workers", None)
    if workers and i < len(workers) and workers[i]:
        return f" from worker {', '.join(workers[i])}"
    return f" from {engine!r}" if engine is not None else ""


def check_batch(
    pieces: Any, tasks: Sequence[Mapping[str, Any]], engine: Any = None
) -> list[list[Mapping[str, Any]]]:
    """Check an engine's answers to :func:`~cobot_design.tuning.problem.run_scenario` tasks.

    Parameters
    ----------
    pieces : object
        What ``engine.map(run_scenario, tasks)`` returned.
    tasks : sequence of mapping
        The tasks (``scenario`` and ``gains`` read, for counts and names).
    engine : Engine, optional
        Named in messages (with the worker of each task when it records them).

    Returns
    -------
    list of list of mapping
        ``pieces``, checked: one list of metrics per task, one per gain vector.

    Raises
    ------
    ValueError
        A wrong count, or a bad run (:func:`check_run_metrics`).
    """
    if type(pieces) is not list or len(pieces) != len(tasks):
        n = len(pieces) if type(pieces) is list else _show(pieces)
        raise ValueError(f"engine {engine!r} returned {n} results for {len(tasks)} tasks")
    for i, (piece, task) in enumerate(zip(pieces, tasks, strict=True)):
        name = task["scenario"].get("name", "?") if isinstance(task["scenario"], dict) else "?"
        k = len(task["gains"])
        src = _worker(engine, i)
        if type(piece) is not list or len(piece) != k:
            got = len(piece) if type(piece) is list else _show(piece)
            raise ValueError(
                f"engine result for scenario {name!r}{src}: {got} runs for the {k} asked"
            )
        for j, m in enumerate(piece):
            check_run_metrics(m, f"scenario {name!r}, design {j + 1}{src}")
    return pieces


def check_gradient_result(r: Any, n_vars: int, where: str) -> Mapping[str, Any]:
    """Check one :func:`~cobot_design.tuning.gradient.gradient_task` answer.

    Parameters
    ----------
    r : object
        What the worker returned.
    n_vars : int
        Design variables (the length of each gradient).
    where : str
        The scenario (and worker), for messages.

    Returns
    -------
    mapping
        ``r``, checked: ``n``, ``n_done`` integers with ``0 <= n_done <= n``; ``progress``
        a number; ``cost`` a finite number ``>= 0``, ``constraint`` finite, ``dcost`` and
        ``dconstraint`` lists of ``n_vars`` finite numbers (when the run finished).

    Raises
    ------
    ValueError
        Naming ``where``, the field and its value.
    """
    if type(r) is not dict:
        raise ValueError(f"engine result for {where} is {_show(r)}, not a dict")

    def number(k: str, v: Any) -> float:
        if type(v) not in _NUMBERS or not math.isfinite(v):
            raise ValueError(
                f"engine result for {where}: {k} must be a finite number, got {_show(v)}"
            )
        return float(v)

    n_raw, done_raw = r.get("n"), r.get("n_done")
    ints = (int, np.int64, np.int32)  # not bool
    n = int(n_raw) if isinstance(n_raw, ints) and not isinstance(n_raw, bool) else -1
    n_done = int(done_raw) if isinstance(done_raw, ints) and not isinstance(done_raw, bool) else -1
    if n < 0 or n_done < 0 or n_done > n:
        raise ValueError(
            f"engine result for {where}: n_done, n must be integers 0 <= n_done <= n, got "
            f"{_show(done_raw)}, {_show(n_raw)}"
        )
    number("progress", r.get("progress"))
    if n_done < n:
        return r
    if number("cost", r.get("cost")) < 0:
        raise ValueError(f"engine result for {where}: cost must be >= 0, got {r['cost']!r}")
    number("constraint", r.get("constraint"))
    for k in ("dcost", "dconstraint"):
        v = r.get(k)
        if type(v) is not list or len(v) != n_vars:
            raise ValueError(
                f"engine result for {where}: {k} must be a list of {n_vars} numbers, got "
                f"{_show(v)}"
            )
        for x in v:
            number(k, x)
    return r
