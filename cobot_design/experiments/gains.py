"""Gains retuned for the simulated plant, and the search that produced them.

The paper's gains (Sects. 3.1.1 and 3.1.2) were tuned on the prototype; a simulated
plant differs (motor, friction, sensing, the human model), so every controller is
retuned here by :func:`retune` with the cost of :func:`tuning_cost` on the
``"prototype"`` sensing preset with the ``"leader"`` human, per experiment.
``RETUNED_GAINS`` is read from ``retuned_gains.json`` beside this module, written by
``tools/retune_shipped_gains.py`` (every controller by the same search with the same
budget of simulations, so the comparison in ``reproduce`` stays fair) with the cost each
search reached and its settings; rerun it after changing the plant, the sensing presets
or the controllers. ``cobot-design retune --write FILE`` writes to a file the user
names, never into the package.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "RETUNED_GAINS",
    "GAIN_BOUNDS",
    "GAINS_FILE",
    "start_gains",
    "tuning_cost",
    "retune",
    "write_gains",
]

#: Search ranges per controller (log-scaled where positive, see tuning.search).
GAIN_BOUNDS: dict[str, list[tuple[float, float]]] = {
    "velocity-ratio": [(1e-3, 20.0), (1e-3, 20.0), (1e-4, 2.0), (1e-4, 2.0)],
    "velocity-ratio-as-printed": [(1e-3, 20.0), (1e-3, 20.0), (1e-4, 2.0), (1e-4, 2.0)],
    "velocity-ratio-no-omega": [(1e-3, 20.0), (1e-3, 20.0), (1e-4, 2.0), (1e-4, 2.0)],
    "classical": [(-20.0, 20.0), (-20.0, 20.0), (-200.0, 200.0), (-200.0, 200.0)],
    "cartesian": [(0.1, 1000.0)],
    "cartesian-dls": [(0.1, 1000.0)],
}

#: File holding the retuned gains, written by ``tools/retune_shipped_gains.py``.
GAINS_FILE = Path(__file__).with_name("retuned_gains.json")


def _load_retuned() -> dict[str, dict[str, list[float]]]:
    data = json.loads(GAINS_FILE.read_text(encoding="utf-8"))
    return {
        exp: {name: list(map(float, e["gains"])) for name, e in ctrls.items()}
        for exp, ctrls in data["gains"].items()
    }


#: Retuned gains per experiment and controller (see module notes).
RETUNED_GAINS: dict[str, dict[str, list[float]]] = _load_retuned()


def start_gains(experiment: str, controller: str) -> np.ndarray:
    """Fixed starting point of :func:`retune`, so that a rerun gives the same gains.

    The paper's gains (Sect. 3.1.1 circle, 3.1.2 ellipse) for the velocity-ratio family
    and the classical controller; ``k_R = 20 1/m`` for the Cartesian baselines.

    Parameters
    ----------
    experiment : {"circle", "ellipse"}
        The paper's experiment.
    controller : str
        Base name of a reproduction controller.

    Returns
    -------
    numpy.ndarray
        The starting gain vector.
    """
    from ..control import PAPER_GAINS_CLASSICAL, PAPER_GAINS_VELOCITY_RATIO

    if controller.startswith("velocity-ratio"):
        return np.array(PAPER_GAINS_VELOCITY_RATIO[experiment], dtype=float)
    if controller == "classical":
        return np.array(PAPER_GAINS_CLASSICAL[experiment], dtype=float)
    return np.array([20.0])


def tuning_cost(metrics: dict[str, Any], status: str, motor_limit: float = 100.0) -> float:
    """Cost of one run for gain tuning, in mm-equivalent.

    ``rms + 0.1 max`` path error (mm), plus 100 mm per unit of path not covered, plus up
    to 10 mm for the peak motor speed relative to the motor limit; ``inf`` if diverged.

    Parameters
    ----------
    metrics : dict of str to Any
        The run's metrics (``rms_path_error_mm``, ``max_path_error_mm``, ``progress``,
        ``peak_motor_speed_rad_s``).
    status : str
        The run's status; ``"diverged"`` costs ``inf``.
    motor_limit : float
        Motor speed limit, rad/s.

    Returns
    -------
    float
        The cost, mm-equivalent (``inf`` for a diverged or non-finite run).
    """
    if status == "diverged":
        return float("inf")
    rms = metrics.get("rms_path_error_mm", np.inf)
    mx = metrics.get("max_path_error_mm", np.inf)
    # a run that reached the end covered the path (its progress stops within tolerance)
    prog = (
        1.0 if metrics.get("end_reached") else float(np.clip(metrics.get("progress", 0.0), 0, 1))
    )
    peak = metrics.get("peak_motor_speed_rad_s", np.inf)
    c = rms + 0.1 * mx + 100.0 * (1.0 - prog) + 10.0 * min(peak / motor_limit, 1.0)
    return float(c) if np.isfinite(c) else float("inf")


def retune(
    experiment: str,
    controller: str,
    *,
    sensing: str = "prototype",
    t_f: float | None = None,
    n_rounds: int = 3,
    n_grid: int = 7,
    progress: Callable[[str], None] | None = None,
) -> Any:
    """Retune one controller's gains for one experiment by batched coordinate search.

    Parameters
    ----------
    experiment : {"circle", "ellipse"}
    controller : str
        Base name of a reproduction controller.
    sensing : {"prototype", "ideal"}
    t_f : float, optional
        Shorten the runs (s); the full path by default.
    n_rounds, n_grid : int
        Search effort (see :func:`~cobot_design.tuning.coordinate_search`).
    progress : callable, optional
        Receives one-line status messages.

    Returns
    -------
    SearchResult
        ``x`` are the retuned gains, ``fun`` their cost.
    """
    from ..simulation import prepare, preset, simulate_batch
    from ..tuning import coordinate_search
    from .setup import SENSING, make_controller

    ctrl = make_controller(controller)
    if sensing not in SENSING:
        raise ValueError(f"sensing must be one of {SENSING}, got {sensing!r}")
    settings = preset(sensing, t_f=t_f, human="leader")
    prepare(experiment, ctrl, settings=settings)  # bad settings, too long a run: refused
    if progress is not None:
        progress("searching")

    def cost(X: np.ndarray) -> np.ndarray:
        runs = simulate_batch(experiment, ctrl, gains=list(X), settings=settings)
        return np.array([tuning_cost(r.metrics, r.status) for r in runs])

    x0 = np.clip(
        start_gains(experiment, controller),
        [b[0] for b in GAIN_BOUNDS[controller]],
        [b[1] for b in GAIN_BOUNDS[controller]],
    )
    return coordinate_search(
        cost,
        x0,
        GAIN_BOUNDS[controller],
        names=ctrl.gain_names,
        n_rounds=n_rounds,
        n_grid=n_grid,
        progress=progress,
    )


def write_gains(
    entries: dict[str, dict[str, dict[str, Any]]],
    settings: dict[str, Any],
    path: str | os.PathLike[str] = GAINS_FILE,
) -> Path:
    """Merge retuned entries into a gains table (atomically) and return its path.

    Parameters
    ----------
    entries : dict
        ``entries[experiment][controller] = {"gains": [...], "cost": c, "cost0": c0, ...}``.
    settings : dict
        How the search was run (recorded in the file).
    path : path-like
        The table, :data:`GAINS_FILE` by default; entries already there for other
        experiments or controllers are kept.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    from .._io import atomic_write_text

    path = Path(path)
    data = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {"gains": {}}
    for exp, ctrls in entries.items():
        data["gains"].setdefault(exp, {}).update(ctrls)
    data["settings"] = settings
    return atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True) + "\n")
