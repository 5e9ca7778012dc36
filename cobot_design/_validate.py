"""Input validation shared by every layer: real numbers and arrays, else ``ValueError``.

Each check names the field and shows the offending value, so a user can tell which
argument (or parameter-file entry) to fix. Numbers must be real: integers and floats
(numpy's included) pass; strings, complex numbers, booleans and ``None`` do not, even
where numpy or ``float`` would convert them silently ("1.5" to 1.5, ``None`` to NaN,
1 + 2j to 1 with a warning, ``True`` to 1.0: ``L1 = true`` in a parameter file is a
mistake, not a length of 1 m). :func:`real_array` still accepts boolean arrays (flags
logged by a simulation).

Names that become file names or C identifiers are checked by :func:`identifier`
against :data:`IDENTIFIER_PATTERN`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "real",
    "positive",
    "nonnegative",
    "positive_int",
    "at_most",
    "real_array",
    "finite_array",
    "identifier",
    "IDENTIFIER_PATTERN",
    "unknown_keys",
]

#: Names that become a file name or a C identifier (a chain's name, the base name of
#: exported C): an ASCII letter, then up to 63 letters, digits or underscores. This is a
#: C identifier that no C compiler truncates (C99 guarantees 63 significant characters),
#: a file stem on every file system, and it cannot hold a path separator, ``..``, a
#: space, a quote or a comment delimiter (``*/``), so it is safe to paste into C source,
#: Markdown and file names unescaped.
IDENTIFIER_PATTERN = r"[A-Za-z][A-Za-z0-9_]{0,63}"
_IDENTIFIER = re.compile(IDENTIFIER_PATTERN)

#: Vectors up to this length are shown whole in a "must be finite" message; longer
#: arrays (and any 2-d array) show the first non-finite entry or row with its index.
_SHOW_WHOLE = 8


def unknown_keys(given: Iterable[Any], allowed: Iterable[Any], *, order: str = "sorted") -> list:
    """The keys of ``given`` that ``allowed`` does not hold.

    The one check behind every "unknown key" error of the package; each caller words its
    message (naming the key, its value and what is allowed).

    Parameters
    ----------
    given : iterable
        Keys given (a mapping gives its keys).
    allowed : iterable
        Keys accepted.
    order : {"sorted", "given"}
        Sorted (by ``str``), or in the order of ``given``.

    Returns
    -------
    list
        The unknown keys; empty when every key is allowed.

    Examples
    --------
    >>> unknown_keys({"b": 1, "a": 2, "c": 3}, ("c",))
    ['a', 'b']
    >>> unknown_keys(["b", "a"], (), order="given")
    ['b', 'a']
    """
    if order not in ("sorted", "given"):
        raise ValueError(f"order must be 'sorted' or 'given', got {order!r}")
    ok = set(allowed)
    bad = [k for k in given if k not in ok]
    return sorted(bad, key=str) if order == "sorted" else bad


def _scalar_like(value: Any) -> bool:
    """Not a string, a complex number or a sequence (objects are left to ``float``)."""
    if isinstance(value, (str, bytes, bool, np.bool_)):
        return False
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged sequences
        return False
    return arr.ndim == 0 and arr.dtype.kind in "biufO"


def real(name: str, value: Any) -> float:
    """A finite real number, as a float.

    Parameters
    ----------
    name : str
        The field, as the user knows it (used in the message).
    value : Any
        The value to check.

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    ValueError
        ``"{name} must be a real number, got ..."`` or ``"{name} must be finite, got ..."``.

    Examples
    --------
    >>> real("L1", 0.32)
    0.32
    >>> real("L1", "0.32")
    Traceback (most recent call last):
    ...
    ValueError: L1 must be a real number, got '0.32'
    >>> real("L1", True)
    Traceback (most recent call last):
    ...
    ValueError: L1 must be a real number, got True
    """
    try:
        v = float(value) if _scalar_like(value) else None
    except (TypeError, ValueError):
        v = None
    except OverflowError:  # an integer beyond float's range: its repr may be huge
        digits = int(int(value).bit_length() * math.log10(2)) + 1
        raise ValueError(f"{name} must be finite, got an integer of ~{digits} digits") from None
    if v is None:
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


def _signed(name: str, value: Any, requirement: str) -> float:
    try:
        return real(name, value)
    except ValueError as exc:
        raise ValueError(f"{exc} ({name} must be {requirement})") from None


def positive(name: str, value: Any) -> float:
    """A finite real number > 0, as a float.

    Parameters
    ----------
    name : str
        The field (used in the message).
    value : Any
        The value to check.

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    ValueError
        Naming the field and the value; a non-finite or non-real value is reported as such,
        and the message says the field must be positive.

    Examples
    --------
    >>> positive("T_s", 1e-3)
    0.001
    >>> positive("T_s", 0)
    Traceback (most recent call last):
    ...
    ValueError: T_s must be positive, got 0.0
    >>> positive("T_s", float("nan"))
    Traceback (most recent call last):
    ...
    ValueError: T_s must be finite, got nan (T_s must be positive)
    """
    v = _signed(name, value, "positive")
    if v <= 0.0:
        raise ValueError(f"{name} must be positive, got {v!r}")
    return v


def nonnegative(name: str, value: Any) -> float:
    """A finite real number >= 0, as a float.

    Parameters
    ----------
    name : str
        The field (used in the message).
    value : Any
        The value to check.

    Returns
    -------
    float
        ``float(value)``.

    Raises
    ------
    ValueError
        Naming the field and the value (see :func:`positive`).

    Examples
    --------
    >>> nonnegative("inertia", -1)
    Traceback (most recent call last):
    ...
    ValueError: inertia must be non-negative, got -1.0
    """
    v = _signed(name, value, "non-negative")
    if v < 0.0:
        raise ValueError(f"{name} must be non-negative, got {v!r}")
    return v


def positive_int(name: str, value: Any) -> int:
    """``value`` as an ``int`` >= 1 (an integral float such as ``4.0`` is accepted).

    Parameters
    ----------
    name : str
        Field name for the error message.
    value : Any
        The number given.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        ``value`` is not a whole number >= 1 (a bool, NaN, 2.5, 0, a string...), or is
        an integer too large for a float (10**309: an ``OverflowError`` before).
    """
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )
    if isinstance(value, int) and abs(value).bit_length() > 1023:  # float() overflows
        digits = int(abs(value).bit_length() * math.log10(2)) + 1  # its repr may not print
        raise ValueError(
            f"{name} must be a positive integer below 2**1023, got one of about {digits} digits"
        )
    if not ok or not math.isfinite(float(value)) or not float(value).is_integer() or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def at_most(name: str, value: float, bound: float, unit: str = "", why: str = "") -> float:
    """Refuse a (checked, real) value above a documented sanity bound.

    Parameters
    ----------
    name : str
        The field (used in the message).
    value : float
        The value, already checked by :func:`real` or :func:`positive`.
    bound : float
        The largest accepted value.
    unit : str
        Unit shown after the numbers in the message, e.g. ``"m"``.
    why : str
        Where the bound comes from, appended to the message.

    Returns
    -------
    float
        ``value``.

    Raises
    ------
    ValueError
        ``"{name} = {value} {unit} exceeds the bound {bound} {unit} ({why})"``.

    Examples
    --------
    >>> at_most("L1", 1e308, 100.0, "m")
    Traceback (most recent call last):
    ...
    ValueError: L1 = 1e+308 m exceeds the bound 100.0 m
    """
    if value > bound:
        u = f" {unit}" if unit else ""
        reason = f" ({why})" if why else ""
        raise ValueError(f"{name} = {value!r}{u} exceeds the bound {bound!r}{u}{reason}")
    return value


def identifier(name: str, value: Any) -> str:
    """A name safe as a file stem and a C identifier (:data:`IDENTIFIER_PATTERN`).

    Parameters
    ----------
    name : str
        The field (used in the message).
    value : Any
        The value to check.

    Returns
    -------
    str
        ``value``.

    Raises
    ------
    ValueError
        When ``value`` is not a string matching :data:`IDENTIFIER_PATTERN`.

    Examples
    --------
    >>> identifier("name", "chain3")
    'chain3'
    >>> identifier("name", "../../x")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: name must be a C identifier and file stem, ..., got '../../x'
    """
    if not isinstance(value, str) or not _IDENTIFIER.fullmatch(value):
        raise ValueError(
            f"{name} must be a C identifier and file stem, {IDENTIFIER_PATTERN} (a letter, "
            f"then letters, digits or underscores, 64 characters at most), got {value!r}"
        )
    return value


def _shape_text(shape: Sequence[int | None]) -> str:
    dims = ["n" if d is None else str(d) for d in shape]
    return f"({dims[0]},)" if len(dims) == 1 else "(" + ", ".join(dims) + ")"


def _fits(actual: tuple[int, ...], shape: Sequence[int | None]) -> bool:
    return len(actual) == len(shape) and all(
        d is None or a == d for a, d in zip(actual, shape, strict=True)
    )


def finite_array(name: str, arr: np.ndarray, *, unit: str = "") -> np.ndarray:
    """Check that every entry of a float array is finite.

    Parameters
    ----------
    name : str
        The field (used in the message).
    arr : numpy.ndarray
        A float array.
    unit : str
        Unit shown after the offending value in the message, e.g. ``"rad"``.

    Returns
    -------
    numpy.ndarray
        ``arr``.

    Raises
    ------
    ValueError
        ``"{name} must be finite, got ..."``: a short vector is shown whole; otherwise the
        first non-finite entry (or row, of a 2-d array) with its index
        (``"q must be finite, got q[1] = [nan, 0.0] rad"``).
    """
    ok = np.isfinite(arr)
    if ok.all():
        return arr
    suffix = f" {unit}" if unit else ""
    if arr.ndim == 0:
        shown = repr(float(arr))
    elif arr.ndim == 1 and arr.size <= _SHOW_WHOLE:
        shown = repr(arr.tolist())
    elif arr.ndim <= 2:
        i = int(np.argmin(ok.reshape(arr.shape[0], -1).all(axis=1)))
        shown = f"{name}[{i}] = {arr[i].tolist()!r}"
    else:
        index = np.unravel_index(int(np.argmin(ok)), arr.shape)
        where = ", ".join(str(int(k)) for k in index)
        shown = f"{name}[{where}] = {float(arr[index])!r}"
    raise ValueError(f"{name} must be finite, got {shown}{suffix}")


def real_array(
    name: str,
    value: Any,
    shape: Sequence[int | None] | None = None,
    *,
    finite: bool = True,
    unit: str = "",
) -> np.ndarray:
    """A real array of the given shape, as floats, finite unless told otherwise.

    Parameters
    ----------
    name : str
        The field (used in the message).
    value : array_like
        The value to check.
    shape : sequence of int or None, optional
        Required shape; ``None`` entries match any length (``(None, 2)`` is n x 2).
        A 1-d shape also accepts a row or a column vector of that many entries. Any
        shape if None.
    finite : bool
        Also require every entry to be finite (see :func:`finite_array`).
    unit : str
        Unit shown after a non-finite value in the message.

    Returns
    -------
    numpy.ndarray
        A new float array of ``shape``.

    Raises
    ------
    ValueError
        ``"{name} must be numeric ..."``, ``"{name} must have shape ..."`` or
        ``"{name} must be finite ..."``, showing the value.

    Examples
    --------
    >>> real_array("q", [[0.1], [0.2]], (2,))
    array([0.1, 0.2])
    >>> real_array("q", [0.1, 0.2, 0.3], (2,))
    Traceback (most recent call last):
    ...
    ValueError: q must have shape (2,), got shape (3,)
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nested sequences
        raise ValueError(f"{name} must be numeric, got {value!r}") from None
    # only booleans, integers and reals: numpy would turn None into NaN and the string
    # "1.5" into 1.5 silently, and drop the imaginary part of complex numbers
    if raw.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be numeric (real numbers), got {value!r}")
    arr = raw.astype(float)
    if shape is not None and not _fits(arr.shape, shape):
        n = shape[0] if len(shape) == 1 else None
        vector = arr.ndim < 2 or (arr.ndim == 2 and 1 in arr.shape)
        if n is not None and arr.size == n and vector:
            arr = arr.reshape(n)  # a scalar for n = 1, a row or a column vector
        else:
            raise ValueError(f"{name} must have shape {_shape_text(shape)}, got shape {arr.shape}")
    return finite_array(name, arr, unit=unit) if finite else arr
