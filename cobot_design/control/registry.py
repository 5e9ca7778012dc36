"""Controllers by name, for the command line and configuration files."""

from __future__ import annotations

from collections.abc import Callable

from .base import Controller
from .classical import CartesianBaseline, ClassicalController, DampedLeastSquaresBaseline
from .defaults import DEFAULT_GAINS, RECOMMENDED_CONTROLLER
from .hold_ratio import HoldRatio
from .testing import PrescribedSpeed, ProportionalRatio
from .velocity_ratio import VelocityRatioController

__all__ = ["CONTROLLERS", "SIZED_CONTROLLERS", "get_controller", "register_controller"]

#: Factories of the registered controllers, by name.
CONTROLLERS: dict[str, Callable[[], Controller]] = {
    HoldRatio.name: HoldRatio,
    PrescribedSpeed.name: PrescribedSpeed,
    ProportionalRatio.name: ProportionalRatio,
    # the paper's two controllers (Eq. 10; Eqs. 2-3) and the baselines of docs/design-notes.md 4.4
    "velocity-ratio": VelocityRatioController,
    "velocity-ratio-as-printed": lambda: VelocityRatioController(form="as-printed"),
    "velocity-ratio-no-omega": lambda: VelocityRatioController(use_omega=False),
    # the start-up option (derivations/velocity_ratio_startup.md): with the paper's law and
    # gains, and without Omega with the tuned default gains (the recommended configuration,
    # control/defaults.py)
    "velocity-ratio-startup": lambda: VelocityRatioController(startup=True),
    RECOMMENDED_CONTROLLER: lambda: VelocityRatioController(
        DEFAULT_GAINS[RECOMMENDED_CONTROLLER], use_omega=False, startup=True
    ),
    "classical": ClassicalController,
    "cartesian": CartesianBaseline,
    "cartesian-dls": DampedLeastSquaresBaseline,
}

_REGISTERED = dict(CONTROLLERS)  # the built-in factories, to tell a user's replacement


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


#: Factories of the registered controllers whose gain layout depends on the number of
#: links N (called with ``n_links``); :func:`get_controller` uses them for N != 2.
SIZED_CONTROLLERS: dict[str, Callable[[int], Controller]] = {
    "velocity-ratio": lambda n: VelocityRatioController(n_links=n),
    "velocity-ratio-as-printed": lambda n: VelocityRatioController(form="as-printed", n_links=n),
    "velocity-ratio-no-omega": lambda n: VelocityRatioController(use_omega=False, n_links=n),
    "velocity-ratio-startup": lambda n: VelocityRatioController(startup=True, n_links=n),
    "velocity-ratio-no-omega-startup": lambda n: VelocityRatioController(
        use_omega=False, startup=True, n_links=n
    ),
}


def get_controller(name: str | Controller, n_links: int = 2) -> Controller:
    """Return a controller instance by name (or pass an instance through).

    Parameters
    ----------
    name : str or Controller
        A registered name (see :data:`CONTROLLERS`) or a controller.
    n_links : int
        Number of links N of the robot it is for: a controller whose gains are laid out
        per joint (:data:`SIZED_CONTROLLERS`) is built for N links when N != 2 (for
        N = 2 the registered factory, the paper's layout, is used unchanged).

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
    if n_links != 2 and isinstance(name, str) and name in SIZED_CONTROLLERS:
        if CONTROLLERS.get(name) is _REGISTERED.get(name):  # not replaced by the user
            return SIZED_CONTROLLERS[name](n_links)
    try:
        return CONTROLLERS[name]()
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}"
        ) from None
