"""Command line interface: ``cobot-design <command>``.

Each command lives in its own module of this package with a ``register(subparsers)``
function; :data:`_COMMANDS` lists them in the order ``--help`` shows them.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from .._version import __version__

__all__ = ["main", "build_parser"]

_COMMANDS = [
    "derive",
    "export-c",
    "manipulability",
    "simulate",
    "reproduce",
    "retune",
    "stability",
    "tune",
]


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every registered command.

    Returns
    -------
    argparse.ArgumentParser
        The ``cobot-design`` parser, one sub-command per module of this package.
    """
    parser = argparse.ArgumentParser(
        prog="cobot-design",
        description="Design controllers for differential-gear (CVT) cobots.",
    )
    parser.add_argument("--version", action="version", version=f"cobot-design {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"{__name__}._{name.replace('-', '_')}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on bad input (with the message on stderr).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:
        print(f"cobot-design {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
