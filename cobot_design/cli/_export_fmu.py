"""``cobot-design export-fmu plant|controller``: FMI 2.0 co-simulation FMUs."""

from __future__ import annotations

import argparse
from typing import Any

from ._gains_option import HELP, add_gains_file_argument, gains_and_robot
from ._inputs import add_robot_arguments, read_path, read_settings
from ._names import (
    CONTROLLER_NAMES,
    DEFAULT_SETTINGS_PRESET,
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
from ._types import c_identifier


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-fmu`` command to ``sub``."""
    p = sub.add_parser(
        "export-fmu",
        help="export the cobot (plant) or a controller as an FMI 2.0 co-simulation FMU",
        description=(
            "Write DIR/NAME.fmu, an FMI 2.0 (or 3.0) co-simulation FMU sampled at the run's T_s "
            "(sources and a binary built with the local C compiler) for Simulink, "
            "OpenModelica, Dymola or any FMI tool. 'plant': robot, gear, motor, human and "
            "encoders; input w_s_cmd, outputs q_meas_1..N, q_1..N, dq_1..N, X, Y. "
            "'controller': estimator, reference, law and speed limit; inputs q_meas_1..N "
            "(and dq_1..N with ideal velocity sensing), output w_s_cmd, the gains as "
            "tunable parameters. Connected by name and stepped at T_s (controller first, "
            "then plant), the pair reproduces `cobot-design simulate` with the same "
            "options."
        ),
    )
    # the metavar is argparse's own spelling of the choices, so that a missing kind is
    # reported with them ("required: {plant,controller}") and the usage is unchanged
    p.add_argument(
        "kind", choices=["plant", "controller"], metavar="{plant,controller}", help="which FMU"
    )
    p.add_argument("--out", default="fmu", help="output folder (default: fmu)")
    p.add_argument(
        "--fmi-version",
        choices=["2.0", "3.0"],
        default="2.0",
        help="FMI version of the FMU (default: 2.0)",
    )
    p.add_argument(
        "--name",
        type=c_identifier,
        default=None,
        help="modelIdentifier and file name (default: cobot_plant, or the controller's "
        "name with - -> _)",
    )
    add_path_argument(p)
    add_robot_arguments(p)
    add_settings_argument(
        p,
        "run settings: a TOML file or a preset "
        f"{list(SETTINGS_PRESETS)}; the options below override it (default: "
        f"{DEFAULT_SETTINGS_PRESET}, as simulate's)",
    )
    add_duration_argument(
        p,
        "duration, s: the default experiment's stop time, and the span a noisy "
        "human's noise is tabulated for (default: the path's)",
    )
    add_sample_period_argument(p, "sample period, s (default 1e-3)")
    add_reference_arguments(p)
    _add_controller_options(p)
    h = p.add_argument_group("human (the plant's; give the controller the same)")
    add_human_argument(h)
    add_seed_argument(h)
    p.set_defaults(func=run)


def _add_controller_options(p: argparse.ArgumentParser) -> None:
    """The ``controller`` group (``--controller``, ``--gain``, ``--force-robot``), a gains file."""
    c = p.add_argument_group("controller")
    c.add_argument(
        "--controller",
        default=None,
        help=f"one of {list(CONTROLLER_NAMES)} (default: the --gains-file's, else "
        f"{RECOMMENDED_CONTROLLER})",
    )
    add_gain_argument(c, "start value of a gain (a tunable parameter; repeatable)")
    add_gains_file_argument(
        p,
        HELP + "; the gains' start values, and its robot unless --params or --links "
        "is given (give it to the plant too, for the same robot)",
    )
    c.add_argument(
        "--force-robot",
        action="store_true",
        help="build the controller for --params/--links although --gains-file was tuned "
        "for another robot (a warning instead of a refusal)",
    )


def run(args: argparse.Namespace) -> int:
    """Execute ``export-fmu``."""
    plant = args.kind == "plant"
    if plant and (args.controller is not None or args.gain):
        raise CLIError("--controller and --gain apply to the controller FMU, not to 'plant'")
    if args.force_robot and (plant or args.gains_file is None):
        raise CLIError("--force-robot applies to the controller FMU with --gains-file")
    # the controller FMU is an artefact for one robot: gains tuned for another are
    # refused, as by export-c (the plant, a model of the robot, is only warned about)
    force = None if plant else args.force_robot
    controller, gains, params = gains_and_robot(args, RECOMMENDED_CONTROLLER, args.path, force)
    apply_gain_options(args.gain, gains)
    settings = read_settings(args.settings)
    t_f = settings.timing.t_f if args.t_f is None else args.t_f
    path = read_path(args.path, t_f)
    common: dict[str, Any] = dict(
        fmi_version=args.fmi_version,
        params=params,
        settings=settings,
        t_f=args.t_f,
        T_s=args.T_s,
        reference=args.reference,
        start=args.start,
    )
    try:
        out, stage = _export(args, plant, controller, gains, path, settings, common)
    except RuntimeError as exc:  # no C compiler, or the build failed: not a bug
        raise CLIError(str(exc)) from None
    print(f"wrote {stage.final(out.path)}")
    print(f"  inputs: {', '.join(out.inputs)}")
    print(f"  outputs: {', '.join(out.outputs)}")
    if out.parameters:
        print(f"  tunable parameters: {', '.join(out.parameters)}")
    print(f"  sample period (default step): {out.T_s:g} s; stop time {out.stop_time:g} s")
    return 0


def _export(
    args: argparse.Namespace,
    plant: bool,
    controller: str,
    gains: dict[str, float],
    path: Any,
    settings: Any,
    common: dict[str, Any],
) -> tuple[Any, OutputDir]:
    """Write the FMU into the staged output folder; its export record and the folder."""
    from ..deploy.fmu import export_controller_fmu, export_plant_fmu

    with OutputDir(args.out, "export-fmu") as stage:
        human: Any = args.human
        if args.seed is not None:
            from ..simulation.human import get_human

            human = get_human(settings.human if human is None else human, seed=args.seed)
        if plant:
            kw = {} if args.name is None else {"name": args.name}
            out = export_plant_fmu(stage.stage, path, human, **kw, **common)
        else:
            out = export_controller_fmu(
                stage.stage,
                controller,
                gains=gains or None,
                path=path,
                human=human,
                name=args.name,
                **common,
            )
    return out, stage
