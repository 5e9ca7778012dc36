"""``cobot-design simulate``: one sampled-data run, written as a result and figures."""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

from ._gains_option import HELP, add_gains_file_argument, gains_and_robot
from ._inputs import (
    PATH_HELP,
    add_reference_arguments,
    add_robot_arguments,
    read_path,
    read_settings,
)
from ._names import (
    CONTROLLER_NAMES,
    DEFAULT_SETTINGS_PRESET,
    HUMAN_NAMES,
    PROTOTYPE_COUNTS_PER_REV,
    PROTOTYPE_CUTOFF_HZ,
    RECOMMENDED_CONTROLLER,
    SETTINGS_PRESETS,
)
from ._output import CLIError, OutputDir
from ._types import non_negative_int, positive_float, positive_int


class _Given(argparse.Action):
    """Store the value and record that the option was given (``args.given``)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        namespace.given = {*getattr(namespace, "given", set()), self.dest}


#: A start farther than this from the path's start is pointed out (m).
START_NOTE_M = 1e-3


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` command to ``sub``."""
    p = sub.add_parser(
        "simulate",
        help="simulate the human-cobot system and write the result and plots",
        description=(
            "Simulate the sampled-data human-cobot system (controller at T_s with "
            "zero-order hold, motor servo, encoders, human model) and write "
            "result.npz/result.json and PNG figures into --out."
        ),
    )
    p.add_argument(
        "--path",
        default="circle",
        help=PATH_HELP,
    )
    p.add_argument(
        "--controller",
        default=None,
        help=f"one of {list(CONTROLLER_NAMES)} (default: the --gains-file's, else the "
        f"recommended {RECOMMENDED_CONTROLLER})",
    )
    add_robot_arguments(p)
    p.add_argument(
        "--redundancy",
        choices=["nominal", "manipulability"],
        default=None,
        help="N > 2 links: how the joint reference resolves the redundancy "
        "(cobot_design.paths.ik_chain; default: nominal)",
    )
    p.add_argument(
        "--human",
        default=None,
        help=f"one of {list(HUMAN_NAMES)} (default: the settings', leader)",
    )
    p.add_argument(
        "--settings",
        default=None,
        metavar="FILE.toml|PRESET",
        help="run settings: a TOML file (as --save-settings writes) or a preset "
        f"{list(SETTINGS_PRESETS)}; the options below override it (default: "
        f"{DEFAULT_SETTINGS_PRESET}, the encoders the default gains were tuned with)",
    )
    p.add_argument("--out", default="simulation", help="output folder (default: simulation)")
    p.add_argument(
        "--t-f",
        type=positive_float,
        default=None,
        help="duration, s (default: the path's, x1.25 with --reference path; for a "
        "generated path the time the human needs, with 25%% slack)",
    )
    p.add_argument(
        "--T-s",
        type=positive_float,
        default=None,
        help="sample period, s (default: the settings', 1e-3)",
    )
    p.add_argument(
        "--sensors",
        choices=["ideal", "encoder"],
        default=None,
        help="ideal sensing, or encoders with filtered differences (default: the "
        f"settings', {DEFAULT_SETTINGS_PRESET}: encoders)",
    )
    p.add_argument(
        "--counts",
        type=positive_int,
        default=PROTOTYPE_COUNTS_PER_REV,
        action=_Given,
        help=f"encoder counts per revolution, with --sensors encoder or settings with "
        f"encoders (default: the settings', else {PROTOTYPE_COUNTS_PER_REV})",
    )
    p.add_argument(
        "--filter-hz",
        type=float,
        default=PROTOTYPE_CUTOFF_HZ,
        action=_Given,
        help=f"velocity filter cut-off, Hz, with --sensors encoder or settings with "
        f"encoders (default: the settings', else {PROTOTYPE_CUTOFF_HZ:g})",
    )
    add_reference_arguments(p)
    p.add_argument(
        "--gain",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a controller gain (repeatable)",
    )
    add_gains_file_argument(
        p,
        HELP + "; --gain overrides single gains; runs the file's robot unless --params "
        "or --links is given",
    )
    p.add_argument(
        "--seed", type=non_negative_int, default=None, help="noise seed of the human model"
    )
    p.add_argument(
        "--save-settings",
        action="store_true",
        help="also write the run's settings as settings.toml (for --settings)",
    )
    p.add_argument("--no-plots", action="store_true", help="write the result only")
    p.add_argument(
        "--sil",
        action="store_true",
        help="software in the loop: the controller is the exported on-board C step "
        "(export-c --onboard), compiled and run sample by sample against the simulated plant",
    )
    p.add_argument(
        "--animate",
        nargs="?",
        const="gif",
        choices=["gif", "mp4"],
        default=None,
        help="also write animation.gif (or .mp4, needs ffmpeg): the arm following the "
        "path, the human's force and the motor speed",
    )
    p.add_argument(
        "--animate-speed",
        type=positive_float,
        default=None,
        metavar="X",
        help="simulated seconds per played second of --animate (default: the run plays "
        "in about 12 s)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``simulate``."""
    from ..simulation.plotting import save_figures
    from ..simulation.run import simulate
    from ..simulation.sensors import Sensors
    from ..simulation.settings import save_settings, settings_of

    args.controller, gains, params = gains_and_robot(args, RECOMMENDED_CONTROLLER, args.path)
    for item in args.gain:
        name, sep, value = item.partition("=")
        if not sep:
            raise CLIError(f"--gain must be NAME=VALUE, got {item!r}")
        try:
            gains[name.strip()] = float(value)
        except ValueError:
            raise CLIError(f"--gain {name}: not a number: {value!r}") from None
    settings = read_settings(args.settings)
    sensors = None  # the settings'
    given: set[str] = getattr(args, "given", set())
    encoder_options = [
        f"{opt} {val:g}"
        for opt, val in (("--counts", args.counts), ("--filter-hz", args.filter_hz))
        if opt.lstrip("-").replace("-", "_") in given
    ]
    if args.sensors == "encoder":
        sensors = Sensors.encoder(args.counts, args.filter_hz)
    elif encoder_options:  # they change the settings' encoders; never silently ignored
        if args.sensors == "ideal" or settings.sensing.velocity != "difference":
            raise CLIError(
                f"{encoder_options[0]} applies to encoder sensing, and this run's is "
                f"ideal: add --sensors encoder or use settings with encoders (prototype)"
            )
        changes: dict[str, Any] = {}
        if "counts" in given:
            changes["counts_per_rev"] = args.counts
        if "filter_hz" in given:  # replaces the settings' filter, whatever it was
            changes.update(cutoff_hz=args.filter_hz, filter_num=None, filter_den=None)
        settings = dataclasses.replace(
            settings, sensing=dataclasses.replace(settings.sensing, **changes)
        )
    elif args.sensors == "ideal":
        sensors = Sensors.ideal()
    human = args.human
    if args.seed is not None:
        from ..simulation.human import get_human

        human = get_human(settings.human if human is None else human, seed=args.seed)
    t_f = settings.timing.t_f if args.t_f is None else args.t_f
    path = read_path(args.path, t_f)
    with OutputDir(args.out, "simulate") as out:
        t0 = time.perf_counter()
        runner: Any = simulate
        extra: dict[str, Any] = {"progress": True}
        if args.sil:
            from ..deploy.sil import run_sil

            runner, extra = run_sil, {}
        result = runner(
            path,
            args.controller,
            human,
            settings=settings,
            gains=gains or None,
            t_f=args.t_f,
            T_s=args.T_s,
            sensors=sensors,
            reference=args.reference,
            start=args.start,
            params=params,
            redundancy=args.redundancy,
            **extra,
        )
        files = list(result.save(out.stage / "result"))
        toml = []
        if args.save_settings:
            toml.append(save_settings(settings_of(result), out.stage / "settings.toml"))
        elapsed = time.perf_counter() - t0
        if not args.no_plots or args.animate:
            import matplotlib

            matplotlib.use("Agg")
        if not args.no_plots:
            files += save_figures(result, out.stage)
        if args.animate:
            from ..simulation.animation import save_animation

            t_run = float(result.t[-1] - result.t[0])
            speed = args.animate_speed if args.animate_speed else max(1.0, t_run / 12.0)
            files.append(
                save_animation(result, out.stage / f"animation.{args.animate}", speed=speed)
            )
    print(result.summary())
    if result.metadata.get("backend") == "sil":  # else the output is the plain run's
        print("  software in the loop: the controller was the exported C step, compiled")
    gap = float(result.metadata.get("start_mismatch_m", 0.0))
    if gap > START_NOTE_M:  # e.g. --start paper on the ellipse (Table 3) or another robot
        print(
            f"note: the initial pose is {1e3 * gap:.1f} mm from the path's start; "
            "--start path begins on the path"
        )
    npz, js, *figures = (out.final(f) for f in files)
    print(f"wrote {npz} and {js} ({elapsed:.2f} s)")
    for f in toml:
        print(f"wrote {out.final(f)}")
    for f in figures:
        print(f"wrote {f}")
    return 0
