"""``cobot-design export-c``: write C99 code of the model functions or of a controller."""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import TYPE_CHECKING, Any

from ._gains_option import (
    HELP,
    add_gains_file_argument,
    read_gains,
    robot_for_gains,
    robot_source,
)
from ._inputs import path_choices, read_path, read_robot
from ._names import (
    CONTROLLER_NAMES,
    DEFAULT_CONTROLLER_T_S,
    PROTOTYPE_COUNTS_PER_REV,
    PROTOTYPE_CUTOFF_HZ,
)
from ._output import CLIError, OutputDir
from ._run_options import (
    add_duration_argument,
    add_path_argument,
    add_reference_arguments,
    deprecated_alias,
)
from ._types import (
    c_identifier,
    c_prefix,
    c_type,
    link_count,
    non_negative_float,
    positive_float,
    positive_int,
)

if TYPE_CHECKING:
    from ..codegen.c_export import CExport
    from ..deploy.controller_c import ControllerCExport


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-c`` command to ``sub``."""
    p = sub.add_parser(
        "export-c",
        help="export the model functions or a controller as self-contained C99 code",
        description=(
            "Generate C99 source, header, an example main.c, a Makefile and a README for "
            "the model functions (CasADi code generation; no heap allocation). By "
            "default every model function of the paper's robot, parameters compiled in. "
            "With --controller NAME: the controller's step function and the velocity "
            "estimator of the sensing model, an example board loop (main.c) and a README "
            "documenting each argument."
        ),
    )
    _add_model_options(p)
    c = p.add_argument_group("controller export (--controller)")
    _add_controller_options(c)
    o = p.add_argument_group("whole on-board step (--controller NAME --onboard)")
    _add_onboard_options(o)
    p.set_defaults(func=run)
    _CONTROLLER_ONLY[:] = [  # refused by the model export (which would ignore them)
        (a.option_strings[-1], a.dest, a.default)
        for a in (*c._group_actions, *o._group_actions)
        if a.dest not in ("controller", "gains_file", "force_robot")
        and a.help != argparse.SUPPRESS  # a deprecated alias: its option is listed
    ]


def _add_model_options(p: argparse.ArgumentParser) -> None:
    """The options of the model export, shared by the controller export but ``--list``."""
    p.add_argument("--out", default="cobot_c", help="output folder (default: cobot_c)")
    p.add_argument(
        "--functions",
        nargs="+",
        default=None,
        metavar="NAME",
        help="model functions to export (default: all; see --list)",
    )
    robot = p.add_mutually_exclusive_group()
    robot.add_argument(
        "--params",
        default=None,
        help="TOML parameter file ([cobot] or [chain]), compiled into the model or the "
        "controller; default: the paper's robot (with --gains-file: the file's robot)",
    )
    robot.add_argument(
        "--links",
        type=link_count,
        default=None,
        metavar="N",
        help="the example N-link cobot instead (cobot_design.params.example_chain: the "
        "paper's reach and build); 2 means Table 1",
    )
    p.add_argument(
        "--name",
        type=c_identifier,
        default=None,
        help="base name of NAME.c/NAME.h, a C identifier (default: cobot_model, or the "
        "controller's name)",
    )
    p.add_argument("--prefix", type=c_prefix, default="", help="prefix for the C function names")
    p.add_argument(
        "--params-as-input",
        action="store_true",
        help="keep the parameter vector p as last input instead of compiling it in",
    )
    p.add_argument(
        "--real-type",
        choices=["double", "float"],
        default="double",
        help="C type of casadi_real (default: double)",
    )
    p.add_argument(
        "--int-type",
        type=c_type,
        default="long long int",
        help="C type of casadi_int (words only, e.g. 'int')",
    )
    p.add_argument(
        "--avoid-stack", action="store_true", help="keep intermediates in w, not the stack"
    )
    p.add_argument("--no-example", action="store_true", help="write only the .c and .h files")
    p.add_argument("--list", action="store_true", help="list the model functions and exit")


def _add_controller_options(c: argparse._ArgumentGroup) -> None:
    """The group of ``--controller NAME``: the gains, the robot check, the estimator."""
    c.add_argument(
        "--controller",
        default=None,
        metavar="NAME",
        help=f"export this controller instead of the model: {', '.join(CONTROLLER_NAMES)}",
    )
    c.add_argument(
        "--gains",
        nargs="+",
        default=None,
        metavar="G",
        help="gain values in the controller's order, or one preset paper:circle, "
        "paper:ellipse, retuned:circle, retuned:ellipse (default: the controller's)",
    )
    add_gains_file_argument(
        c,
        HELP + "; sets --controller, excludes --gains; compiles in the file's robot "
        "unless --params is given",
    )
    c.add_argument(
        "--force-robot",
        action="store_true",
        help="compile in --params although --gains-file was tuned for another robot "
        "(a warning instead of a refusal)",
    )
    c.add_argument(
        "--gains-as-input",
        action="store_true",
        help="keep the gains a runtime input of NAME_controller instead of compiling them in",
    )
    c.add_argument(
        "--no-estimator", action="store_true", help="do not export the velocity estimator"
    )
    c.add_argument(
        "--counts-per-rev",
        type=positive_int,
        default=PROTOTYPE_COUNTS_PER_REV,
        help=f"encoder resolution (default {PROTOTYPE_COUNTS_PER_REV}, the prototype preset's)",
    )
    c.add_argument(
        "--cutoff-hz",
        type=non_negative_float,
        default=PROTOTYPE_CUTOFF_HZ,
        help=f"velocity filter cut-off, Hz, first order (default {PROTOTYPE_CUTOFF_HZ:g}; "
        "0: raw difference)",
    )
    c.add_argument(
        "--sample-period",
        type=positive_float,
        default=DEFAULT_CONTROLLER_T_S,
        metavar="T_S",
        help=f"controller sample period, s (default {DEFAULT_CONTROLLER_T_S})",
    )


def _add_onboard_options(o: argparse._ArgumentGroup) -> None:
    """The group of ``--onboard``: the step, its path, reference mode and duration."""
    o.add_argument(
        "--onboard",
        action="store_true",
        help="export one step function NAME_step(q_meas, t, state) -> w_s_cmd holding the "
        "reference along --path, the velocity estimator, the law and the motor speed limit",
    )
    add_path_argument(
        o,
        f"the path of the on-board reference: {path_choices()} (default: circle)",
    )
    add_reference_arguments(o, start=False, default="time", default_note="time")
    add_duration_argument(
        o,
        "traversal time of a waypoint file, s (default 20; refused for a preset or a "
        "generated path, which have their own)",
        aliases=("--duration",),
    )
    o.add_argument(
        "--chain-ik",
        choices=["exact", "table"],
        default="exact",
        help="time-indexed reference of an N > 2 chain: the simulator's projection "
        "(exact) or a cheaper Hermite table (default: exact)",
    )


_CONTROLLER_ONLY: list[tuple[str, str, Any]] = []


def run(args: argparse.Namespace) -> int:
    """Execute ``export-c``."""
    from ..codegen.c_export import export_c, model_function_names

    params = read_robot(args)  # --params or --links; None: Table 1
    if args.list:
        for name in model_function_names(params):
            print(name)
        return 0
    alias = deprecated_alias(args, "t_f")
    if alias is not None:
        print(
            f"cobot-design export-c: warning: {alias} is deprecated; use --t-f (the same "
            "traversal time, s)",
            file=sys.stderr,
        )
    command = _command_line(args)  # before the gains file fills in --controller, --gains
    gf = None
    if args.force_robot and args.gains_file is None:
        raise CLIError("--force-robot applies to --gains-file, which is not given")
    if args.gains_file is not None:
        if args.gains is not None:
            raise ValueError("give --gains or --gains-file, not both")
        gf = read_gains(args.gains_file, args.controller)
        assert gf is not None
        args.controller, args.gains = gf.controller, dict(gf.gains)
    if args.controller is not None:
        robot = robot_for_gains(gf, params, robot_source(args), args.force_robot)
        return _run_controller(args, robot, command)
    for option, dest, default in _CONTROLLER_ONLY:
        if getattr(args, dest, default) != default:
            option = deprecated_alias(args, dest) or option
            raise CLIError(f"{option} applies to --controller NAME, which is not given")
    with OutputDir(args.out, "export-c") as stage:
        out = export_c(
            args.functions,
            stage.stage,
            name=args.name or "cobot_model",
            params=params,
            bind_params=not args.params_as_input,
            prefix=args.prefix,
            real_type=args.real_type,
            int_type=args.int_type,
            avoid_stack=args.avoid_stack,
            example=not args.no_example,
        )
    _print_written(out, stage)
    return 0


def _print_written(out: CExport | ControllerCExport, stage: OutputDir) -> None:
    """List the files written and each generated function's work-vector sizes."""
    for path in out.files:
        print(f"wrote {stage.final(path)}")
    for f in out.functions:
        print(f"  {f.name}: arg[{f.sz_arg}] res[{f.sz_res}] iw[{f.sz_iw}] w[{f.sz_w}]")


def _gains(
    controller: str, values: list[str] | dict[str, float] | None, n_links: int = 2
) -> list[float] | None:
    """Parse ``--gains``: numbers, or one ``paper:EXP`` / ``retuned:EXP`` preset."""
    if values is None:
        return None
    from ..control.registry import get_controller

    if isinstance(values, dict):  # from --gains-file: by name, the others the defaults
        return list(get_controller(controller, n_links=n_links).gain_vector(values))
    if len(values) == 1 and ":" in values[0]:
        if n_links != 2:
            raise CLIError(
                f"--gains {values[0]}: the paper's and the retuned gains are for the "
                f"2-link robot, and this one has {n_links} links"
            )
        from ..control import PAPER_GAINS_CLASSICAL, PAPER_GAINS_VELOCITY_RATIO
        from ..experiments.gains import RETUNED_GAINS

        kind, _, exp = values[0].partition(":")
        if exp not in ("circle", "ellipse") or kind not in ("paper", "retuned"):
            raise CLIError(
                f"--gains: unknown gain preset {values[0]!r}; use paper|retuned:circle|ellipse"
            )
        if kind == "retuned":
            if controller not in RETUNED_GAINS[exp]:
                raise CLIError(f"--gains: no retuned gains for {controller!r} on the {exp}")
            return list(RETUNED_GAINS[exp][controller])
        if controller.startswith("velocity-ratio"):
            return list(PAPER_GAINS_VELOCITY_RATIO[exp])
        if controller == "classical":
            return list(PAPER_GAINS_CLASSICAL[exp])
        raise CLIError(f"--gains: the paper gives no gains for {controller!r}")
    try:
        return [float(v) for v in values]
    except ValueError:
        raise CLIError(f"--gains must be numbers or one preset, got {values}") from None


def _command_line(args: argparse.Namespace) -> str:
    """The ``cobot-design export-c`` command line of ``args`` (the options given)."""
    from . import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parts = ["cobot-design", "export-c"]
    for action in sub.choices["export-c"]._actions:
        value = getattr(args, action.dest, None)
        if not action.option_strings or value is None or value == action.default:
            continue
        if action.dest == "debug" or value is False:  # not an option of the files
            continue
        if action.help == argparse.SUPPRESS:  # a deprecated alias: the new option is written
            continue
        option = action.option_strings[-1]
        if isinstance(action, argparse._StoreTrueAction):
            parts.append(option)
        elif isinstance(value, list):
            parts += [option, *map(str, value)]
        else:
            parts += [option, str(value)]
    return shlex.join(parts)


def _run_controller(args: argparse.Namespace, robot: Any, command: str) -> int:
    """``export-c --controller NAME`` for ``robot`` (``None``: Table 1)."""
    from ..deploy.controller_c import export_controller_c
    from ..model.numeric import numeric_model
    from ..simulation.sensors import Sensors

    if args.functions or args.params_as_input or args.prefix:
        raise CLIError(
            "--functions, --params-as-input and --prefix apply to the model "
            "export, not to --controller (use --name for the base name)"
        )
    model = numeric_model(robot)
    if args.onboard:
        return _run_onboard(args, robot, command)
    for option, value in (("--path", "circle"), ("--reference", "time"), ("--chain-ik", "exact")):
        if getattr(args, option[2:].replace("-", "_")) != value:
            raise CLIError(f"{option} applies to --onboard, which is not given")
    if args.t_f is not None:
        option = deprecated_alias(args, "t_f") or "--t-f"
        raise CLIError(f"{option} applies to --onboard, which is not given")
    sensors = None
    if not args.no_estimator:
        cutoff = None if args.cutoff_hz == 0 else args.cutoff_hz  # nan, -5: refused by Sensors
        sensors = Sensors.encoder(args.counts_per_rev, cutoff)
    gains = _gains(args.controller, args.gains, model.n_links)
    with OutputDir(args.out, "export-c") as stage:
        out = export_controller_c(
            args.controller,
            stage.stage,
            model=model,
            gains=gains,
            gains_as_input=args.gains_as_input,
            sensors=sensors,
            T_s=args.sample_period,
            name=args.name,
            real_type=args.real_type,
            int_type=args.int_type,
            avoid_stack=args.avoid_stack,
            example=not args.no_example,
            command=command,
        )
    _print_written(out, stage)
    shown = ", ".join(f"{k}={v:g}" for k, v in zip(out.gain_names, out.gains, strict=True))
    where = "runtime input" if out.gains_as_input else "compiled in"
    print(f"  gains ({where}): {shown or 'none'}")
    return 0


def _run_onboard(args: argparse.Namespace, robot: Any, command: str) -> int:
    """``export-c --controller NAME --onboard``: the whole step (:mod:`..deploy.onboard`)."""
    from ..deploy.onboard import onboard_step
    from ..deploy.onboard_c import export_onboard_c
    from ..paths import PAPER_EXPERIMENTS
    from ..paths.generate import is_generated
    from ..simulation.run import resolve_path
    from ..simulation.sensors import Sensors

    if args.gains_as_input or args.avoid_stack:
        raise CLIError("--gains-as-input and --avoid-stack do not apply to --onboard")
    n_links = 2 if robot is None else robot.n_links
    if args.chain_ik != "exact" and (n_links == 2 or args.reference != "time"):
        raise CLIError(  # the 2-link inverse kinematics is closed-form: no table to use
            f"--chain-ik {args.chain_ik} applies to the time-indexed reference of a chain "
            f"of N > 2 links; this is a {n_links}-link robot with --reference {args.reference}"
        )
    if args.no_estimator:  # velocities measured on the board: the step takes them
        sensors = Sensors.ideal()
    else:
        cutoff = None if args.cutoff_hz == 0 else args.cutoff_hz
        sensors = Sensors.encoder(args.counts_per_rev, cutoff)
    if args.t_f is not None and (args.path in PAPER_EXPERIMENTS or is_generated(args.path)):
        option = deprecated_alias(args, "t_f") or "--t-f"
        raise CLIError(
            f"{option} sets a waypoint file's traversal time; --path {args.path!r} has its "
            "own (give a waypoint file, or leave it out)"
        )
    gains = _gains(args.controller, args.gains, n_links)
    curve = resolve_path(read_path(args.path, args.t_f))  # read_path: --path's messages
    step = onboard_step(
        curve,
        args.controller,
        gains=gains,
        name=args.name,
        params=robot,
        reference=args.reference,
        T_s=args.sample_period,
        sensors=sensors,
        chain_ik=args.chain_ik,
        backend="vm",
    )
    with OutputDir(args.out, "export-c") as stage:
        out = export_onboard_c(
            step,
            stage.stage,
            real_type=args.real_type,
            int_type=args.int_type,
            command=command,
            example=not args.no_example,
        )
    for path in out.files:
        print(f"wrote {stage.final(path)}")
    print(
        f"  {out.name}_step: state[{out.state_size}], constants[{out.n_constants}] "
        f"({out.n_constants * (8 if out.real_type == 'double' else 4) / 1e3:.0f} kB, "
        f"static const); {step.reference}-indexed reference along {curve.name!r}"
    )
    return 0
