"""The options that describe a run, declared once for every command that takes them.

``simulate``, ``export-fmu``, ``stability`` and ``export-c --onboard`` describe a run with the
same options: the path (``--path``), its duration (``--t-f``), the sample period (``--T-s``),
the reference mode and the start (``--reference``, ``--start``), the human (``--human``,
``--seed``), the run settings (``--settings``) and single gains (``--gain``). Each option's
name, type and value check live here; a command passes only what its help says about its
own default.
"""

from __future__ import annotations

import argparse
from typing import Any

from ._inputs import path_help
from ._names import HUMAN_NAMES
from ._output import CLIError
from ._types import non_negative_int, positive_float

__all__ = [
    "add_path_argument",
    "add_duration_argument",
    "deprecated_alias",
    "add_sample_period_argument",
    "add_reference_arguments",
    "add_human_argument",
    "add_seed_argument",
    "add_settings_argument",
    "add_gain_argument",
    "apply_gain_options",
]

#: What each argparse container (a parser or an argument group) is called here.
Container = argparse.ArgumentParser | argparse._ArgumentGroup


def add_path_argument(p: Container, help: str | None = None) -> None:
    """``--path``: a path name, a generated-path spec or a waypoint file (default circle).

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    help : str, optional
        Its help (default :func:`~cobot_design.cli._inputs.path_help`, made when the
        parser is, so it lists the paths registered by then).
    """
    p.add_argument("--path", default="circle", help=path_help() if help is None else help)


def add_duration_argument(p: Container, help: str, *, aliases: tuple[str, ...] = ()) -> None:
    """``--t-f``: the run's duration (traversal time), s, positive (default ``None``).

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    help : str
        Its help: what the duration means for the command and its default.
    aliases : tuple of str
        Deprecated spellings, accepted without a help line; :func:`deprecated_alias`
        says which one was given.
    """
    p.add_argument("--t-f", type=positive_float, default=None, help=help)
    for alias in aliases:
        p.add_argument(
            alias,
            dest="t_f",
            type=positive_float,
            action=_Alias,
            default=None,
            help=argparse.SUPPRESS,
        )


class _Alias(argparse.Action):
    """Store the value under the new option's ``dest`` and note the old spelling used."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        namespace.aliases_given = {
            **getattr(namespace, "aliases_given", {}),
            self.dest: option_string,
        }


def deprecated_alias(args: argparse.Namespace, dest: str) -> str | None:
    """The deprecated option that gave ``dest`` (:func:`add_duration_argument`), or None.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.
    dest : str
        The option's destination (``"t_f"``).

    Returns
    -------
    str or None
        The old spelling (``"--duration"``) when it was used.
    """
    return getattr(args, "aliases_given", {}).get(dest)


def add_sample_period_argument(p: Container, help: str) -> None:
    """``--T-s``: the controller's sample period, s, positive (default ``None``).

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    help : str
        Its help, with the command's default.
    """
    p.add_argument("--T-s", type=positive_float, default=None, help=help)


def add_reference_arguments(
    p: Container,
    *,
    start: bool = True,
    default: str | None = None,
    default_note: str = "the settings', time",
) -> None:
    """``--reference time|path`` and ``--start auto|paper|path``: how a run follows its path.

    By default both are ``None``: the settings' value (time-indexed, automatic start).

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        The command's parser.
    start : bool
        Also declare ``--start``.
    default : str, optional
        ``--reference``'s default (``None``: the settings').
    default_note : str
        What ``--reference``'s help says its default is.
    """
    p.add_argument(
        "--reference",
        choices=["time", "path"],
        default=default,
        help=f"time-indexed (the paper's) or path-indexed reference (default: {default_note})",
    )
    if start:
        p.add_argument(
            "--start",
            choices=["auto", "paper", "path"],
            default=None,
            help="initial pose: paper's table, IK of the path start, or auto (default: the "
            "settings', auto)",
        )


def add_human_argument(p: Container) -> None:
    """``--human NAME``: a human model (default: the settings').

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    """
    p.add_argument(
        "--human",
        default=None,
        help=f"one of {list(HUMAN_NAMES)} (default: the settings', leader)",
    )


def add_seed_argument(p: Container) -> None:
    """``--seed N``: the noise seed of the human model.

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    """
    p.add_argument(
        "--seed", type=non_negative_int, default=None, help="noise seed of the human model"
    )


def add_settings_argument(p: Container, help: str) -> None:
    """``--settings FILE.toml|PRESET``: the run settings the other options override.

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    help : str
        Its help, with the command's default.
    """
    p.add_argument("--settings", default=None, metavar="FILE.toml|PRESET", help=help)


def add_gain_argument(p: Container, help: str) -> None:
    """``--gain NAME=VALUE`` (repeatable): one controller gain.

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the option goes.
    help : str
        Its help.
    """
    p.add_argument("--gain", action="append", default=[], metavar="NAME=VALUE", help=help)


def apply_gain_options(items: list[str], gains: dict[str, Any]) -> dict[str, Any]:
    """Set each ``--gain NAME=VALUE`` of ``items`` in ``gains`` (in place, and returned).

    Parameters
    ----------
    items : list of str
        The ``--gain`` values.
    gains : dict
        Gains by name, updated.

    Returns
    -------
    dict
        ``gains``.

    Raises
    ------
    CLIError
        An item without ``=`` or whose value is not a number.
    """
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise CLIError(f"--gain must be NAME=VALUE, got {item!r}")
        try:
            gains[name.strip()] = float(value)
        except ValueError:
            raise CLIError(f"--gain {name}: not a number: {value!r}") from None
    return gains
