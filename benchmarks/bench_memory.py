"""Memory of batches and long runs: metrics accumulated in the loop vs full logs.

Usage: ``python benchmarks/bench_memory.py [--runs 256] [--t-f 30] [--long 3600] [--repeat 3]
[--ideal-sensing]``

Measures, in one process, the peak memory that numpy allocates (``tracemalloc``, which
numpy reports to; deterministic, unlike RSS on a busy machine) during:

1. a batch of ``--runs`` runs of ``--t-f`` s (circle, velocity-ratio, leader, 1 kHz;
   the default sensing, the prototype's encoder, or with ``--ideal-sensing`` ideal),
   keeping full logs (``log_every=1``: the baseline, as every run kept before the
   figures of merit were accumulated in the compiled loop) and metrics only
   (``log_every`` = the run's length: one logged sample per run);
2. one long run of ``--long`` s with ``log_every=100`` (path- and time-indexed, noisy
   leader), with its per-sample inputs tabulated for the whole run (as before issue
   13's streaming; forced here through ``simulation._run_inputs.STREAM_SAMPLES``) and streamed
   block by block (runs of more than ``STREAM_SAMPLES`` samples, now).

It prints each peak in MB, the ratio to the baseline, and the issue's targets (a
metrics-only batch of 256 x 30 s under 100 MB above the import; a one-hour run with
``log_every=100`` under 50 MB; a full-log batch of 256 x 30 s under 1 GB). Before
those, without ``tracemalloc`` (which slows allocations), it times ``--repeat`` batches
of each kind: CPU per run (``time.process_time``: every thread, the kernel's page
faults included) and minor page faults per run, and the ratio full logs / metrics only
(target 1.3) of the first batches (the full-log one on pages never used before, as in
a fresh process) and of the least of each. A batch's results are kept until it ends,
as a caller's list would keep them.

The per-sample inputs (time, force noise, and for a time-indexed reference the
reference: 11 numbers per sample) of runs up to ``STREAM_SAMPLES`` samples are
tabulated once and shared by a batch; longer runs compute them block by block as they
run.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import resource
import time
import tracemalloc

import numpy as np

from cobot_design.simulation import Sensors, prepare, simulate, simulate_batch
from cobot_design.simulation._run_cache import REFS as _REFS


def peak_mb(fn) -> tuple[float, float, object]:
    """Peak traced allocation (MB) and wall time (s) of ``fn()``."""
    tracemalloc.start()
    tracemalloc.reset_peak()
    t0 = time.perf_counter()
    out = fn()
    wall = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 1e6, wall, out


def cpu_per_run(fn, runs: int, repeat: int) -> list[tuple[float, float]]:
    """CPU time per run, s, and page faults per run of ``repeat`` calls of ``fn()``."""
    rows = []
    for _ in range(repeat):
        gc.collect()
        f0, c0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt, time.process_time()
        out = fn()
        cpu = (time.process_time() - c0) / runs
        rows.append((cpu, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / runs))
        del out
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=256)
    ap.add_argument("--t-f", type=float, default=30.0)
    ap.add_argument("--long", type=float, default=3600.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--ideal-sensing",
        action="store_true",
        help="ideal sensing (14 stored values per sample) instead of the default "
        "prototype encoder and filter (16: its quantised angles are made on first read)",
    )
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    base = np.array([0.0752, 0.0862, 0.0050, 0.0050])
    gains = [base * rng.uniform(0.8, 1.25, 4) for _ in range(args.runs)]
    kw: dict = {"t_f": args.t_f}
    if args.ideal_sensing:
        kw["sensors"] = Sensors.ideal()
    print(f"sensing: {'ideal' if args.ideal_sensing else 'default (the prototype encoder)'}")
    prep = prepare("circle", "velocity-ratio", **kw)  # build and compile outside the timing
    simulate("circle", "velocity-ratio", "leader", **kw)
    every = prep.n_samples

    def batch(log_every: int):
        return lambda: simulate_batch(
            "circle", "velocity-ratio", "leader", gains=gains, log_every=log_every, **kw
        )

    # CPU first: the first full-log batch gets pages never used before (a fresh process)
    cpu_full = cpu_per_run(batch(1), args.runs, args.repeat)
    cpu_thin = cpu_per_run(batch(every), args.runs, args.repeat)

    full, t_full, r_full = peak_mb(
        lambda: simulate_batch("circle", "velocity-ratio", "leader", gains=gains, **kw)
    )
    thin, t_thin, r_thin = peak_mb(
        lambda: simulate_batch(
            "circle", "velocity-ratio", "leader", gains=gains, log_every=every, **kw
        )
    )
    worst = max(
        abs(a.metrics["rms_path_error_mm"] - b.metrics["rms_path_error_mm"])
        / a.metrics["rms_path_error_mm"]
        for a, b in zip(r_full, r_thin, strict=True)
    )
    del r_full, r_thin
    print(f"batch of {args.runs} x {args.t_f:g} s runs:")
    target = (
        f"(target < 1000 MB: {'met' if full < 1000 else 'NOT met'})"
        if (args.runs, args.t_f) == (256, 30.0)
        else "(the target is for 256 x 30 s)"
    )
    print(f"  full logs     peak {full:8.1f} MB  wall {t_full:6.2f} s   {target}")
    print(
        f"  metrics only  peak {thin:8.1f} MB  wall {t_thin:6.2f} s   "
        f"ratio {thin / full:.4f} of the baseline  (target < 100 MB: "
        f"{'met' if thin < 100 else 'NOT met'})"
    )
    print(f"  largest relative difference of the RMS path error: {worst:.1e}")
    print(
        f"  CPU per run (no tracemalloc; ms, page faults per run) of {args.repeat} batches "
        "each, the first on fresh pages:"
    )
    for label, rows in (("full logs", cpu_full), ("metrics only", cpu_thin)):
        cells = "  ".join(f"{1e3 * c:6.2f} ms {f:5.0f}" for c, f in rows)
        print(f"    {label:13s} {cells}")
    first = cpu_full[0][0] / cpu_thin[0][0]
    best = min(c for c, _ in cpu_full) / min(c for c, _ in cpu_thin)
    print(
        f"    ratio full / metrics only: first batches {first:.2f}, least of each {best:.2f}  "
        f"(target <= 1.3: {'met' if max(first, best) <= 1.3 else 'NOT met'})"
    )

    sim_mod = importlib.import_module("cobot_design.simulation._run_inputs")
    streamed = sim_mod.STREAM_SAMPLES
    for reference in ("path", "time"):

        def long_run(reference=reference):
            return simulate(
                "circle",
                "velocity-ratio",
                "noisy-leader",
                t_f=args.long,
                reference=reference,
                log_every=100,
            )

        prepare("circle", "velocity-ratio", t_f=args.long, reference=reference)  # compile
        rows = {}
        for label, limit in (
            ("tabulated inputs (before)", 10**12),
            ("streamed inputs (now)", streamed),
        ):
            sim_mod.STREAM_SAMPLES = limit
            _REFS.clear()  # the run's per-sample inputs count: allocate them inside the measure
            rows[label] = peak_mb(long_run)
        sim_mod.STREAM_SAMPLES = streamed
        (before, _, r0), (after, wall, r) = rows.values()
        same = r0.metrics == r.metrics and np.array_equal(r0.X, r.X)
        print(
            f"one {args.long:g} s {reference}-indexed run (noisy leader), log_every=100, "
            f"{r.t.size} logged samples, status {r.status}:"
        )
        for label, (peak, w, _) in rows.items():
            print(f"  {label:26s} peak {peak:7.1f} MB  wall {w:6.2f} s")
        print(
            f"  ratio {after / before:.3f}; metrics and logs identical: {same}  "
            f"(target < 50 MB: {'met' if after < 50 else 'NOT met'})"
        )
        del r0, r, rows


if __name__ == "__main__":
    main()
