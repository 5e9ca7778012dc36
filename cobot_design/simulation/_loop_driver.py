"""Running the loop: the compiled driver in one call or in blocks, or the VM in chunks.

:meth:`~.loop.Simulator.run` is :func:`run_loop`: it sizes the log, runs the samples
(interruptible between blocks, with a progress bar on request), stops at the first
divergent sample and reports why (:class:`SimulatorRun`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .._threads import STOP_RUNS, RunCancelled
from ._compile import ACC_FIELDS, new_accumulator

if TYPE_CHECKING:
    from .loop import Simulator


#: Samples per block of a run driven block by block (callable inputs, no progress bar):
#: 16384 rows of inputs (0.4 MB for a path-indexed reference) at a time.
STREAM_BLOCK = 1 << 14


# Longer runs go in blocks of STREAM_BLOCK samples: between blocks the main thread takes
# Ctrl-C and worker threads check STOP_RUNS (cobot_design._threads). So no stretch of a
# run goes unchecked for more than 16384 samples whatever t_f (runs up to 2^18 samples,
# 0.15-0.3 s for a 200 s circle here, went in one unchecked call); the blocks give the
# same results bit for bit (tests/simulation/test_interrupts.py) in the same time.
ONE_CALL_SAMPLES = STREAM_BLOCK


@dataclass
class SimulatorRun:
    """Raw outputs of one :meth:`Simulator.run`: the logs and why it stopped.

    :func:`cobot_design.simulate` turns it into a :class:`SimulationResult`.

    Attributes
    ----------
    logs : numpy.ndarray, shape (n, len(columns))
        One row per logged sample, one column per logged signal (the entries
        ``columns`` of :attr:`Simulator.y`, all by default); rows from ``n_valid`` (over
        ``every``) on are not meaningful.
    n_valid : int
        Number of samples before the first divergent one (``n`` if none).
    diverged : str or None
        Why the run stopped early (``"non-finite state"`` or
        ``"joint speed above ... rad/s"``), ``None`` if it did not.
    wall_time : float
        Time the run took, s.
    backend : {"compiled", "vm"}
        Where it ran.
    every : int
        Row ``j`` of ``logs`` is sample ``j * every``.
    accumulator : numpy.ndarray or None
        The compiled loop's figures of merit over every valid sample (fields
        :data:`~cobot_design.simulation._compile.ACC_FIELDS`); ``None`` from the
        virtual machine, whose ``logs`` then hold every sample.
    flags : numpy.ndarray of uint8 or None
        With ``flags=True``: per logged sample, bit 0 the speed limit and bit 1 the
        acceleration limit (``sat_speed``, ``sat_accel`` of :attr:`Simulator.y`).
    """

    logs: np.ndarray
    n_valid: int
    diverged: str | None
    wall_time: float
    backend: str
    every: int = 1
    accumulator: np.ndarray | None = None
    flags: np.ndarray | None = None


def run_loop(
    sim: Simulator,
    z0: np.ndarray,
    c: np.ndarray,
    seq: np.ndarray | Callable[[int, int], np.ndarray],
    n: int | None = None,
    *,
    max_joint_speed: float,
    progress: bool = False,
    out: np.ndarray | None = None,
    log_every: int = 1,
    targets: np.ndarray | None = None,
    columns: np.ndarray | None = None,
    flags: bool = False,
) -> SimulatorRun:
    """:meth:`Simulator.run <.loop.Simulator.run>` of ``sim`` (its parameters)."""
    t0 = time.perf_counter()
    n, seq, rows = _samples(sim, seq, n)
    every = int(log_every) if sim.compiled is not None else 1
    logs, vm_logs, columns, flag_bytes = _log_buffers(sim, n, every, columns, out, flags)
    z = np.asarray(z0, dtype=float)
    c = np.ascontiguousarray(c, dtype=float)
    acc = new_accumulator() if sim.compiled is not None else None
    opts: dict[str, Any] = {
        "every": every,
        "targets": targets,
        "acc": acc,
        "columns": columns,
        "flags": flag_bytes,
    }
    one_call = n <= ONE_CALL_SAMPLES  # longer runs: blocks, interruptible between them
    if sim.compiled is not None and not progress and isinstance(seq, np.ndarray) and one_call:
        z, n_valid = sim.compiled.run(z, c, seq, logs, n, max_joint_speed, **opts)
    else:
        z, n_valid = _run_blocks(
            sim, z, c, seq, rows, n, logs, vm_logs, max_joint_speed, progress, opts, t0
        )
    diverged = _divergence(acc, vm_logs, n_valid, n, max_joint_speed)
    backend = "compiled" if sim.compiled is not None else "vm"
    kept = -(-n // every)
    if sim.compiled is None:  # the VM logged every signal: keep the columns, flags
        if flag_bytes is not None:
            flag_bytes[:kept] = sim.limit_flags(vm_logs[:kept])
        if vm_logs is not logs:
            logs[:kept] = vm_logs[:kept, columns]
    return SimulatorRun(
        logs[:kept],
        n_valid,
        diverged,
        time.perf_counter() - t0,
        backend,
        every,
        acc,
        None if flag_bytes is None else flag_bytes[:kept],
    )


def _samples(
    sim: Simulator, seq: np.ndarray | Callable[[int, int], np.ndarray], n: int | None
) -> tuple[int, Any, Callable[[int, int], np.ndarray] | None]:
    """The samples to run, the input table padded to whole chunks, or the row function."""
    rows = seq if callable(seq) else None
    if rows is not None and n is None:
        raise ValueError("n (the number of samples) is required with callable inputs")
    if not isinstance(seq, np.ndarray):
        n = int(n)  # type: ignore[arg-type]
    else:
        n = seq.shape[0] if n is None else int(n)
    K = sim.chunk
    n_chunks = -(-n // K)
    if isinstance(seq, np.ndarray):
        if seq.shape[0] < n_chunks * K:
            seq = np.vstack([seq, np.repeat(seq[-1:], n_chunks * K - seq.shape[0], axis=0)])
        seq = np.ascontiguousarray(seq, dtype=float)
    return n, seq, rows


def _log_buffers(
    sim: Simulator,
    n: int,
    every: int,
    columns: np.ndarray | None,
    out: np.ndarray | None,
    flags: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """The log (``out`` when it fits), the VM's full log, the columns, the flag bytes."""
    K = sim.chunk
    n_chunks = -(-n // K)
    width = sim.y.size if columns is None else len(columns)
    # the compiled loop writes the n samples it runs; the VM whole chunks
    shape = sim.log_shape(n if sim.compiled is not None else n_chunks * K, every, width)
    if out is not None and out.shape == shape and out.flags.c_contiguous:
        logs = out
    else:
        logs = np.empty(shape)
    if columns is not None:
        columns = np.ascontiguousarray(columns, dtype=np.int64)
    # the VM logs every signal of every chunk, then keeps the columns asked for
    vm_logs = logs if sim.compiled is not None or columns is None else None
    if vm_logs is None:
        vm_logs = np.empty(sim.log_shape(n_chunks * K, 1))
    flag_bytes = np.empty(shape[0], dtype=np.uint8) if flags else None
    return logs, vm_logs, columns, flag_bytes


def _run_blocks(
    sim: Simulator,
    z: np.ndarray,
    c: np.ndarray,
    seq: Any,
    rows: Callable[[int, int], np.ndarray] | None,
    n: int,
    logs: np.ndarray,
    vm_logs: np.ndarray,
    max_joint_speed: float,
    progress: bool,
    opts: dict[str, Any],
    t0: float,
) -> tuple[np.ndarray, int]:
    """The run block by block (interruptible between blocks): final state, valid samples."""
    K = sim.chunk
    n_valid = n
    shown = False
    # blocks: chunks for a progress bar or the VM, else STREAM_BLOCK samples
    B = K if progress or sim.compiled is None else K * -(-STREAM_BLOCK // K)
    for i in range(-(-n // B)):
        if STOP_RUNS.is_set():  # an interrupted engine stops its workers (_threads)
            raise RunCancelled(f"run stopped at sample {i * B} of {n}: interrupted")
        lo, hi = i * B, min((i + 1) * B, n)
        if rows is not None:
            end = hi if sim.compiled is not None else lo + K  # the VM runs whole chunks
            block, first = np.ascontiguousarray(rows(lo, end), dtype=float), lo
        else:
            assert isinstance(seq, np.ndarray)
            block, first = seq, 0
        if sim.compiled is not None:
            z, done = sim.compiled.run(
                z,
                c,
                block,
                logs,
                hi - lo,
                max_joint_speed,
                start=lo,
                seq_start=first,
                **opts,
            )
            bad_at = lo + done if done < hi - lo else None
        else:
            z, bad_at = _vm_chunk(
                sim, z, c, block[lo - first : lo - first + K], vm_logs, lo, hi, max_joint_speed
            )
        if bad_at is not None:
            n_valid = bad_at
            break
        if progress and time.perf_counter() - t0 > 0.3:  # only for long runs
            shown = True
            bar = "#" * int(30 * hi / n)
            print(
                f"\r  simulating [{bar:<30}] {100 * hi / n:5.1f}%",
                end="",
                file=sys.stderr,
                flush=True,
            )
    if shown:
        print(file=sys.stderr)
    return z, n_valid


def _vm_chunk(
    sim: Simulator,
    z: np.ndarray,
    c: np.ndarray,
    block: np.ndarray,
    vm_logs: np.ndarray,
    lo: int,
    hi: int,
    max_joint_speed: float,
) -> tuple[np.ndarray, int | None]:
    """One chunk in the VM from sample ``lo``: the state after it, the first bad sample."""
    K = sim.chunk
    z_f, y = sim.chunk_function(z, c, block.T)
    z = np.array(z_f).ravel()
    vm_logs[lo : lo + K] = np.array(y).T
    y = vm_logs[lo:hi]
    ok = np.isfinite(y).all(axis=1)
    ok &= np.abs(np.nan_to_num(y[:, sim.y["dq"]], nan=0.0)).max(axis=1) <= max_joint_speed
    return z, (lo + int(np.argmin(ok)) if not ok.all() else None)


def _divergence(
    acc: np.ndarray | None, vm_logs: np.ndarray, n_valid: int, n: int, max_joint_speed: float
) -> str | None:
    """Why the run stopped before ``n`` samples (``None``: it did not)."""
    if n_valid >= n:
        return None
    if acc is not None:
        nonfinite = acc[ACC_FIELDS.index("bad")] == 1
    else:
        nonfinite = not np.isfinite(vm_logs[n_valid]).all()
    return "non-finite state" if nonfinite else f"joint speed above {max_joint_speed:g} rad/s"
