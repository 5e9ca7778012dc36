"""The constants, read-only mappings and value checks the scenario modules share.

Values a :class:`~cobot_design.tuning.scenarios.Scenario` fixes for every run (sample
period, motor limits), the names of its fields, and the checks that turn a field into a
validated value (a one-line ValueError naming the field otherwise).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator, Mapping
from dataclasses import fields
from typing import Any

import numpy as np

from .._validate import unknown_keys
from ..params import CobotParams
from ..simulation.settings import PRESETS, SENSING_PRESETS

__all__ = [
    "T_S",
    "MOTOR_SPEED_LIMIT",
    "MOTOR_ACCEL_LIMIT",
    "PATH_INDEXED_SLACK",
    "ROBOT_PARAMS",
    "SPLIT_AXES",
    "FIELDS",
    "INT_KEYS",
    "SENSING_KEYS",
    "GENERATE_KEYS",
    "FrozenMap",
    "as_int",
    "as_real",
    "as_sensing",
]


#: Controller sample period of every scenario, s (the presets').
T_S = PRESETS["prototype"].timing.T_s
#: Motor speed limit, rad/s, and acceleration limit, rad/s^2 (the servo is 10 ms).
MOTOR_SPEED_LIMIT = PRESETS["prototype"].motor.speed_limit
MOTOR_ACCEL_LIMIT = PRESETS["prototype"].motor.accel_limit
#: Duration of a path-indexed run relative to the path's nominal one when ``t_f`` is not
#: given: a human on its own pace needs slack to finish (as the reproduction's robustness
#: study, :data:`cobot_design.experiments.reproduce.PATH_INDEXED_SLACK`).
PATH_INDEXED_SLACK = 1.25
#: Robot parameter symbols a scenario may override (Table 1 names).
ROBOT_PARAMS = tuple(f.name for f in fields(CobotParams))
#: The fields of a scenario, in the order of :meth:`Scenario.to_dict`.
FIELDS = (
    "name",
    "path",
    "human",
    "human_params",
    "seed",
    "sensing",
    "reference",
    "t_f",
    "params",
    "links",
)
#: Axes whose ranges draw integers.
INT_KEYS = ("seed", "resolution")
#: The keys of an explicit sensing (as :class:`SensingSettings`).
SENSING_KEYS = ("counts_per_rev", "cutoff_hz")
#: Axes :meth:`ScenarioSet.split` can hold out by.
SPLIT_AXES = ("seed", "path", "human")
#: The keys of a ``{"generate": ...}`` path range.
GENERATE_KEYS = ("families", "seed", "margin", "scale")


class FrozenMap(Mapping):
    """A read-only, hashable, picklable mapping of names to values (sorted by name).

    Parameters
    ----------
    data : mapping, optional
        The entries.
    """

    __slots__ = ("_items",)

    def __init__(self, data: Mapping[str, Any] | None = None) -> None:
        self._items = tuple(sorted(dict(data or {}).items()))

    def __getitem__(self, key: str) -> Any:
        for k, v in self._items:
            if k == key:
                return v
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return (k for k, _ in self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(self._items)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def __repr__(self) -> str:
        return repr(dict(self._items))

    def __reduce__(self):
        return (FrozenMap, (dict(self._items),))


def as_int(name: str, value: Any, minimum: int | None = None) -> int:
    """``value`` as an integer (an integral float is accepted), refused with its name.

    Parameters
    ----------
    name : str
        What the value is, for the error message.
    value : Any
    minimum : int, optional
        Smallest value allowed.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        Not an integer (a bool is not), or below ``minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, int) and abs(value) > 2**63 - 1:  # float() overflowed: exit 1
        raise ValueError(f"{name} must be at most 2**63 - 1, got {value.bit_length()} bits")
    if not float(value).is_integer():
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return v


def as_real(name: str, value: Any) -> float:
    """``value`` as a finite real (:func:`cobot_design._validate.real`).

    Parameters
    ----------
    name : str
        What the value is, for the error message.
    value : Any

    Returns
    -------
    float
    """
    from .._validate import real

    return real(name, value)


def as_sensing(name: str, value: Any) -> str | FrozenMap:
    """A scenario's sensing: a preset name or ``{"counts_per_rev", "cutoff_hz"}`` checked.

    The old key ``resolution`` is read as ``counts_per_rev`` with a FutureWarning.

    Parameters
    ----------
    name : str
        What the value is, for the error message.
    value : str or mapping

    Returns
    -------
    str or FrozenMap
        The preset name, or the validated explicit numbers.
    """
    if isinstance(value, str):
        if value not in SENSING_PRESETS:
            raise ValueError(
                f"{name} must be one of {sorted(SENSING_PRESETS)} or "
                f"{{'counts_per_rev': int, 'cutoff_hz': float}}, got {value!r}"
            )
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a preset name or a mapping, got {value!r}")
    if "resolution" in value:  # the key of configurations written before the rename
        if "counts_per_rev" in value:
            raise ValueError(
                f"{name} gives both 'resolution' and 'counts_per_rev'; keep 'counts_per_rev'"
            )
        warnings.warn(
            f"{name}: 'resolution' is now 'counts_per_rev' (as in SensingSettings and "
            f"[sensing] of settings files); read as counts_per_rev = "
            f"{value['resolution']!r}",
            FutureWarning,
            stacklevel=2,
        )
        value = {("counts_per_rev" if k == "resolution" else k): v for k, v in value.items()}
    unknown = unknown_keys(value, SENSING_KEYS)
    if unknown:
        raise ValueError(
            f"unknown key {unknown[0]!r} in {name} (value {value[unknown[0]]!r}); "
            f"allowed: {sorted(SENSING_KEYS)}"
        )
    for k in SENSING_KEYS:
        if k not in value:
            raise ValueError(f"{name} needs {k!r}, got {dict(value)!r}")
    res = as_int(f"{name}.counts_per_rev", value["counts_per_rev"], minimum=1)
    cut = as_real(f"{name}.cutoff_hz", value["cutoff_hz"])
    if cut <= 0:
        raise ValueError(f"{name}.cutoff_hz must be positive, got {value['cutoff_hz']!r}")
    return FrozenMap({"counts_per_rev": res, "cutoff_hz": cut})
