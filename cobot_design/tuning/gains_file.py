"""Gains files: a controller's tuned gains by name, as ``cobot-design tune`` writes them.

A gains file is a JSON object::

    {"controller": "velocity-ratio",
     "gains": {"K11": 1.2, "K12": 1.4, "K21": 0.003, "K22": 0.05},
     "experiments": {"circle": {...}, "ellipse": {...}},   # optional
     "cost": 0.31, "method": "cma", ...}                   # anything else: recorded only

``gains`` holds some or all of the controller's gains (the others keep the controller's
defaults where the file is used). The optional ``experiments`` table gives gains per
experiment of the paper (``circle``, ``ellipse``); where an experiment is asked for and
listed there, its entry is used instead of ``gains``. Other keys (cost, method, dates)
are kept for the record and ignored when reading.

The commands ``simulate``, ``reproduce``, ``stability`` and ``export-c`` take such a
file with ``--gains-file``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .._io import atomic_write_text, read_json_file
from .._validate import real, unknown_keys

#: Largest gains file read, bytes (a gains file is a few KB; FIFOs and devices are refused).
MAX_GAINS_BYTES = 1 << 20

__all__ = ["load_gains_file", "save_gains_file", "check_gains"]


def check_gains(
    controller: str, gains: Mapping[str, Any], where: str = "gains"
) -> dict[str, float]:
    """Check gains by name against a registered controller.

    Parameters
    ----------
    controller : str
        A registered controller name (:data:`~cobot_design.control.registry.CONTROLLERS`).
    gains : mapping of str to float
        Gain values by name.
    where : str
        Name of the field, used in messages.

    Returns
    -------
    dict of str to float
        The gains as floats, in the order given.

    Raises
    ------
    ValueError
        Unknown controller, gain names the controller does not have (all of them are
        named), or a value that is not a finite real number.
    """
    from ..control.registry import get_controller

    if not isinstance(gains, Mapping):
        raise ValueError(f"{where} must be a table of gain values by name, got {gains!r}")
    names = get_controller(controller).gain_names
    unknown = unknown_keys(gains, names, order="given")
    if unknown:
        raise ValueError(
            f"{where}: unknown gain name(s) {unknown} for controller {controller!r}; "
            f"its gains are {list(names)}"
        )
    return {k: real(f"{where}.{k}", v) for k, v in gains.items()}


def load_gains_file(
    path: str | os.PathLike[str], experiment: str | None = None
) -> tuple[str, dict[str, float]]:
    """Read a gains file (module notes).

    Parameters
    ----------
    path : path-like
        The JSON file.
    experiment : str, optional
        Return the file's ``experiments[experiment]`` gains if it has them, else its
        ``gains``.

    Returns
    -------
    controller : str
        The registered controller name the gains belong to.
    gains : dict of str to float
        Gain values by name (possibly a subset of the controller's gains).

    Raises
    ------
    ValueError
        Missing or unreadable file, not JSON, no ``controller`` string, unknown
        controller or gain names, non-finite values, or no gains for ``experiment``.
    """
    p = Path(path)
    data = read_json_file(p, "gains file", MAX_GAINS_BYTES)  # regular, small, shallow
    if not isinstance(data, dict):
        raise ValueError(f"gains file {str(p)!r} must hold a JSON object")
    controller = data.get("controller")
    if not isinstance(controller, str):
        raise ValueError(
            f"gains file {str(p)!r}: 'controller' must be a controller name, got {controller!r}"
        )
    per_exp = data.get("experiments", {})
    if not isinstance(per_exp, dict):
        raise ValueError(f"gains file {str(p)!r}: 'experiments' must be a table by experiment")
    if experiment is not None and experiment in per_exp:
        return controller, check_gains(
            controller, per_exp[experiment], f"{p.name}: experiments.{experiment}"
        )
    if "gains" not in data:
        missing = f" nor experiments.{experiment}" if experiment else ""
        raise ValueError(f"gains file {str(p)!r} has no 'gains'{missing}")
    return controller, check_gains(controller, data["gains"], f"{p.name}: gains")


def save_gains_file(
    path: str | os.PathLike[str],
    controller: str,
    gains: Mapping[str, float] | None,
    **extra: Any,
) -> Path:
    """Write a gains file atomically (module notes).

    Parameters
    ----------
    path : path-like
        Destination; its folder is created if needed.
    controller : str
        Registered controller name.
    gains : mapping of str to float, or None
        Gain values by name (checked against the controller); None writes no ``gains``
        entry, then ``extra`` must hold ``experiments``.
    **extra
        Other JSON-ready entries (``cost``, ``method``, ``experiments``, ...).

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ValueError
        Unknown controller or gain names, non-finite values, or no gains at all.
    """
    data: dict[str, Any] = {"controller": controller}
    if gains is not None:
        data["gains"] = check_gains(controller, gains)
    per_exp = dict(extra.pop("experiments", None) or {})
    if gains is None and not per_exp:
        raise ValueError("a gains file needs gains, or gains per experiment")
    if per_exp:
        data["experiments"] = {
            exp: check_gains(controller, g, f"experiments.{exp}") for exp, g in per_exp.items()
        }
    data.update(extra)
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
