"""Saving and loading analysis results: arrays in ``.npz``, metadata in ``.json``.

A result saved as ``name`` is two files written atomically side by side:
``name.npz`` (numpy arrays, loaded with ``allow_pickle=False``) and ``name.json``
(human-readable metadata: the result kind, a format version, the parameters as TOML
text, settings).
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any, Self

import numpy as np

from .._io import atomic_write, atomic_write_text
from .._version import __version__
from ..params import ChainParams, CobotParams, params_from_toml, params_to_toml

__all__ = [
    "SavedResult",
    "result_paths",
    "save_result",
    "load_result_files",
    "params_to_text",
    "params_from_text",
]

FORMAT_VERSION = 1


def result_paths(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Return the ``(.npz, .json)`` pair for ``path`` (with or without a suffix).

    Parameters
    ----------
    path : path-like
        The result's base name, optionally ending in ``.npz`` or ``.json``.

    Returns
    -------
    tuple of pathlib.Path
        The arrays file and the metadata file.
    """
    path = Path(path)
    if path.suffix in (".npz", ".json"):
        path = path.with_suffix("")
    return path.with_name(path.name + ".npz"), path.with_name(path.name + ".json")


def params_to_text(params: CobotParams | ChainParams) -> str:
    """Parameters as TOML text (exact round trip through :func:`params_from_text`).

    Parameters
    ----------
    params : CobotParams or ChainParams
        The robot.

    Returns
    -------
    str
        TOML text.
    """
    return params_to_toml(params)


def params_from_text(text: str) -> CobotParams | ChainParams:
    """Inverse of :func:`params_to_text`.

    Parameters
    ----------
    text : str
        TOML text with a ``[cobot]`` or ``[chain]`` table.

    Returns
    -------
    CobotParams or ChainParams
        The robot.
    """
    return params_from_toml(text, "saved parameters")


def save_result(
    path: str | os.PathLike[str], kind: str, meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> Path:
    """Write ``arrays`` to ``path.npz`` and ``meta`` to ``path.json``, atomically.

    Parameters
    ----------
    path : path-like
        Base name of the two files (see :func:`result_paths`).
    kind : str
        The result type's name, stored so :func:`load_result_files` can check it.
    meta : dict of str to Any
        JSON-serialisable metadata.
    arrays : dict of str to numpy.ndarray
        The numeric data.

    Returns
    -------
    pathlib.Path
        The ``.npz`` file.
    """
    npz, js = result_paths(path)
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    data = buf.getvalue()
    atomic_write(npz, lambda fh: fh.write(data))
    doc = {"kind": kind, "format_version": FORMAT_VERSION, "cobot_design": __version__, **meta}
    atomic_write_text(js, json.dumps(doc, indent=2, sort_keys=True) + "\n")
    return npz


def load_result_files(
    path: str | os.PathLike[str], kind: str
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a result written by :func:`save_result` and check its kind.

    Parameters
    ----------
    path : path-like
        Base name of the two files (see :func:`result_paths`).
    kind : str
        The result type expected.

    Returns
    -------
    meta : dict of str to Any
        The metadata.
    arrays : dict of str to numpy.ndarray
        The numeric data.

    Raises
    ------
    ValueError
        Missing file, another kind of result or an unknown format version.
    """
    npz, js = result_paths(path)
    for f in (npz, js):
        if not f.is_file():
            raise ValueError(f"{f}: no such file (a saved result is a .npz and a .json pair)")
    try:
        meta = json.loads(js.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{js}: not valid JSON: {exc}") from None
    if meta.get("kind") != kind:
        raise ValueError(f"{js}: holds a {meta.get('kind')!r}, expected a {kind!r}")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{js}: format version {meta.get('format_version')!r} is not {FORMAT_VERSION}"
        )
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return meta, arrays


class SavedResult:
    """Mixin giving a result type :meth:`save` and :meth:`load` (see the module notes).

    A subclass says what to store with ``_files() -> (meta, arrays)`` and how to rebuild
    itself with the class method ``_from_files(meta, arrays)``; the kind written to the
    ``.json`` and checked on loading is the class name.
    """

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        raise NotImplementedError

    @classmethod
    def _from_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> Self:
        raise NotImplementedError

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Save as ``path.npz`` (arrays) + ``path.json`` (metadata), atomically.

        Parameters
        ----------
        path : path-like
            Base name of the two files; a ``.npz`` or ``.json`` suffix is dropped.

        Returns
        -------
        pathlib.Path
            The ``.npz`` file.
        """
        meta, arrays = self._files()
        return save_result(path, type(self).__name__, meta, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Self:
        """Load a result written by :meth:`save`.

        Parameters
        ----------
        path : path-like
            Base name of the two files, as given to :meth:`save`.

        Returns
        -------
        Self
            The saved result, its arrays read-only.

        Raises
        ------
        ValueError
            Missing file, another kind of result or an unknown format version.
        """
        meta, arrays = load_result_files(path, cls.__name__)
        return cls._from_files(meta, arrays)
