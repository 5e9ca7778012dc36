"""The recommended velocity-ratio configuration and its default gains.

:data:`RECOMMENDED_CONTROLLER` names the law the toolbox recommends for users:
``"velocity-ratio-no-omega-startup"``, the consistent reading of Eq. (10) of the paper
without the velocity-ratio matrix Omega and with the start-up term of
derivations/velocity_ratio_startup.md (why Omega is left out and what the start-up term
does: docs/controllers.md). The paper's own laws keep the paper's gains as their
defaults, so the reproduction is unchanged.

:data:`DEFAULT_GAINS` holds, per controller, the gains used when none are given,
read from ``default_gains.json`` beside this module, which records where its numbers
came from (:data:`DEFAULT_GAINS_PROVENANCE`). The present gains come from a grid on the
generator of ``benchmarks/bench_generalisation.py`` with development seeds (generated
paths of every family, leaders and pushers, five encoders, +-10 % masses and friction;
never the benchmark's reported seed). ``tools/tune_default_gains.py`` replaces them with
the output of a robust, path-diverse tuning run (the shipped example of
``cobot-design tune``) only when that completes at least as many unseen tasks; rerun it
after changing the plant, the law or the example.

Units: ``K1`` in 1/s, ``K2`` dimensionless.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "RECOMMENDED_CONTROLLER",
    "DEFAULT_GAINS",
    "DEFAULT_GAINS_FILE",
    "DEFAULT_GAINS_PROVENANCE",
]

#: The velocity-ratio law recommended for users (module notes).
RECOMMENDED_CONTROLLER = "velocity-ratio-no-omega-startup"

#: The file holding the tuned default gains (``tools/tune_default_gains.py``).
DEFAULT_GAINS_FILE = Path(__file__).with_name("default_gains.json")


def _load() -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    data = json.loads(DEFAULT_GAINS_FILE.read_text(encoding="utf-8"))
    gains = {
        name: np.array([float(v) for v in entry["gains"].values()])
        for name, entry in data["controllers"].items()
    }
    provenance = {name: entry.get("provenance", {}) for name, entry in data["controllers"].items()}
    return gains, provenance


#: Default gains by controller name, in the controller's gain order (N = 2).
DEFAULT_GAINS: dict[str, np.ndarray]
#: Per controller, how its default gains were found (config, figures, date).
DEFAULT_GAINS_PROVENANCE: dict[str, dict[str, Any]]
DEFAULT_GAINS, DEFAULT_GAINS_PROVENANCE = _load()
