r"""How much a run may cost: a bound on the samples and an estimate of the memory.

A run of ``n = round(t_f / T_s) + 1`` samples keeps every logged signal of every sample
(the compiled loop keeps every ``log_every``-th one as it runs; the virtual machine logs
all and thins afterwards), so its memory grows linearly with ``t_f / T_s``; a batch
multiplies it by the number of runs. :func:`check_run` refuses,
before anything is allocated, a run

- of more than :data:`MAX_SAMPLES` samples (``1e8``: 28 h at 1 kHz, about a minute of
  the compiled loop), or
- whose estimated memory (:func:`run_memory`) exceeds the limit :func:`max_memory`: 4 GiB
  by default, set by the environment variable ``COBOT_DESIGN_MAX_MEMORY`` (bytes, or
  with a unit: ``512MiB``, ``16GiB``, ``2G`` (= GiB), ``8GB`` (= 1e9 bytes), or
  ``unlimited``).

The estimate counts 8-byte values per sample (padded to whole chunks of the loop):

- shared by the runs of a structure: the per-sample inputs (``n_seq`` values), the time
  axis and a time-indexed run's constant reference progress (2);
- before the runs, while the time-indexed reference is tabulated,
  :data:`REFERENCE_TEMPORARIES` more (freed before the first run);
- kept per run: the values its result stores (``n_y``: each signal once, the derived
  ones made on first read, :attr:`~cobot_design.simulation.run.PreparedRun.log_width`)
  and the two motor-limit flags (a byte each), or with ``log_every = k > 1`` a ``1/k``
  copy of those and of the reference columns;
- in flight per worker thread: the per-sample inputs again and 2 noise values when the
  human's force noise is on, 6 for the figures of merit, and with ``log_every > 1`` the
  log buffer the thread reuses (``n_y / log_every`` values compiled); the virtual
  machine holds every logged value of every sample (``n_logged``).

So ``values = shared + max(temporaries, workers * in_flight + n_runs * kept)``. Measured
with ``tracemalloc`` on the 2-link cobot (velocity-ratio controller, encoder sensing,
noisy leader, 18183 samples): peak 44.7 values per sample time-indexed (estimate 52.5),
37.3 path-indexed (estimate 45.2). The 6 values for the figures of merit are spent only
by the virtual machine (the compiled loop accumulates them), so the estimate errs on
the safe side. Reading the derived arrays (the end-effector position, ``det J``, the
gear residual, the applied command, the kinetic energy) and saving a result (the CLI)
are not counted: together about one more copy of its arrays.
``tests/simulation/test_budget.py`` checks the estimate against the measurement.

The figures draw at most :data:`~cobot_design.simulation.plotting.MAX_PLOT_POINTS`
buckets per line (a min/max envelope, ``plotting.plot_samples``), so they cost a fixed
few MB whatever the run's length. Measured as the whole process's peak (``ru_maxrss``
of ``simulate`` in a child process, default settings, 1 kHz, before results stored each
signal once): at ``t_f = 1000`` s 449.3 MB without figures, 455.6 MB with them (892.8 MB
when the figures drew every sample); at ``t_f = 8000`` s 3.1345 GB without figures and
3.1346 GB with them (6.18 GB when they drew every sample, over the 4 GiB limit).
"""

from __future__ import annotations

import math
import os
import re

__all__ = [
    "MAX_SAMPLES",
    "MAX_SUBSTEPS",
    "MAX_MEMORY_ENV",
    "DEFAULT_MAX_MEMORY",
    "REFERENCE_TEMPORARIES",
    "max_memory",
    "run_memory",
    "check_samples",
    "check_run",
    "format_bytes",
]

#: Most samples one run may have (``round(t_f / T_s) + 1``).
MAX_SAMPLES = 100_000_000
#: Most motor-servo integration steps per sample (``substeps``): each costs about what a
#: sample does, and ``substeps = 10**6`` ran past 200 s on a 0.5 s run.
MAX_SUBSTEPS = 1000
#: Environment variable holding the memory limit of a run or batch.
MAX_MEMORY_ENV = "COBOT_DESIGN_MAX_MEMORY"
#: Memory limit when :data:`MAX_MEMORY_ENV` is not set, bytes (4 GiB).
DEFAULT_MAX_MEMORY = 4 * 2**30
#: Temporary values per sample while the time-indexed reference is tabulated (measured:
#: 30.6 for the 2-link cobot, rounded up).
REFERENCE_TEMPORARIES = 32

_UNITS = {
    "": 1,
    "b": 1,
    "k": 2**10,
    "m": 2**20,
    "g": 2**30,
    "t": 2**40,
    "kib": 2**10,
    "mib": 2**20,
    "gib": 2**30,
    "tib": 2**40,
    "kb": 10**3,
    "mb": 10**6,
    "gb": 10**9,
    "tb": 10**12,
}


def max_memory() -> float:
    """The memory limit of a run or batch, bytes (``inf`` if ``unlimited``).

    Returns
    -------
    float
        :data:`DEFAULT_MAX_MEMORY`, or the value of ``COBOT_DESIGN_MAX_MEMORY``.

    Raises
    ------
    ValueError
        The variable is set to something that is not a positive size.
    """
    text = os.environ.get(MAX_MEMORY_ENV, "").strip()
    if not text:
        return float(DEFAULT_MAX_MEMORY)
    if text.lower() == "unlimited":
        return math.inf
    m = re.fullmatch(r"([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)", text)
    unit = _UNITS.get(m.group(2).lower()) if m else None
    try:
        value = float(m.group(1)) * unit if m and unit else math.nan
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(
            f"{MAX_MEMORY_ENV} must be a positive size in bytes, optionally with a unit "
            f"(e.g. 512MiB, 16GiB, 8GB) or 'unlimited', got {text!r}"
        )
    return value


def format_bytes(n: float) -> str:
    """``n`` bytes in KiB, MiB, GiB or TiB, 3 significant digits.

    Parameters
    ----------
    n : float
        Bytes.

    Returns
    -------
    str
    """
    if not math.isfinite(n):
        return "unlimited"
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def run_memory(
    n_samples: int,
    n_y: int,
    n_seq: int,
    *,
    time_indexed: bool,
    n_runs: int = 1,
    workers: int = 1,
    log_every: int = 1,
    noise: bool = True,
    chunk: int = 1000,
    n_reference: int = 8,
    decimating: bool = True,
    n_logged: int | None = None,
) -> int:
    """Estimated peak memory of ``n_runs`` runs of ``n_samples`` samples, bytes.

    Parameters
    ----------
    n_samples : int
        Samples per run.
    n_y, n_seq : int
        Values a result stores per logged sample (:attr:`PreparedRun.log_width
        <cobot_design.simulation.run.PreparedRun.log_width>`) and per-sample inputs
        (the simulator's ``seq`` layout).
    time_indexed : bool
        Whether the reference is tabulated per sample (``reference="time"``).
    n_runs : int
        Runs kept in memory together (a batch).
    workers : int
        Runs in flight at once (threads).
    log_every : int
        Decimation of the kept logs.
    noise : bool
        Whether the runs copy the per-sample inputs to add force noise (assumed, as the
        human is not known when a run is prepared).
    chunk : int
        Samples per chunk; logs are padded to whole chunks.
    n_reference : int
        Reference values per sample copied into a decimated result (time-indexed).
    decimating : bool
        Whether the loop keeps only every ``log_every``-th sample as it runs (the
        compiled loop); the virtual machine logs every sample and thins afterwards.
    n_logged : int, optional
        Values the loop logs per sample (the simulator's ``y`` layout; default
        ``n_y``): what the virtual machine holds in flight.

    Returns
    -------
    int
        Bytes (module docstring: what is counted).
    """
    rows = -(-int(n_samples) // int(chunk)) * int(chunk)
    if not decimating:  # the VM logs every signal of every sample, then keeps n_y
        buffer = float(n_y if n_logged is None else n_logged)
    else:
        buffer = n_y / log_every if log_every > 1 else 0
    flight = (n_seq + 2 if noise else 0) + 6 + buffer
    flags = 0.25  # the two motor-limit flags, a byte each
    if log_every > 1:
        kept = (n_y + flags + (n_reference if time_indexed else 0)) / log_every
    else:
        kept = n_y + flags
    runs = min(int(workers), int(n_runs)) * flight + int(n_runs) * kept
    shared = n_seq + 2 / log_every  # the inputs; the time axis and a constant progress
    # the reference's temporaries are freed before the first run starts
    values = shared + max(REFERENCE_TEMPORARIES if time_indexed else 1, runs)
    return int(math.ceil(8 * rows * values))


def check_samples(n_samples: int, t_f: float, T_s: float) -> None:
    """Refuse a run of more than :data:`MAX_SAMPLES` samples, naming ``t_f`` and ``T_s``.

    Parameters
    ----------
    n_samples : int
        ``round(t_f / T_s) + 1``.
    t_f, T_s : float
        Duration and sample period, s.

    Raises
    ------
    ValueError
        Too many samples.
    """
    if n_samples > MAX_SAMPLES:
        raise ValueError(
            f"t_f = {t_f:g} s at T_s = {T_s:g} s is {n_samples} samples, more than "
            f"the {MAX_SAMPLES} a run may have (cobot_design.simulation.budget."
            f"MAX_SAMPLES); shorten t_f or lengthen T_s"
        )


def check_run(
    n_samples: int,
    n_y: int,
    n_seq: int,
    *,
    t_f: float,
    T_s: float,
    time_indexed: bool,
    n_runs: int = 1,
    workers: int = 1,
    log_every: int = 1,
    chunk: int = 1000,
    decimating: bool = True,
    n_logged: int | None = None,
) -> int:
    """Refuse a run or batch whose estimated memory exceeds :func:`max_memory`.

    Parameters
    ----------
    n_samples, n_y, n_seq, time_indexed, n_runs, workers, log_every, chunk, decimating, n_logged
        As :func:`run_memory`.
    t_f, T_s : float
        Duration and sample period, s (for the message).

    Returns
    -------
    int
        The estimate, bytes.

    Raises
    ------
    ValueError
        Naming ``t_f``, ``T_s`` (and for a batch ``n_runs``, ``log_every``), the estimate
        and the limit.
    """
    check_samples(n_samples, t_f, T_s)
    need = run_memory(
        n_samples,
        n_y,
        n_seq,
        time_indexed=time_indexed,
        n_runs=n_runs,
        workers=workers,
        log_every=log_every,
        chunk=chunk,
        decimating=decimating,
        n_logged=n_logged,
    )
    limit = max_memory()
    if need > limit:
        batch = f" x {n_runs} runs (log_every = {log_every})" if n_runs > 1 else ""
        hint = ", use fewer runs or log_every > 1" if n_runs > 1 else ""
        raise ValueError(
            f"t_f = {t_f:g} s at T_s = {T_s:g} s ({n_samples} samples{batch}) needs "
            f"about {format_bytes(need)} of memory ({n_y} stored values per sample), "
            f"more than the limit of {format_bytes(limit)}; shorten t_f, lengthen T_s"
            f"{hint}, or raise the limit with {MAX_MEMORY_ENV} (e.g. 16GiB)"
        )
    return need
