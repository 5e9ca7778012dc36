"""The result of a simulation: a frozen record of one run, its figures of merit, its origin.

:class:`SimulationResult` holds the logs at the sample times, the figures of merit of
docs/design-notes.md section 6 (:attr:`SimulationResult.metrics`), a ``status`` and everything that
produced it (:attr:`SimulationResult.metadata`: parameters, controller and gains, human,
sensors, motor, settings, seed). It saves to ``NAME.npz`` (arrays) plus ``NAME.json``
(status, metrics, metadata), replaced together with a shared run id, and loads back
unchanged; loading refuses a pair of two saves, a truncated or oversized archive, and a
result that is not one run (:func:`check_result_files`).

The words are those of :mod:`.vocabulary` (never "completed" alone):

- the run's physical **status** (:data:`STATUSES`): ``"ok"`` (ran to its end within the
  motor limits), ``"saturated"`` (ran to its end, a motor limit was active) or
  ``"diverged"`` (stopped early), decided by :func:`run_status`;
- the **end reached** (the metric ``end_reached``, within ``end_tol`` of the path's end);
- the **task**: :func:`task_completed`, the end of the path reached *and* the path error
  within :data:`TASK_MAX_PATH_ERROR_MM` throughout. The command line, the reproduction
  and the tuning all use this one test.

Results saved with the old names (status ``"completed"``, metric ``completed``,
``completion_tol``) load with the new ones and a
:class:`~cobot_design.simulation.vocabulary.RenamedWarning` (:func:`upgrade_saved_names`).

Units: s, rad, rad/s, m, N, J; path errors in the metrics are in mm (named ``_mm``).
"""

from __future__ import annotations

import math
import os
import threading
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from .._pairs import check_arrays, load_pair, save_pair
from .vocabulary import TASK_MAX_PATH_ERROR_MM, RenamedWarning

__all__ = [
    "SimulationResult",
    "Status",
    "STATUSES",
    "TASK_MAX_PATH_ERROR_MM",
    "run_status",
    "task_completed",
    "upgrade_saved_names",
    "ARRAY_FIELDS",
    "compute_metrics",
    "metrics_from_accumulator",
    "check_result_files",
]

Status = Literal["ok", "saturated", "diverged"]
#: The values of :attr:`SimulationResult.status`: the run's physical outcome, not the task's.
STATUSES: tuple[str, ...] = ("ok", "saturated", "diverged")

#: Names used by results saved before the status/task vocabulary was split.
_OLD_STATUS = {"completed": "ok"}
_OLD_METRICS = {"completed": "end_reached", "completion_time_s": "end_reached_time_s"}
_OLD_METADATA = {"completion_tol": "end_tol"}

_OWNED = threading.local()

#: Arrays that follow from the others (the end-effector position and ``det J`` from
#: ``q``, the gear residual from ``dq`` and ``w_s``, the kinetic energy from ``q`` and
#: ``dq``, the applied command from ``w_s_cmd``): a result may be given each as a
#: zero-argument function, called on first read, so a run whose caller never reads
#: them pays neither their memory nor their time.
_DERIVED_FIELDS = ("w_s_applied", "X", "gear_residual", "det_J", "kinetic_energy")


class _Pending:
    """A derived array not made yet: its function and whether to copy what it returns."""

    __slots__ = ("make", "copy")

    def __init__(self, make: Any, copy: bool) -> None:
        self.make, self.copy = make, copy


class _Derived:
    """A data descriptor for a field of :data:`_DERIVED_FIELDS`: made on first read.

    The value sits in the instance's ``__dict__`` under the field's own name (so
    pickling and ``vars`` see it); a :class:`_Pending` there is replaced, on first read,
    by the read-only array its function returns. Two threads reading it at once may both
    make it: the function is pure, so either array is the value.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:  # no class default: the dataclass field stays required
            raise AttributeError(self.name)
        value = obj.__dict__[self.name]
        if isinstance(value, _Pending):
            made = value.make()  # numpy 1.26 has no copy=None: asarray copies only if needed
            arr = np.array(made, dtype=float) if value.copy else np.asarray(made, dtype=float)
            arr.setflags(write=False)
            obj.__dict__[self.name] = value = arr
        return value

    def __set__(self, obj: Any, value: Any) -> None:
        obj.__dict__[self.name] = value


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


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return str(obj)


@dataclass(frozen=True)
class SimulationResult:
    """One simulated run of the human-cobot system (arrays have one row per sample).

    Attributes
    ----------
    t : numpy.ndarray, (n,)
        Sample times ``k T_s``, s (up to the divergence time, if any).
    q, dq : numpy.ndarray, (n, N)
        True joint angles, rad, and velocities, rad/s.
    q_meas, dq_meas : numpy.ndarray, (n, N)
        What the controller saw: encoder angles and estimated velocities.
    w_s : numpy.ndarray, (n, N - 1)
        Motor (sun-gear) speed, rad/s.
    w_s_cmd, w_s_applied : numpy.ndarray, (n, N - 1)
        Controller output and the held command after the speed limit, rad/s.
    X, X_d, dX_d : numpy.ndarray, (n, 2)
        End-effector position, reference point (m) and reference velocity (m/s).
    q_d, dq_d : numpy.ndarray, (n, N)
        Joint reference given to the controller.
    F : numpy.ndarray, (n, 2)
        Human force, N.
    lam : numpy.ndarray, (n, N - 1)
        Gear constraint multiplier (the gear torque on the joints is ``A^T lam``).
    gear_residual : numpy.ndarray, (n, N - 1)
        ``A dq - S w_s`` (Eq. 1), m/s.
    det_J : numpy.ndarray, (n,)
        ``det J`` (N = 2) or ``sqrt(det J J^T)``, m^2.
    path_error : numpy.ndarray, (n,)
        Distance from the end effector to the path, m.
    progress : numpy.ndarray, (n,)
        Curve parameter of the path point nearest to the end effector.
    s_ref : numpy.ndarray, (n,)
        Progress of a path-indexed reference (constant for a time-indexed one).
    speed_saturated, accel_limited : numpy.ndarray of bool, (n,)
        Whether the speed limit clipped the command / the acceleration limit was active.
    energy : numpy.ndarray, (n, 3)
        Energy supplied by the human, by the motor, and dissipated by friction, J.
    kinetic_energy : numpy.ndarray, (n,)
        J.

        ``w_s_applied``, ``X``, ``gear_residual``, ``det_J`` and ``kinetic_energy``
        follow from the other arrays; :func:`~cobot_design.simulate` gives them as
        functions made on first read (the constructor accepts, for each of them, an
        array or a zero-argument callable returning it).
    status : {"ok", "saturated", "diverged"}
        The run's physical outcome (:func:`run_status`), not the task's
        (:meth:`task_completed`): ``"diverged"``: non-finite state or joint speed beyond
        the bound (see ``message``, ``t_diverged``); ``"saturated"``: ran to the end but
        a motor limit was active; ``"ok"``: ran to the end within the limits.
    message : str
        Human-readable status.
    t_diverged : float or None
        Time of divergence, s.
    metrics : dict
        Figures of merit (:func:`compute_metrics`).
    metadata : dict
        What produced the run.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_meas: np.ndarray
    dq_meas: np.ndarray
    w_s: np.ndarray
    w_s_cmd: np.ndarray
    if TYPE_CHECKING:  # made on first read (_Derived): required for the type checker
        w_s_applied: np.ndarray
    else:
        w_s_applied: np.ndarray = _Derived()
    if TYPE_CHECKING:  # made on first read (_Derived): required for the type checker
        X: np.ndarray
    else:
        X: np.ndarray = _Derived()
    X_d: np.ndarray
    dX_d: np.ndarray
    q_d: np.ndarray
    dq_d: np.ndarray
    F: np.ndarray
    lam: np.ndarray
    if TYPE_CHECKING:  # made on first read (_Derived): required for the type checker
        gear_residual: np.ndarray
    else:
        gear_residual: np.ndarray = _Derived()
    if TYPE_CHECKING:  # made on first read (_Derived): required for the type checker
        det_J: np.ndarray
    else:
        det_J: np.ndarray = _Derived()
    path_error: np.ndarray
    progress: np.ndarray
    s_ref: np.ndarray
    speed_saturated: np.ndarray
    accel_limited: np.ndarray
    energy: np.ndarray
    if TYPE_CHECKING:  # made on first read (_Derived): required for the type checker
        kinetic_energy: np.ndarray
    else:
        kinetic_energy: np.ndarray = _Derived()
    status: Status = "ok"
    message: str = ""
    t_diverged: float | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        copy = not getattr(_OWNED, "active", False)
        for name in ARRAY_FIELDS:
            value = self.__dict__[name]
            if name in _DERIVED_FIELDS and callable(value):
                self.__dict__[name] = _Pending(value, copy)
                continue
            arr = np.array(value, copy=copy)  # private and read-only
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __getstate__(self) -> dict[str, Any]:
        """The instance's fields for pickling, with every derived array made."""
        for name in _DERIVED_FIELDS:
            getattr(self, name)
        return dict(self.__dict__)

    @classmethod
    def _owned(cls, arrays: Mapping[str, Any], **rest: Any) -> SimulationResult:
        """Build from freshly made arrays nobody else holds, without copying them."""
        _OWNED.active = True
        try:
            return cls(**arrays, **rest)
        finally:
            _OWNED.active = False

    @property
    def success(self) -> bool:
        """Whether the run reached its end without diverging (SciPy's word)."""
        return self.status != "diverged"

    def task_completed(self, max_path_error_mm: float = TASK_MAX_PATH_ERROR_MM) -> bool:
        """Whether the run completed the task (:func:`task_completed`).

        Parameters
        ----------
        max_path_error_mm : float
            Largest path error allowed over the run, mm.

        Returns
        -------
        bool
        """
        return task_completed(self.metrics, self.status, max_path_error_mm)

    def __repr__(self) -> str:
        """One line: what ran, the status and whether the task was done (not the arrays)."""
        return (
            f"<SimulationResult {self.metadata.get('controller', '?')} on "
            f"{self.metadata.get('path', '?')}: {self.status}, task "
            f"{'completed' if self.task_completed() else 'NOT completed'}, "
            f"{self.t.shape[0]} samples to t = {float(self.t[-1]) if self.t.size else 0.0:g} s>"
        )

    def summary(self) -> str:
        """A few lines with the status and the main figures of merit.

        Returns
        -------
        str
            Three lines: controller, path, human and status (with ", task NOT
            completed" when the run did not do its task); path error (mm),
            progress and the task (:meth:`task_completed`); motor speed (rad/s),
            smallest ``|det J|`` (m^2) and largest gear residual (m/s). Missing metrics
            show as ``nan``.
        """
        m = self.metrics
        return (
            f"{self.metadata.get('controller', '?')} on {self.metadata.get('path', '?')} "
            f"with {self.metadata.get('human', {}).get('name', '?')}: {self.status}"
            f"{' (' + self.message + ')' if self.message else ''}"
            f"{'' if self.task_completed() else ', task NOT completed'}\n"
            f"  path error RMS {m.get('rms_path_error_mm', np.nan):.3f} mm, max "
            f"{m.get('max_path_error_mm', np.nan):.3f} mm; progress "
            f"{100 * m.get('progress', np.nan):.1f}%; task completed: "
            f"{'yes' if self.task_completed() else 'no'} (end reached: "
            f"{'yes' if m.get('end_reached') else 'no'}, max path error <= "
            f"{TASK_MAX_PATH_ERROR_MM:g} mm: "
            f"{'yes' if m.get('max_path_error_mm', np.inf) <= TASK_MAX_PATH_ERROR_MM else 'no'})\n"
            f"  motor speed peak {m.get('peak_motor_speed_rad_s', np.nan):.3f} rad/s, RMS "
            f"{m.get('rms_motor_speed_rad_s', np.nan):.3f} rad/s; min |det J| "
            f"{m.get('min_abs_det_J', np.nan):.3e} m^2; max gear residual "
            f"{m.get('max_gear_residual', np.nan):.1e} m/s"
        )

    # -- saving ----------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> tuple[Path, Path]:
        """Write ``path.npz`` (arrays) and ``path.json`` (the rest), replaced together.

        Both files are written to temporary names, then renamed; they share a random run
        id, so a pair left mixed by a crash between the renames is refused by
        :meth:`load` (:mod:`cobot_design._pairs`).

        Parameters
        ----------
        path : path-like
            File name with or without the ``.npz`` suffix.

        Returns
        -------
        (pathlib.Path, pathlib.Path)
            The two files.
        """
        npz, js = _paths(path)
        arrays = {name: getattr(self, name) for name in ARRAY_FIELDS}
        meta = {
            "format": FORMAT,
            "status": self.status,
            "message": self.message,
            "t_diverged": self.t_diverged,
            # for the reader of the file (derived: load recomputes it from the metrics)
            "task_completed": self.task_completed(),
            "metrics": self.metrics,
            "metadata": self.metadata,
        }
        save_pair(npz, js, meta, arrays, json_default=_json_default)
        return npz, js

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], *, max_bytes: int | None = None
    ) -> SimulationResult:
        """Read a result written by :meth:`save`, refusing anything inconsistent.

        Besides the checks of :func:`cobot_design._pairs.load_pair` (one save, numeric
        arrays of the listed shapes, sizes capped before reading), the result must make
        sense as a run (:func:`check_result_files`).

        Parameters
        ----------
        path : path-like
            File name with or without the ``.npz`` or ``.json`` suffix; both files must
            exist.
        max_bytes : int, optional
            Largest total size of the arrays, bytes
            (:data:`cobot_design._pairs.MAX_RESULT_BYTES` by default).

        Returns
        -------
        SimulationResult
            The saved arrays, status, metrics and metadata.

        Raises
        ------
        ValueError
            Naming the file: see :func:`check_result_files` and
            :func:`cobot_design._pairs.load_pair`.
        """
        npz, js = _paths(path)

        def check_format(meta: dict[str, Any]) -> None:
            if meta.get("format") != FORMAT:
                raise ValueError(
                    f"{js}: format {meta.get('format')!r} is not {FORMAT!r} "
                    "(save the result again with this version)"
                )

        meta, arrays = load_pair(npz, js, max_bytes=max_bytes, check_meta=check_format)
        meta = upgrade_saved_names(meta, str(js))
        try:
            check_result_files(meta, arrays)
        except ValueError as exc:
            raise ValueError(f"{js}: {exc}") from None
        extra = {k: meta[k] for k in ("status", "message", "t_diverged", "metrics", "metadata")}
        fields: dict[str, Any] = {name: arrays[name] for name in ARRAY_FIELDS}
        return cls(**fields, **extra)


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


def _paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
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
        "rms_path_error_mm": float(1e3 * np.sqrt(acc["sum_e2"] / n)),
        "max_path_error_mm": float(1e3 * acc["max_e"]),
        "progress": float((acc["max_prog"] - s_start) / s_span),
        "end_reached": done,
        "end_reached_time_s": float(int(acc["k_done"]) * T_s) if done else None,
        "peak_motor_speed_rad_s": float(acc["max_w"]),
        "rms_motor_speed_rad_s": float(np.sqrt(acc["sum_w2"] / (n * n_gears))),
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
