"""The command line's static names agree with what the layers register."""

from __future__ import annotations

import subprocess
import sys

from cobot_design.cli import _names
from cobot_design.control.registry import CONTROLLERS
from cobot_design.deploy.controller_c import DEFAULT_T_S
from cobot_design.experiments.setup import CONTROLLER_NAMES, EXPERIMENTS
from cobot_design.paths import path_names
from cobot_design.simulation.human import HUMANS
from cobot_design.simulation.settings import DEFAULT_PRESET, PRESETS
from cobot_design.symbolic.derive import MAX_DERIVE_LINKS
from cobot_design.tuning.method_registry import method_names


def test_names_equal_the_registries():
    from cobot_design.control import RECOMMENDED_CONTROLLER

    assert _names.CONTROLLER_NAMES == tuple(sorted(CONTROLLERS))
    assert _names.RECOMMENDED_CONTROLLER == RECOMMENDED_CONTROLLER
    assert _names.HUMAN_NAMES == tuple(sorted(HUMANS))
    assert _names.PATH_NAMES == path_names()
    assert _names.TUNING_METHODS == method_names()
    assert _names.DEFAULT_CONTROLLER_T_S == DEFAULT_T_S
    assert _names.REPRODUCTION_CONTROLLERS == tuple(CONTROLLER_NAMES)
    assert _names.EXPERIMENTS == tuple(EXPERIMENTS)
    assert _names.SETTINGS_PRESETS == tuple(PRESETS)
    assert _names.DEFAULT_SETTINGS_PRESET == DEFAULT_PRESET
    assert _names.MAX_LINKS == MAX_DERIVE_LINKS
    proto = PRESETS["prototype"].sensing
    assert _names.PROTOTYPE_COUNTS_PER_REV == proto.counts_per_rev
    assert _names.PROTOTYPE_CUTOFF_HZ == proto.cutoff_hz


def test_help_loads_no_heavy_dependency():
    code = (
        "import sys, contextlib, io\n"
        "from cobot_design.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    main([])\n"
        "print(sorted(m for m in ('sympy', 'casadi', 'control', 'matplotlib', 'scipy')"
        " if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out.splitlines()[-1] == "[]"
