"""CPU per sample of long runs against a 30 s run, both reference modes (issue 24).

Usage: ``python benchmarks/bench_long_runs.py [--repeat 3] [--long 3000] [--log-every 10]
[--path circle ellipse] [--json FILE]``

For each path (by default the paper's circle, closed, and its ellipse, open: a long run
of an open path is nearly all rest after its end, which had costs of its own: subnormal
numbers, a reference solved again for every sample), in one process, after a 1 s run
that builds (or loads) the compiled loop, for each reference mode (``"time"``,
``"path"``) the runs alternate ``--repeat`` times:

- ``30 s first``: a 30 s run whose per-sample inputs are not yet tabulated (its
  duration differs by 1 ms per repeat, so each builds its own time-indexed reference);
- ``30 s again``: the same 30 s run repeated (the tabulated inputs reused: the loop and
  the result alone, the strictest baseline);
- ``long``: a ``--long`` s run (streamed inputs, computed block by block as it runs).

Printed: the median process CPU time per sample (ns) of each and the ratio of the long
run's to each 30 s one (target: within 1.3 of ``30 s again``). Logs are decimated
(``--log-every``), as a long run's would be. CPU time, not wall time: the machine may be
shared.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from _machine import machine_record  # benchmarks/_machine.py (run as a script)

from cobot_design._io import atomic_write_text
from cobot_design.simulation import simulate


def cpu_per_sample(path: str, mode: str, t_f: float, log_every: int) -> float:
    """Process CPU time of one run per sample, ns."""
    t0 = time.process_time()
    simulate(path, t_f=t_f, reference=mode, log_every=log_every)
    cpu = time.process_time() - t0
    return cpu / (round(t_f * 1000) + 1) * 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--long", type=float, default=3000.0)
    ap.add_argument("--log-every", type=int, default=10)
    ap.add_argument("--path", nargs="+", default=["circle", "ellipse"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    record = {**machine_record("bench_long_runs"), "long_s": args.long, "paths": {}}
    worst = 0.0
    for path in args.path:
        record["paths"][path] = {}
        for mode in ("time", "path"):
            simulate(path, t_f=1.0, reference=mode)  # the compiled loop, built or loaded
            cpu_per_sample(path, mode, 30.0, args.log_every)  # tabulates the 30 s inputs
            rows: dict[str, list[float]] = {"30 s first": [], "30 s again": [], "long": []}
            for k in range(args.repeat):
                rows["30 s first"].append(
                    cpu_per_sample(path, mode, 30.0 + 1e-3 * (k + 1), args.log_every)
                )
                rows["30 s again"].append(cpu_per_sample(path, mode, 30.0, args.log_every))
                rows["long"].append(cpu_per_sample(path, mode, args.long, args.log_every))
            med = {k: statistics.median(v) for k, v in rows.items()}
            print(f"reference {mode!r} ({path}, log every {args.log_every}):")
            for k, v in med.items():
                print(f"  {k:>12s}: {v:7.0f} ns/sample")
            for base in ("30 s first", "30 s again"):
                print(f"  {args.long:g} s / {base}: {med['long'] / med[base]:.2f}")
            worst = max(worst, med["long"] / med["30 s again"])
            record["paths"][path][mode] = {"ns_per_sample": med, "samples": rows}
    verdict = "met" if worst <= 1.3 else "NOT met"
    print(f"target: {args.long:g} s within 1.3x of 30 s again, every path and mode: ", end="")
    print(f"{worst:.2f}, {verdict}")
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.json:
        atomic_write_text(args.json, json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
