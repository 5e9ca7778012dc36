"""Atomic file writing shared by every layer that saves results."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

__all__ = ["atomic_write", "atomic_write_text"]


def atomic_write(path: str | os.PathLike[str], writer: Callable[[IO[bytes]], None]) -> Path:
    """Write a file atomically: ``writer`` fills a temporary file, then it is renamed.

    A crash or an exception part-way leaves any previous file at ``path`` untouched.

    Parameters
    ----------
    path : path-like
        Destination file; its folder is created if needed.
    writer : callable
        Called with a binary file object open for writing.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write`).

    Parameters
    ----------
    path : path-like
        Destination file; its folder is created if needed.
    text : str
        The file's content.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    data = text.encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(data))
