"""``argparse`` types that refuse bad option values with one line naming the option.

argparse reports a ``ValueError`` / ``ArgumentTypeError`` from a type function as
``argument --seed: invalid ... value`` or with our message; both name the option.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable

__all__ = [
    "positive_float",
    "non_negative_float",
    "non_negative_int",
    "positive_int",
    "int_at_least",
    "link_count",
    "c_identifier",
    "c_prefix",
    "c_type",
]

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
_PREFIX = re.compile(r"(?:[A-Za-z_][A-Za-z0-9_]{0,63})?")


def positive_float(text: str) -> float:
    """A finite number > 0.

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    float

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text!r}")
    return v


def non_negative_float(text: str) -> float:
    """A finite number >= 0.

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    float

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"must be zero or positive and finite, got {text!r}")
    return v


def _integer(text: str) -> int:
    """``text`` as an integer, or the one-line argparse error every integer option gives."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None


def non_negative_int(text: str) -> int:
    """An integer >= 0 (e.g. a noise seed).

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    int

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    v = _integer(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {v}")
    return v


def positive_int(text: str) -> int:
    """An integer >= 1.

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    int

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    v = _integer(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {v}")
    return v


def c_identifier(text: str) -> str:
    """A C identifier of at most 64 characters (it names files and C symbols).

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    str

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    if not _IDENT.fullmatch(text):
        raise argparse.ArgumentTypeError(
            f"must be a C identifier (letters, digits, '_', not starting with a digit, at "
            f"most 64 characters), got {text!r}"
        )
    return text


def c_prefix(text: str) -> str:
    """Empty, or the start of a C identifier (prefixed to the C function names).

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    str

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    if not _PREFIX.fullmatch(text):
        raise argparse.ArgumentTypeError(
            f"must be empty or a C identifier (letters, digits, '_', not starting with a "
            f"digit), got {text!r}"
        )
    return text


_C_TYPE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?: [A-Za-z_][A-Za-z0-9_]*){0,3}")


def c_type(text: str) -> str:
    """A C type name of one to four words (``int``, ``long long int``, ``int64_t``).

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    str

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    if not _C_TYPE.fullmatch(text):
        raise argparse.ArgumentTypeError(
            f"must be a C type name of one to four words (e.g. 'int', 'long long int'), "
            f"got {text!r}"
        )
    return text


def int_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``minimum`` (e.g. samples along a path, >= 2).

    Parameters
    ----------
    minimum : int
        The smallest value accepted.

    Returns
    -------
    callable
        ``str -> int``, raising :class:`argparse.ArgumentTypeError` (reported by
        argparse as one line naming the option) for anything else.
    """

    def parse(text: str) -> int:
        v = _integer(text)
        if v < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {v}")
        return v

    return parse


def link_count(text: str) -> int:
    """An argparse type: a number of links, 2 to :data:`~._names.MAX_LINKS`.

    One link is no cobot (the gear couples two joints at least), and the symbolic
    derivation of each model grows about 2.3x per link (N = 6 takes about 9 s).

    Parameters
    ----------
    text : str
        The option's value as typed.

    Returns
    -------
    int

    Raises
    ------
    argparse.ArgumentTypeError
        Reported by argparse as one line naming the option.
    """
    from ._names import MAX_LINKS

    v = _integer(text)
    if not 2 <= v <= MAX_LINKS:
        raise argparse.ArgumentTypeError(
            f"must be 2 to {MAX_LINKS} links (the gear couples two joints at least; the "
            f"symbolic derivation grows about 2.3x per link), got {v}"
        )
    return v
