"""The on-disk cache of compiled loops: the rules of :mod:`cobot_design._cache`.

The folder policy, digest records, verification, atomic publication, builders' lock
and fallback are those of :mod:`cobot_design._cache` (shared with the model's cached
Functions, which sit below this layer); this module gives the compiled loop its own
size limit and private-folder memory, so that both can be changed here alone (tests do).
"""

from __future__ import annotations

from pathlib import Path

from .. import _cache as _base
from .._cache import (
    STALE_BUILD_S,
    CacheRefused,
    build_folder,
    build_lock,
    cache_dir,
    open_cache_dir,
    publish,
    record_path,
    remove_stale_builds,
)

__all__ = [
    "CacheRefused",
    "MAX_LIBRARY_BYTES",
    "STALE_BUILD_S",
    "build_folder",
    "build_lock",
    "cache_dir",
    "open_cache_dir",
    "private_dir",
    "publish",
    "record_path",
    "remove_stale_builds",
    "verify",
]

#: Largest library accepted from the cache, bytes.
MAX_LIBRARY_BYTES = _base.MAX_LIBRARY_BYTES
_PRIVATE: list[Path] = _base._PRIVATE  # the process's one private folder, shared


def verify(library: Path) -> None:
    """Check a cached library and its digest record before it is loaded.

    Parameters
    ----------
    library : pathlib.Path

    Raises
    ------
    CacheRefused
        The library must not be loaded; the message says why (``"no library"`` when it
        simply does not exist), see :func:`cobot_design._cache.read_verified`.
    """
    _base.verify(library, MAX_LIBRARY_BYTES)


def private_dir() -> Path:
    """A private temporary folder (mode 0700) for this process, removed at exit.

    Returns
    -------
    pathlib.Path
        The same folder on every call.

    Raises
    ------
    OSError
        No temporary folder can be created.
    """
    return _base.private_dir(_PRIVATE)
