"""The ``--gains-file PATH`` option shared by simulate, reproduce, stability and export-c.

A gains file names the robot its gains were tuned for
(:mod:`cobot_design.tuning.gains_file`). The commands that take ``--params``/``--links``
resolve the robot to run with :func:`robot_for_gains`:

- neither option given: the file's robot runs (its tuned robot parameters, e.g. a
  co-designed gear, included); a file that does not know its robot (written before it
  was recorded, without tuned parameters) leaves the command's default, Table 1, and so
  does a file whose robot Table 1 matches (a robust tuning that spread the masses and
  friction around Table 1 records the middle of each range, which is not Table 1: the
  gains were tuned for every robot in the ranges, Table 1 among them);
- ``--params``/``--links`` given: that robot runs. It must have the file's number of
  links (the gains' layout) and the values of the file's tuned robot parameters (they
  are part of the design): otherwise the command refuses, naming them. A robot that
  differs from the file's in other parameters runs with one warning line on stderr
  naming both robots (name and :func:`~cobot_design.tuning.gains_file.robot_hash`) and
  the differing parameters.
- ``export-c --controller`` compiles the robot into code for the board: there a
  ``--params`` robot other than the file's (tuned parameters included) is refused with
  that line, unless ``--force-robot`` turns the refusal into the warning.

``reproduce`` runs the paper's robot only: it refuses a file with tuned robot
parameters or another layout, and warns for a file tuned on another robot
(:func:`check_paper_robot`).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import TYPE_CHECKING, Any

from ._output import CLIError

if TYPE_CHECKING:
    from ..tuning.gains_file import GainsFile

HELP = "gains.json as `cobot-design tune` writes it ({controller, gains: {name: value}})"

#: Relative tolerance of "the same value" of a tuned robot parameter.
_RTOL = 1e-9
#: Differing parameters named in a warning; the others are counted.
_SHOWN = 4


def add_gains_file_argument(
    p: argparse.ArgumentParser | argparse._ArgumentGroup, help: str = HELP
) -> None:
    """Add ``--gains-file PATH`` to ``p``."""
    p.add_argument("--gains-file", default=None, metavar="PATH", help=help)


def read_gains(
    path: str | None, controller: str | None, experiment: str | None = None
) -> GainsFile | None:
    """The ``--gains-file``, checked against ``--controller`` (``None`` without a file).

    The file's controller is used when ``--controller`` is not given (``None``); a
    different one given explicitly is an error naming both. ``experiment`` (the path,
    e.g. ``"circle"``) selects the file's gains for that experiment where it has them.
    """
    if path is None:
        return None
    from ..tuning.gains_file import read_gains_file

    gf = read_gains_file(path, experiment)
    if controller is not None and controller != gf.controller:
        raise ValueError(
            f"--gains-file {path} holds gains of controller {gf.controller!r}, "
            f"not of --controller {controller!r}"
        )
    return gf


def gains_from_file(
    path: str | None, controller: str | None, default: str, experiment: str | None = None
) -> tuple[str, dict[str, float]]:
    """The controller to run and the gains of ``--gains-file`` (empty without a file).

    As :func:`read_gains`; ``default`` is the controller without a file.
    """
    gf = read_gains(path, controller, experiment)
    if gf is None:
        return controller or default, {}
    return gf.controller, dict(gf.gains)


def describe_robot(robot: Any) -> str:
    """A robot as a noun phrase with its hash (Table 1's for ``None``), for messages.

    ``"Table 1's robot (hash)"``, ``"a 2-link robot other than Table 1's (hash)"`` or
    ``"the N-link robot 'name' (hash)"``.
    """
    from ..params import CobotParams
    from ..tuning.gains_file import robot_hash

    robot = CobotParams() if robot is None else robot
    if robot == CobotParams():
        name = "Table 1's robot"
    elif isinstance(robot, CobotParams):
        name = "a 2-link robot other than Table 1's"
    else:
        name = f"the {robot.n_links}-link robot {robot.name!r}"
    return f"{name} ({robot_hash(robot)})"


def _mismatch(gf: GainsFile, robot: Any, source: str) -> str | None:
    """The robots and their differing parameters in one line; ``None`` if they match."""
    diffs = gf.differences(robot)
    if not diffs:
        return None
    shown = "; ".join(diffs[:_SHOWN])
    if len(diffs) > _SHOWN:
        shown += f"; and {len(diffs) - _SHOWN} more"
    return (
        f"--gains-file {gf.path} was tuned for {describe_robot(gf.robot)}, "
        f"this run's robot is {describe_robot(robot)} ({source}): {shown}"
    )


def _warn(gf: GainsFile, robot: Any, source: str) -> None:
    line = _mismatch(gf, robot, source)
    if line is not None:
        print(f"warning: {line}", file=sys.stderr)


def robot_for_gains(
    gf: GainsFile | None, robot: Any, source: str, force: bool | None = None
) -> Any:
    """The robot to run with a gains file (module notes).

    Parameters
    ----------
    gf : GainsFile or None
        The ``--gains-file`` (``None``: none given).
    robot : CobotParams or ChainParams or None
        The robot of ``--params``/``--links``; ``None`` when neither was given.
    source : str
        Where ``robot`` comes from, for messages (``"--params FILE"``).
    force : bool, optional
        ``None`` (simulate, stability): another robot is warned about, contradicting
        tuned parameters are refused. ``False`` (export-c): another robot, tuned
        parameters included, is refused; ``True`` (``--force-robot``): it is warned
        about.

    Returns
    -------
    CobotParams or ChainParams or None
        ``None``: the command's default robot (Table 1).

    Raises
    ------
    CLIError
        ``robot`` has another number of links than the gains' layout, or other values
        of the file's tuned robot parameters (unless ``force``), or differs from the
        file's robot with ``force=False``.
    """
    if gf is None:
        return robot
    if robot is None:
        from ..params import CobotParams

        mine = gf.robot
        if mine is None and gf.n_links != 2:
            raise CLIError(
                f"--gains-file {gf.path} holds gains of a {gf.n_links}-link robot and "
                f"names no robot: give it with --params or --links"
            )
        if mine is not None and gf.n_links == 2 and not gf.differences(CobotParams()):
            return None  # Table 1 is one of the robots the gains were tuned for
        if mine is not None and mine != CobotParams():
            print(
                f"note: running the robot of --gains-file {gf.path}, {describe_robot(mine)}.",
                file=sys.stderr,
            )
        return mine
    if robot.n_links != gf.n_links:
        raise CLIError(
            f"--gains-file {gf.path} holds gains of a {gf.n_links}-link robot; "
            f"{source} is a {robot.n_links}-link robot"
        )
    values = robot.symbol_values()
    conflict = {
        k: v
        for k, v in gf.params.items()
        if k not in values or not math.isclose(values[k], v, rel_tol=_RTOL)
    }
    if force is False:
        line = _mismatch(gf, robot, source)
        if line is not None:
            raise CLIError(
                f"{line}; leave out {source.split()[0]} to compile in the file's robot, "
                f"or add --force-robot"
            )
    if conflict and not force:
        tuned = ", ".join(f"{k}={v:g}" for k, v in conflict.items())
        here = ", ".join(f"{k}={values[k]:g}" if k in values else f"no {k}" for k in conflict)
        raise CLIError(
            f"--gains-file {gf.path} was tuned together with the robot parameters "
            f"{tuned}; {source} has {here}: leave out {source.split()[0]} to run the "
            f"file's robot, or give those values"
        )
    _warn(gf, robot, source)
    return robot


def gains_and_robot(
    args: argparse.Namespace,
    default: str,
    experiment: str | None = None,
    force: bool | None = None,
) -> tuple[str, dict[str, float], Any]:
    """``--gains-file`` with ``--controller`` and ``--params``/``--links`` (module notes).

    ``force`` is :func:`robot_for_gains`'s: ``None`` warns about another robot (a
    run), ``False`` refuses it (an artefact for the robot: the controller FMU), ``True``
    (``--force-robot``) warns.

    Returns
    -------
    controller : str
        The file's, ``--controller`` or ``default``.
    gains : dict of str to float
        The file's gains (empty without a file).
    robot : CobotParams or ChainParams or None
        :func:`robot_for_gains`; ``None`` is Table 1.
    """
    from ._inputs import read_robot

    gf = read_gains(args.gains_file, args.controller, experiment)
    given = read_robot(args)
    if given is None and args.links == 2:  # Table 1, given explicitly
        from ..params import CobotParams

        given = CobotParams()
    robot = robot_for_gains(gf, given, robot_source(args), force)
    if gf is None:
        return args.controller or default, {}, robot
    return gf.controller, dict(gf.gains), robot


def robot_source(args: argparse.Namespace) -> str:
    """How the command line chose its robot: ``--params FILE``, ``--links N``."""
    if getattr(args, "params", None) is not None:
        return f"--params {args.params}"
    if getattr(args, "links", None) is not None:
        return f"--links {args.links}"
    return "Table 1"


def check_paper_robot(gf: GainsFile, command: str) -> None:
    """For a command that runs the paper's robot only: refuse or warn (module notes).

    Raises
    ------
    CLIError
        The file's gains are laid out for another number of links, or were tuned
        together with robot parameters (which the command cannot apply).
    """
    from ..params import CobotParams

    if gf.n_links != 2:
        raise CLIError(
            f"--gains-file {gf.path} holds gains of a {gf.n_links}-link robot; {command} "
            f"runs the paper's 2-link robot (Table 1): use simulate --gains-file"
        )
    if gf.params:
        tuned = ", ".join(f"{k}={v:g}" for k, v in gf.params.items())
        raise CLIError(
            f"--gains-file {gf.path} was tuned together with the robot parameters "
            f"{tuned}, and {command} runs the paper's robot (Table 1) only: use "
            f"simulate --gains-file, which runs the file's robot"
        )
    _warn(gf, CobotParams(), f"{command} runs the paper's robot")
