"""Benchmark of the tuning methods (issue 10, "Methods, compared on the same budget").

Usage: ``python benchmarks/bench_tuning.py [--fast] [--budget N] [--methods ...]
[--scheduler threads]`` (from the repository root).

For the velocity-ratio controller on one fixed scenario set, the circle problem that was
the shipped example until it became path-diverse (``benchmarks/circle_tune.toml``: the
circle, noisy leader and pusher, 16384 /
4096 / 2000 counts/rev, masses and friction +-10%, 12 training and 12 held-out
scenarios with disjoint noise seeds, CVaR of the worst quarter), each method (the
coordinate search, CMA-ES, and the gradient method where
``cobot_design.tuning.gradient`` provides it) is given the same budget of simulated
runs. The table reports, at 25%, 50% and 100% of the budget, the simulations used, the
wall time, the best training objective and the held-out cost (aggregate) and task
completion of that best design; held-out runs are not charged to the budget.

``--fast``: 3 s runs on two training and two held-out scenarios and a small budget (a
smoke test of the benchmark, not a measurement).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from cobot_design._io import atomic_write_text
from cobot_design.tuning import ScenarioSet, get_engine, tune
from cobot_design.tuning.config import load_config

FRACTIONS = (0.25, 0.5, 1.0)
#: The circle-only robust problem (the shipped example before it became path-diverse).
CIRCLE_CONFIG = Path(__file__).with_name("circle_tune.toml")


def problem_and_budget(fast: bool, budget: int | None):
    """The circle problem (shortened with ``fast``) and the budget."""
    cfg = load_config(CIRCLE_CONFIG)
    problem = cfg.to_problem()
    if fast:

        def short(s: ScenarioSet) -> ScenarioSet:
            # leader and pusher at 16384 counts/rev, 3 s
            return ScenarioSet([dataclasses.replace(x, t_f=3.0) for x in (s[0], s[6])])

        problem = dataclasses.replace(
            problem, train=short(problem.train), held_out=short(problem.held_out)
        )
    n = len(problem.train)
    return problem, budget if budget is not None else (34 * n if fast else cfg.budget)


def main() -> int:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fast", action="store_true", help="tiny smoke run")
    ap.add_argument("--budget", type=int, default=None, help="simulated runs per method")
    ap.add_argument("--methods", nargs="+", default=["coordinate", "cma", "gradient"])
    ap.add_argument("--scheduler", default="threads", help="engine spec (get_engine)")
    ap.add_argument("--json", metavar="FILE", help="also write the table as JSON (docs)")
    args = ap.parse_args()
    problem, budget = problem_and_budget(args.fast, args.budget)
    print(
        f"velocity-ratio, {len(problem.train)} training / {len(problem.held_out)} held-out "
        f"scenarios, budget {budget} runs per method, engine {args.scheduler}, "
        f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}"
    )
    engine = get_engine(args.scheduler)
    rows = []
    try:
        for method in args.methods:
            t0 = time.perf_counter()
            try:
                res = tune(problem, method, budget=budget, engine=engine, seed=0)
            except RuntimeError as exc:  # the gradient method without a C compiler
                print(f"{method}: not available ({exc})")
                continue
            wall = time.perf_counter() - t0
            print(f"{method}: {res.message} ({wall:.1f} s)", flush=True)
            hist = res.history
            picks = []
            for f in FRACTIONS:
                upto = [h for h in hist if h["n_simulations"] <= f * budget] or hist[:1]
                picks.append(upto[-1])
            X = np.array([p["best_x"] for p in picks])
            ev = problem.evaluate(X, problem.held_out, engine=engine)
            for f, p, agg, rate in zip(
                FRACTIONS, picks, ev.aggregate, ev.task_completed_rate, strict=True
            ):
                rows.append(
                    (
                        method,
                        f,
                        p["n_simulations"],
                        p["elapsed_s"],
                        p["best_fun"],
                        float(agg),
                        float(rate),
                    )
                )
        x0 = problem.x0[None, :]
        start = problem.evaluate(x0, problem.held_out, engine=engine)
        start_train = problem.evaluate(x0, engine=engine)
    finally:
        engine.close()
    print()
    print(
        "| method | budget used | simulations | wall time (s) | best training objective "
        "| held-out cost | held-out completion |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    print(
        f"| start (paper's circle gains) | - | {len(problem.train)} | - | "
        f"{start_train.objective[0]:.4g} | {start.aggregate[0]:.4g} | "
        f"{start.task_completed_rate[0]:.0%} |"
    )
    for method, f, n, wall, fun, agg, rate in rows:
        print(f"| {method} | {f:.0%} | {n} | {wall:.1f} | {fun:.4g} | {agg:.4g} | {rate:.0%} |")
    if args.json:
        keys = (
            "method",
            "budget_fraction",
            "n_simulations",
            "wall_s",
            "best_training_objective",
            "held_out_cost",
            "held_out_task_completed_rate",
        )
        doc = {
            "benchmark": "bench_tuning",
            "fast": args.fast,
            "budget": budget,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
            "n_train": len(problem.train),
            "n_held_out": len(problem.held_out),
            "start": {
                "best_training_objective": float(start_train.objective[0]),
                "held_out_cost": float(start.aggregate[0]),
                "held_out_task_completed_rate": float(start.task_completed_rate[0]),
            },
            "rows": [dict(zip(keys, r, strict=True)) for r in rows],
        }
        atomic_write_text(args.json, json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
