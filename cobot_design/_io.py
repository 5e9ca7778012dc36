"""Atomic file writing, and guarded reading of small input files, shared by every layer."""

from __future__ import annotations

import os
import re
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

__all__ = [
    "atomic_write",
    "atomic_write_text",
    "read_text_file",
    "read_json_file",
    "read_toml_file",
    "parse_toml",
    "new_file_mode",
]


def _umask() -> int:
    """The process's umask, read without changing it where the OS allows (Linux)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (not thread-safe, but brief)
    os.umask(mask)
    return mask


def new_file_mode() -> int:
    """Permissions of a newly created ordinary file: ``0o666 & ~umask``.

    :func:`tempfile.mkstemp` creates its file 0600 whatever the umask; files the user
    asked for get the mode ``open()`` would have given them.

    Returns
    -------
    int
        The mode bits, e.g. ``0o644`` under the usual umask ``022``.
    """
    return 0o666 & ~_umask()


def atomic_write(path: str | os.PathLike[str], writer: Callable[[IO[bytes]], object]) -> Path:
    """Write a file atomically: ``writer`` fills a temporary file, then it is renamed.

    A crash or an exception part-way leaves any previous file at ``path`` untouched.
    The file gets ordinary permissions, ``0o666 & ~umask`` (:func:`new_file_mode`). An
    ``OSError`` of the write that names no file (a full disk, ``EFBIG`` beyond
    ``RLIMIT_FSIZE``: "File too large") is raised again naming ``path``.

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
        os.fchmod(fd, new_file_mode())
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is None and exc.errno is not None:  # write() names no file
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
        raise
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


def read_text_file(path: str | os.PathLike[str], what: str, max_bytes: int) -> str:
    """Read a small regular UTF-8 text file, refusing anything else before reading it.

    The file is opened without blocking and checked with ``fstat`` on the open
    descriptor (no race with a file swapped in between): a FIFO, a device such as
    ``/dev/zero``, a socket or a folder is refused, and at most ``max_bytes + 1`` bytes
    are read.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for the messages (``"parameter file"``).
    max_bytes : int
        Largest accepted size, bytes.

    Returns
    -------
    str
        The decoded text (a leading UTF-8 byte order mark dropped).

    Raises
    ------
    ValueError
        Missing, not a regular file, larger than ``max_bytes``, unreadable or not UTF-8,
        naming the file.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise ValueError(f"{what} {str(path)!r} does not exist") from None
    except OSError as exc:
        raise ValueError(f"{what} {str(path)!r} cannot be opened: {exc.strerror}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a folder" if stat.S_ISDIR(mode) else "not a regular file"
        raise ValueError(f"{what} {str(path)!r} is {kind}")
    size = os.fstat(fd).st_size
    with os.fdopen(fd, "rb") as fh:
        try:  # read() preallocates its argument: ask for no more than the file holds
            data = fh.read(min(size, max_bytes) + 1)
        except OSError as exc:
            raise ValueError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None
    if len(data) > max_bytes:
        raise ValueError(f"{what} {str(path)!r} is larger than {max_bytes} bytes")
    try:  # utf-8-sig: a leading byte order mark (Excel's "CSV UTF-8") is not text
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: "
            f"{data[exc.start : exc.start + 1]!r})"
        ) from None


#: Deepest nesting of arrays and objects a JSON file may have (the toolbox's own files
#: nest a few levels; deeper is refused before the parser, which recurses, is called).
MAX_JSON_DEPTH = 100

_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def _json_depth(text: str) -> int:
    """Deepest nesting of ``[``/``{`` outside strings (a linear scan, no recursion)."""
    depth = deepest = 0
    for ch in _JSON_STRING.sub('""', text):
        if ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def read_json_file(path: str | os.PathLike[str], what: str, max_bytes: int) -> Any:
    """Read and parse a small JSON file with :func:`read_text_file`'s limits.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for the messages (``"gains file"``).
    max_bytes : int
        Largest accepted size, bytes.

    Returns
    -------
    Any
        The parsed document.

    Raises
    ------
    ValueError
        Any refusal of :func:`read_text_file`, invalid JSON, nesting too deep for the
        parser, or an integer too long to read, naming the file.
    """
    import json

    text = read_text_file(path, what, max_bytes)
    if _json_depth(text) > MAX_JSON_DEPTH:  # refused before the parser recurses
        raise ValueError(
            f"{what} {str(path)!r} is not valid JSON: nested too deeply (more than "
            f"{MAX_JSON_DEPTH} levels)"
        )
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{what} {str(path)!r} is not valid JSON: {exc}") from None
    except RecursionError:
        raise ValueError(f"{what} {str(path)!r} is not valid JSON: nested too deeply") from None
    except ValueError as exc:  # an integer beyond Python's digit limit
        raise ValueError(f"{what} {str(path)!r} is not valid JSON: {exc}") from None


def read_toml_file(path: str | os.PathLike[str], what: str, max_bytes: int) -> dict[str, Any]:
    """Read and parse a small TOML file with :func:`read_text_file`'s limits.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is, for the messages (``"tuning config"``).
    max_bytes : int
        Largest accepted size, bytes.

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ValueError
        Any refusal of :func:`read_text_file`, invalid TOML or nesting too deep for the
        parser, naming the file.
    """
    text = read_text_file(path, what, max_bytes)
    return parse_toml(text, f"{what} {str(path)!r}")


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML ``text``; every parser failure is one ``ValueError`` naming ``source``.

    ``tomllib`` recurses on nested arrays (5000 levels: ``RecursionError``) and reads
    integers of any length (5000 digits: a ``ValueError`` about
    ``sys.set_int_max_str_digits`` that names no file); both are refused here.

    Parameters
    ----------
    text : str
        The TOML document.
    source : str
        What and where it is, for the messages (``"settings file 'a.toml'"``).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ValueError
        ``"<source>: not valid TOML: ..."``.
    """
    import tomllib

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ValueError(f"{source}: not valid TOML: nested too deeply") from None
    except ValueError as exc:  # an integer beyond Python's digit limit
        raise ValueError(f"{source}: not valid TOML: {exc}") from None
