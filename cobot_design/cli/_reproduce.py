"""``cobot-design reproduce``: the paper's experiments, figures, report and JSON."""

from __future__ import annotations

import argparse

from ._gains_option import check_paper_robot
from ._output import OutputDir, check_output_file
from ._progress import stderr_progress
from ._types import positive_int


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``reproduce`` command to ``sub``."""
    p = sub.add_parser(
        "reproduce",
        help="run every controller on the paper's circle and ellipse; figures + report",
        description=(
            "Reproduce the paper's two experiments (Sect. 3): every controller, the "
            "paper's Figs. 4-11 with controllers overlaid, a Markdown report with the "
            "figures of merit and a robustness table, and a JSON summary."
        ),
    )
    p.add_argument(
        "which",
        nargs="?",
        default="all",
        choices=["circle", "ellipse", "all"],
        help="the experiment to run (default: all)",
    )
    p.add_argument("--out", default="reproduction", help="output folder (default: reproduction)")
    p.add_argument(
        "--json", default=None, help="JSON summary file (default: OUT/reproduction.json)"
    )
    p.add_argument(
        "--sensing",
        default="prototype",
        choices=["prototype", "ideal"],
        help="sensor and motor preset of every run (default: prototype, the encoders)",
    )
    p.add_argument("--fast", action="store_true", help="shortened runs (12 s), 3 seeds")
    p.add_argument("--no-robustness", action="store_true", help="skip the robustness study")
    p.add_argument(
        "--beyond",
        action="store_true",
        help="also run every law on 240 unseen tasks and 60 pushed straight segments "
        "(generated paths, humans, encoders and robots off every preset; with --fast 12 "
        "and 6): OUT/beyond.md, beyond.json, beyond.png (a few minutes)",
    )
    p.add_argument(
        "--seeds", type=positive_int, default=10, help="noise seeds per robustness cell"
    )
    p.add_argument(
        "--gains-file",
        action="append",
        default=[],
        metavar="PATH",
        help="gains.json of one compared controller (repeatable, one per controller): its "
        "gains replace the retuned ones in both experiments, or per experiment where the "
        "file has an 'experiments' table, and in --beyond (its circle gains); the start-up "
        "laws (velocity-ratio-no-omega-startup, the recommended one, and "
        "velocity-ratio-startup) are compared in --beyond only, so their files need "
        "--beyond; refused if tuned with robot parameters or for another number of links, "
        "a warning if tuned for another robot (reproduce runs Table 1)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``reproduce``."""
    from ..experiments import reproduce, write_reproduction

    if args.json is not None:
        check_output_file(args.json, "--json")
    which = ("circle", "ellipse") if args.which == "all" else (args.which,)
    # read and checked before the work
    gains = _gains_files(args.gains_file, which)
    beyond_gains = _beyond_gains(args.gains_file, args.beyond)
    with OutputDir(args.out, "reproduce") as out:
        say = stderr_progress()
        rep = reproduce(
            which,
            sensing=args.sensing,
            fast=args.fast,
            robustness=not args.no_robustness,
            seeds=args.seeds,
            progress=say,
            gains=gains,
        )
        json_path = None if args.json is None else out.file(args.json)
        files = write_reproduction(rep, out.stage, json_path)
        beyond = {}
        if args.beyond:
            from ..experiments.beyond import study_beyond, write_beyond

            study = study_beyond(fast=args.fast, progress=say, gains=beyond_gains)
            beyond = write_beyond(study, out.stage)
    for key in ("report", "json", "robustness"):
        if key in files:
            print(f"wrote {out.final(files[key])}")
    for key in ("report", "json", "figure"):
        if key in beyond:
            print(f"wrote {out.final(beyond[key])}")
    n_png = sum(p.suffix == ".png" for p in files.values())
    print(f"wrote {n_png} figures to {out.path}")
    return 0


def _gains_files(paths: list[str], which: tuple[str, ...]) -> dict:
    """``{experiment: {controller: gains}}`` from the ``--gains-file`` options."""
    from ..experiments.beyond import BEYOND_CONTROLLERS
    from ..experiments.setup import CONTROLLER_NAMES
    from ..tuning.gains_file import read_gains_file

    out: dict[str, dict[str, dict[str, float]]] = {exp: {} for exp in which}
    seen: dict[str, str] = {}
    for path in paths:
        for k, exp in enumerate(which):
            gf = read_gains_file(path, exp)
            if k == 0:  # the robot: one refusal or warning per file
                check_paper_robot(gf, "reproduce")
            ctrl, gains = gf.controller, gf.gains
            if seen.setdefault(ctrl, path) != path:
                raise ValueError(
                    f"--gains-file {path} and {seen[ctrl]} both hold gains of {ctrl!r}"
                )
            if ctrl in BEYOND_CONTROLLERS and ctrl not in CONTROLLER_NAMES:
                break  # compared in --beyond only (_beyond_gains)
            if ctrl not in CONTROLLER_NAMES:
                raise ValueError(
                    f"--gains-file {path}: controller {ctrl!r} is not compared "
                    f"in reproduce; those are {list(CONTROLLER_NAMES)}, and with "
                    f"--beyond {list(BEYOND_CONTROLLERS)}"
                )
            out[exp][ctrl] = gains
    return out


def _beyond_gains(paths: list[str], beyond: bool) -> dict[str, dict[str, float]]:
    """``{controller: gains}`` of the ``--gains-file`` options for ``--beyond``.

    The study beyond the paper's paths runs the circle's gains (it compares the circle
    retunes); a file of a law it alone compares (the start-up laws) without ``--beyond``
    is refused rather than ignored.
    """
    from ..experiments.beyond import BEYOND_CONTROLLERS
    from ..experiments.setup import CONTROLLER_NAMES
    from ..tuning.gains_file import read_gains_file

    out: dict[str, dict[str, float]] = {}
    for path in paths:
        gf = read_gains_file(path, "circle")
        if not beyond:
            if gf.controller not in CONTROLLER_NAMES:
                raise ValueError(
                    f"--gains-file {path}: controller {gf.controller!r} is compared only "
                    "beyond the paper's paths; add --beyond"
                )
        elif gf.controller in BEYOND_CONTROLLERS:
            out[gf.controller] = gf.gains
    return out
