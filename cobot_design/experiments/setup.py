"""The paper's experiments as presets: controllers, gains, sensing, human.

Sensing presets: those of :data:`cobot_design.simulation.settings.SENSING_PRESETS`, the
one registry of them (``"prototype"``: 16384 counts/rev encoders with a first-order
30 Hz velocity filter; ``"ideal"``: exact sensing), with the timing and motor of the
run-settings presets (1 kHz, the 10 ms motor servo limited to 100 rad/s and 1e4 rad/s^2).

Controllers of the reproduction, by name (the names ``classical`` and ``velocity-ratio``
are the paper's two controllers with their default settings):

- ``velocity-ratio``: Eq. (10), sign-consistent reading, with Omega;
- ``velocity-ratio-as-printed``: Eq. (10)'s first row taken literally;
- ``velocity-ratio-no-omega``: the consistent law with Omega = I (ablation);
- ``classical``: Eqs. (2)-(3) as printed;
- ``cartesian`` and ``cartesian-dls``: the well-posed Cartesian baselines.

Each runs with the gains retuned for the simulated plant (:mod:`.gains`), and the paper's
two controllers also with the paper's printed gains (``*-paper-gains``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from ..control import PAPER_GAINS_CLASSICAL, PAPER_GAINS_VELOCITY_RATIO, Controller
from ..control.registry import get_controller
from ..simulation.settings import PRESETS, SENSING_PRESETS, get_sensing
from .gains import RETUNED_GAINS

__all__ = [
    "CONTROLLER_NAMES",
    "EXPERIMENTS",
    "as_experiment",
    "SENSING",
    "ControllerSpec",
    "reproduction_controllers",
    "sensing_preset",
    "make_controller",
]

Experiment = Literal["circle", "ellipse"]
EXPERIMENTS: tuple[Experiment, ...] = ("circle", "ellipse")
#: The built-in sensing presets (:data:`~cobot_design.simulation.settings.SENSING_PRESETS`
#: holds these and any registered later).
SENSING = tuple(SENSING_PRESETS)  # ("prototype", "ideal")


def as_experiment(name: str) -> Experiment:
    """The name of one of the paper's experiments, checked.

    Parameters
    ----------
    name : str
        ``"circle"`` or ``"ellipse"``.

    Returns
    -------
    {"circle", "ellipse"}
        ``name``.

    Raises
    ------
    ValueError
        For another name.
    """
    for e in EXPERIMENTS:
        if name == e:
            return e
    raise ValueError(f"experiment must be one of {EXPERIMENTS}, got {name!r}")


#: Registered names of the controllers compared (cobot_design.control.registry).
CONTROLLER_NAMES = (
    "velocity-ratio",
    "velocity-ratio-as-printed",
    "velocity-ratio-no-omega",
    "classical",
    "cartesian",
    "cartesian-dls",
)
_PAPER = {"velocity-ratio": PAPER_GAINS_VELOCITY_RATIO, "classical": PAPER_GAINS_CLASSICAL}


@dataclass(frozen=True)
class ControllerSpec:
    """A controller of the reproduction with its gains for one experiment.

    Attributes
    ----------
    label : str
        Key in the report and JSON (e.g. ``"classical"``, ``"classical-paper-gains"``).
    controller : Controller
    gains : numpy.ndarray
    gain_source : str
        ``"retuned"``, ``"paper"`` (Sect. 3.1.1 / 3.1.2) or ``"gains-file"`` (given by
        the user, see :func:`reproduction_controllers`).
    """

    label: str
    controller: Controller
    gains: np.ndarray
    gain_source: str


def make_controller(name: str) -> Controller:
    """A fresh controller of the reproduction by base name (see module notes).

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.

    Returns
    -------
    Controller
        A new instance with its default gains.
    """
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"unknown controller {name!r}; choose one of {list(CONTROLLER_NAMES)}")
    return get_controller(name)


def reproduction_controllers(
    experiment: Experiment,
    *,
    include_paper_gains: bool = True,
    gains: Mapping[str, Mapping[str, float]] | None = None,
) -> list[ControllerSpec]:
    """Every controller of the reproduction for ``experiment`` (module notes).

    Parameters
    ----------
    experiment : {"circle", "ellipse"}
    include_paper_gains : bool
        Also run the paper's two controllers with the printed gains.
    gains : mapping, optional
        ``gains[controller] = {gain name: value}`` replace the retuned gains of those
        controllers (the gains not named keep their retuned values); their specs get
        ``gain_source = "gains-file"``.

    Returns
    -------
    list of ControllerSpec
    """
    if experiment not in EXPERIMENTS:
        raise ValueError(f"experiment must be one of {EXPERIMENTS}, got {experiment!r}")
    gains = dict(gains or {})
    for name in gains:
        make_controller(name)  # a controller of the reproduction, else ValueError
    specs = []
    for name in CONTROLLER_NAMES:
        ctrl = make_controller(name)
        vec = ctrl.gain_vector(RETUNED_GAINS[experiment][name])
        source = "retuned"
        if name in gains:
            vec = ctrl.gain_vector({**dict(zip(ctrl.gain_names, vec, strict=True)), **gains[name]})
            source = "gains-file"
        specs.append(ControllerSpec(name, ctrl, vec, source))
    if include_paper_gains:
        for name, table in _PAPER.items():
            ctrl = make_controller(name)
            specs.append(
                ControllerSpec(
                    f"{name}-paper-gains", ctrl, ctrl.gain_vector(table[experiment]), "paper"
                )
            )
    return specs


def sensing_preset(name: str = "prototype", counts_per_rev: int | None = None) -> dict:
    """Simulation settings for a sensing preset (module notes).

    Parameters
    ----------
    name : str
        A sensing preset of :data:`~cobot_design.simulation.settings.SENSING_PRESETS`
        (``"prototype"``, ``"ideal"``, ...).
    counts_per_rev : int, optional
        Encoder resolution replacing the preset's (the prototype's is 16384); a preset
        of exact angles (``"ideal"``) stays exact.

    Returns
    -------
    dict
        Keyword arguments for :func:`~cobot_design.simulate`: ``sensors``, ``motor``,
        ``T_s`` (of :func:`cobot_design.simulation.settings.preset`).
    """
    sensing = get_sensing(name)
    if sensing.counts_per_rev is not None and counts_per_rev is not None:
        sensing = replace(sensing, counts_per_rev=counts_per_rev)
    # timing and motor of the run-settings preset of that name (the default ones else)
    settings = PRESETS.get(name, PRESETS["ideal"])
    return {
        "sensors": sensing.sensors(),
        "motor": settings.motor.motor(),
        "T_s": settings.timing.T_s,
    }
