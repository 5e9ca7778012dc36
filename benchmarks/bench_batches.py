"""Batches that keep both cores busy: runs per second and CPU per run (issue 13).

Usage: ``python benchmarks/bench_batches.py [--k 16] [--t-f 10]``

Measures, in one process:

1. a tuning generation of ``--k`` design vectors on ONE scenario (velocity-ratio, the
   circle, noisy leader, ``--t-f`` s), through :meth:`TuningProblem.evaluate` on a
   thread engine with every CPU: as before (one engine task per scenario, so one
   scenario ran on one core: ``run_scenario`` of the whole task) and now (the
   scenario's gain vectors split into one task per worker);
2. a robustness cell (``--k`` noise seeds of one controller, as the reproduction's
   robustness table runs them) through :func:`simulate_batch` with 1 and with every
   worker.

Each line gives the wall time, runs per second and the CPU time per run
(``time.process_time``: every thread of the process, so the compiled loops' threads
count), and the results are checked equal across the ways of running them.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO as PAPER
from cobot_design.simulation import get_human, simulate_batch
from cobot_design.tuning import Scenario, ScenarioSet, ThreadEngine, TuningProblem, gain_variables
from cobot_design.tuning.problem import run_scenario


def timed(fn):
    """``(wall s, CPU s of the process, fn())``."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t0, time.process_time() - c0, out


def line(label: str, k: int, wall: float, cpu: float) -> None:
    print(
        f"  {label:44s} {wall:6.2f} s  {k / wall:6.1f} runs/s  CPU {1e3 * cpu / k:6.1f} ms/run"
        f"  ({cpu / wall:.2f} cores busy)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, default=16)
    ap.add_argument("--t-f", type=float, default=10.0)
    args = ap.parse_args()
    k, cpus = args.k, os.cpu_count() or 1
    names = ("K11", "K12", "K21", "K22")
    scen = ScenarioSet([Scenario("c", "circle", human="noisy-leader", seed=1, t_f=args.t_f)])
    p = TuningProblem(
        "velocity-ratio",
        gain_variables(names, PAPER["circle"], [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2),
        scen,
    )
    rng = np.random.default_rng(0)
    X = np.array(PAPER["circle"]) * rng.uniform(0.8, 1.25, (k, 4))
    p.evaluate(X[:2], scen, ThreadEngine(1))  # compile outside the timing
    print(f"load {os.getloadavg()[0]:.1f}, {cpus} CPUs")
    print(f"1. tuning generation: {k} design vectors on one {args.t_f:g} s scenario")
    eng = ThreadEngine(cpus)
    w0, c0, before = timed(lambda: eng.map(run_scenario, p.tasks(X, scen)))
    line("one task per scenario (before)", k, w0, c0)
    w1, c1, ev = timed(lambda: p.evaluate(X, scen, eng))
    line(f"split into {cpus} tasks (now)", k, w1, c1)
    same = [m for m in before[0]] == [ev.metrics[i][0] for i in range(k)]
    print(f"  speed-up {w0 / w1:.2f}x; identical metrics: {same}")

    print(f"2. robustness cell: {k} noise seeds, velocity-ratio, circle, {args.t_f:g} s")
    humans = [get_human("noisy-leader", seed=s) for s in range(k)]
    kw = {"t_f": args.t_f, "log_every": int(args.t_f * 1000) + 1}
    res = {}
    for workers in (1, cpus):
        w, c, res[workers] = timed(
            lambda workers=workers: simulate_batch(
                "circle",
                "velocity-ratio",
                humans,
                gains=[PAPER["circle"]] * k,
                workers=workers,
                **kw,
            )
        )
        line(f"simulate_batch, {workers} worker(s)", k, w, c)
    same = [r.metrics for r in res[1]] == [r.metrics for r in res[cpus]]
    print(f"  identical metrics: {same}")


if __name__ == "__main__":
    main()
