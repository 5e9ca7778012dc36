"""Controllers by name, for the command line and configuration files."""

from __future__ import annotations

from collections.abc import Callable

from .base import Controller
from .classical import CartesianBaseline, ClassicalController, DampedLeastSquaresBaseline
from .hold_ratio import HoldRatio
from .testing import PrescribedSpeed, ProportionalRatio
from .velocity_ratio import VelocityRatioController

__all__ = ["CONTROLLERS", "get_controller", "register_controller"]

#: Factories of the registered controllers, by name.
CONTROLLERS: dict[str, Callable[[], Controller]] = {
    HoldRatio.name: HoldRatio,
    PrescribedSpeed.name: PrescribedSpeed,
    ProportionalRatio.name: ProportionalRatio,
    # the paper's two controllers (Eq. 10; Eqs. 2-3) and the baselines of docs/design-notes.md 4.4
    "velocity-ratio": VelocityRatioController,
    "velocity-ratio-as-printed": lambda: VelocityRatioController(form="as-printed"),
    "velocity-ratio-no-omega": lambda: VelocityRatioController(use_omega=False),
    "classical": ClassicalController,
    "cartesian": CartesianBaseline,
    "cartesian-dls": DampedLeastSquaresBaseline,
}


def register_controller(name: str, factory: Callable[[], Controller]) -> None:
    """Register a controller factory under ``name`` (replacing any previous one).

    Parameters
    ----------
    name : str
        The name :func:`get_controller` will know it by.
    factory : callable
        Called with no arguments; returns a new :class:`Controller`.
    """
    CONTROLLERS[name] = factory


def get_controller(name: str | Controller) -> Controller:
    """Return a controller instance by name (or pass an instance through).

    Parameters
    ----------
    name : str or Controller
        A registered name (see :data:`CONTROLLERS`) or a controller.

    Returns
    -------
    Controller
        A new instance for a name; ``name`` itself for a controller.

    Raises
    ------
    ValueError
        Unknown name, listing the registered ones.
    """
    if isinstance(name, Controller):
        return name
    try:
        return CONTROLLERS[name]()
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}"
        ) from None
