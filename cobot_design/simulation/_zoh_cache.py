"""The first-order velocity filter's zero-order hold, kept on disk so warm runs skip scipy.

The prototype's filter ``w / (s + w)`` (realisation ``A = -w, B = 1, C = w``) is
discretised at ``T_s`` as ``scipy.signal.cont2discrete``'s zoh (and so python-control's
``c2d``) does: ``expm([[A, B], [0, 0]] T_s)``, whose first row is ``(A_d, B_d)``
(``tests/simulation/test_sensors.py`` checks the bits against ``c2d``). A closed form
(``exp(-w T_s)``, ``-expm1(-w T_s) / w``) misses ``expm``'s bits by an ulp, and importing
``scipy.linalg`` costs 0.1-0.3 s of a process that simulates for milliseconds. So the
two numbers are computed once, stored as exact hexadecimal floats in the compiled-loop
cache folder, and read back, the same bits, by every later process.

Key
    The file name carries a SHA-256 of the format, ``w`` and ``T_s`` (as
    :meth:`float.hex`) and the bytes of scipy's ``version.py`` (found without importing
    scipy), so another scipy computes its own.
Rules
    Those of :mod:`cobot_design._cache` (private folder, digest record, verification
    before use, atomic publication, builders' lock). A file that fails verification or
    does not decode is computed again and replaced, with a :class:`RuntimeWarning`; a
    folder refused or not writable computes for the process only, silently (the
    compiled loop reports the folder).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
import threading
from pathlib import Path

import numpy as np

from .. import _cache

__all__ = ["first_order_zoh", "zoh_by_expm", "file_name"]

_FORMAT = 1
_MAX_FILE_BYTES = 4096
_WHAT = "filter discretisation file"
_MEMO: dict[tuple[float, float], tuple[float, float]] = {}
_MEMO_LOCK = threading.Lock()


def zoh_by_expm(w: float, T_s: float) -> tuple[float, float]:
    """``(A_d, B_d)`` of ``w / (s + w)`` at ``T_s`` by scipy's ``expm`` (imports scipy).

    Parameters
    ----------
    w : float
        Cut-off, rad/s (> 0).
    T_s : float
        Sample period, s (> 0).

    Returns
    -------
    tuple of float
        The first row of ``expm([[-w, 1], [0, 0]] T_s)``; where that overflows (scipy
        < 1.12's ``expm`` for ``w T_s`` above ~700, where the filter has settled within
        the sample) the closed form of the same zoh, ``exp(-w T_s)`` and
        ``(1 - exp(-w T_s)) / w``.
    """
    from scipy.linalg import expm  # only here: the import costs 0.1-0.3 s

    with np.errstate(over="ignore", invalid="ignore"):
        ms = expm(T_s * np.array([[-w, 1.0], [0.0, 0.0]]))
    if not np.all(np.isfinite(ms)):
        return math.exp(-w * T_s), -math.expm1(-w * T_s) / w
    return float(ms[0, 0]), float(ms[0, 1])


def _scipy_stamp() -> bytes:
    """The bytes of the installed scipy's ``version.py`` (empty if not found)."""
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:
        return b""
    try:
        return (Path(next(iter(spec.submodule_search_locations))) / "version.py").read_bytes()
    except OSError:
        return b""


def file_name(w: float, T_s: float) -> str:
    """Name of the file of ``(w, T_s)`` in the cache folder.

    Parameters
    ----------
    w : float
        Cut-off, rad/s.
    T_s : float
        Sample period, s.

    Returns
    -------
    str
        ``zoh_first_order_<first 16 hex digits of the key>.json``.
    """
    h = hashlib.sha256(json.dumps([_FORMAT, float(w).hex(), float(T_s).hex()]).encode())
    h.update(b"\0" + _scipy_stamp())
    return f"zoh_first_order_{h.hexdigest()[:16]}.json"


def _encode(w: float, T_s: float, ad_bd: tuple[float, float]) -> bytes:
    doc = {"format": _FORMAT, "w": w.hex(), "T_s": T_s.hex(), "A_d": ad_bd[0].hex()}
    doc["B_d"] = ad_bd[1].hex()
    return json.dumps(doc, sort_keys=True).encode("ascii")


def _decode(data: bytes, w: float, T_s: float) -> tuple[float, float]:
    """``(A_d, B_d)`` in ``data``; ValueError if it is not the file of ``(w, T_s)``."""
    try:
        doc = json.loads(data.decode("ascii"))
        if not (
            isinstance(doc, dict)
            and doc.get("format") == _FORMAT
            and doc.get("w") == w.hex()
            and doc.get("T_s") == T_s.hex()
        ):
            raise TypeError("not the file of this filter and period")
        ad, bd = float.fromhex(doc["A_d"]), float.fromhex(doc["B_d"])
    except (UnicodeDecodeError, ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"does not decode ({exc})") from None
    if not (math.isfinite(ad) and math.isfinite(bd)):
        raise ValueError("does not decode (non-finite entries)")
    return ad, bd


def _from_disk(w: float, T_s: float) -> tuple[float, float]:
    return _cache.cached_value(
        file_name(w, T_s),
        lambda: zoh_by_expm(w, T_s),
        lambda ad_bd: _encode(w, T_s, ad_bd),
        lambda data: _decode(data, w, T_s),
        limit=_MAX_FILE_BYTES,
        what=_WHAT,
        label="filter discretisation",
        again="computing it again",
        stacklevel=4,
    )


def first_order_zoh(w: float, T_s: float) -> tuple[float, float]:
    """``(A_d, B_d)`` of ``w / (s + w)`` at ``T_s``: :func:`zoh_by_expm`'s bits, cached.

    From this process's memory, else from the cache folder (module notes), else
    computed by :func:`zoh_by_expm` and stored.

    Parameters
    ----------
    w : float
        Cut-off, rad/s (> 0).
    T_s : float
        Sample period, s (> 0).

    Returns
    -------
    tuple of float
        ``A_d`` and ``B_d`` (``C_d = w``).

    Warns
    -----
    RuntimeWarning
        A cached file was refused (planted, corrupt, not ours, or not decodable) and
        is computed again.
    """
    key = (float(w), float(T_s))
    with _MEMO_LOCK:
        if key in _MEMO:
            return _MEMO[key]
    ad_bd = _from_disk(*key)
    with _MEMO_LOCK:
        _MEMO[key] = ad_bd
    return ad_bd
