"""The on-disk cache: a private folder, verified files (compiled loops, model Functions).

A compiled library is native code that the process executes when it loads it, and a
serialized CasADi Function becomes the model the process computes with, so the cache
trusts nothing it did not build itself, in a folder only this user can write. The
compiled loop (:mod:`cobot_design.simulation._compile`, through
:mod:`cobot_design.simulation._cache`) and the model's Functions
(:mod:`cobot_design.codegen._function_cache`) share the folder and these rules, as does
the velocity filter's discretisation (:mod:`cobot_design.simulation._zoh_cache`); below,
"library" is any cached file:

Folder
    ``$COBOT_DESIGN_CACHE`` if set, else ``$XDG_CACHE_HOME/cobot_design``, else
    ``~/.cache/cobot_design``. A relative ``$COBOT_DESIGN_CACHE`` (it would depend on
    the working directory) is refused; a relative ``$XDG_CACHE_HOME`` is ignored, as
    the XDG specification asks. The folder must be a directory owned by the user and
    not writable by group or others (a shared ``/tmp`` itself is refused), and its
    parent must be owned by the user or by root and not writable by group or others
    unless sticky (``/tmp/<private folder>`` is fine). Missing folders are created one
    level at a time with mode 0700 whatever the umask, and checked again after
    creation; a folder that fails is not used (see Fallback).
Libraries
    Built in a ``tmp*`` folder inside the cache folder (mode 0700), then renamed into
    place with :func:`os.replace`: first the digest record ``<library>.sha256``
    (``sha256sum`` format, mode 0600), then the library (mode 0700). A per-library
    lock (``<library>.lock``, :func:`fcntl.flock`) serialises builders, in threads
    and in processes, so the second one waits and loads the first one's library.
Verification
    Before a library is loaded, it and its record must be regular files owned by the
    user and not writable by group or others, the library must be 1 byte to
    :data:`MAX_LIBRARY_BYTES` long, and its SHA-256 must equal the recorded one.
    Anything else (a planted library without a record, a truncated, empty or garbage
    file, a record that does not match) is not loaded: it is rebuilt, with a
    :class:`RuntimeWarning` naming the file and the reason.
Fallback
    When the folder is refused or cannot be written, the library is built in a
    private temporary folder (:func:`tempfile.mkdtemp`, mode 0700) used for the rest of
    the process and removed at exit, with a :class:`RuntimeWarning` saying why.
Clean-up
    A build removes its ``tmp*`` folder on any exception, including
    :class:`KeyboardInterrupt`. A process killed outright (``SIGKILL``) cannot, so
    every build first removes ``tmp*`` folders older than :data:`STALE_BUILD_S`.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import shutil
import stat
import tempfile
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

try:  # POSIX; elsewhere builders are not serialised (the verification still holds)
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]  # no module off POSIX: locks are skipped

__all__ = [
    "CacheRefused",
    "MAX_LIBRARY_BYTES",
    "read_verified",
    "STALE_BUILD_S",
    "build_folder",
    "build_lock",
    "cache_dir",
    "cached_value",
    "open_cache_dir",
    "private_dir",
    "publish",
    "record_path",
    "remove_stale_builds",
    "store_file",
    "verify",
]

#: Largest library accepted from the cache, bytes.
MAX_LIBRARY_BYTES = 1 << 30
#: Age after which a ``tmp*`` build folder in the cache is removed as abandoned, s.
STALE_BUILD_S = 3600.0
_MAX_RECORD_BYTES = 4096
_RECORD_SUFFIX = ".sha256"


class CacheRefused(Exception):
    """The cache folder or a cached file fails the policy; the message says why."""


def _uid() -> int | None:
    return os.geteuid() if hasattr(os, "geteuid") else None


def cache_dir() -> Path:
    """Folder of the compiled-function cache (not checked or created here).

    Returns
    -------
    pathlib.Path
        ``$COBOT_DESIGN_CACHE`` if set, else ``$XDG_CACHE_HOME/cobot_design`` if
        ``$XDG_CACHE_HOME`` is absolute, else ``~/.cache/cobot_design``. It may not
        exist yet, and it may be relative (then :func:`open_cache_dir` refuses it).
    """
    env = os.environ.get("COBOT_DESIGN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    if not base or not os.path.isabs(base):
        base = os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cobot_design"


def _check_folder(path: Path, st: os.stat_result) -> None:
    """The cache folder itself: a directory of ours, not writable by group or others."""
    if not stat.S_ISDIR(st.st_mode):
        raise CacheRefused(f"{path} is not a folder")
    uid = _uid()
    if uid is not None and st.st_uid != uid:
        raise CacheRefused(f"{path} is owned by uid {st.st_uid}, not by this user ({uid})")
    if st.st_mode & 0o022:
        raise CacheRefused(
            f"{path} is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
        )


def _check_parent(path: Path) -> None:
    """A folder above the cache: ours or root's, not writable by others unless sticky."""
    st = os.stat(path)
    if not stat.S_ISDIR(st.st_mode):
        raise CacheRefused(f"{path} is not a folder")
    uid = _uid()
    if uid is not None and st.st_uid not in (uid, 0):
        raise CacheRefused(f"{path} is owned by uid {st.st_uid}, not by this user or root")
    if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
        raise CacheRefused(
            f"{path} is writable by group or others and not sticky "
            f"(mode {stat.S_IMODE(st.st_mode):04o})"
        )


def open_cache_dir(path: Path | None = None) -> Path:
    """Check the cache folder against the policy, creating it (mode 0700) if missing.

    Parameters
    ----------
    path : pathlib.Path or None
        The folder; default :func:`cache_dir`.

    Returns
    -------
    pathlib.Path
        The folder, absolute, existing and private.

    Raises
    ------
    CacheRefused
        The path is relative, is not a folder, or it or its parent fails the ownership
        and permission checks (module docstring).
    OSError
        A folder cannot be created.
    """
    path = cache_dir() if path is None else Path(path)
    if not path.is_absolute():
        raise CacheRefused(f"{str(path)!r} is a relative path")
    path = Path(os.path.normpath(path))
    missing: list[Path] = []
    p = path
    while not os.path.lexists(p):
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    _check_parent(path.parent if not missing else missing[-1].parent)
    for folder in reversed(missing):
        try:
            os.mkdir(folder, 0o700)
        except FileExistsError:
            pass  # made meanwhile, by us or another user: the checks below decide
        else:
            os.chmod(folder, 0o700)  # the umask may have removed owner bits
        _check_folder(folder, os.lstat(folder))
    _check_folder(path, os.stat(path))
    return path


_PRIVATE: list[Path] = []
_PRIVATE_LOCK = threading.Lock()


def private_dir(store: list[Path] | None = None) -> Path:
    """A private temporary folder (mode 0700) for this process, removed at exit.

    Parameters
    ----------
    store : list of pathlib.Path or None
        Where the folder is remembered (empty until the first call); default this
        module's, so every caller shares one folder.

    Returns
    -------
    pathlib.Path
        The same folder on every call with the same ``store``.

    Raises
    ------
    OSError
        No temporary folder can be created.
    """
    folders = _PRIVATE if store is None else store
    with _PRIVATE_LOCK:
        if not folders:
            folder = Path(tempfile.mkdtemp(prefix="cobot_design-"))
            atexit.register(shutil.rmtree, folder, True)
            folders.append(folder)
        return folders[0]


def record_path(library: Path) -> Path:
    """The digest record of ``library``: ``<library>.sha256``.

    Parameters
    ----------
    library : pathlib.Path

    Returns
    -------
    pathlib.Path
    """
    return library.with_name(library.name + _RECORD_SUFFIX)


def _read_private(path: Path, limit: int, what: str) -> bytes:
    """Read a regular file of ours that nobody else can write, at most ``limit`` bytes."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise CacheRefused(f"no {what}") from None
    except OSError as exc:
        raise CacheRefused(f"cannot open the {what} ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fd)
        uid = _uid()
        if not stat.S_ISREG(st.st_mode):
            raise CacheRefused(f"the {what} is not a regular file")
        if uid is not None and st.st_uid != uid:
            raise CacheRefused(f"the {what} is owned by uid {st.st_uid}, not {uid}")
        if st.st_mode & 0o022:
            raise CacheRefused(
                f"the {what} is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
            )
        if not 0 < st.st_size <= limit:
            raise CacheRefused(f"the {what} is {st.st_size} bytes (expected 1 to {limit})")
        data = fh.read(limit + 1)
    if len(data) != st.st_size:
        raise CacheRefused(f"the {what} changed while it was read")
    return data


def read_verified(library: Path, limit: int | None = None, what: str = "library") -> bytes:
    """Read a cached file after checking it and its digest record.

    Parameters
    ----------
    library : pathlib.Path
        The cached file.
    limit : int or None
        Largest size accepted, bytes; default :data:`MAX_LIBRARY_BYTES`.
    what : str
        What the file is, for the messages (``"no library"``).

    Returns
    -------
    bytes
        The file's contents, as checked against the record (read once: what is
        returned is what was verified).

    Raises
    ------
    CacheRefused
        The file must not be used; the message says why (``"no <what>"`` when it
        simply does not exist).
    """
    record = _read_private(record_path(library), _MAX_RECORD_BYTES, "digest record")
    try:
        expected, name = record.decode("ascii").split()
    except (UnicodeDecodeError, ValueError):
        raise CacheRefused("the digest record is malformed") from None
    if name != library.name or len(expected) != 64:
        raise CacheRefused("the digest record is malformed")
    data = _read_private(library, MAX_LIBRARY_BYTES if limit is None else limit, what)
    if hashlib.sha256(data).hexdigest() != expected:
        raise CacheRefused("digest mismatch (planted or corrupt)")
    return data


def verify(library: Path, limit: int | None = None) -> None:
    """Check a cached library and its digest record before it is loaded.

    Parameters
    ----------
    library : pathlib.Path
    limit : int or None
        Largest library accepted, bytes; default :data:`MAX_LIBRARY_BYTES`.

    Raises
    ------
    CacheRefused
        The library must not be loaded; the message says why (``"no library"`` when it
        simply does not exist).
    """
    read_verified(library, limit)


def publish(built: Path, library: Path, mode: int = 0o700) -> None:
    """Move a freshly built library into place with its digest record.

    Parameters
    ----------
    built : pathlib.Path
        The library in a build folder on the same file system as ``library``.
    library : pathlib.Path
        Its place in the cache.
    mode : int
        Its permissions: 0700 for a library, 0600 for data.
    """
    digest = hashlib.sha256(built.read_bytes()).hexdigest()
    rec = built.with_name(built.name + _RECORD_SUFFIX)
    fd = os.open(rec, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(f"{digest}  {library.name}\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.chmod(rec, 0o600)
    os.chmod(built, mode)
    os.replace(rec, record_path(library))  # the record first: a library never lacks it
    os.replace(built, library)


@contextlib.contextmanager
def build_lock(library: Path) -> Iterator[None]:
    """Hold the builders' lock of ``library`` (``<library>.lock``) for the block.

    Parameters
    ----------
    library : pathlib.Path

    Yields
    ------
    None
    """
    if fcntl is None:  # pragma: no cover
        yield
        return
    lock = library.with_name(library.name + ".lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


@contextlib.contextmanager
def build_folder(folder: Path) -> Iterator[Path]:
    """A ``tmp*`` folder (mode 0700) inside ``folder``, removed on exit, whatever happens.

    Parameters
    ----------
    folder : pathlib.Path
        The cache folder.

    Yields
    ------
    pathlib.Path
    """
    tmp = Path(tempfile.mkdtemp(prefix="tmp", dir=folder))
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def remove_stale_builds(folder: Path, age: float = STALE_BUILD_S) -> list[Path]:
    """Remove ``tmp*`` build folders of ours older than ``age`` seconds.

    Parameters
    ----------
    folder : pathlib.Path
        The cache folder.
    age : float
        Minimum age (modification time), s.

    Returns
    -------
    list of pathlib.Path
        The folders removed.
    """
    now, uid, gone = time.time(), _uid(), []
    for entry in folder.glob("tmp*"):
        try:
            st = entry.lstat()
        except OSError:
            continue
        if (
            stat.S_ISDIR(st.st_mode)
            and (uid is None or st.st_uid == uid)
            and now - st.st_mtime > age
        ):
            shutil.rmtree(entry, ignore_errors=True)
            gone.append(entry)
    return gone


def store_file(folder: Path, path: Path, data: bytes) -> None:
    """Write ``data`` as the verified file ``path`` (mode 0600): built, then published.

    Parameters
    ----------
    folder : pathlib.Path
        The cache folder.
    path : pathlib.Path
        The file, in ``folder``.
    data : bytes
    """
    remove_stale_builds(folder)
    with build_folder(folder) as tmp:
        built = tmp / path.name
        fd = os.open(built, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        publish(built, path, mode=0o600)


_T = TypeVar("_T")


def cached_value(
    name: str,
    build: Callable[[], _T],
    encode: Callable[[_T], bytes],
    decode: Callable[[bytes], _T],
    *,
    limit: int,
    what: str,
    label: str,
    again: str,
    stacklevel: int = 2,
) -> _T:
    """A value kept in the cache folder as the verified file ``name`` (module notes).

    Under the file's builders' lock: the file read, verified and decoded if it is there,
    else ``build()``, stored (a full disk or a read-only folder only skips the store)
    and returned. Without a usable folder, ``build()`` for this process only.

    Parameters
    ----------
    name : str
        The file's name in the cache folder (its key).
    build : callable
        Computes the value; called only when no verified, decodable file exists.
    encode, decode : callable
        The value to the file's bytes and back; ``decode`` raises ValueError for bytes
        that are not this key's value.
    limit : int
        Largest file read, bytes.
    what : str
        The file's kind, in :func:`read_verified`'s reasons (``"model-function file"``).
    label : str
        The value's kind, in the warning (``"model functions"``).
    again : str
        What a refusal leads to, in the warning (``"deriving them again"``).
    stacklevel : int
        Of the warning, counted from the caller of this function.

    Returns
    -------
    object
        The value.

    Warns
    -----
    RuntimeWarning
        A file there was refused (planted, corrupt, not ours, or not decodable), naming
        it and the reason; the value is computed again.
    """
    try:
        folder = open_cache_dir()
        path = folder / name
        lock = contextlib.ExitStack()
        lock.enter_context(build_lock(path))
    except (CacheRefused, OSError):
        return build()  # no usable folder: for this process only
    with lock:  # one builder per key; the others wait and read its file
        why: Exception | None = None
        try:
            return decode(read_verified(path, limit, what))
        except CacheRefused as exc:
            if os.path.lexists(path) or os.path.lexists(record_path(path)):
                why = exc
        except ValueError as exc:
            why = exc
        if why is not None:
            warnings.warn(
                f"refused cached {label} {path}: {why}; {again}",
                RuntimeWarning,
                stacklevel=stacklevel + 1,
            )
        value = build()
        with contextlib.suppress(OSError):  # full disk, read-only folder: keep going
            store_file(folder, path, encode(value))
        return value
