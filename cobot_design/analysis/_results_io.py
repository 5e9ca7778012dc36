"""Saving and loading analysis results: arrays in ``.npz``, metadata in ``.json``.

A result saved as ``name`` is two files side by side: ``name.npz`` (numpy arrays) and
``name.json`` (human-readable metadata: the result kind, a format version, the
parameters as TOML text, settings), replaced together and sharing a run id; loading
checks the pair, sizes and dtypes before reading an array (:mod:`cobot_design._pairs`),
then each result type checks its arrays' shapes against each other and the metadata,
and that the entries its physics needs are finite (``_check_files``). Format version 2
(this one) added the run id; version 1 files are refused (save them again).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Self

import numpy as np

from .._pairs import load_pair, save_pair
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

FORMAT_VERSION = 2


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
    """Write ``arrays`` to ``path.npz`` and ``meta`` to ``path.json``, replaced together.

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
    doc = {"kind": kind, "format_version": FORMAT_VERSION, "cobot_design": __version__, **meta}
    save_pair(npz, js, doc, arrays)
    return npz


def load_result_files(
    path: str | os.PathLike[str], kind: str, *, max_bytes: int | None = None
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a result written by :func:`save_result` and check its kind.

    Parameters
    ----------
    path : path-like
        Base name of the two files (see :func:`result_paths`).
    kind : str
        The result type expected.
    max_bytes : int, optional
        Largest total size of the arrays (:data:`cobot_design._pairs.MAX_RESULT_BYTES`).

    Returns
    -------
    meta : dict of str to Any
        The metadata.
    arrays : dict of str to numpy.ndarray
        The numeric data.

    Raises
    ------
    ValueError
        Missing file, another kind of result, an unknown format version, or a pair
        :func:`cobot_design._pairs.load_pair` refuses.
    """
    npz, js = result_paths(path)

    def check(meta: dict[str, Any]) -> None:
        if meta.get("kind") != kind:
            raise ValueError(f"{js}: holds a {meta.get('kind')!r}, expected a {kind!r}")
        if meta.get("format_version") != FORMAT_VERSION:
            raise ValueError(
                f"{js}: format version {meta.get('format_version')!r} is not {FORMAT_VERSION}"
                " (save the result again with this version)"
            )

    return load_pair(npz, js, max_bytes=max_bytes, check_meta=check)


class SavedResult:
    """Mixin giving a result type :meth:`save` and :meth:`load` (see the module notes).

    A subclass says what to store with ``_files() -> (meta, arrays)`` and how to rebuild
    itself with the class method ``_from_files(meta, arrays)``, and checks what it
    loads with ``_check_files(meta, arrays)`` (shapes, finiteness; raise ``ValueError``);
    the kind written to the ``.json`` and checked on loading is the class name.
    """

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        raise NotImplementedError

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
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
    def load(cls, path: str | os.PathLike[str], *, max_bytes: int | None = None) -> Self:
        """Load a result written by :meth:`save`.

        Parameters
        ----------
        path : path-like
            Base name of the two files, as given to :meth:`save`.
        max_bytes : int, optional
            Largest total size of the arrays, bytes
            (:data:`cobot_design._pairs.MAX_RESULT_BYTES` by default).

        Returns
        -------
        Self
            The saved result, its arrays read-only.

        Raises
        ------
        ValueError
            Missing file, another kind of result, an unknown format version, files of
            two different saves, a truncated archive, arrays too large, not numeric, of
            inconsistent shapes or non-finite where they must be finite, or malformed
            metadata: naming the file.
        """
        meta, arrays = load_result_files(path, cls.__name__, max_bytes=max_bytes)
        js = result_paths(path)[1]
        try:
            cls._check_files(meta, arrays)
            return cls._from_files(meta, arrays)
        except ValueError as exc:
            raise ValueError(f"{js}: {exc}") from None
        except (KeyError, TypeError, IndexError, AttributeError) as exc:
            raise ValueError(
                f"{js}: malformed {cls.__name__} ({type(exc).__name__}: {exc})"
            ) from None
