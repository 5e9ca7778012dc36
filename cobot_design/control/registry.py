"""Controllers by name, for the command line and configuration files."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from functools import partial

from .base import Controller
from .classical import CartesianBaseline, ClassicalController, DampedLeastSquaresBaseline
from .defaults import DEFAULT_GAINS, RECOMMENDED_CONTROLLER
from .hold_ratio import HoldRatio
from .testing import PrescribedSpeed, ProportionalRatio
from .velocity_ratio import VelocityRatioController

__all__ = ["CONTROLLERS", "get_controller", "register_controller", "takes_n_links"]


def _recommended(n_links: int = 2) -> Controller:
    # the tuned default gains are the paper robot's (2 links); other N start from the
    # law's own defaults
    gains = DEFAULT_GAINS[RECOMMENDED_CONTROLLER] if n_links == 2 else None
    # the forward start (Eq. S14 of derivations/velocity_ratio_startup.md) is part of it
    return VelocityRatioController(
        gains,
        use_omega=False,
        startup=True,
        forward_start=True,
        n_links=n_links,
        name=RECOMMENDED_CONTROLLER,
    )


#: Factories of the registered controllers, by name: the one registry of controllers
#: (:func:`register_controller` adds to it). A factory is called with no arguments for
#: the paper's 2-link robot; one that takes an ``n_links`` keyword (:func:`takes_n_links`)
#: lays its gains out per joint and is called with the robot's N when N != 2.
CONTROLLERS: dict[str, Callable[..., Controller]] = {
    HoldRatio.name: HoldRatio,
    PrescribedSpeed.name: PrescribedSpeed,
    ProportionalRatio.name: ProportionalRatio,
    # the paper's two controllers (Eq. 10; Eqs. 2-3) and the baselines of docs/design-notes.md 4.4
    "velocity-ratio": VelocityRatioController,
    "velocity-ratio-as-printed": partial(VelocityRatioController, form="as-printed"),
    "velocity-ratio-no-omega": partial(VelocityRatioController, use_omega=False),
    # the start-up option (derivations/velocity_ratio_startup.md): with the paper's law and
    # gains, and without Omega with the tuned default gains (the recommended configuration,
    # control/defaults.py)
    "velocity-ratio-startup": partial(VelocityRatioController, startup=True),
    RECOMMENDED_CONTROLLER: _recommended,
    "classical": ClassicalController,
    "cartesian": CartesianBaseline,
    "cartesian-dls": DampedLeastSquaresBaseline,
}


def register_controller(
    name: str, factory: Callable[[], Controller], *, overwrite: bool = False
) -> None:
    """Register a controller factory under ``name``.

    Parameters
    ----------
    name : str
        The name :func:`get_controller` will know it by.
    factory : callable
        Called with no arguments; returns a new :class:`Controller`. A factory that
        also takes an ``n_links`` keyword is called with the robot's number of links
        when it is not 2 (:data:`CONTROLLERS`).
    overwrite : bool
        Replace a controller already registered under ``name`` (a built-in law
        included); without it a taken name is refused, as the other registries do.

    Raises
    ------
    ValueError
        ``name`` not a non-empty string, ``factory`` not callable, or the name taken
        (and not ``overwrite``).
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"controller name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise ValueError(f"controller {name!r}: factory must be callable, got {factory!r}")
    if CONTROLLERS.get(name) is not None and not overwrite:
        raise ValueError(f"controller {name!r} is already registered (overwrite=True replaces it)")
    CONTROLLERS[name] = factory


def takes_n_links(factory: Callable[..., Controller]) -> bool:
    """Whether a controller factory takes an ``n_links`` keyword (its gains per joint).

    Parameters
    ----------
    factory : callable
        A factory of :data:`CONTROLLERS`.

    Returns
    -------
    bool
    """
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # a builtin without a signature
        return False
    p = params.get("n_links")
    return p is not None and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)


def get_controller(name: str | Controller, n_links: int = 2) -> Controller:
    """Return a controller instance by name (or pass an instance through).

    Parameters
    ----------
    name : str or Controller
        A registered name (see :data:`CONTROLLERS`) or a controller.
    n_links : int
        Number of links N of the robot it is for: a factory that takes ``n_links``
        (:func:`takes_n_links`) is called with it when N != 2 (for N = 2 the factory
        is called with no arguments, the paper's layout).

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
        factory = CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown controller {name!r}; choose one of {sorted(CONTROLLERS)}"
        ) from None
    if n_links != 2 and takes_n_links(factory):
        return factory(n_links=n_links)
    return factory()
