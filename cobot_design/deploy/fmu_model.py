"""The variables and the sampled model an FMU is built from (:mod:`.fmu_build`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

__all__ = ["FmuVariable", "FmuModel", "FmiVersion", "UNITS"]

Causality = Literal["input", "output", "parameter"]
FmiVersion = Literal["2.0", "3.0"]
Variability = Literal["fixed", "tunable", "discrete", "continuous"]

#: Units used by the FMUs and their SI base units (the ``<BaseUnit>`` exponents).
UNITS = {"rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "m": {"m": 1}, "s": {"s": 1}}


@dataclass(frozen=True)
class FmuVariable:
    """One ``Real`` variable of an FMU (its value reference is its position).

    Parameters
    ----------
    name : str
        Variable name (flat naming convention).
    causality : {"input", "output", "parameter"}
        FMI 2.0 causality.
    variability : {"fixed", "tunable", "discrete", "continuous"}
        FMI 2.0 variability (parameters: ``"fixed"`` or ``"tunable"``).
    description : str
        One line, with the unit.
    unit : str or None
        ``"rad"``, ``"rad/s"``, ``"m"``, ``"s"`` or ``None`` (dimensionless or mixed).
    start : float
        Value after instantiation: the XML ``start`` of inputs and parameters; for
        outputs (``initial="calculated"``, no ``start`` in the XML) the value before
        initialisation computes it.
    """

    name: str
    causality: Causality
    variability: Variability
    description: str
    unit: str | None = None
    start: float = 0.0

    def __post_init__(self) -> None:
        if self.causality not in ("input", "output", "parameter"):
            raise ValueError(f"causality of {self.name!r} must be input, output or parameter")
        if self.causality == "parameter" and self.variability not in ("fixed", "tunable"):
            raise ValueError(f"parameter {self.name!r} must be fixed or tunable")
        if self.causality != "parameter" and self.variability not in ("discrete", "continuous"):
            raise ValueError(f"{self.causality} {self.name!r} must be discrete or continuous")
        if self.unit is not None and self.unit not in UNITS:
            raise ValueError(f"unit of {self.name!r} must be one of {sorted(UNITS)}")
        if not np.isfinite(self.start):
            raise ValueError(f"start of {self.name!r} must be finite, got {self.start!r}")


@dataclass(frozen=True)
class FmuModel:
    """A discrete-time model sampled at ``T_s``, ready for :func:`build_fmu`.

    Parameters
    ----------
    identifier : str
        ``modelIdentifier`` (a C identifier): the binary's and the zip's name.
    description : str
        One line for the XML.
    variables : sequence of FmuVariable
        The ``Real`` variables; value reference ``i`` is ``variables[i]``.
    functions : sequence of casadi.Function
        Generated into ``<identifier>_casadi.c``, callable from :attr:`code` by name
        with CasADi's convention (dense arguments, the work arrays of ``ModelData``).
    n_state : int
        Length of the state ``d->x``.
    constants : mapping of str to numpy.ndarray
        ``static const double NAME[]`` arrays of ``model.c`` (and ``NAME_N``, their
        lengths, as macros).
    code : str
        The C of ``model.c`` after the tables: it defines ``void model_reset(ModelData*
        d)`` (start values and initial state), ``int model_outputs(ModelData* d, long k,
        const char** why)`` (outputs at ``t_k`` from the state, at the end of
        initialisation) and ``int model_sample(ModelData* d, long k, const char** why)``
        (one sample at ``t_k = k T_s``; non-zero with ``*why`` set on failure). It may
        use ``MODEL_START`` (the start values), ``MODEL_NR``, ``MODEL_T_S`` and one
        ``VR_<name>`` macro per variable.
    T_s : float
        Sample period, s (the default experiment's step).
    stop_time : float
        The default experiment's stop time, s.
    k_max : int
        Last sample index the model can run to (``-1``: none); steps past it fail.
    k_max_why : str
        Why ``k_max`` exists, for the error message.
    feedthrough : bool
        Whether the outputs at ``t_k`` depend on the inputs at ``t_k`` (declared in the
        model structure; ``model_outputs`` then reads the inputs).
    """

    identifier: str
    description: str
    variables: tuple[FmuVariable, ...]
    functions: tuple[ca.Function, ...]
    n_state: int
    constants: Mapping[str, np.ndarray]
    code: str
    T_s: float
    stop_time: float
    k_max: int = -1
    k_max_why: str = ""
    feedthrough: bool = False
