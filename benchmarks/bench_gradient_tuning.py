"""Wall time of a full robust tuning with the gradient method (issue 10's 64-scenario case).

Run: ``python benchmarks/bench_gradient_tuning.py [--quick] [--budget N] [--mode M]
[--solver slsqp|descent] [--aggregate mean|worst|cvar]``.
A script, not a test. The velocity-ratio controller's 4 gains (the paper's circle gains
to start, bounds as the tuning tests'), 64 training scenarios sampled with seed 1: the
circle and the ellipse, the noisy leader (time-indexed reference) or the noisy pusher
(path-indexed), 16384/4096/2000-count encoders, noise seeds, masses and joint frictions
within +-10%; 16 held-out scenarios with other seeds. Full-length runs (``--quick``: 8
training scenarios of 2 s). Prints the progress per iteration, the wall time, the
simulations used, and the true objective on training and held-out sets at the start and
at the result. The compiled libraries are built first (not timed) in the usual cache.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    """Run the tuning and print the report."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--budget", type=int, default=None)
    ap.add_argument("--mode", default="auto")
    ap.add_argument("--aggregate", default="mean")
    ap.add_argument("--solver", default="slsqp", choices=["slsqp", "descent"])
    args = ap.parse_args()

    from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO as PAPER
    from cobot_design.tuning import (
        Requirements,
        Scenario,
        ScenarioSet,
        TuningProblem,
        gain_variables,
        tune,
    )
    from cobot_design.tuning.gradient import auto_mode, scenario_gradient
    from cobot_design.tuning.smooth_cost import SmoothCost

    n_train, t_f = (8, 2.0) if args.quick else (64, None)
    ranges = {
        "path": ["circle", "ellipse"],
        "operator": [
            {"human": "noisy-leader", "reference": "time"},
            {"human": "noisy-pusher", "reference": "path"},
        ],
        "resolution": [16384, 4096, 2000],
        "seed": (0, 100000),
        "m1": ("rel", 0.1),
        "m2": ("rel", 0.1),
        "b1": ("rel", 0.1),
        "b2": ("rel", 0.1),
    }
    base = Scenario("r", "circle", t_f=t_f)
    pool = ScenarioSet.sample(base, ranges, n=n_train + n_train // 4, seed=1)
    train, held = pool.split(0.2, seed=1)
    names = ("K11", "K12", "K21", "K22")
    bounds = [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2
    problem = TuningProblem(
        "velocity-ratio",
        gain_variables(names, PAPER["circle"], bounds),
        train,
        held,
        requirements=Requirements(aggregate=args.aggregate),
    )
    n = len(problem.variables)
    budget = args.budget or len(train) * ((1 + n) + 1) * 30
    mode = args.mode if args.mode != "auto" else auto_mode(n)
    t0 = time.perf_counter()  # build (or load) every structure's library, untimed
    cost = SmoothCost(problem.requirements)
    seen = set()
    for s in train:
        key = (s.path, s.reference, s.resolution is None)
        if key not in seen:
            seen.add(key)
            scenario_gradient(
                s.with_("t_f", 0.01),
                "velocity-ratio",
                PAPER["circle"],
                problem.variables,
                problem.x0,
                cost,
                mode,
            )
    print(
        f"{len(train)} training / {len(held)} held-out scenarios, {len(seen)} structures; "
        f"libraries ready in {time.perf_counter() - t0:.1f} s; budget {budget}"
    )

    def show(info):
        print(
            f"  it {info['iteration']:3d}  sims {info['n_simulations']:6d}  "
            f"best {info['best_fun']:9.4f}  surrogate {info['surrogate']:9.4f}  "
            f"{info['elapsed_s']:6.1f} s",
            flush=True,
        )

    t0 = time.perf_counter()
    opts = {"mode": args.mode, "solver": args.solver}
    r = tune(problem, "gradient", budget=budget, callback=show, options=opts)
    wall = time.perf_counter() - t0
    print(f"{r.message}\nwall {wall:.1f} s, {r.n_simulations} simulations, {r.nit} iterations")
    print("gains", dict(zip(names, np.round(r.x, 6).tolist(), strict=True)))
    for label, X in (("start", problem.x0), ("tuned", r.x)):
        ev_t = problem.evaluate(X)
        ev_h = problem.evaluate(X, held)
        print(
            f"{label}: train objective {ev_t.objective[0]:.4f} "
            f"(completed {ev_t.task_completed_rate[0]:.0%}), held-out {ev_h.objective[0]:.4f} "
            f"(completed {ev_h.task_completed_rate[0]:.0%})"
        )


if __name__ == "__main__":
    main()
