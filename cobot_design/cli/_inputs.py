"""Input files of the commands, read at one boundary that names the file in every error.

Whatever goes wrong while one input file is read (it does not exist, is a folder, cannot
be read, is not UTF-8, not TOML, nested too deeply, or has the wrong structure so that
the loader trips over a ``KeyError`` or ``TypeError``) becomes one :class:`CLIError`
naming the option and the file. Only the reading of that file is guarded, so the same
exceptions elsewhere still surface as bugs.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ._names import DEFAULT_SETTINGS_PRESET, PATH_NAMES, SETTINGS_PRESETS
from ._output import CLIError
from ._types import link_count

if TYPE_CHECKING:
    from ..simulation.settings import RunSettings

__all__ = [
    "reading",
    "read_params",
    "read_path",
    "read_settings",
    "add_robot_arguments",
    "read_robot",
    "path_names",
    "path_choices",
    "path_help",
]

#: The paper's equation of each built-in path, for the help.
_EQUATIONS = {"circle": "Eq. 11", "ellipse": "Eq. 12"}


def path_names() -> tuple[str, ...]:
    """The path names ``--path`` takes: the built-in ones, and any registered since.

    The registry (:data:`cobot_design.paths.registry.PATHS`) is read only when it is
    loaded already (a script that registered a path before calling the CLI), so
    ``--help`` loads no layer.

    Returns
    -------
    tuple of str
        Sorted.
    """
    registry = sys.modules.get("cobot_design.paths.registry")
    return PATH_NAMES if registry is None else registry.path_names()


def path_choices() -> str:
    """What ``--path`` takes, for a help text: the names (:func:`path_names`) and the rest.

    Returns
    -------
    str
    """
    names = ", ".join(f"{n} ({_EQUATIONS[n]})" if n in _EQUATIONS else n for n in path_names())
    return f"{names}, a generated path 'generated:<family>:<seed>' or a waypoint file x,y per line"


def path_help() -> str:
    """The ``--path`` help of every command that reads it with :func:`read_path`.

    Returns
    -------
    str
    """
    return f"{path_choices()} (default: circle)"


def check_file(option: str, path: str | os.PathLike[str], what: str) -> Path:
    p = Path(path)
    if str(path) == "":
        raise CLIError(f"{option} must name a {what}, got an empty string")
    if not p.exists():
        raise CLIError(f"{option} {str(path)!r}: no such file")
    if p.is_dir():
        raise CLIError(f"{option} {str(path)!r} is a folder, not a {what}")
    return p


@contextlib.contextmanager
def reading(option: str, path: str | os.PathLike[str]) -> Iterator[None]:
    """Turn any failure to read input file ``path`` (given by ``option``) into a CLIError.

    Parameters
    ----------
    option : str
        The option naming the file (``"--params"``).
    path : path-like
        The file.

    Yields
    ------
    None

    Raises
    ------
    CLIError
        One line naming ``option`` and ``path``.
    """
    where = f"{option} {str(path)!r}"
    try:
        yield
    except CLIError:
        raise
    except UnicodeDecodeError as exc:
        raise CLIError(f"{where}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except ValueError as exc:
        msg = str(exc)  # the library's message may name the file already
        raise CLIError(f"{option}: {msg}" if str(path) in msg else f"{where}: {msg}") from None
    except OSError as exc:
        raise CLIError(f"{where}: cannot read: {exc.strerror or exc}") from None
    except RecursionError:
        raise CLIError(f"{where}: nested too deeply to be read") from None
    except MemoryError:
        raise CLIError(f"{where}: too large to be read into memory") from None
    except (KeyError, TypeError, AttributeError, IndexError) as exc:
        raise CLIError(f"{where}: malformed content ({type(exc).__name__}: {exc})") from None


def read_params(path: str | None, option: str = "--params") -> Any:
    """Load a TOML parameter file for the CLI, or ``None`` when no file was given.

    Parameters
    ----------
    path : str or None
        The file (``--params``).
    option : str
        Option name for messages.

    Returns
    -------
    CobotParams or ChainParams or None

    Raises
    ------
    CLIError
        Naming the option and the file.
    """
    if path is None:
        return None
    from ..params import load_params

    p = check_file(option, path, "TOML parameter file")
    with reading(option, p):
        return load_params(p)


def read_path(path: str, t_f: float | None = None, option: str = "--path") -> Any:
    """A path name or a generated-path spec as is, or the waypoint file loaded as a Curve.

    Parameters
    ----------
    path : str
        A name of the path registry (:data:`cobot_design.paths.registry.PATHS`:
        ``"circle"``, ``"ellipse"`` and any registered), a generated-path spec
        ``"generated:<family>:<seed>"`` (:mod:`cobot_design.paths.generate`) or a
        waypoint file.
    t_f : float, optional
        Traversal duration of a waypoint file, s (default 20).
    option : str
        Option name for messages.

    Returns
    -------
    str or Curve

    Raises
    ------
    CLIError
        Naming the option and the file.
    """
    if path in PATH_NAMES:
        return path
    from ..paths.generate import generated_path, is_generated
    from ..paths.registry import PATHS

    if path in PATHS:  # a registered name: simulate resolves it
        return path
    if is_generated(path):  # "generated:<family>:<seed>": simulate resolves the spec
        try:
            return generated_path(path).name
        except ValueError as exc:
            raise CLIError(f"{option}: {exc}") from None
    from ..paths.curves import load_curve

    p = Path(path)
    if not p.exists():
        raise CLIError(
            f"{option} must be one of {', '.join(path_names())}, a generated path "
            f"'generated:<family>:<seed>' or a waypoint file of x,y points in m; "
            f"{path!r} is neither (no such file)"
        )
    p = check_file(option, path, "waypoint file")
    with reading(option, p):
        return load_curve(p, t_f=20.0 if t_f is None else t_f)


def read_settings(value: str | None) -> RunSettings:
    """``--settings``: a preset name or a TOML settings file (``prototype`` when not given).

    Parameters
    ----------
    value : str or None
        A name of :data:`~cobot_design.simulation.settings.PRESETS` or a file as
        ``simulate --save-settings`` writes.

    Returns
    -------
    RunSettings

    Raises
    ------
    ValueError
        Naming the file and the offending key or value.
    """
    from ..simulation.settings import load_settings, preset

    if value is None or value in SETTINGS_PRESETS:
        return preset(value or DEFAULT_SETTINGS_PRESET)
    if not os.path.lexists(value):  # a mistyped preset, most likely
        raise CLIError(
            f"--settings must be a preset {list(SETTINGS_PRESETS)} or a settings file "
            f"(TOML, as simulate --save-settings writes); {value!r} is neither"
        )
    return load_settings(value)


def add_robot_arguments(p: argparse.ArgumentParser, links_note: str = "") -> None:
    """``--params TOML`` or ``--links N`` (exclusive): the robot of a command.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    links_note : str
        What the command adds to ``--links``' help (e.g. the N it supports).
    """
    robot = p.add_mutually_exclusive_group()
    robot.add_argument(
        "--params",
        default=None,
        metavar="TOML",
        help="robot parameter file (CobotParams or a chain of N links; default: Table 1)",
    )
    robot.add_argument(
        "--links",
        type=link_count,
        default=None,
        metavar="N",
        help="the example N-link cobot (cobot_design.params.example_chain: the paper's reach "
        "and build); 2 means Table 1" + links_note,
    )


def read_robot(args: argparse.Namespace) -> Any:
    """The robot of :func:`add_robot_arguments`' options, or ``None`` (Table 1).

    Parameters
    ----------
    args : argparse.Namespace
        With ``params`` and ``links``.

    Returns
    -------
    CobotParams or ChainParams or None

    Raises
    ------
    CLIError
        A parameter file that cannot be read, or ``--links`` below 2.
    """
    params = read_params(args.params)
    if args.links is not None and args.links != 2:
        if args.links < 2:
            raise CLIError(f"--links must be at least 2, got {args.links}")
        from ..params import example_chain

        params = example_chain(args.links)
    return params
