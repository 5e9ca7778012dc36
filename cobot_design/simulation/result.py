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

import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._pairs import load_pair, save_pair
from ._result_files import (
    ARRAY_FIELDS,
    FORMAT,
    check_result_files,
    result_paths,
    upgrade_saved_names,
)
from ._result_metrics import (
    STATUSES,
    Status,
    compute_metrics,
    metrics_from_accumulator,
    run_status,
    task_completed,
)
from .vocabulary import TASK_MAX_PATH_ERROR_MM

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


_OWNED = threading.local()

#: Arrays that follow from the others (the end-effector position and ``det J`` from
#: ``q``, the gear residual from ``dq`` and ``w_s``, the kinetic energy from ``q`` and
#: ``dq``, the applied command from ``w_s_cmd``, an encoder's angles from ``q``, the
#: motor-limit flags from the loop's flag bytes): a result may be given each as a
#: zero-argument function, called on first read, so a run whose caller never reads them
#: pays neither their memory nor their time.
_DERIVED_FIELDS = (
    "q_meas",
    "w_s_applied",
    "X",
    "gear_residual",
    "det_J",
    "speed_saturated",
    "accel_limited",
    "kinetic_energy",
)

_DERIVED_SET = frozenset(_DERIVED_FIELDS)

#: The derived arrays of booleans (the others are float).
_BOOL_FIELDS = frozenset({"speed_saturated", "accel_limited"})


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
            dtype = bool if self.name in _BOOL_FIELDS else float
            arr = np.array(made, dtype=dtype) if value.copy else np.asarray(made, dtype=dtype)
            arr.setflags(write=False)
            obj.__dict__[self.name] = value = arr
        return value

    def __set__(self, obj: Any, value: Any) -> None:
        obj.__dict__[self.name] = value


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
    if TYPE_CHECKING:  # made on first read (_Derived): required for the type checker
        q_meas: np.ndarray
    else:
        q_meas: np.ndarray = _Derived()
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
    if TYPE_CHECKING:  # made on first read (_Derived): required for the type checker
        speed_saturated: np.ndarray
        accel_limited: np.ndarray
    else:
        speed_saturated: np.ndarray = _Derived()
        accel_limited: np.ndarray = _Derived()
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
            if name in _DERIVED_SET and callable(value):
                self.__dict__[name] = _Pending(value, copy)
                continue
            # private and read-only (an owned array as it is: np.array(copy=False) is it)
            arr = value if not copy and type(value) is np.ndarray else np.array(value, copy=copy)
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
        npz, js = result_paths(path)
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
        npz, js = result_paths(path)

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
