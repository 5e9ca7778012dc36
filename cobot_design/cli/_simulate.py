"""``cobot-design simulate``: one sampled-data run, written as a result and figures."""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import TYPE_CHECKING, Any

from ._gains_option import HELP, add_gains_file_argument, gains_and_robot
from ._inputs import add_robot_arguments, read_path, read_settings
from ._names import (
    CONTROLLER_NAMES,
    DEFAULT_SETTINGS_PRESET,
    PROTOTYPE_COUNTS_PER_REV,
    PROTOTYPE_CUTOFF_HZ,
    RECOMMENDED_CONTROLLER,
    SETTINGS_PRESETS,
)
from ._output import CLIError, OutputDir
from ._run_options import (
    add_duration_argument,
    add_gain_argument,
    add_human_argument,
    add_path_argument,
    add_reference_arguments,
    add_sample_period_argument,
    add_seed_argument,
    add_settings_argument,
    apply_gain_options,
)
from ._types import positive_float, positive_int

if TYPE_CHECKING:
    from ..simulation.sensors import Sensors
    from ..simulation.settings import RunSettings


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
    add_path_argument(p)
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
    _add_run_options(p)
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
    _add_animation_options(p)
    p.set_defaults(func=run)


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """The human, the settings and what overrides them, the reference, the gains."""
    add_human_argument(p)
    add_settings_argument(
        p,
        "run settings: a TOML file (as --save-settings writes) or a preset "
        f"{list(SETTINGS_PRESETS)}; the options below override it (default: "
        f"{DEFAULT_SETTINGS_PRESET}, the encoders the default gains were tuned with)",
    )
    p.add_argument("--out", default="simulation", help="output folder (default: simulation)")
    add_duration_argument(
        p,
        "duration, s (default: the path's, x1.25 with --reference path; for a "
        "generated path the time the human needs, with 25%% slack)",
    )
    add_sample_period_argument(p, "sample period, s (default: the settings', 1e-3)")
    _add_sensing_options(p)
    add_reference_arguments(p)
    add_gain_argument(p, "set a controller gain (repeatable)")
    add_gains_file_argument(
        p,
        HELP + "; --gain overrides single gains; runs the file's robot unless --params "
        "or --links is given",
    )
    add_seed_argument(p)


def _add_sensing_options(p: argparse.ArgumentParser) -> None:
    """``--sensors``, and ``--counts``/``--filter-hz`` (recorded in ``args.given``)."""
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


def _add_animation_options(p: argparse.ArgumentParser) -> None:
    """``--animate [gif|mp4]`` and ``--animate-speed X``."""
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


def run(args: argparse.Namespace) -> int:
    """Execute ``simulate``."""
    from ..simulation.run import simulate

    args.controller, gains, params = gains_and_robot(args, RECOMMENDED_CONTROLLER, args.path)
    if args.redundancy is not None and (params is None or params.n_links == 2):
        raise CLIError(
            f"--redundancy {args.redundancy} applies to chains of N > 2 links (--links N or "
            "a [chain] --params file); this robot has N = 2"
        )
    apply_gain_options(args.gain, gains)
    settings, sensors = _sensing(args, read_settings(args.settings))
    human: Any = args.human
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
        files, toml, elapsed = _write(args, result, out, t0)
    _report(result, out, files, toml, elapsed)
    return 0


def _sensing(
    args: argparse.Namespace, settings: RunSettings
) -> tuple[RunSettings, Sensors | None]:
    """The settings with ``--counts``/``--filter-hz`` applied, and the ``--sensors`` given."""
    from ..simulation.sensors import Sensors

    given: set[str] = getattr(args, "given", set())
    encoder_options = [
        f"{opt} {val:g}"
        for opt, val in (("--counts", args.counts), ("--filter-hz", args.filter_hz))
        if opt.lstrip("-").replace("-", "_") in given
    ]
    if args.sensors == "encoder":
        return settings, Sensors.encoder(args.counts, args.filter_hz)
    if encoder_options:  # they change the settings' encoders; never silently ignored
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
        return settings, None  # the settings'
    if args.sensors == "ideal":
        return settings, Sensors.ideal()
    return settings, None


def _write(
    args: argparse.Namespace, result: Any, out: OutputDir, t0: float
) -> tuple[list, list, float]:
    """Save the result, the settings, the figures and the animation into the stage.

    Returns the files, the settings files, and the seconds from ``t0`` (a
    ``time.perf_counter()``) to the result saved, before the figures.
    """
    from ..simulation.plotting import save_figures
    from ..simulation.settings import save_settings, settings_of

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
        files.append(save_animation(result, out.stage / f"animation.{args.animate}", speed=speed))
    return files, toml, elapsed


def _report(result: Any, out: OutputDir, files: list, toml: list, elapsed: float) -> None:
    """Print the run's summary, a note on a start off the path, and the files written."""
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
