"""A run's figures of merit and status: from its full log or the loop's accumulator.

The figures of merit of docs/design-notes.md section 6 (:func:`compute_metrics`, or
:func:`metrics_from_accumulator` for the compiled loop, which accumulates them over every
sample), the run's physical status (:func:`run_status`) and the task test
(:func:`task_completed`). Package-private: :mod:`.result` is the API.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from .vocabulary import TASK_MAX_PATH_ERROR_MM

Status = Literal["ok", "saturated", "diverged"]


#: The values of :attr:`SimulationResult.status`: the run's physical outcome, not the task's.
STATUSES: tuple[str, ...] = ("ok", "saturated", "diverged")


def compute_metrics(
    arrays: dict[str, np.ndarray],
    *,
    end_point: np.ndarray,
    s_end: float,
    tol_s: float,
    tol_m: float,
    s_start: float,
    s_span: float,
) -> dict[str, Any]:
    """Figures of merit of docs/design-notes.md section 6 from the logged arrays.

    Parameters
    ----------
    arrays : dict
        The per-sample arrays (names of :data:`ARRAY_FIELDS`), up to the last valid one.
    end_point : numpy.ndarray
        The path's end ``P(s1)``, m.
    s_end, tol_s : float
        ``s1`` and the parameter distance equivalent to ``tol_m`` at the end.
    tol_m : float
        Completion tolerance, m.
    s_start, s_span : float
        Initial progress and the parameter length ``s1 - s0``.

    Returns
    -------
    dict
        Over the samples up to completion (the whole run if it does not complete):
        ``rms_path_error_mm, max_path_error_mm`` (distance to the path),
        ``progress`` (fraction of the path's parameter range covered),
        ``end_reached`` (the end effector came within ``tol_m`` of the path's end with its
        progress within ``tol_s`` of ``s1``; not the task, :func:`task_completed`),
        ``end_reached_time_s`` (when, s, or None),
        ``peak_motor_speed_rad_s``,
        ``rms_motor_speed_rad_s``, ``peak_motor_command_rad_s``,
        ``max_gear_residual`` (m/s), ``min_abs_det_J`` (m^2), ``human_energy_J``,
        ``motor_energy_J``, ``friction_energy_J``, ``speed_saturated_fraction``,
        ``accel_limited_fraction``, ``duration_s``.
    """
    e = arrays["path_error"]
    w = arrays["w_s"]
    prog = arrays["progress"]
    n = e.size
    if n == 0:
        return {"end_reached": False, "progress": 0.0}
    X = arrays["X"]
    dx, dy = X[:, 0] - end_point[0], X[:, 1] - end_point[1]
    near_end = dx * dx + dy * dy <= tol_m * tol_m
    reached = prog >= s_end - tol_s
    done = np.flatnonzero(near_end & reached)
    completion_time = None
    if done.size:
        # The task ends when the path's end is reached: a human who keeps pushing past
        # it (a path-indexed run given slack) is no longer doing the task, so every
        # figure of merit covers the samples up to completion only.
        k = int(done[0]) + 1
        completion_time = float(arrays["t"][k - 1] - arrays["t"][0])
        arrays = {name: a[:k] for name, a in arrays.items()}
        e, w, prog, n = arrays["path_error"], arrays["w_s"], arrays["progress"], k
    energy = arrays["energy"][-1]
    return {
        "rms_path_error_mm": float(1e3 * np.sqrt(np.sum(e * e) / n)),
        "max_path_error_mm": float(1e3 * np.max(e)),
        "progress": float((np.max(prog) - s_start) / s_span),
        "end_reached": bool(done.size),
        "end_reached_time_s": completion_time,
        "peak_motor_speed_rad_s": float(np.max(np.abs(w))),
        "rms_motor_speed_rad_s": float(np.sqrt(np.sum(np.square(w)) / w.size)),
        "peak_motor_command_rad_s": float(np.max(np.abs(arrays["w_s_cmd"]))),
        "max_gear_residual": float(np.max(np.abs(arrays["gear_residual"]))),
        "min_abs_det_J": float(np.min(np.abs(arrays["det_J"]))),
        "human_energy_J": float(energy[0]),
        "motor_energy_J": float(energy[1]),
        "friction_energy_J": float(energy[2]),
        "speed_saturated_fraction": float(np.mean(arrays["speed_saturated"])),
        "accel_limited_fraction": float(np.mean(arrays["accel_limited"])),
        "duration_s": float(arrays["t"][-1] - arrays["t"][0]),
    }


def metrics_from_accumulator(
    acc: dict[str, float], *, T_s: float, s_start: float, s_span: float, n_gears: int
) -> dict[str, Any]:
    """The figures of :func:`compute_metrics` from the compiled loop's accumulator.

    The compiled loop accumulates, sample by sample and up to the sample that completes
    the task (the same test as :func:`compute_metrics`), the sums, extrema and counts
    these figures need, so a run's metrics do not need its full log. They equal
    :func:`compute_metrics` on the full log to round-off (sums are accumulated in
    order, numpy's are pairwise).

    Parameters
    ----------
    acc : dict of str to float
        The accumulator by field name (``cobot_design.simulation._compile.ACC_FIELDS``).
    T_s : float
        Sample period, s.
    s_start, s_span : float
        Initial progress and the parameter length ``s1 - s0``.
    n_gears : int
        Number of motors (entries of ``w_s`` per sample).

    Returns
    -------
    dict
        As :func:`compute_metrics`.
    """
    n = int(acc["n"])
    if n == 0:
        return {"end_reached": False, "progress": 0.0}
    done = bool(acc["done"])
    return {
        "rms_path_error_mm": float(1e3 * math.sqrt(acc["sum_e2"] / n)),
        "max_path_error_mm": float(1e3 * acc["max_e"]),
        "progress": float((acc["max_prog"] - s_start) / s_span),
        "end_reached": done,
        "end_reached_time_s": float(int(acc["k_done"]) * T_s) if done else None,
        "peak_motor_speed_rad_s": float(acc["max_w"]),
        "rms_motor_speed_rad_s": float(math.sqrt(acc["sum_w2"] / (n * n_gears))),
        "peak_motor_command_rad_s": float(acc["max_wcmd"]),
        "max_gear_residual": float(acc["max_res"]),
        "min_abs_det_J": float(acc["min_det"]),
        "human_energy_J": float(acc["E_h"]),
        "motor_energy_J": float(acc["E_m"]),
        "friction_energy_J": float(acc["E_f"]),
        "speed_saturated_fraction": float(acc["n_sat_s"] / n),
        "accel_limited_fraction": float(acc["n_sat_a"] / n),
        "duration_s": float((n - 1) * T_s),
    }


def task_completed(
    metrics: Mapping[str, Any],
    status: str | None = None,
    max_path_error_mm: float = TASK_MAX_PATH_ERROR_MM,
) -> bool:
    """Whether a run completed the task: end of the path reached, path error within bound.

    The one definition of the task used by :meth:`SimulationResult.summary` (the command
    line), the reproduction and the tuning's requirements. A diverged run never
    completes it.

    Parameters
    ----------
    metrics : mapping
        The run's metrics (``end_reached``, ``max_path_error_mm``; ``status`` when
        ``status`` is not given).
    status : str, optional
        The run's status (:data:`STATUSES`); default ``metrics["status"]``.
    max_path_error_mm : float
        Largest path error allowed over the run, mm.

    Returns
    -------
    bool

    Examples
    --------
    >>> task_completed({"end_reached": True, "max_path_error_mm": 80.0}, "ok")
    False
    >>> task_completed({"end_reached": True, "max_path_error_mm": 3.0}, "saturated")
    True
    """
    if (metrics.get("status") if status is None else status) == "diverged":
        return False
    err = metrics.get("max_path_error_mm", math.inf)
    try:
        err = math.inf if err is None or isinstance(err, bool) else float(err)
    except (TypeError, ValueError):
        err = math.inf
    return (
        bool(metrics.get("end_reached", False))
        and math.isfinite(err)
        and (err <= max_path_error_mm)
    )


def run_status(
    diverged: str | None,
    metrics: Mapping[str, Any],
    *,
    n_samples: int,
    T_s: float,
    first_limited: Mapping[str, float],
    speed_limit: float,
    accel_limit: float,
) -> tuple[Status, float | None, str]:
    """The run's physical status, its divergence time and the message explaining it.

    Parameters
    ----------
    diverged : str or None
        Why the loop stopped early (None if it ran to its end).
    metrics : mapping
        The run's metrics (``speed_saturated_fraction``, ``accel_limited_fraction``).
    n_samples : int
        Samples simulated (up to the divergence).
    T_s : float
        Sample period, s.
    first_limited : mapping
        ``{"speed": t, "accel": t}``: when each limit was first active, s.
    speed_limit, accel_limit : float
        The motor's limits, rad/s and rad/s^2 (for the message).

    Returns
    -------
    (str, float or None, str)
        ``status`` (:data:`STATUSES`), ``t_diverged`` (s, None unless diverged) and
        ``message`` (empty for ``"ok"``).
    """
    if diverged is not None:
        t_div = float(n_samples * T_s)
        return "diverged", t_div, f"diverged at t = {t_div:.4f} s: {diverged}"
    speed = float(metrics.get("speed_saturated_fraction", 0) or 0)
    accel = float(metrics.get("accel_limited_fraction", 0) or 0)
    if speed <= 0 and accel <= 0:
        return "ok", None, ""
    parts = []
    if speed > 0:
        parts.append(
            f"speed limit {speed_limit:g} rad/s from t = {first_limited['speed']:.4f}"
            f" s ({100 * speed:.2f}% of samples)"
        )
    if accel > 0:
        parts.append(
            f"acceleration limit {accel_limit:g} rad/s^2 from t = "
            f"{first_limited['accel']:.4f} s ({100 * accel:.2f}% of samples)"
        )
    return "saturated", None, "; ".join(parts)
