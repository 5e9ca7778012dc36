"""A result's saved form: its arrays, the checks on loading, the upgrade of old names.

What :meth:`~.result.SimulationResult.save` writes and
:meth:`~.result.SimulationResult.load` accepts (:func:`check_result_files`), and the
names of results saved before the status/task vocabulary was split
(:func:`upgrade_saved_names`). Package-private: :mod:`.result` is the API.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._pairs import check_arrays
from ._result_metrics import STATUSES
from .vocabulary import RenamedWarning

#: Names of the per-sample arrays of :class:`SimulationResult`, in saving order.
ARRAY_FIELDS = (
    "t",
    "q",
    "dq",
    "q_meas",
    "dq_meas",
    "w_s",
    "w_s_cmd",
    "w_s_applied",
    "X",
    "X_d",
    "dX_d",
    "q_d",
    "dq_d",
    "F",
    "lam",
    "gear_residual",
    "det_J",
    "path_error",
    "progress",
    "s_ref",
    "speed_saturated",
    "accel_limited",
    "energy",
    "kinetic_energy",
)


#: What :meth:`SimulationResult.save` writes in the ``.json`` (version 2: with a run id).
FORMAT = "cobot_design.SimulationResult/2"


_BOOL_FIELDS = ("speed_saturated", "accel_limited")


_SHAPES: dict[str, tuple[str | int, ...]] = {
    "t": ("n",),
    "q": ("n", "N"),
    "dq": ("n", "N"),
    "q_meas": ("n", "N"),
    "dq_meas": ("n", "N"),
    "w_s": ("n", "G"),
    "w_s_cmd": ("n", "G"),
    "w_s_applied": ("n", "G"),
    "X": ("n", 2),
    "X_d": ("n", 2),
    "dX_d": ("n", 2),
    "q_d": ("n", "N"),
    "dq_d": ("n", "N"),
    "F": ("n", 2),
    "lam": ("n", "G"),
    "gear_residual": ("n", "G"),
    "det_J": ("n",),
    "path_error": ("n",),
    "progress": ("n",),
    "s_ref": ("n",),
    "speed_saturated": ("n",),
    "accel_limited": ("n",),
    "energy": ("n", 3),
    "kinetic_energy": ("n",),
}


def result_paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    base = Path(path)
    if base.suffix in (".npz", ".json"):
        base = base.with_suffix("")
    return base.with_suffix(".npz"), base.with_suffix(".json")


def _number(meta: dict[str, Any], key: str) -> float | None:
    v = meta.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def check_result_files(meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    """Check that a loaded result is one run: what :meth:`SimulationResult.load` refuses.

    - ``status`` is one of :data:`STATUSES`; ``message`` a
      string; ``metrics`` and ``metadata`` objects; ``t_diverged`` a finite number for
      a diverged run and null otherwise;
    - the arrays are exactly :data:`ARRAY_FIELDS`, each with ``n`` rows, ``N`` joint
      columns, ``N - 1`` gear columns, 2 for planar vectors, 3 energies (the shapes of
      the attributes of :class:`SimulationResult`); ``N`` agrees with the parameters in
      the metadata when they are given; the two limit flags are boolean, the rest real;
    - every real array is finite: a run is logged up to its last finite sample (a
      diverged run stops there), so a NaN or inf in a saved result means corruption;
    - the times are strictly increasing, and when the metadata gives ``T_s``, ``t_f``
      and ``log_every``: ``t = k T_s log_every`` and a run that did not diverge holds
      every sample to ``t_f`` (``round(t_f / T_s) + 1`` samples, decimated by
      ``log_every``), a diverged one no more;
    - with every sample kept (``log_every = 1``), the status agrees with the arrays: a
      motor limit flag set if and only if ``saturated`` (for runs that did not
      diverge), and ``t_diverged = n T_s`` for a diverged run.

    Parameters
    ----------
    meta : dict of str to Any
        The ``.json`` content.
    arrays : dict of str to numpy.ndarray
        The ``.npz`` content.

    Raises
    ------
    ValueError
        Naming the field and what is wrong with it.
    """
    status = meta.get("status")
    if status not in STATUSES:
        raise ValueError(f"status must be one of {list(STATUSES)}, got {status!r}")
    if not isinstance(meta.get("message"), str):
        raise ValueError(f"message must be a string, got {meta.get('message')!r}")
    for key in ("metrics", "metadata"):
        if not isinstance(meta.get(key), dict):
            raise ValueError(f"{key} must be an object, got {meta.get(key)!r}")
    t_div = meta.get("t_diverged")
    if status == "diverged" and _number(meta, "t_diverged") is None:
        raise ValueError(f"t_diverged of a diverged run must be a finite number, got {t_div!r}")
    if status != "diverged" and t_div is not None:
        raise ValueError(
            f"t_diverged must be null for a run with status {status!r}, got {t_div!r}"
        )
    if sorted(arrays) != sorted(ARRAY_FIELDS):
        missing = sorted(set(ARRAY_FIELDS) - set(arrays))
        extra = sorted(set(arrays) - set(ARRAY_FIELDS))
        raise ValueError(f"arrays must be {list(ARRAY_FIELDS)}: missing {missing}, extra {extra}")
    real_fields = tuple(k for k in ARRAY_FIELDS if k not in _BOOL_FIELDS)
    dims = check_arrays(arrays, _SHAPES, finite=real_fields, bools=_BOOL_FIELDS)
    if dims["G"] != dims["N"] - 1:
        raise ValueError(f"{dims['N']} joints need {dims['N'] - 1} gear columns, got {dims['G']}")
    md = meta["metadata"]
    values = md.get("params", {}).get("values") if isinstance(md.get("params"), dict) else None
    if isinstance(values, dict):
        n_links = sum(1 for k in values if k[:1] == "L" and k[1:].isdigit())
        if n_links and n_links != dims["N"]:
            raise ValueError(f"metadata params describe {n_links} links, arrays have {dims['N']}")
    t, n = arrays["t"], dims["n"]
    if n > 1 and not (np.diff(t) > 0).all():
        raise ValueError("array 't' must be strictly increasing")
    T_s, t_f, every = _number(md, "T_s"), _number(md, "t_f"), _number(md, "log_every")
    if T_s is None or t_f is None or T_s <= 0 or t_f < 0:
        return
    every = int(every) if every is not None and every >= 1 else 1
    n_samples = int(round(t_f / T_s)) + 1
    expected = -(-n_samples // every)
    if n > expected or (status != "diverged" and n != expected):
        raise ValueError(
            f"arrays hold {n} samples, metadata t_f = {t_f!r} s, T_s = {T_s!r} s, "
            f"log_every = {every} mean {expected if status != 'diverged' else f'<= {expected}'}"
        )
    step = T_s * every
    if n and not np.allclose(t, np.arange(n) * step, rtol=1e-9, atol=1e-12 * max(1.0, t_f)):
        raise ValueError(f"array 't' is not k * T_s * log_every = k * {step!r} s")
    if every == 1:  # every sample kept: the status follows from the arrays
        limited = bool(arrays["speed_saturated"].any() or arrays["accel_limited"].any())
        if status == "ok" and limited:
            raise ValueError("status 'ok' but a motor limit is active in the arrays")
        if status == "saturated" and not limited:
            raise ValueError("status 'saturated' but no motor limit is active in the arrays")
        diverged = status == "diverged" and t_div is not None  # a number: checked above
        if diverged and not math.isclose(float(t_div or 0.0), n * T_s, rel_tol=1e-9):
            raise ValueError(
                f"t_diverged = {t_div!r} s but the arrays end at sample {n} (t = {n * T_s!r} s)"
            )


#: Names used by results saved before the status/task vocabulary was split.
_OLD_STATUS = {"completed": "ok"}


_OLD_METRICS = {"completed": "end_reached", "completion_time_s": "end_reached_time_s"}


_OLD_METADATA = {"completion_tol": "end_tol"}


def upgrade_saved_names(meta: dict[str, Any], source: str = "saved result") -> dict[str, Any]:
    """The ``.json`` of a saved result with the current status, metric and setting names.

    Results saved before the vocabulary of :mod:`.vocabulary` called a run within the
    motor limits ``"completed"``, the end-reached metric ``completed`` (and
    ``completion_time_s``) and the end tolerance ``completion_tol``; they read as
    ``"ok"``, ``end_reached``, ``end_reached_time_s`` and ``end_tol``, with one
    :class:`~cobot_design.simulation.vocabulary.RenamedWarning` listing the old and new
    names. Current files pass unchanged and silently.

    Parameters
    ----------
    meta : dict of str to Any
        The ``.json`` content of a saved result.
    source : str
        Where it came from, for the warning (the file name).

    Returns
    -------
    dict of str to Any
        A new dict (the input is not modified).
    """
    out = dict(meta)
    seen: list[str] = []

    def status_of(value: Any) -> Any:
        if isinstance(value, str) and value in _OLD_STATUS:
            seen.append(f"status {value!r} -> {_OLD_STATUS[value]!r}")
            return _OLD_STATUS[value]
        return value

    def renamed(table: Any, names: Mapping[str, str]) -> Any:
        if not isinstance(table, dict):
            return table
        t = dict(table)
        for old, new in names.items():
            if old in t and new not in t:
                t[new] = t.pop(old)
                seen.append(f"{old!r} -> {new!r}")
        return t

    if "status" in out:
        out["status"] = status_of(out["status"])
    if isinstance(out.get("metrics"), dict):
        m = renamed(out["metrics"], _OLD_METRICS)
        if "status" in m:
            m["status"] = status_of(m["status"])
        out["metrics"] = m
    if isinstance(out.get("metadata"), dict):
        md = renamed(out["metadata"], _OLD_METADATA)
        rs = md.get("run_settings")
        if isinstance(rs, dict) and isinstance(rs.get("limits"), dict):
            md["run_settings"] = {**rs, "limits": renamed(rs["limits"], _OLD_METADATA)}
        out["metadata"] = md
    if seen:
        warnings.warn(
            f"{source}: old names read as the new ones: {', '.join(dict.fromkeys(seen))} "
            "(save the result again to update the file)",
            RenamedWarning,
            stacklevel=2,
        )
    return out
