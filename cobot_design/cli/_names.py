"""Names the command line shows before it loads any layer, so ``--help`` is instant.

Each constant equals what its layer registers (``tests/cli/test_names.py`` checks that
they agree); the commands still validate their inputs through the layers themselves.
"""

from __future__ import annotations

#: The built-in controllers of ``cobot_design.control.registry.CONTROLLERS``, sorted.
CONTROLLER_NAMES = (
    "cartesian",
    "cartesian-dls",
    "classical",
    "hold-ratio",
    "prescribed-speed",
    "proportional-ratio",
    "velocity-ratio",
    "velocity-ratio-as-printed",
    "velocity-ratio-no-omega",
    "velocity-ratio-no-omega-startup",
    "velocity-ratio-startup",
)

#: ``cobot_design.control.RECOMMENDED_CONTROLLER``: the default of ``simulate``.
RECOMMENDED_CONTROLLER = "velocity-ratio-no-omega-startup"

#: The human presets of ``cobot_design.simulation.human.HUMANS``, sorted.
HUMAN_NAMES = (
    "biased-leader",
    "fast-leader",
    "leader",
    "noisy-leader",
    "noisy-pusher",
    "none",
    "pusher",
    "slow-leader",
)

#: The built-in paths of ``cobot_design.paths.registry.PATHS`` (the paper's), sorted.
PATH_NAMES = ("circle", "ellipse")

#: The tuning methods of ``cobot_design.tuning.method_registry.METHODS``, sorted.
TUNING_METHODS = ("cma", "coordinate", "gradient", "racing")

#: ``cobot_design.deploy.controller_c.DEFAULT_T_S``: exported controllers' period, s.
DEFAULT_CONTROLLER_T_S = 1e-3

#: ``cobot_design.simulation.settings.PRESETS``: the run-settings presets, in order.
SETTINGS_PRESETS = ("prototype", "ideal")
#: ``cobot_design.simulation.settings.DEFAULT_PRESET``: the settings of every command.
DEFAULT_SETTINGS_PRESET = "prototype"
#: The encoder resolution (counts/rev) and velocity-filter cut-off (Hz) of the
#: ``"prototype"`` preset (``cobot_design.simulation.settings.PRESETS``).
PROTOTYPE_COUNTS_PER_REV = 16384
PROTOTYPE_CUTOFF_HZ = 30.0

#: ``cobot_design.experiments.setup.CONTROLLER_NAMES``: the controllers ``reproduce``
#: compares, in its order.
REPRODUCTION_CONTROLLERS = (
    "velocity-ratio",
    "velocity-ratio-as-printed",
    "velocity-ratio-no-omega",
    "classical",
    "cartesian",
    "cartesian-dls",
)

#: ``cobot_design.experiments.setup.EXPERIMENTS``: the paper's two experiments.
EXPERIMENTS = ("circle", "ellipse")

#: ``cobot_design.symbolic.derive.MAX_DERIVE_LINKS``: the most links a robot of
#: ``--links`` may have (each model is derived symbolically, about 2.3x slower per link).
MAX_LINKS = 8
