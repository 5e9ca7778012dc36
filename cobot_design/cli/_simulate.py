"""``cobot-design simulate``: one sampled-data run, written as a result and figures."""

from __future__ import annotations

import argparse
import time

from ._gains_option import HELP, add_gains_file_argument, gains_from_file
from ._inputs import read_path
from ._names import CONTROLLER_NAMES, HUMAN_NAMES
from ._output import CLIError, OutputDir
from ._types import non_negative_int, positive_float, positive_int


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
        help="circle (Eq. 11), ellipse (Eq. 12) or a waypoint file x,y per line (default: circle)",
    )
    p.add_argument(
        "--controller",
        default=None,
        help=f"one of {list(CONTROLLER_NAMES)} (default: the --gains-file's, else hold-ratio)",
    )
    p.add_argument("--human", default="leader",
                   help=f"one of {list(HUMAN_NAMES)} (default: leader)")  # fmt: skip
    p.add_argument("--out", default="simulation", help="output folder (default: simulation)")
    p.add_argument("--t-f", type=positive_float, default=None,
                   help="duration, s (default: the path's)")  # fmt: skip
    p.add_argument("--T-s", type=positive_float, default=1e-3,
                   help="sample period, s (default: 1e-3)")  # fmt: skip
    p.add_argument(
        "--sensors",
        choices=["ideal", "encoder"],
        default="ideal",
        help="ideal sensing, or encoders with filtered differences (default: ideal)",
    )
    p.add_argument(
        "--counts", type=positive_int, default=16384,
        help="encoder counts per revolution (default: 16384)",
    )
    p.add_argument(
        "--filter-hz", type=float, default=30.0, help="velocity filter cut-off, Hz (default: 30)"
    )
    p.add_argument(
        "--reference",
        choices=["time", "path"],
        default="time",
        help="time-indexed (the paper's) or path-indexed reference (default: time)",
    )
    p.add_argument(
        "--start",
        choices=["auto", "paper", "path"],
        default="auto",
        help="initial pose: paper's table, IK of the path start, or auto",
    )
    p.add_argument(
        "--gain",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a controller gain (repeatable)",
    )
    add_gains_file_argument(p, HELP + "; --gain overrides single gains")
    p.add_argument("--seed", type=non_negative_int, default=None,
                   help="noise seed of the human model")  # fmt: skip
    p.add_argument("--no-plots", action="store_true", help="write the result only")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``simulate``."""
    from ..simulation.plotting import save_figures
    from ..simulation.run import simulate
    from ..simulation.sensors import Sensors

    args.controller, gains = gains_from_file(
        args.gains_file, args.controller, "hold-ratio", args.path
    )
    for item in args.gain:
        name, sep, value = item.partition("=")
        if not sep:
            raise CLIError(f"--gain must be NAME=VALUE, got {item!r}")
        try:
            gains[name.strip()] = float(value)
        except ValueError:
            raise CLIError(f"--gain {name}: not a number: {value!r}") from None
    sensors = (Sensors.encoder(args.counts, args.filter_hz) if args.sensors == "encoder"
               else Sensors.ideal())  # fmt: skip
    human = args.human
    if args.seed is not None:
        from ..simulation.human import get_human

        human = get_human(args.human, seed=args.seed)
    path = read_path(args.path, args.t_f)
    with OutputDir(args.out, "simulate") as out:
        t0 = time.perf_counter()
        result = simulate(path, args.controller, human, gains=gains or None, t_f=args.t_f,
                          T_s=args.T_s, sensors=sensors, reference=args.reference,
                          start=args.start, progress=True)  # fmt: skip
        files = list(result.save(out.stage / "result"))
        elapsed = time.perf_counter() - t0
        if not args.no_plots:
            import matplotlib

            matplotlib.use("Agg")
            files += save_figures(result, out.stage)
    print(result.summary())
    npz, js, *figures = (out.final(f) for f in files)
    print(f"wrote {npz} and {js} ({elapsed:.2f} s)")
    for f in figures:
        print(f"wrote {f}")
    return 0
