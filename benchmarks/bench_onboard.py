"""The whole on-board step in C: software in the loop vs simulate, and its cost per sample.

Run: ``python benchmarks/bench_onboard.py [--quick] [--json FILE]``. A script, not a
test: timings depend on the machine. For each case (the velocity-ratio controller with
its default gains, prototype sensing: 16384 counts/rev, 30 Hz filter, T_s = 1 ms; the
leader human time-indexed, the pusher path-indexed):

1. **SIL vs simulate.** :func:`cobot_design.deploy.run_sil` over the whole duration
   (30 s; 3 s with ``--quick``) and :func:`cobot_design.simulate` with the same
   settings: ``max |q_sil - q_sim|`` (rad) and ``max |w_sil - w_sim|`` (rad/s).
2. **Cost per sample.** The exported C (``export_onboard_c``) compiled with ``cc -O2``
   (and ``-fstack-usage``) into a driver that replays the SIL run's encoder angles
   through ``NAME_step`` sample by sample, timing each call with
   ``clock_gettime(CLOCK_MONOTONIC)``: median, 99th percentile and worst over the run
   (first pass), and the worst of each sample's best of 3 passes (the slowest path
   through the code without the machine's interruptions). Also the CasADi instruction
   count of the step, the x86 instructions and ``.text`` bytes of the object (step and
   initialisation), a bound on the stack (``-fstack-usage``: the sum of every frame;
   nothing recurses), the static RAM of the work arrays and the constants table.

Ratios printed: the step's median per sample over ``T_s`` (the share of a 1 kHz
controller's period) and over the compiled simulation's whole sample (plant, motor,
human and controller) measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from _machine import machine_record  # benchmarks/_machine.py (run as a script)

from cobot_design._io import atomic_write_text
from cobot_design.deploy import compile_onboard, export_onboard_c, onboard_step_for, run_sil_for
from cobot_design.params import example_chain
from cobot_design.paths.curves import waypoint_spline
from cobot_design.simulation import prepare, simulate

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "NAME.h"

static double ns_between(const struct timespec* a, const struct timespec* b) {
  return 1e9 * (double)(b->tv_sec - a->tv_sec) + (double)(b->tv_nsec - a->tv_nsec);
}

int main(int argc, char** argv) {
  long n = atol(argv[2]), k;
  int N = NAME_N_JOINTS, rep, i;
  double *q = malloc(sizeof(double) * (size_t)(n * N));
  double *first = malloc(sizeof(double) * (size_t)n), *best = malloc(sizeof(double) * (size_t)n);
  double state[NAME_STATE_SIZE], w[NAME_N_GEARS];
  double dq0[NAME_N_JOINTS] = {0}, sink = 0.0, overhead = 1e30;
  struct timespec a, b;
  FILE *f = fopen(argv[1], "rb"), *o;
  if (!f || fread(q, sizeof(double), (size_t)(n * N), f) != (size_t)(n * N)) return 2;
  fclose(f);
  for (i = 0; i < 1000; ++i) {  /* the timer's own cost */
    clock_gettime(CLOCK_MONOTONIC, &a);
    clock_gettime(CLOCK_MONOTONIC, &b);
    if (ns_between(&a, &b) < overhead) overhead = ns_between(&a, &b);
  }
  for (rep = 0; rep < 3; ++rep) {
    if (NAME_step_init(q, dq0, state)) return 3;
    for (k = 0; k < n; ++k) {
      clock_gettime(CLOCK_MONOTONIC, &a);
      NAME_step(q + k * N, (double)k * NAME_T_S, state, w);
      clock_gettime(CLOCK_MONOTONIC, &b);
      sink += w[0];
      double t = ns_between(&a, &b) - overhead;
      if (rep == 0) first[k] = best[k] = t;
      else if (t < best[k]) best[k] = t;
    }
  }
  o = fopen(argv[3], "wb");
  fwrite(first, sizeof(double), (size_t)n, o);
  fwrite(best, sizeof(double), (size_t)n, o);
  fclose(o);
  printf("overhead %.1f\nsink %.17g\n", overhead, sink);
  return 0;
}
"""


def _waypoints():
    th = np.linspace(0.0, 2 * np.pi, 11)[:-1]
    pts = np.c_[0.36 + 0.09 * np.cos(th), -0.15 + 0.07 * np.sin(2 * th) + 0.05 * np.sin(th)]
    return waypoint_spline(pts, t_f=5.0, closed=False, name="wp")


def _cases() -> list[tuple[str, object, str, int, str]]:
    out = []
    for label, path in (("circle", "circle"), ("ellipse", "ellipse"), ("waypoints", None)):
        for ref in ("time", "path"):
            for links in (2, 3):
                out.append((label, path, ref, links, "exact"))
    out.append(("ellipse", "ellipse", "time", 3, "table"))
    return out


def _timing(step, q_meas: np.ndarray, tmp: Path) -> dict[str, float]:
    """Per-sample nanoseconds of the compiled ``NAME_step`` replaying ``q_meas``."""
    cc = shutil.which("cc")
    out = export_onboard_c(step, tmp)
    (tmp / "driver.c").write_text(DRIVER.replace("NAME", step.name))
    exe = tmp / "driver"
    subprocess.run(
        [cc, "-std=c99", "-O2", "-fstack-usage", "-c", str(out.source), "-o", str(tmp / "s.o")],
        check=True,
        cwd=tmp,
    )
    subprocess.run(
        [cc, "-std=c99", "-O2", str(tmp / "driver.c"), str(tmp / "s.o"), "-o", str(exe), "-lm"],
        check=True,
        cwd=tmp,
    )
    data = tmp / "q.bin"
    np.ascontiguousarray(q_meas, dtype=np.float64).tofile(data)
    res = tmp / "ns.bin"
    run = subprocess.run(
        [str(exe), str(data), str(q_meas.shape[0]), str(res)],
        capture_output=True,
        text=True,
        check=True,
    )
    ns = np.fromfile(res).reshape(2, -1)
    first, best = ns[0], ns[1]
    overhead = float(run.stdout.split()[1])
    frames = {}
    for su in tmp.glob("*.su"):
        for line in su.read_text().splitlines():
            fields = line.split("\t")
            if len(fields) >= 2:
                frames[fields[0].rsplit(":", 1)[-1]] = int(fields[1])
    size = subprocess.run(["size", str(tmp / "s.o")], capture_output=True, text=True)
    text_bytes = int(size.stdout.splitlines()[1].split()[0]) if size.returncode == 0 else -1
    dump = subprocess.run(["objdump", "-d", str(tmp / "s.o")], capture_output=True, text=True)
    x86 = len(re.findall(r"(?m)^\s+[0-9a-f]+:\t", dump.stdout)) if dump.returncode == 0 else -1
    core = [f for f in out.functions if f.name.endswith("_step_core")][0]
    init = [f for f in out.functions if f.name.endswith("_step_init_core")][0]
    return {
        "median_ns": float(np.median(first)),
        "p99_ns": float(np.percentile(first, 99)),
        "max_ns": float(first.max()),
        "max_of_best_ns": float(best.max()),
        "timer_overhead_ns": overhead,
        "casadi_instructions": int(step.core.n_instructions()),
        "x86_instructions": x86,
        "stack_max_frame_bytes": max(frames.values(), default=-1),
        # no recursion: any call chain uses at most every frame once
        "stack_bound_bytes": sum(frames.values()),
        "text_bytes": text_bytes,  # code and read-only data (the constants)
        "work_bytes": 8 * max(core.sz_w, init.sz_w),
        "constants_bytes": 8 * out.n_constants,
        "state": out.state_size,
    }


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 s runs instead of 30 s")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    t_f = 3.0 if args.quick else 30.0
    if shutil.which("cc") is None:
        raise SystemExit("bench_onboard needs a C compiler (cc)")
    rows = []
    head = (
        f"{'case':<26} {'|dq| rad':>9} {'|dw| rad/s':>10} {'median':>8} {'p99':>8} "
        f"{'max':>8} {'max best':>8} {'of T_s':>7} {'of sim':>7} {'x86 ins':>7} {'stack':>6}"
    )
    print(head)
    for label, path, ref, links, chain_ik in _cases():
        curve = _waypoints() if path is None else path
        params = example_chain(3) if links == 3 else None
        human = "pusher" if ref == "path" else "leader"
        opts = {"reference": ref, "params": params, "t_f": t_f}
        prep = prepare(curve, "velocity-ratio", settings="prototype", **opts)
        step = onboard_step_for(prep, chain_ik=chain_ik)
        r = run_sil_for(prep, None, human, compiled=compile_onboard(step))
        s = simulate(curve, "velocity-ratio", human, settings="prototype", **opts)
        sim_ns = 1e9 * s.metadata["wall_time_s"] / s.t.size
        dq = float(np.max(np.abs(r.q - s.q)))
        dw = float(np.max(np.abs(r.w_s_cmd - s.w_s_cmd)))
        with tempfile.TemporaryDirectory(prefix="bench_onboard_") as tmp:
            tm = _timing(step, np.asarray(r.q_meas), Path(tmp))
        name = f"{label}-{ref}-N{links}" + ("-table" if chain_ik == "table" else "")
        row = {
            "case": name,
            "t_f": t_f,
            "max_dq_rad": dq,
            "max_dw_rad_s": dw,
            "status": [r.status, s.status],
            "sim_ns_per_sample": sim_ns,
            **tm,
        }
        rows.append(row)
        print(
            f"{name:<26} {dq:>9.2g} {dw:>10.2g} {tm['median_ns']:>6.0f}ns "
            f"{tm['p99_ns']:>6.0f}ns {tm['max_ns']:>6.0f}ns {tm['max_of_best_ns']:>6.0f}ns "
            f"{tm['median_ns'] / (1e9 * prep.T_s):>7.2%} {tm['median_ns'] / sim_ns:>7.2f} "
            f"{tm['x86_instructions']:>7d} {tm['stack_bound_bytes']:>5d}B",
            flush=True,
        )
    print(
        "|dq|, |dw|: SIL - simulate over the run; median/p99/max: per-sample NAME_step "
        "(first pass, timer overhead subtracted); max best: worst of each sample's best of "
        "3 passes; of T_s: median / sample period; of sim: median / simulate's whole "
        "compiled sample; x86 ins: instructions of the object (step and init); stack: bound "
        "from -fstack-usage (sum of every frame of the object)"
    )
    if args.json:
        doc = {**machine_record("bench_onboard"), "quick": args.quick, "cases": rows}
        atomic_write_text(args.json, json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
