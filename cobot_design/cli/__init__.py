"""Command line interface: ``cobot-design <command>``.

Each command lives in its own module of this package with a ``register(subparsers)``
function; :data:`_COMMANDS` lists them in the order ``--help`` shows them.

Failures end with one line on stderr and an exit code:

- 2, ``cobot-design <command>: error: ...``: bad input, naming the option, file or value
  (a bad option, a missing, unreadable or malformed input file, an output that cannot be
  written, a run too large for the memory limit, any ``ValueError`` of the library);
- 130, ``cobot-design <command>: interrupted``: Ctrl-C (``SIGINT``); 143 for ``SIGTERM``;
- 141, nothing printed: stdout was a pipe whose reader closed (``... | head``), as for
  a command killed by ``SIGPIPE``;
- 1, ``cobot-design <command>: internal error: ...``: an unexpected exception, which is a
  bug: rerun with ``--debug`` (or ``COBOT_DESIGN_DEBUG=1``) to see its traceback.

Output folders are checked before the work starts and filled only when it succeeds
(:mod:`cobot_design.cli._output`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from typing import NoReturn

from .._version import __version__

__all__ = ["main", "build_parser"]

_COMMANDS = [
    "derive",
    "export-c",
    "export-fmu",
    "manipulability",
    "simulate",
    "reproduce",
    "retune",
    "stability",
    "tune",
]

#: Environment variable that, set to a non-empty value other than ``0``, shows the
#: traceback of unexpected exceptions (same as ``--debug``).
DEBUG_ENV = "COBOT_DESIGN_DEBUG"


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage block) and exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


class _Terminated(BaseException):
    """Raised in the main thread by ``SIGTERM``, so outputs are cleaned up as on Ctrl-C."""


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every registered command.

    Returns
    -------
    argparse.ArgumentParser
        The ``cobot-design`` parser, one sub-command per module of this package.
    """
    parser = _Parser(
        prog="cobot-design",
        description="Design controllers for differential-gear (CVT) cobots.",
    )
    parser.add_argument("--version", action="version", version=f"cobot-design {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help=f"show the traceback of an unexpected error (also: {DEBUG_ENV}=1)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"{__name__}._{name.replace('-', '_')}").register(sub)
    for command in sub.choices.values():  # the error hint's "--debug" works after it too
        command.add_argument(
            "--debug",
            action="store_true",
            default=argparse.SUPPRESS,  # absent: keep the value given before the command
            help="show the traceback of an unexpected error",
        )
    return parser


@contextlib.contextmanager
def _one_line_warnings(head: str) -> Iterator[None]:
    """While the command runs, each warning shown is one stderr line ``head: warning: ...``.

    Python's own format adds the file, line number and source line of the library code
    that warned (two lines, naming nothing the user wrote); the filters are unchanged.
    """
    with warnings.catch_warnings():

        def show(message, category, filename, lineno, file=None, line=None):
            kind = "" if category is UserWarning else f" ({category.__name__})"
            print(f"{head}: warning{kind}: {_one_line(message)}", file=sys.stderr, flush=True)

        warnings.showwarning = show
        yield


#: The signals received while :func:`main` runs (``SIGINT``, ``SIGTERM``), in order.
_RECEIVED: list[int] = []


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While the command runs, ``SIGTERM`` raises :class:`_Terminated` (main thread only).

    ``SIGINT`` raises ``KeyboardInterrupt`` as before (unless it is ignored), and both
    are recorded in :data:`_RECEIVED`: a library may turn the exception into another
    (numpy's import makes a Ctrl-C in its C extension's import an ``ImportError``, "the
    numpy C-extensions failed"), and the command then still ends as interrupted.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _RECEIVED.clear()

    def on_term(signum, frame):
        _RECEIVED.append(signum)
        raise _Terminated()

    def on_int(signum, frame):
        _RECEIVED.append(signum)
        raise KeyboardInterrupt

    old_term = signal.signal(signal.SIGTERM, on_term)
    old_int = signal.getsignal(signal.SIGINT)
    if old_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, on_int)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old_term)
        if old_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, old_int)


#: What an interrupted command prints, by exit code (128 + the signal's number).
_INTERRUPTED = {130: "interrupted", 143: "terminated"}


def _signal_code(exc: KeyboardInterrupt | _Terminated) -> int:
    """130 for Ctrl-C's exception, 143 for ``SIGTERM``'s."""
    return 130 if isinstance(exc, KeyboardInterrupt) else 143


def _interrupted_code(exc: BaseException) -> int | None:
    """The exit code of an interrupted command, or None if ``exc`` is no signal's.

    130 (Ctrl-C) or 143 (``SIGTERM``): ``exc`` is the signal's exception, or a signal
    came while :func:`main` ran and a library turned it into ``exc``.
    """
    if isinstance(exc, (KeyboardInterrupt, _Terminated)):
        return _signal_code(exc)
    if not _RECEIVED:
        return None
    return 130 if _RECEIVED[0] == signal.SIGINT else 143


def _stdout_closed() -> bool:
    """Whether stdout is a pipe whose reader has gone (``cobot-design ... | head``)."""
    import select

    try:
        poll = select.poll()
        poll.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poll.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll (Windows), no real stdout
        return True


def _quiet_stdout() -> None:
    """Point stdout at the null device, so the interpreter's flush at exit cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (AttributeError, OSError, ValueError):  # stdout replaced (tests): nothing to do
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on bad input (no command: the help on stderr), 130 on Ctrl-C,
        143 on ``SIGTERM``, 141 when stdout's pipe closed (nothing printed), 1 on an
        unexpected error (a bug); every other failure prints one line on stderr.

    Notes
    -----
    The commands render figures to files: Matplotlib's backend is Agg for this process
    (set before Matplotlib is imported, unless it already was); the library itself
    never selects a backend.

    ``SIGTERM`` raises (as Ctrl-C does) from the first line to the last: between the
    parse and the command it had its default action (exit -15), and a Ctrl-C there, or
    while the help is printed, was a traceback.
    """
    try:
        with _sigterm_raises():
            return _main(argv)
    except (KeyboardInterrupt, _Terminated) as exc:  # outside the command's own handling
        eval("0")  # noqa: S307 - clears the "unhandled KeyboardInterrupt" flag (_main)
        code = _signal_code(exc)
        print(f"cobot-design: {_INTERRUPTED[code]}", file=sys.stderr)
        return code


def _main(argv: Sequence[str] | None) -> int:
    """:func:`main` with ``SIGTERM`` raising :class:`_Terminated`."""
    if "matplotlib" not in sys.modules:
        os.environ["MPLBACKEND"] = "Agg"
    try:  # the commands' modules import numpy: a signal there was a traceback (exit -2)
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if extra:  # reported by the command's parser, so the line names the command
            commands = next(
                a for a in parser._actions if isinstance(a, argparse._SubParsersAction)
            )
            owner = commands.choices.get(args.command, parser) if args.command else parser
            owner.error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # --help, --version, or a bad option (one line, code 2)
        return exc.code if isinstance(exc.code, int) else 2
    except (KeyboardInterrupt, _Terminated, Exception) as exc:  # before any input is read
        code = _interrupted_code(exc)  # or a signal an import turned into its error (numpy)
        if code is None:
            raise
        eval("0")  # noqa: S307 - clears the "unhandled KeyboardInterrupt" flag (below)
        print(f"cobot-design: {_INTERRUPTED[code]}", file=sys.stderr)
        return code
    if args.command is None:  # a usage error, as argparse treats one: help on stderr, 2
        parser.print_help(sys.stderr)
        return 2
    debug = args.debug or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    head = f"cobot-design {args.command}"

    def fail(code: int, text: str) -> int:
        print(f"{head}: {_one_line(text)}", file=sys.stderr, flush=True)
        return code

    try:
        with contextlib.nullcontext() if debug else _one_line_warnings(head):
            code = int(args.func(args) or 0)
            sys.stdout.flush()  # a closed pipe fails here, not at exit after main
            return code
    except BrokenPipeError:
        if not _stdout_closed():
            return fail(2, "error: Broken pipe")
        _quiet_stdout()
        return 141  # 128 + SIGPIPE, as for a command killed by SIGPIPE
    except (KeyboardInterrupt, _Terminated) as exc:
        code = _signal_code(exc)
        return fail(code, _INTERRUPTED[code])
    except ValueError as exc:
        return fail(2, f"error: {exc}")
    except OSError as exc:  # an input or output the checks could not foresee (disk full)
        where = f"{exc.filename!r}: " if exc.filename else ""
        return fail(2, f"error: {where}{exc.strerror or exc}")
    except MemoryError:
        return fail(
            2,
            "error: out of memory (the COBOT_DESIGN_MAX_MEMORY limit of the "
            "simulator refuses such runs up front)",
        )
    except Exception as exc:
        code = _interrupted_code(exc)
        if code is not None:  # a library turned the signal into its own error
            return fail(code, _INTERRUPTED[code])
        if debug:
            raise
        return fail(
            1,
            f"internal error: {type(exc).__name__}: {exc} (this is a bug, please "
            f"report it; rerun with --debug or {DEBUG_ENV}=1 for the traceback)",
        )
    finally:
        # A Ctrl-C that lands in a string exec (a dataclass or namedtuple being made
        # while a module imports) sets CPython's "unhandled KeyboardInterrupt" flag even
        # when it is caught; under `python -m` the interpreter then kills itself with
        # SIGINT at exit (-2, not 130: 4 of 14 interrupts at 0.25-0.7 s in the soak's
        # reproduction). A string eval clears the flag as it starts.
        eval("0")  # noqa: S307 - a constant


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
