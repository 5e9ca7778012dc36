"""Output folders of the commands: checked before the work, filled all at once at the end.

A command that writes several files does its work into a staging folder
``OUT/INCOMPLETE-<command>-XXXXXXXX`` (visible, named so nobody mistakes it for a result)
created before the work starts, which also proves that ``OUT`` is writable. On success
the files are moved into ``OUT`` one ``os.replace`` each (with ``SIGINT`` and ``SIGTERM``
held back until the last file is in place, and a marker file ``OUT/INCOMPLETE`` present
while they move) and the staging folder is removed; on an error or an interrupt the
staging folder is removed and ``OUT`` keeps its previous content untouched. Only a hard
kill (``SIGKILL``, power loss) can leave a staging folder behind (or, during the moves,
the marker), and its name says what it is; the next command into the folder removes
such a folder when it takes the folder's lock.

Nothing is written through a symbolic link planted in ``OUT``: the marker is created
with ``O_EXCL | O_NOFOLLOW`` and a marker path that is a link is refused before the
work starts; files move in with ``os.replace``, which replaces a link, never its target.
Before the first move every destination is checked: one that is a folder, or a folder on
the way that is a link or a file, is refused and ``OUT`` keeps its previous content.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._io import atomic_write, read_text_file

__all__ = ["CLIError", "OutputDir", "check_output_file", "output_lock", "MARKER", "LOCK"]

#: Name of the marker file present in an output folder while files move into it.
MARKER = "INCOMPLETE"
#: Name of the lock file of an output folder while a command works on it.
LOCK = ".cobot-design.lock"
_LOCKS: dict[str, int] = {}  # folders this process holds, with their nesting depth


class CLIError(ValueError):
    """Bad command-line input: the CLI prints the message as one line and exits 2."""


def _describe(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(folder: Path, option: str, target: Path) -> None:
    """Create and remove a file in ``folder`` (``os.access`` is wrong for root, NFS, ACLs)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix="cobot-design-probe-", dir=folder)
    except OSError as exc:
        raise CLIError(
            f"{option} {str(target)!r}: cannot write into {str(folder)!r}: {_describe(exc)}"
        ) from None
    os.close(fd)
    os.unlink(tmp)


def check_output_file(path: str | os.PathLike[str], option: str) -> Path:
    """Check that ``path`` can be written as a file, before any work is done.

    Parameters
    ----------
    path : path-like
        The file a command will write (its folders may not exist yet).
    option : str
        The option that named it, for the message (e.g. ``"--json"``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    CLIError
        ``path`` is an existing folder, one of its parents is a file, or the nearest
        existing folder is not writable.
    """
    p = Path(path)
    if str(path) == "" or p.is_dir():
        raise CLIError(f"{option} {str(path)!r} is a folder; give a file name")
    if p.exists() and not p.is_file():
        raise CLIError(f"{option} {str(path)!r} exists and is not a regular file")
    base = _nearest_existing(p.parent if p.parent != Path("") else Path("."))
    if not base.is_dir():
        raise CLIError(f"{option} {str(path)!r}: {str(base)!r} is a file, not a folder")
    _probe_writable(base, option, p)
    return p


def _move(src: Path, dst: Path) -> None:
    """Move one file into place atomically (a copy and a rename across file systems)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.replace(src, dst)
    except OSError as exc:
        if exc.errno != errno.EXDEV:
            raise
        with open(src, "rb") as fh:
            atomic_write(dst, lambda out: shutil.copyfileobj(fh, out))
        src.unlink()


#: Signals deferred while the files move (``SIGTERM`` raises in the CLI: cli.main).
_HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Defer ``SIGINT`` and ``SIGTERM`` (re-raised after the block) while the files move.

    A Python-level handler, not a signal mask: Python runs handlers in the main thread
    whichever thread the kernel delivers the signal to.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    old = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in _HELD}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        for signum in dict.fromkeys(pending):  # each once, in the order they came
            signal.raise_signal(signum)


def _write_marker(marker: Path, text: str) -> None:
    """Create the marker file, never through a symbolic link (``O_EXCL | O_NOFOLLOW``)."""
    if marker.is_symlink():
        raise CLIError(f"{str(marker)!r} is a symbolic link; refusing to write through it")
    with contextlib.suppress(FileNotFoundError):
        marker.unlink()  # a marker left by a hard-killed run: a regular file
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    fd = os.open(marker, flags, 0o644)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _remove_stale_stages(folder: Path) -> None:
    """Remove the staging folders a hard-killed command left in ``folder``.

    Called when a command takes the folder's lock: no other command then works in it,
    so every ``INCOMPLETE-<command>-*`` folder is a dead run's (a ``SIGKILL`` between
    the staging and the moves; found by ``benchmarks/soak_tune.py``). Only real folders
    of that name are removed, never through a symbolic link; the ``INCOMPLETE`` marker
    file is kept (it says the folder may mix two runs until a command completes).
    """
    with contextlib.suppress(OSError):
        for p in folder.iterdir():
            if p.name.startswith(f"{MARKER}-") and p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)


@contextlib.contextmanager
def output_lock(
    folder: str | os.PathLike[str], command: str, option: str = "--out"
) -> Iterator[None]:
    """Hold ``folder`` for one command: a second command into it is refused, naming this one.

    The lock is a file ``folder/.cobot-design.lock`` (created with ``O_EXCL |
    O_NOFOLLOW``) holding this process's id and command; a lock left by a process that
    no longer runs (a hard kill) is taken over. Nested use in one process is allowed.
    ``folder`` is created if needed, and removed again at the end if it was created here
    and is left empty.

    Parameters
    ----------
    folder : path-like
        The output folder.
    command : str
        The command's name (written into the lock, named to a second command).
    option : str
        The option naming the folder, for messages.

    Yields
    ------
    None
        While the folder is held.

    Raises
    ------
    CLIError
        Another running command holds the folder, or the lock is a symbolic link.
    """
    if os.fspath(folder) == "":
        raise CLIError(f"{option} must not be empty")
    folder = Path(folder)
    key = str(folder.resolve())
    if key in _LOCKS:
        _LOCKS[key] += 1
        try:
            yield
        finally:
            _LOCKS[key] -= 1
        return
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    for _ in range(2):
        try:
            fd = os.open(lock, flags, 0o644)
            break
        except FileExistsError:
            if lock.is_symlink():
                raise CLIError(
                    f"{option} {str(folder)!r}: {str(lock)!r} is a symbolic link; refusing "
                    f"to write through it (remove it)"
                ) from None
            if lock.is_dir():  # was "cannot write: Is a directory", naming no lock
                raise CLIError(
                    f"{option} {str(folder)!r}: {str(lock)!r} is a folder (remove it)"
                ) from None
            try:  # a regular file of a line: a FIFO planted as the lock blocked forever
                pid_text, _, other = read_text_file(lock, "lock", 4096).partition(" ")
                pid = int(pid_text)
            except (OSError, ValueError):
                pid, other = -1, "?"
            if pid > 0 and pid != os.getpid() and _alive(pid):
                raise CLIError(
                    f"{option} {str(folder)!r} is in use by cobot-design {other.strip()} "
                    f"(process {pid}); wait for it to end or choose another folder"
                ) from None
            lock.unlink(missing_ok=True)  # left by a run that no longer exists
    else:  # pragma: no cover - two takeovers raced
        raise CLIError(f"{option} {str(folder)!r}: its lock could not be taken; retry")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(f"{os.getpid()} {command}\n")
    _LOCKS[key] = 1
    _remove_stale_stages(folder)
    try:
        yield
    finally:
        del _LOCKS[key]
        lock.unlink(missing_ok=True)
        if created:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if left empty


class OutputDir:
    """The output folder of one command, staged (see the module docstring).

    Parameters
    ----------
    path : path-like
        The folder the user asked for (``--out``).
    command : str
        The command's name (part of the staging folder's name).
    option : str
        The option naming the folder, for messages.

    Examples
    --------
    ``with OutputDir(args.out, "simulate") as out: write(out.stage / "a.txt")``; after
    the block ``out.final(path)`` maps a staged path to where it ended up.
    """

    def __init__(self, path: str | os.PathLike[str], command: str, option: str = "--out"):
        if os.fspath(path) == "":  # Path("") is "." (the outputs went into the current folder)
            raise CLIError(f"{option} must not be empty")
        self.path = Path(path)
        self.command = command
        self.option = option
        self.stage: Path = Path()
        self._created: list[Path] = []
        self._lock: Any = contextlib.nullcontext()
        self._external: dict[Path, Path] = {}
        self.moved: list[Path] = []
        self._check()

    def _check(self) -> None:
        p, opt = self.path, self.option
        if p.exists() and not p.is_dir():
            raise CLIError(f"{opt} {str(p)!r} exists and is not a folder")
        base = _nearest_existing(p)
        if not base.is_dir():
            raise CLIError(f"{opt} {str(p)!r} cannot be created: {str(base)!r} is a file")
        marker = p / MARKER
        if marker.is_symlink():
            raise CLIError(
                f"{opt} {str(p)!r}: {str(marker)!r} is a symbolic link; refusing to write "
                f"through it (remove it)"
            )
        if marker.is_dir():  # refused now, not after the work (the marker cannot be made)
            raise CLIError(f"{opt} {str(p)!r}: {str(marker)!r} is a folder (remove it)")
        _probe_writable(base, opt, p)

    def __enter__(self) -> OutputDir:
        missing = []
        p = self.path
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._created = missing  # deepest first: removed in this order if left empty
            self._lock = output_lock(self.path, self.command, self.option)
            self._lock.__enter__()  # a second command into this folder is refused
            self.stage = Path(
                tempfile.mkdtemp(prefix=f"INCOMPLETE-{self.command}-", dir=self.path)
            )
        except OSError as exc:
            self._lock.__exit__(None, None, None)
            self._remove_created()
            raise CLIError(
                f"{self.option} {str(self.path)!r}: cannot write: {_describe(exc)}"
            ) from None
        except CLIError:  # the folder is another command's
            self._remove_created()
            raise
        return self

    def file(self, path: str | os.PathLike[str]) -> Path:
        """Where to write the final file ``path`` during the work (inside the stage).

        Parameters
        ----------
        path : path-like
            A final file, inside or outside the output folder (e.g. ``--json``).

        Returns
        -------
        pathlib.Path
            Its staging location, moved to ``path`` on success.
        """
        p = Path(path)
        try:
            rel = p.resolve().relative_to(self.path.resolve())
        except ValueError:
            staged = self.stage / f"EXTERNAL-{len(self._external)}-{p.name}"
            self._external[staged] = p
            return staged
        return self.stage / rel

    def final(self, staged: str | os.PathLike[str]) -> Path:
        """The final location of a staged file.

        Parameters
        ----------
        staged : path-like
            A path inside :attr:`stage`.

        Returns
        -------
        pathlib.Path
        """
        staged = Path(staged)
        if staged in self._external:
            return self._external[staged]
        return self.path / staged.relative_to(self.stage)

    def _check_destinations(self, files: list[Path]) -> None:
        """Refuse, before the first move, a destination no move could fill.

        A folder where a file goes (``os.replace`` fails on it: the moves stopped
        part-way, the marker and a mix of two runs left), or a folder on the way inside
        ``OUT`` that is a symbolic link or a file (the move would write through the link,
        outside ``OUT``).
        """
        for f in files:
            dst = self.final(f)
            if dst.is_dir() and not dst.is_symlink():
                raise CLIError(
                    f"{self.option} {str(self.path)!r}: cannot write {str(dst)!r}: it is a "
                    f"folder; the folder keeps its previous outputs"
                )
            if f in self._external:
                continue
            for part in reversed(dst.relative_to(self.path).parents[:-1]):
                p = self.path / part
                if p.is_symlink() or (p.exists() and not p.is_dir()):
                    raise CLIError(
                        f"{self.option} {str(self.path)!r}: cannot write {str(dst)!r}: "
                        f"{str(p)!r} is a symbolic link or a file; the folder keeps its "
                        f"previous outputs"
                    )

    def _commit(self) -> None:
        files = sorted(f for f in self.stage.rglob("*") if f.is_file() or f.is_symlink())
        files = [f for f in files if not (f.name.startswith(".") and f.name.endswith(".tmp"))]
        self._check_destinations(files)
        marker = self.path / MARKER
        with _signals_held():
            _write_marker(
                marker,
                f"cobot-design {self.command} stopped while moving its files into this "
                "folder: they may mix two runs. Run the command again.\n",
            )
            for f in files:
                dst = self.final(f)
                _move(f, dst)
                self.moved.append(dst)
            marker.unlink()
            shutil.rmtree(self.stage, ignore_errors=True)

    def _remove_created(self) -> None:
        for d in self._created:
            with contextlib.suppress(OSError):
                d.rmdir()  # only if empty

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                try:
                    self._commit()
                except CLIError:
                    shutil.rmtree(self.stage, ignore_errors=True)
                    raise
                except OSError as err:
                    shutil.rmtree(self.stage, ignore_errors=True)
                    name = err.filename or self.path
                    raise CLIError(
                        f"{self.option} {str(self.path)!r}: cannot write "
                        f"{str(name)!r}: {_describe(err)}"
                    ) from None
                except BaseException:  # a signal before the moves (they hold signals)
                    shutil.rmtree(self.stage, ignore_errors=True)
                    raise
                return
            shutil.rmtree(self.stage, ignore_errors=True)
        finally:
            self._lock.__exit__(None, None, None)
        self._remove_created()
        if isinstance(exc, OSError):
            failed = self._staged_write_failed(exc)
            if failed is not None:
                raise failed from None

    def _staged_write_failed(self, exc: OSError) -> CLIError | None:
        """A staged file could not be written (a full disk): one line naming the file.

        The :class:`CLIError` names the final file (not its staging copy) and says that
        the folder keeps its previous outputs; ``None`` for an error outside the stage.
        """
        try:
            staged = Path(exc.filename)
            staged.relative_to(self.stage)
        except (TypeError, ValueError):
            return None
        return CLIError(
            f"{self.option} {str(self.path)!r}: cannot write {str(self.final(staged))!r}: "
            f"{_describe(exc)}; the folder keeps its previous outputs"
        )
