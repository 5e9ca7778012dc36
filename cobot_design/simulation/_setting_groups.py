"""The groups of a run's settings: timing, sensing, motor, reference, limits, logging.

Small frozen dataclasses, each validated when it is made (a ``ValueError`` naming the
field and the value), held by :class:`~.settings.RunSettings` (where the groups, the
presets and the files are described). Package-private: :mod:`.settings` is the API.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._validate import positive, positive_int, real_array
from ._lti import is_lti, python_control
from .budget import MAX_SUBSTEPS
from .motor import Motor
from .sensors import Sensors
from .vocabulary import END_TOL_M


def _positive(name: str, value: Any) -> float:
    """A finite real number > 0, reported as "positive and finite" for every failure."""
    try:
        return positive(name, value)
    except ValueError:
        raise ValueError(f"{name} must be positive and finite, got {value!r}") from None


def one_of(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in choices:
        shown = (
            " or ".join(repr(c) for c in choices)
            if len(choices) == 2
            else (", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}")
        )
        raise ValueError(f"{name} must be {shown}, got {value!r}")
    return value


def _coefficients(name: str, value: Any) -> tuple[float, ...]:
    arr = real_array(name, value, (None,))
    if arr.size == 0:
        raise ValueError(f"{name} must have at least one coefficient, got {value!r}")
    return tuple(float(v) for v in arr)


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _transfer_function(obj: Any, num: str, den: str) -> None:
    """Check and normalise the coefficient fields ``num``/``den`` of ``obj`` (both or none)."""
    n, d = getattr(obj, num), getattr(obj, den)
    if (n is None) != (d is None):
        raise ValueError(f"{num} and {den} must be given together, got {n!r} and {d!r}")
    if n is not None:
        _set(obj, num, _coefficients(num, n))
        _set(obj, den, _coefficients(den, d))


@dataclass(frozen=True)
class TimingSettings:
    """Sample period, duration and integration steps of a run.

    Parameters
    ----------
    T_s : float
        Controller sample period, s (> 0; default 1 ms).
    t_f : float, optional
        Duration, s (> 0); ``None``: the path's (30 s circle, 20 s ellipse).
    substeps : int
        RK4 steps per sample (>= 1).
    """

    T_s: float = 1e-3
    t_f: float | None = None
    substeps: int = 1

    def __post_init__(self) -> None:
        _set(self, "T_s", _positive("T_s", self.T_s))
        if self.t_f is not None:
            _set(self, "t_f", _positive("t_f", self.t_f))
        _set(self, "substeps", positive_int("substeps", self.substeps))
        if self.substeps > MAX_SUBSTEPS:
            raise ValueError(f"substeps must be at most {MAX_SUBSTEPS}, got {self.substeps}")


@dataclass(frozen=True)
class SensingSettings:
    """Joint sensing: encoder resolution and velocity estimate (:class:`.Sensors`).

    Parameters
    ----------
    counts_per_rev : int, optional
        Encoder resolution, counts per revolution; ``None`` for exact angles.
    velocity : {"ideal", "difference"}
        True joint velocities, or backward differences of the measured angles.
    cutoff_hz : float, optional
        Cut-off of the first-order velocity filter, Hz; ``None`` for none (or for the
        transfer function below). A filter needs ``velocity = "difference"``.
    filter_num, filter_den : tuple of float, optional
        A general velocity filter as transfer-function coefficients (highest power of
        ``s`` first, unit static gain); not together with ``cutoff_hz``.
    """

    counts_per_rev: int | None = None
    velocity: Literal["ideal", "difference"] = "ideal"
    cutoff_hz: float | None = None
    filter_num: tuple[float, ...] | None = None
    filter_den: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.counts_per_rev is not None:
            _set(self, "counts_per_rev", positive_int("counts_per_rev", self.counts_per_rev))
        one_of("velocity", self.velocity, ("ideal", "difference"))
        if self.cutoff_hz is not None:
            _set(self, "cutoff_hz", positive("filter cut-off frequency (Hz)", self.cutoff_hz))
        _transfer_function(self, "filter_num", "filter_den")
        if self.filter_num is not None and self.cutoff_hz is not None:
            raise ValueError(
                f"give cutoff_hz or filter_num/filter_den, not both "
                f"(cutoff_hz = {self.cutoff_hz!r})"
            )
        given = "cutoff_hz" if self.filter_num is None else "filter_num"
        if getattr(self, given) is not None and self.velocity == "ideal":
            raise ValueError(
                f"{given} = {getattr(self, given)!r} has no effect with velocity = 'ideal' "
                f"(the filter acts on the backward difference): add velocity = 'difference'"
            )
        self.sensors()  # the Sensors model checks the rest (e.g. the filter's static gain)

    def sensors(self) -> Sensors:
        """The sensing model these settings describe (one shared instance per value).

        Returns
        -------
        Sensors
        """
        return _sensors(self)

    @classmethod
    def from_sensors(cls, sensors: Sensors) -> SensingSettings:
        """The settings of a sensing model (an LTI filter as its transfer function).

        Parameters
        ----------
        sensors : Sensors

        Returns
        -------
        SensingSettings
        """
        if not isinstance(sensors, Sensors):
            raise ValueError(f"sensors must be a Sensors, got {sensors!r}")
        f = sensors.filter
        if is_lti(f):
            return cls(sensors.counts_per_rev, sensors.velocity, None, *_tf_coefficients(f))
        return cls(sensors.counts_per_rev, sensors.velocity, f)


@functools.lru_cache(maxsize=64)
def _sensors(s: SensingSettings) -> Sensors:
    filt: Any = s.cutoff_hz
    if s.filter_num is not None:
        filt = python_control().tf(list(s.filter_num), list(s.filter_den or ()))
    return Sensors(counts_per_rev=s.counts_per_rev, velocity=s.velocity, filter=filt)


@dataclass(frozen=True)
class MotorSettings:
    """The sun-gear velocity servo and its limits (:class:`.Motor`).

    Parameters
    ----------
    time_constant : float
        Time constant of the first-order servo ``1 / (T s + 1)``, s (default 10 ms).
    speed_limit : float
        Largest commanded speed, rad/s (``inf`` for none).
    accel_limit : float
        Largest motor acceleration, rad/s^2 (``inf`` for none).
    servo_num, servo_den : tuple of float, optional
        A general servo as transfer-function coefficients (highest power of ``s``
        first); replaces the first-order servo (``time_constant`` is then ignored).
    """

    time_constant: float = 0.01
    speed_limit: float = 100.0
    accel_limit: float = 1.0e4
    servo_num: tuple[float, ...] | None = None
    servo_den: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        _set(self, "time_constant", positive("time_constant", self.time_constant))
        for name in ("speed_limit", "accel_limit"):
            v = getattr(self, name)
            if (
                isinstance(v, (str, bool))
                or not isinstance(v, (int, float, np.number))
                or not v > 0
            ):
                raise ValueError(f"{name} must be positive, got {v!r}")
            _set(self, name, float(v))
        _transfer_function(self, "servo_num", "servo_den")
        self.motor()  # the Motor model checks the servo (stable, strictly proper, ...)

    def motor(self) -> Motor:
        """The motor these settings describe (one shared instance per value).

        Returns
        -------
        Motor
        """
        return _motor(self)

    @classmethod
    def from_motor(cls, motor: Motor) -> MotorSettings:
        """The settings of a motor (a servo other than ``1 / (T s + 1)`` by coefficients).

        Parameters
        ----------
        motor : Motor

        Returns
        -------
        MotorSettings
        """
        if not isinstance(motor, Motor):
            raise ValueError(f"motor must be a Motor, got {motor!r}")
        num, den = _tf_coefficients(motor.servo)
        if len(num) == 1 and len(den) == 2 and num[0] == den[1] == 1.0:  # 1 / (T s + 1)
            return cls(den[0], motor.speed_limit, motor.accel_limit)
        return cls(0.01, motor.speed_limit, motor.accel_limit, num, den)


def _tf_coefficients(lti: Any) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Numerator and denominator of a SISO LTI object (a transfer function's own ones).

    A state-space object is converted with :func:`control.ss2tf`; leading coefficients
    at round-off level (``<= 1e-12`` of the largest) are dropped. A number is the time
    constant ``T`` of a first-order servo (:class:`.Motor`): ``(1,), (T, 1)``.
    """
    if not is_lti(lti):
        return (1.0,), (float(lti), 1.0)
    ct = python_control()
    tf = lti if isinstance(lti, ct.TransferFunction) else ct.ss2tf(ct.ss(lti))

    def trim(c: Any) -> tuple[float, ...]:
        c = np.asarray(c, dtype=float).ravel()
        big = np.max(np.abs(c)) if c.size else 0.0
        k = 0
        while k < c.size - 1 and abs(c[k]) <= 1e-12 * big:
            k += 1
        return tuple(c[k:].tolist())

    return trim(tf.num[0][0]), trim(tf.den[0][0])


@functools.lru_cache(maxsize=64)
def _motor(m: MotorSettings) -> Motor:
    if m.servo_num is not None:
        servo = python_control().tf(list(m.servo_num), list(m.servo_den or ()))
    else:  # 1 / (T s + 1), realised by the Motor without python-control
        servo = m.time_constant
    return Motor(servo=servo, speed_limit=m.speed_limit, accel_limit=m.accel_limit)


@dataclass(frozen=True)
class ReferenceSettings:
    """How the joint reference is indexed and on which branch, and where a run starts.

    Parameters
    ----------
    mode : {"time", "path"}
        Time-indexed (the paper's) or path-indexed joint reference (the ``reference``
        keyword of :func:`~cobot_design.simulate`).
    elbow : {1, -1}, optional
        Elbow branch (default: that of the path's suggested pose, else +1).
    through_boundary : {"flip", "keep"}
        Branch handling where the path touches the workspace boundary.
    start : {"auto", "paper", "path"}
        How ``q0`` is chosen when not given (:mod:`.simulate`).
    redundancy : {"nominal", "manipulability"}, optional
        Chains of N > 2 links: how the joint reference resolves the redundancy
        (:mod:`cobot_design.paths.ik_chain`; default ``"nominal"``); refused for N = 2.
    """

    mode: Literal["time", "path"] = "time"
    elbow: Literal[1, -1] | None = None
    through_boundary: Literal["flip", "keep"] = "flip"
    start: Literal["auto", "paper", "path"] = "auto"
    redundancy: Literal["nominal", "manipulability"] | None = None

    def __post_init__(self) -> None:
        one_of("reference", self.mode, ("time", "path"))
        if self.elbow is not None and (isinstance(self.elbow, bool) or self.elbow not in (1, -1)):
            raise ValueError(f"elbow must be 1 or -1, got {self.elbow!r}")
        if self.elbow is not None:
            _set(self, "elbow", int(self.elbow))
        one_of("through_boundary", self.through_boundary, ("flip", "keep"))
        one_of("start", self.start, ("auto", "paper", "path"))
        if self.redundancy is not None:
            one_of("redundancy", self.redundancy, ("nominal", "manipulability"))


@dataclass(frozen=True)
class LimitSettings:
    """When a run counts as diverged and as having reached the path's end.

    Parameters
    ----------
    max_joint_speed : float
        Joint speed beyond which the run counts as diverged, rad/s.
    end_tol : float
        Distance to the path's end counted as reaching it (the metric ``end_reached``;
        :mod:`.vocabulary`), m (default 5 mm). The old name ``completion_tol`` is read
        from files with a warning.
    """

    max_joint_speed: float = 50.0
    end_tol: float = END_TOL_M

    def __post_init__(self) -> None:
        _set(self, "max_joint_speed", _positive("max_joint_speed", self.max_joint_speed))
        _set(self, "end_tol", _positive("end_tol", self.end_tol))


@dataclass(frozen=True)
class LoggingSettings:
    """What a run keeps and shows.

    Parameters
    ----------
    log_every : int
        Keep every ``log_every``-th sample in the result's arrays (1: all).
    progress : bool
        Show a progress bar on stderr.
    """

    log_every: int = 1
    progress: bool = False

    def __post_init__(self) -> None:
        _set(self, "log_every", positive_int("log_every", self.log_every))
        if not isinstance(self.progress, (bool, np.bool_)):
            raise ValueError(f"progress must be true or false, got {self.progress!r}")
        _set(self, "progress", bool(self.progress))
