"""Checks of a tuning method's resume state read back from a checkpoint.

A resume state comes from a file a user (or anything else) can edit. Before a method
replays it, every field it reads is checked here: a malformed one is a one-line
``ValueError`` naming the field (``resume state: iterations[2].f ...``), never a
traceback from deep inside the replay. What the checks cannot see, a recorded value
that is well formed but false, is caught by re-simulation: the replay re-simulates
every recorded point that would become the incumbent (:func:`verified_value`), so a
forged objective value (``-1e6``) never becomes a reported result.

Replayed points are compared with :func:`same_points`, to :data:`POINT_RTOL` of each
variable's range and not bit for bit: CMA-ES under another BLAS kernel
(``OPENBLAS_CORETYPE=Prescott`` against the default Haswell kernel on the same machine)
asks points that differ in their last bits, and a checkpoint written under one was
refused under the other ("resume state does not match iteration 3").
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "POINT_RTOL",
    "VALUE_RTOL",
    "ResumeStateWarning",
    "record_list",
    "point_matrix",
    "value_vector",
    "state_number",
    "same_points",
    "verified_value",
]

#: A replayed point matches the recorded one within this fraction of each variable's
#: range (bounds upper - lower). A BLAS kernel changes CMA-ES's points by ~1e-15 of the
#: range; a forged or foreign record by the method's step (>> 1e-7 until it converges).
POINT_RTOL = 1e-7
#: A recorded objective value matches its re-simulation to this relative tolerance.
VALUE_RTOL = 1e-9


class ResumeStateWarning(UserWarning):
    """A recorded value of a resume state differed from its re-simulation (corrected)."""


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def record_list(state: dict[str, Any], key: str) -> list[dict[str, Any]]:
    """``state[key]`` as a list of dicts (an empty list when absent).

    Parameters
    ----------
    state : dict
        A resume state.
    key : str
        The field holding the records (``"iterations"``, ``"history"``).

    Returns
    -------
    list of dict

    Raises
    ------
    ValueError
        Not a list, or an entry that is not an object, naming the field.
    """
    value = state.get(key, [])
    if not isinstance(value, list):
        raise ValueError(f"resume state: {key} must be a list, got {_show(value)}")
    for i, rec in enumerate(value):
        if not isinstance(rec, dict):
            raise ValueError(f"resume state: {key}[{i}] must be an object, got {_show(rec)}")
    return value


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def point_matrix(field: str, value: Any, d: int) -> np.ndarray:
    """A recorded batch of design vectors: a non-empty list of ``d`` finite numbers each.

    Parameters
    ----------
    field : str
        The field's name in messages (``"iterations[2].X"``).
    value : object
        The recorded value.
    d : int
        Design variables.

    Returns
    -------
    numpy.ndarray
        Shape ``(k, d)``.

    Raises
    ------
    ValueError
        Naming the field and the offending entry.
    """
    if not isinstance(value, list) or not value:
        raise ValueError(f"resume state: {field} must be a non-empty list of points")
    for i, row in enumerate(value):
        if (
            not isinstance(row, list)
            or len(row) != d
            or not all(_number(v) and math.isfinite(v) for v in row)
        ):
            raise ValueError(
                f"resume state: {field}[{i}] must be a list of {d} finite numbers, "
                f"got {_show(row)}"
            )
    return np.array(value, dtype=float)


def value_vector(field: str, value: Any, n: int, *, nonnegative: bool = False) -> np.ndarray:
    """Recorded objective values or costs: ``n`` numbers (``null`` read as infinite).

    Parameters
    ----------
    field : str
        The field's name in messages.
    value : object
        The recorded value.
    n : int
        Entries expected.
    nonnegative : bool
        Refuse negative entries (run costs are ``>= 0``).

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    ValueError
        Naming the field and the offending entry.
    """
    if not isinstance(value, list) or len(value) != n:
        raise ValueError(
            f"resume state: {field} must be a list of {n} numbers, got {_show(value)}"
        )
    out = np.empty(n)
    for i, v in enumerate(value):
        if v is None:
            out[i] = math.inf
        elif _number(v) and not math.isnan(v) and not (nonnegative and v < 0):
            out[i] = float(v)
        else:
            kind = "non-negative numbers" if nonnegative else "numbers"
            raise ValueError(
                f"resume state: {field}[{i}] must be one of {n} {kind} (null for "
                f"infinite), got {_show(v)}"
            )
    return out


def state_number(
    state: dict[str, Any], key: str, default: float, *, integer: bool = False
) -> float:
    """A counter or a time of a resume state: a finite number ``>= 0`` (``default`` if absent).

    Parameters
    ----------
    state : dict
    key : str
    default : float
    integer : bool
        Refuse a fractional value.

    Returns
    -------
    float or int

    Raises
    ------
    ValueError
        Naming the field and its value.
    """
    if key not in state:
        return default
    v = state[key]
    ok = _number(v) and math.isfinite(v) and v >= 0
    if ok and integer:
        ok = float(v).is_integer()
    if not ok:
        kind = "a non-negative integer" if integer else "a finite number >= 0"
        raise ValueError(f"resume state: {key} must be {kind}, got {_show(v)}")
    return int(v) if integer else float(v)


def same_points(
    recorded: np.ndarray, asked: np.ndarray, bounds: Sequence[tuple[float, float]]
) -> bool:
    """Whether a method asked the recorded batch, to :data:`POINT_RTOL` of each range.

    Parameters
    ----------
    recorded, asked : numpy.ndarray
        Batches of design vectors, ``(k, d)``.
    bounds : sequence of (float, float)
        Each variable's bounds.

    Returns
    -------
    bool
    """
    if recorded.shape != asked.shape:
        return False
    width = np.array([hi - lo for lo, hi in bounds], dtype=float)
    return bool(np.all(np.abs(recorded - asked) <= POINT_RTOL * width))


def verified_value(recorded: float, simulated: float, where: str) -> float:
    """The re-simulated value, with a :class:`ResumeStateWarning` when it differs.

    Parameters
    ----------
    recorded : float
        The value the resume state holds.
    simulated : float
        Its re-simulation.
    where : str
        What the value is, for the message (``"iteration 3, point 2"``).

    Returns
    -------
    float
        ``simulated``.
    """
    same = recorded == simulated or math.isclose(recorded, simulated, rel_tol=VALUE_RTOL)
    if not same:
        warnings.warn(
            f"resume state: {where} was recorded with objective {recorded:.6g} but "
            f"re-simulates to {simulated:.6g}; the re-simulated value is used (the "
            f"checkpoint was edited or written by another version)",
            ResumeStateWarning,
            stacklevel=3,
        )
    return simulated
