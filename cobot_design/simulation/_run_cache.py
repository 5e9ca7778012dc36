"""The pieces runs share, cached in memory: models, paths, joint references, inputs.

Bounded least-recently-used stores behind one lock (tuning and Monte Carlo prepare the
same structures again and again): numeric models by robot, joint references by path
and link lengths, reference tables by structure, nearest path points; and
:func:`resolve_path`, which names a run's path (named paths are cached by the path
registry, :mod:`~cobot_design.paths.registry`). Package-private:
:mod:`.run` is the API.
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..model.numeric import NumericModel, numeric_model
from ..params import ChainParams, CobotParams
from ..paths.curves import Curve, load_curve
from ..paths.reference import JointPath
from ..paths.registry import get_path, is_path_name, path_names

MODELS: OrderedDict[tuple, NumericModel] = OrderedDict()  # most recently used last


MODELS_SIZE = 64


PATHS: OrderedDict[tuple, JointPath] = OrderedDict()


REFS: OrderedDict[tuple, np.ndarray] = OrderedDict()


NEAREST: OrderedDict[tuple, float] = OrderedDict()


LOCK = threading.Lock()


def cached(store: OrderedDict, key: tuple, make, size: int = 32):
    with LOCK:
        if key in store:
            store.move_to_end(key)
            return store[key]
    value = make()
    with LOCK:
        store[key] = value
        if len(store) > size:
            store.popitem(last=False)
    return value


def numeric_model_of(params: CobotParams | ChainParams | None) -> NumericModel:
    params = CobotParams() if params is None else params
    key = (type(params), repr(params))
    with LOCK:  # bounded: tuning over robot parameters makes a new robot per sample
        if key in MODELS:
            MODELS.move_to_end(key)
        else:
            MODELS[key] = numeric_model(params)
            if len(MODELS) > MODELS_SIZE:
                MODELS.popitem(last=False)
        return MODELS[key]


def kinematic_key(params: CobotParams | ChainParams) -> tuple:
    """What the joint reference of a path depends on: the link lengths (:mod:`..paths.ik`)."""
    return tuple(link.length for link in params.to_chain().links)


def resolve_path(path: str | os.PathLike[str] | Curve, t_f: float | None = None) -> Curve:
    """A :class:`Curve` from a path name (``"circle"``, ``"ellipse"``), a file, or a Curve.

    Parameters
    ----------
    path : str, path-like or Curve
        A name of the path registry :data:`~cobot_design.paths.PATHS` (the paper's
        presets and what :func:`~cobot_design.paths.register_path` added), a
        generated-path spec ``"generated:<family>:<seed>[:key=value...]"``
        (:func:`~cobot_design.paths.generate.generated_curve`), a waypoint file (see
        :func:`~cobot_design.paths.curves.load_curve`), or a curve (returned as is).
    t_f : float, optional
        Traversal duration for a waypoint file, s (default 20); ignored otherwise (a
        generated path's default traversal is its nominal time).

    Returns
    -------
    Curve
        Named and generated paths are cached and shared (:func:`~cobot_design.paths.get_path`).

    Raises
    ------
    ValueError
        Neither a registered name, a well-formed generated-path spec (the error names
        it) nor an existing file.
    """
    if isinstance(path, Curve):
        return path
    if is_path_name(path):
        return get_path(str(path))
    if not isinstance(path, (str, os.PathLike)):  # Path() raised a bare TypeError
        shown = " ".join(repr(path).split())
        raise ValueError(
            f"path must be one of {list(path_names())}, a generated-path spec, a "
            f"waypoint file or a Curve (waypoints as an array: "
            f"cobot_design.paths.curves.waypoint_spline), "
            f"got {type(path).__name__} {shown[:60] + ('...' if len(shown) > 60 else '')}"
        )
    p = Path(path)
    if p.is_file():
        return load_curve(p, t_f=20.0 if t_f is None else t_f)
    raise ValueError(
        f"path must be one of {list(path_names())}, a generated-path spec "
        f"('generated:<family>:<seed>'), a waypoint file or a Curve, got {str(path)!r}"
        f" ({'not a regular file' if p.exists() else 'no such file'})"
    )


def nearest_s(curve: Curve, X: np.ndarray) -> float:
    return cached(
        NEAREST,
        (curve.key, *np.asarray(X, dtype=float).tolist()),
        lambda: curve.nearest(X),
        size=256,
    )


def curve_ends(curve: Curve) -> tuple[np.ndarray, np.ndarray, float]:
    """``P(s0)``, ``P(s1)`` and ``|dP/ds(s1)|``, cached on the curve."""
    return curve.ends()
