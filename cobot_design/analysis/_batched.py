"""Evaluate a CasADi Function over many points in blocks, straight into numpy arrays.

Package-private, used by :mod:`._linearise`. A call of a mapped Function through
CasADi's Python interface returns a ``DM``, and turning a 4000-point Jacobian batch into
numpy goes through a Python list of every entry (27% of a 20x20 window stability map,
measured in ``benchmarks/bench_stability.py``); a new ``Function.map(n)`` per call costs
another ~11 ms. Here one mapped Function of a fixed block size is built per
``(Function, block, workers)`` and kept, it is evaluated through a
:meth:`casadi.Function.buffer` (inputs and outputs are numpy memory, no conversion), and
with ``workers > 1`` the map is CasADi's ``"thread"`` map, whose threads run outside
Python's GIL (a CasADi call through Python holds the GIL, so Python threads do not help).
The last block is padded with copies of its last point; the padded results are dropped.
Every point is evaluated by the same Function as a serial map, so the numbers are
identical (tested in ``tests/analysis/test_batched.py``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK
from .._validate import positive_int

#: Points per mapped call: bounds the memory of one call (the inputs and outputs of
#: ``BLOCK`` points; for the loop's Jacobians about 4096 x 170 doubles, 6 MB).
BLOCK = 4096


def resolve_workers(workers: int | None) -> int:
    """Threads: ``workers`` (a positive integer), or the number of CPUs when ``None``."""
    return (os.cpu_count() or 1) if workers is None else positive_int("workers", workers)


def _mapped(cache: dict, fn: ca.Function, n: int, workers: int) -> ca.Function:
    key = (id(fn), n, workers)
    m = cache.get(key)
    if m is None:
        with CASADI_LOCK:  # builds a graph
            m = fn.map(n, "thread", workers) if workers > 1 else fn.map(n)
        # keep fn alive with its map: the key holds its id
        cache[key] = m = (fn, m)
    return m[1]


def evaluate(
    cache: dict,
    fn: ca.Function,
    args: Sequence[np.ndarray],
    workers: int = 1,
    block: int | None = None,
) -> list[np.ndarray]:
    """Evaluate ``fn`` at every row of the inputs; one row of each output per point.

    Parameters
    ----------
    cache : dict
        Where the mapped Functions are kept (one per ``fn``, block size and workers).
    fn : casadi.Function
        Dense inputs.
    args : sequence of numpy.ndarray
        Input ``i`` as ``(n, fn.nnz_in(i))``, one row per point (a 1-d array for a
        scalar input).
    workers : int
        Threads of CASADI's ``"thread"`` map (1: serial).
    block : int, optional
        Points per mapped call (default :data:`BLOCK`).

    Returns
    -------
    list of numpy.ndarray
        Output ``i`` as ``(n, fn.nnz_out(i))``: the nonzeros of each point, in the order
        of ``fn.sparsity_out(i)``.
    """
    rows = [np.asarray(a, dtype=float) for a in args]
    rows = [a.reshape(a.shape[0], int(np.prod(a.shape[1:]))) for a in rows]
    n = len(rows[0])
    for i, a in enumerate(rows):
        if not fn.sparsity_in(i).is_dense() or a.shape != (n, fn.nnz_in(i)):
            raise ValueError(f"input {i} of {fn.name()} must be dense ({n}, {fn.nnz_in(i)})")
    outs = [np.empty((n, fn.nnz_out(i))) for i in range(fn.n_out())]
    if n == 0:
        return outs
    size = min(n, BLOCK if block is None else max(1, int(block)))
    m = _mapped(cache, fn, size, workers)
    buf, run = m.buffer()
    for lo in range(0, n, size):
        hi = min(lo + size, n)
        pad = size - (hi - lo)
        ins = [_block(a, lo, hi, pad) for a in rows]
        res = [np.empty((size, fn.nnz_out(i))) for i in range(fn.n_out())]
        # CasADi's typemap takes the size from the buffer: the stub's third argument
        # (a byte count) does not exist at run time (passing one crashes)
        for i, a in enumerate(ins):
            buf.set_arg(i, a.data)  # type: ignore[call-arg]
        for i, r in enumerate(res):
            buf.set_res(i, r.data)  # type: ignore[call-arg]
        run()
        for o, r in zip(outs, res, strict=True):
            o[lo:hi] = r[: hi - lo]
    return outs


def _block(a: np.ndarray, lo: int, hi: int, pad: int) -> np.ndarray:
    """Rows ``lo:hi`` of ``a``, C-contiguous, padded with ``pad`` copies of the last."""
    part = a[lo:hi]
    if pad:
        part = np.concatenate([part, np.repeat(part[-1:], pad, axis=0)])
    return np.ascontiguousarray(part)


def dense(values: np.ndarray, sparsity: Any) -> np.ndarray:
    """``(n, nrow, ncol)`` dense matrices from the per-point nonzeros of ``sparsity``."""
    row, col = sparsity.get_triplet()
    out = np.zeros((len(values), sparsity.size1(), sparsity.size2()))
    out[:, np.asarray(row, dtype=int), np.asarray(col, dtype=int)] = values
    return out
