"""The test suite's wall time and memory, as the README runs it and in one process.

Usage: ``python benchmarks/bench_suite.py [--workers 2] [--no-serial] [--json FILE]``

Runs, from the repository's root, in this order:

- the README's test command, ``python -m pytest -n WORKERS`` (pytest-xdist; default 2,
  the development machine's cores);
- unless ``--no-serial``, the baseline: ``python -m pytest``, the same tests in one
  process.

Each run gets a cache folder of its own (``COBOT_DESIGN_CACHE`` is set by the suite's
``tests/conftest.py`` per process, so every worker starts cold, as CI does). While a run
goes, the resident memory of its whole process tree (the pytest controller, its workers
and every child they start: notebook kernels, CLI subprocesses, compilers) is sampled
every 0.2 s with ``psutil``; the peak of the sum is printed with the largest single
process. Summing RSS counts pages shared between processes once per process, so the
tree's peak is an upper bound. CPU time is the children's user + system time
(``resource.getrusage``). Targets (from the project's issues): under 5 minutes of wall
time on the 2-core development machine and under 4 GB peak.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
from _machine import machine_record  # benchmarks/_machine.py (run as a script)

from cobot_design._io import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]
#: Wall time and memory targets of the suite (issue 24).
TARGET_WALL_S = 300.0
TARGET_PEAK_GB = 4.0


def _tree_rss(proc: psutil.Process) -> tuple[int, int]:
    """Sum and maximum of the resident memory of ``proc`` and its descendants, bytes."""
    rss = []
    for p in [proc, *proc.children(recursive=True)]:
        try:
            rss.append(p.memory_info().rss)
        except psutil.Error:  # ended between the listing and the reading
            continue
    return sum(rss), max(rss, default=0)


def run_suite(args: list[str]) -> dict[str, float | int | str]:
    """Run ``python -m pytest *args`` from the root; time it and sample its memory."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    child = subprocess.Popen(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    peak = {"tree": 0, "process": 0}
    tree = psutil.Process(child.pid)

    def sample() -> None:
        while child.poll() is None:
            try:
                total, largest = _tree_rss(tree)
            except psutil.Error:
                return
            peak["tree"] = max(peak["tree"], total)
            peak["process"] = max(peak["process"], largest)
            time.sleep(0.2)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    out, _ = child.communicate()
    wall = time.perf_counter() - t0
    sampler.join()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary = next(
        (line for line in reversed(out.splitlines()) if " passed" in line or " failed" in line),
        out.splitlines()[-1] if out.strip() else "(no output)",
    )
    failed = [line for line in out.splitlines() if line.startswith(("FAILED", "ERROR"))]
    return {
        "command": " ".join(["python -m pytest", *args]),
        "failed": failed,
        "returncode": child.returncode,
        "summary": summary.strip("= "),
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_tree_gb": peak["tree"] / 1e9,
        "peak_process_gb": peak["process"] / 1e9,
    }


def main(argv: list[str] | None = None) -> int:
    """Run the suite as the README does (and in one process), print times and memory."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="pytest-xdist workers (-n)")
    parser.add_argument("--no-serial", action="store_true", help="skip the one-process run")
    parser.add_argument("--json", type=Path, help="write the rows to this file")
    opts = parser.parse_args(argv)
    if opts.workers < 1:
        parser.error(f"--workers must be >= 1, got {opts.workers}")
    runs = [run_suite(["-n", str(opts.workers)])]
    if not opts.no_serial:
        runs.append(run_suite([]))
    print(f"{'command':<28} {'wall s':>8} {'CPU s':>8} {'peak GB':>8} {'1 proc GB':>9}  result")
    for r in runs:
        print(
            f"{r['command']:<28} {r['wall_s']:8.1f} {r['cpu_s']:8.1f} "
            f"{r['peak_tree_gb']:8.2f} {r['peak_process_gb']:9.2f}  {r['summary']}"
        )
    for line in (f for r in runs for f in r["failed"]):
        print(line)
    first = runs[0]
    if len(runs) > 1:
        ratio = first["wall_s"] / runs[1]["wall_s"]
        print(f"wall time, {first['command']} / one process: {ratio:.2f}")
    wall_ok = first["wall_s"] < TARGET_WALL_S
    mem_ok = first["peak_tree_gb"] < TARGET_PEAK_GB
    load = os.getloadavg()[0]
    print(
        f"target wall < {TARGET_WALL_S:.0f} s: {'met' if wall_ok else 'NOT met'}; "
        f"peak < {TARGET_PEAK_GB:.0f} GB: {'met' if mem_ok else 'NOT met'} "
        f"(load at the end {load:.1f}; other work on the machine slows the suite)"
    )
    if opts.json:
        record = {**machine_record("bench_suite"), "runs": runs}
        atomic_write_text(opts.json, json.dumps(record, indent=2) + "\n")
    return 0 if all(r["returncode"] == 0 for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
