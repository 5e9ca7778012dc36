"""``cobot-design derive``: write the symbolic derivation documents."""

from __future__ import annotations

import argparse
import time

from ._inputs import read_params
from ._output import OutputDir
from ._types import link_count


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``derive`` command to ``sub``."""
    p = sub.add_parser(
        "derive",
        help="derive the equations symbolically and write Markdown/LaTeX documents",
        description=(
            "Derive M, C, J, det J, the gear constraint (Eq. 1) and the constrained "
            "equations of motion with SymPy and write one Markdown file per robot."
        ),
    )
    p.add_argument("--out", default="derivations", help="output folder (default: derivations)")
    p.add_argument(
        "--params",
        default=None,
        help="TOML parameter file ([cobot] or [chain]); default: the paper's robot",
    )
    p.add_argument(
        "--links",
        type=link_count,
        nargs="*",
        default=None,
        metavar="N",
        help="also derive generic N-link chains (e.g. --links 3 4)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``derive``."""
    from ..symbolic.report import write_derivation

    robots: list = [read_params(args.params)]
    robots.extend(args.links or [])  # each 2 to MAX_LINKS (link_count)
    done = []
    with OutputDir(args.out, "derive") as out:
        for robot in robots:
            t0 = time.perf_counter()
            path = write_derivation(robot, out.stage)
            done.append((path, time.perf_counter() - t0))
    for path, dt in done:
        print(f"wrote {out.final(path)} ({dt:.2f} s)")
    return 0
