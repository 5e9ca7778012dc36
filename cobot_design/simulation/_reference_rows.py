"""The time-indexed reference written into rows of a run's inputs, compiled where it can be.

:func:`time_indexed_rows` is what the loop's per-sample inputs read for
``reference="time"``: the bits of :meth:`~cobot_design.paths.reference.JointPath.time_indexed`
(the reference a user plots), at about 30 ns a sample instead of 150.

For a closed curve of two links whose every point lies at least
:data:`~cobot_design.paths.reference.RATE_MARGIN` inside the workspace (the common case),
the point and tangent come from the curve's own vector evaluator and the arccos and
arctan2 from numpy (vectorised, faster than the C library's, and other bits); the rest
(the inverse kinematics' arithmetic of :func:`~cobot_design.paths.ik.inverse_kinematics_rate`,
the continuation along the curve with ``numpy.interp``, the writes into the rows) is
``templates/reference_rows.c.in``, compiled once per machine into the compiled loop's
cache: the same IEEE operations in the same order, without fused multiply-adds, so the
same bits. A long run spends most of its reference time there: numpy made a pass over
memory for each operation and wrote each of the 8 columns into strided rows, about
25 ns a sample of a 230 ns loop sample (``benchmarks/bench_long_runs.py``).

The first use in a process checks the kernel against ``time_indexed`` on that block,
bit for bit; a mismatch (a numpy built with fused multiply-adds, say) or no C compiler
falls back to ``time_indexed`` itself for the process, as does every other case (an
open curve, a point near a boundary touch, a chain of more links).
"""

from __future__ import annotations

import ctypes
import threading
import warnings
from importlib import resources
from typing import Any

import numpy as np

from ..codegen._sx_numpy import set_sincos
from ..paths.ik import link_lengths
from ..paths.reference import RATE_MARGIN, JointPath
from . import _cache
from ._compile import cache_key, find_compiler, verified_library

__all__ = ["time_indexed_rows"]

#: The kernel's own flags: no fused multiply-add (numpy's ufuncs round each operation),
#: whatever ``$COBOT_DESIGN_CFLAGS`` asks of the loop.
_FLAGS = ["-O2", "-shared", "-fPIC", "-ffp-contract=off"]
#: Use the compiled kernel when it loads and agrees with numpy (tests switch it off).
USE_KERNEL = True

_P = ctypes.c_void_p
_I = ctypes.c_longlong
_D = ctypes.c_double


class _Kernel:
    """The two entry points of the compiled reference rows, called through ctypes."""

    def __init__(self, library: str) -> None:
        lib = ctypes.CDLL(library)
        self.pre = lib.cobot_reference_pre
        self.pre.restype = ctypes.c_int
        self.pre.argtypes = [_I, _P, _D, _D, _P, _D, _D, _P, _P, _P, _P, _P]
        self.post = lib.cobot_reference_post
        self.post.restype = None
        self.post.argtypes = [_I, *[_P] * 10, _D, _D, _D, _D, _I, _P, _P, _P, _D, _D, _P]
        self.post.argtypes += [_I] * 5
        self._sincos = lib.cobot_sincos
        self._sincos.restype = None
        self._sincos.argtypes = [_I, _P, _P, _P]
        self._lib = lib  # kept loaded with the functions

    def sincos(self, x: np.ndarray, s: np.ndarray, c: np.ndarray) -> None:
        """``s[:] = sin(x)``, ``c[:] = cos(x)`` (float64, C-contiguous, one length)."""
        self._sincos(x.size, x.ctypes.data, s.ctypes.data, c.ctypes.data)


def _sincos_is_numpys(k: _Kernel) -> bool:
    """Whether the kernel's ``sincos`` gives numpy's ``sin`` and ``cos``, bit for bit.

    On 2^15 arguments (1.5 ms): uniform on [-10, 10] and [0, 2 pi], up to 10^6, below
    10^-3 (each sign), and the multiples of pi/4 up to 100 pi (another implementation
    of either differs on about one argument in ten, as numpy's ``arccos`` from the C
    library's ``acos`` on this kind of machine).
    """
    rng = np.random.default_rng(20261224)
    x = np.concatenate(
        [
            rng.uniform(-10.0, 10.0, 1 << 13),
            rng.uniform(0.0, 2 * np.pi, 1 << 13),
            rng.uniform(-1e6, 1e6, 1 << 12),
            rng.uniform(-1e-3, 1e-3, 1 << 12),
            np.arange((1 << 13) - 7) * (np.pi / 4) % (100 * np.pi),
            [0.0, -0.0, np.pi, -np.pi, 1e300, -1e300, 5e-324],
        ]
    )
    s, c = np.empty_like(x), np.empty_like(x)
    k.sincos(x, s, c)
    bits = np.int64
    return np.array_equal(s.view(bits), np.sin(x).view(bits)) and np.array_equal(
        c.view(bits), np.cos(x).view(bits)
    )


_LOCK = threading.Lock()
_STATE: dict[str, Any] = {"kernel": None, "tried": False, "checked": False}


def _load() -> _Kernel | None:
    """The compiled kernel (built once per machine, cached), or ``None`` (warned)."""
    cc = find_compiler()
    if cc is None:
        return None
    src = resources.files(__package__).joinpath("templates/reference_rows.c.in").read_bytes()
    name = f"reference_rows_{cache_key(src, [cc, *_FLAGS])}.so"
    for folder in (_cache.open_cache_dir, _cache.private_dir):
        try:
            lib = verified_library(src, cc, _FLAGS, folder(), name)
            return None if lib is None else _Kernel(str(lib))
        except (_cache.CacheRefused, OSError, AttributeError) as exc:
            warnings.warn(
                f"reference rows kernel: {exc}; trying the next folder",
                RuntimeWarning,
                stacklevel=3,
            )
    return None


def _kernel() -> _Kernel | None:
    if not USE_KERNEL:
        return None
    if not _STATE["tried"]:
        with _LOCK:
            if not _STATE["tried"]:
                k = _load()
                if k is not None and _sincos_is_numpys(k):
                    set_sincos(k.sincos)  # curve evaluators: one sincos per pair
                _STATE["kernel"] = k
                _STATE["tried"] = True
    return _STATE["kernel"]


def _copy_time_indexed(
    jp: JointPath,
    t: np.ndarray,
    out: np.ndarray,
    cols: tuple[int, ...],
    pace: float,
    rows: slice | np.ndarray = slice(None),
) -> None:
    """``time_indexed(t)`` into the columns of ``out[rows]`` (one time: every row)."""
    r = jp.time_indexed(t, pace)
    for key, c in zip(("X_d", "dX_d", "q_d", "dq_d"), cols, strict=True):
        out[rows, c : c + r[key].shape[1]] = r[key]


def _kernel_rows(
    k: _Kernel, jp: JointPath, t: np.ndarray, out: np.ndarray, cols: tuple[int, ...], pace: float
) -> bool:
    """The kernel's rows into ``out``; False (nothing written) where it does not apply."""
    n = t.size
    rate = jp.curve.rate * pace
    u, loops = jp._fold(jp.curve.s0 + rate * t)
    P = np.ascontiguousarray(jp._points(u).T)  # x, y, dx/ds, dy/ds: four rows of n
    L1, L2 = link_lengths(jp.params)
    sign = jp._elbows(u)
    if isinstance(sign, np.ndarray):
        sign_arr: np.ndarray | None = np.ascontiguousarray(sign, dtype=float)
        sign0 = 1.0
    else:
        sign_arr, sign0 = None, float(sign)
    work = np.empty((5, n))
    r2, c2, s2, ay, ax = work
    sign_p = None if sign_arr is None else sign_arr.ctypes.data
    d = [a.ctypes.data for a in work]
    if not k.pre(n, P.ctypes.data, L1, L2, sign_p, sign0, RATE_MARGIN, *d):
        return False
    q2raw = np.arccos(c2)  # numpy's (ik._angles), then the sign in the kernel
    a1 = np.arctan2(P[1], P[0])
    a2 = np.arctan2(ay, ax)
    grid = _grid(jp)
    assert grid is not None  # _applies
    xp, fp, slope, lap = grid
    loops = np.ascontiguousarray(loops, dtype=float)
    k.post(
        n,
        P.ctypes.data,
        *d[:3],
        q2raw.ctypes.data,
        a1.ctypes.data,
        a2.ctypes.data,
        u.ctypes.data,
        loops.ctypes.data,
        sign_p,
        sign0,
        L1,
        L2,
        rate,
        xp.size,
        xp.ctypes.data,
        fp.ctypes.data,
        slope.ctypes.data,
        lap[0],
        lap[1],
        out.ctypes.data,
        out.strides[0] // 8,
        *cols,
    )
    return True


_Grid = tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]
_GRIDS: dict[int, tuple[JointPath, _Grid | None]] = {}


def _grid(jp: JointPath) -> _Grid | None:
    """The continuation's guide of ``jp``: ``s_grid``, ``q_grid`` (2, m) and slopes, laps.

    The slopes are numpy.interp's, ``(fp[i+1] - fp[i]) / (xp[i+1] - xp[i])``. ``None``
    where the kernel's interpolation does not apply (not two joints, ``s_grid`` not a
    strictly increasing float64 array). Kept for the last few references (a run reads
    its reference block after block).
    """
    hit = _GRIDS.get(id(jp))
    if hit is not None and hit[0] is jp:
        return hit[1]
    xp = jp.s_grid
    grid: _Grid | None = None
    if (
        jp.q_grid.shape[1] == 2
        and xp.dtype == np.float64
        and xp.flags.c_contiguous
        and xp.size >= 2
        and bool(np.all(xp[1:] > xp[:-1]))
    ):
        fp = np.ascontiguousarray(jp.q_grid.T)  # (2, m)
        slope = np.ascontiguousarray(np.diff(fp, axis=1) / np.diff(xp))
        grid = (xp, fp, slope, [float(v) for v in jp.q_grid[-1] - jp.q_grid[0]])
    with _LOCK:
        if len(_GRIDS) >= 8:
            _GRIDS.pop(next(iter(_GRIDS)))
        _GRIDS[id(jp)] = (jp, grid)
    return grid


def _applies(jp: JointPath, t: np.ndarray, out: np.ndarray) -> bool:
    return (
        type(jp) is JointPath  # two links, not a chain's
        and jp.curve.closed
        and t.size > 0
        and out.dtype == np.float64
        and out.strides[1] == 8
        and out.strides[0] % 8 == 0
        and out.flags.writeable
        and _grid(jp) is not None
    )


def time_indexed_rows(
    jp: JointPath, t: Any, out: np.ndarray, columns: dict[str, int], pace: float = 1.0
) -> None:
    """:meth:`JointPath.time_indexed` written into columns of ``out``: the same bits.

    Parameters
    ----------
    jp : JointPath
        The joint-space reference.
    t : array_like, shape (n,)
        Times, s.
    out : numpy.ndarray, shape (n, m)
        Written in place: the columns named by ``columns``.
    columns : dict of str to int
        The first column of each of ``X_d``, ``dX_d``, ``q_d``, ``dq_d`` (their entries
        in consecutive columns: x then y, joint 1, 2, ...).
    pace : float
        As in :meth:`JointPath.time_indexed`.
    """
    t = np.ascontiguousarray(t, dtype=float)
    cols = tuple(int(columns[key]) for key in ("X_d", "dX_d", "q_d", "dq_d"))
    if not jp.curve.closed:
        _open_rows(jp, t, out, cols, pace)
        return
    k = _kernel()
    if k is not None and _applies(jp, t, out):
        with np.errstate(all="ignore"):
            done = _kernel_rows(k, jp, t, out, cols, pace)
        if done:
            if not _STATE["checked"]:
                _check(jp, t, out, cols, pace)
            return
    _copy_time_indexed(jp, t, out, cols, pace)


def _used(jp: JointPath, cols: tuple[int, ...]) -> list[int]:
    """The columns the rows of ``jp`` fill: ``X_d``, ``dX_d`` (2 each), ``q_d``, ``dq_d``."""
    widths = (2, 2, jp.q_grid.shape[1], jp.q_grid.shape[1])
    return [c + i for c, w in zip(cols, widths, strict=True) for i in range(w)]


def _open_rows(
    jp: JointPath, t: np.ndarray, out: np.ndarray, cols: tuple[int, ...], pace: float
) -> None:
    """An open curve's rows: ``time_indexed`` up to the end, one row repeated after it.

    Past the end (``s > s1``) the reference stands at the end with zero velocity, the
    same row for every time (``X_d = P(s1)``, ``dX_d = dP/ds(s1) 0``, ``q_d(s1)``,
    ``dq_d = 0``): computed once and repeated. A long run of an open path is nearly all
    such rows (a 3000 s run of the 20 s ellipse: 99.3 %).
    """
    beyond = jp.curve.s0 + jp.curve.rate * pace * t > jp.curve.s1  # as time_indexed's s
    if not beyond.any():
        _copy_time_indexed(jp, t, out, cols, pace)
        return
    moving = np.flatnonzero(~beyond)
    if moving.size:
        _copy_time_indexed(jp, t[moving], out, cols, pace, rows=_as_rows(moving))
    at = np.flatnonzero(beyond)
    end = _end_row(jp, pace, t[at[0]])
    rows = _as_rows(at)
    for key, c in zip(("X_d", "dX_d", "q_d", "dq_d"), cols, strict=True):
        out[rows, c : c + end[key].shape[1]] = end[key]


def _as_rows(idx: np.ndarray) -> slice | np.ndarray:
    """Ascending row indices as a slice where they are consecutive, else themselves.

    A block's rows before and after the end are consecutive; numpy writes a slice
    without gathering (the ellipse's rows past its end: 50 to 18 ns a sample).
    """
    if idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


_ENDS: dict[tuple[int, float], tuple[JointPath, dict[str, np.ndarray]]] = {}


def _end_row(jp: JointPath, pace: float, t_beyond: float) -> dict[str, np.ndarray]:
    """``time_indexed`` at one time past the end of ``jp``'s open curve, kept per pace.

    The same row for every such time, so a run's blocks after the end share one
    evaluation (``time_indexed`` of one time costs about 0.4 ms, 50 ns a sample of an
    8192-sample block). Kept for the last few references.
    """
    key = (id(jp), float(pace))
    hit = _ENDS.get(key)
    if hit is not None and hit[0] is jp:
        return hit[1]
    row = jp.time_indexed(np.array([t_beyond]), pace)
    with _LOCK:
        if len(_ENDS) >= 8:
            _ENDS.pop(next(iter(_ENDS)))
        _ENDS[key] = (jp, row)
    return row


def _check(
    jp: JointPath, t: np.ndarray, out: np.ndarray, cols: tuple[int, ...], pace: float
) -> None:
    """Compare the kernel's first rows of the process with ``time_indexed``, bit for bit."""
    ref = np.array(out, copy=True)
    _copy_time_indexed(jp, t, ref, cols, pace)
    used = _used(jp, cols)
    same = np.array_equal(out[:, used].view(np.int64), ref[:, used].view(np.int64))
    with _LOCK:
        _STATE["checked"] = True
        if not same:
            _STATE["kernel"] = None
            set_sincos(None)
            warnings.warn(
                "the compiled time-indexed reference differs from numpy's in the last "
                "bits on this machine; using numpy's (slower) for this process",
                RuntimeWarning,
                stacklevel=3,
            )
    if not same:
        out[:, used] = ref[:, used]
