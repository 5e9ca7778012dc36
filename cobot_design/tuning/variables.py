"""Design variables: controller gains and robot parameters with bounds and a scale.

A variable of kind ``"gain"`` is a gain of the tuned controller (by its gain name); one
of kind ``"param"`` is a robot parameter (a :class:`~cobot_design.params.CobotParams`
symbol, e.g. the gear radii ``r_r``, ``r_s``): the value replaces that parameter in
every scenario (co-design of the gear and its controller).

Optimisers work in the unit cube: :func:`to_unit` maps a design vector to ``[0, 1]^n``,
linearly in ``x`` (``"linear"``) or in ``log x`` (``"log"``, for positive ranges spanning
decades), and :func:`from_unit` maps back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

import numpy as np

from .._validate import real, unknown_keys
from ..params import CobotParams

__all__ = ["DesignVariable", "to_unit", "from_unit", "check_variables", "gain_variables"]

_PARAMS = tuple(f.name for f in fields(CobotParams))


@dataclass(frozen=True)
class DesignVariable:
    """One design variable (module notes).

    Parameters
    ----------
    name : str
        A gain name of the controller (kind ``"gain"``) or a robot parameter symbol
        (kind ``"param"``).
    lower, upper : float
        Bounds, ``lower < upper`` (SI units of the gain or parameter).
    start : float
        Starting value, within the bounds.
    scale : {"log", "linear"}
        Scale of the search (``"log"`` needs ``lower > 0``).
    kind : {"gain", "param"}

    Raises
    ------
    ValueError
        Naming the variable: bounds not finite or not ordered, start outside them, log
        scale with ``lower <= 0``, unknown kind or scale, unknown robot parameter.

    Examples
    --------
    >>> v = DesignVariable("K11", 1e-3, 10.0, 0.0752)
    >>> round(v.from_unit(v.to_unit(0.5)), 12)
    0.5
    """

    name: str
    lower: float
    upper: float
    start: float
    scale: Literal["log", "linear"] = "log"
    kind: Literal["gain", "param"] = "gain"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"design variable name must be a non-empty string, got {self.name!r}")
        w = f"design variable {self.name!r}"
        set_ = object.__setattr__
        for k in ("lower", "upper", "start"):
            set_(self, k, real(f"{w}: {k}", getattr(self, k)))
        if not self.lower < self.upper:
            raise ValueError(f"{w}: lower ({self.lower!r}) must be below upper ({self.upper!r})")
        if not self.lower <= self.start <= self.upper:
            raise ValueError(
                f"{w}: start {self.start!r} lies outside its bounds "
                f"[{self.lower!r}, {self.upper!r}]"
            )
        if self.scale not in ("log", "linear"):
            raise ValueError(f"{w}: scale must be 'log' or 'linear', got {self.scale!r}")
        if self.scale == "log" and self.lower <= 0:
            raise ValueError(f"{w}: log scale needs lower > 0, got lower = {self.lower!r}")
        if self.kind not in ("gain", "param"):
            raise ValueError(f"{w}: kind must be 'gain' or 'param', got {self.kind!r}")
        if self.kind == "param" and self.name not in _PARAMS:
            raise ValueError(f"{w}: unknown robot parameter; choose one of {list(_PARAMS)}")

    def _ends(self) -> tuple[float, float]:
        if self.scale == "log":
            return math.log(self.lower), math.log(self.upper)
        return self.lower, self.upper

    def to_unit(self, x: Any) -> Any:
        """Map values to ``[0, 1]`` (log or linear; values are not clipped).

        Parameters
        ----------
        x : float or array_like

        Returns
        -------
        float or numpy.ndarray
        """
        a, b = self._ends()
        v = np.asarray(x, dtype=float)
        v = np.log(v) if self.scale == "log" else v
        out = (v - a) / (b - a)
        return float(out) if out.ndim == 0 else out

    def from_unit(self, u: Any) -> Any:
        """Map ``[0, 1]`` to values (inverse of :meth:`to_unit`; clipped into the bounds).

        Parameters
        ----------
        u : float or array_like

        Returns
        -------
        float or numpy.ndarray
        """
        a, b = self._ends()
        v = a + np.asarray(u, dtype=float) * (b - a)
        out = np.exp(v) if self.scale == "log" else v
        out = np.clip(out, self.lower, self.upper)  # round-off at the ends only
        return float(out) if out.ndim == 0 else out

    def to_dict(self) -> dict[str, Any]:
        """Every field by name (JSON/TOML-safe).

        Returns
        -------
        dict
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DesignVariable:
        """Build from a mapping (unknown keys are errors, naming them).

        Parameters
        ----------
        data : mapping

        Returns
        -------
        DesignVariable
        """
        allowed = [f.name for f in fields(cls)]
        unknown = unknown_keys(data, allowed)
        if unknown:
            raise ValueError(
                f"unknown design-variable key(s) {unknown} in {dict(data)!r}; allowed: {allowed}"
            )
        return cls(**dict(data))


def _matrix(variables: Sequence[DesignVariable], x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape[-1:] != (len(variables),):
        raise ValueError(
            f"design vectors must have {len(variables)} entries (last axis), got shape {a.shape}"
        )
    return a


def to_unit(variables: Sequence[DesignVariable], x: Any) -> np.ndarray:
    """Map design vectors (last axis: one entry per variable) to the unit cube.

    Parameters
    ----------
    variables : sequence of DesignVariable
    x : array_like, (..., n)

    Returns
    -------
    numpy.ndarray, (..., n)
    """
    a = _matrix(variables, x)
    return np.stack([v.to_unit(a[..., i]) for i, v in enumerate(variables)], axis=-1)


def from_unit(variables: Sequence[DesignVariable], u: Any) -> np.ndarray:
    """Map unit-cube points back to design vectors (inverse of :func:`to_unit`).

    Parameters
    ----------
    variables : sequence of DesignVariable
    u : array_like, (..., n)

    Returns
    -------
    numpy.ndarray, (..., n)
    """
    a = _matrix(variables, u)
    return np.stack([np.asarray(v.from_unit(a[..., i])) for i, v in enumerate(variables)], axis=-1)


def check_variables(variables: Sequence[DesignVariable], gain_names: Sequence[str]) -> None:
    """Check that the variables are distinct and their gain names exist.

    Parameters
    ----------
    variables : sequence of DesignVariable
    gain_names : sequence of str
        Gain names of the controller.

    Raises
    ------
    ValueError
        Naming the first unknown or repeated variable.
    """
    if len(variables) == 0:
        raise ValueError("at least one design variable is needed")
    seen: set[str] = set()
    for v in variables:
        if not isinstance(v, DesignVariable):
            raise ValueError(f"design variables must be DesignVariable, got {v!r}")
        if v.name in seen:
            raise ValueError(f"design variable {v.name!r} is given twice")
        seen.add(v.name)
        if v.kind == "gain" and v.name not in gain_names:
            raise ValueError(
                f"design variable {v.name!r}: not a gain of the controller; "
                f"its gains are {list(gain_names)}"
            )


def gain_variables(
    gain_names: Sequence[str],
    start: Sequence[float],
    bounds: Sequence[tuple[float, float]],
) -> tuple[DesignVariable, ...]:
    """Gain variables with bounds, log-scaled where the range is positive.

    Parameters
    ----------
    gain_names : sequence of str
    start : sequence of float
    bounds : sequence of (lower, upper)

    Returns
    -------
    tuple of DesignVariable
    """
    if not len(gain_names) == len(start) == len(bounds):
        raise ValueError(
            f"gain_names, start and bounds disagree in length: {len(gain_names)}, "
            f"{len(start)}, {len(bounds)}"
        )
    return tuple(
        DesignVariable(n, float(lo), float(hi), float(x0), "log" if lo > 0 else "linear")
        for n, x0, (lo, hi) in zip(gain_names, start, bounds, strict=True)
    )
