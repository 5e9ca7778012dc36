"""Robust tuning of the three-link cobot's velocity-ratio gains on the ellipse (issue 14).

Usage: ``python benchmarks/tune_three_link.py [--fast] [--budget-per-scenario N]
[--method cma|coordinate] [--draws N] [--ideal] [--json out.json]`` (from the repository root).

The robot is :func:`cobot_design.params.example_chain` ``(3)`` (scenarios with
``links = 3``), its six velocity-ratio gains ``K11..K13`` (one per joint of the first
gear row) and ``K21..K23`` are the design variables, started at the chain controller's
defaults, searched in the 2-link bounds of
:data:`cobot_design.experiments.gains.GAIN_BOUNDS` (per row). The scenario sets follow
notebook 06's: the ellipse (Eq. 12, full duration) x encoder (16384, 4096 counts/rev,
the prototype's 30 Hz filter; ``--ideal``: and exact sensing) x operator (a noisy
leader on the time-indexed reference, a noisy pusher on the path-indexed one), with
the human's stiffness and damping drawn within +-20% (a chain takes no Table 1 robot
overrides) and noise seeds 0-499 for training, 500-999 held
out; the aggregate is the CVaR of the worst quarter of the run costs. The held-out set
is only validated on (:func:`cobot_design.tuning.validate`).

``--fast``: 2 s runs, two training and two held-out scenarios, a small budget (a
smoke test of the script, not a measurement).
"""

from __future__ import annotations

import argparse
import json
import time

from cobot_design.control.registry import get_controller
from cobot_design.experiments.gains import GAIN_BOUNDS
from cobot_design.tuning import (
    Requirements,
    Scenario,
    ScenarioSet,
    TuningProblem,
    gain_variables,
    get_engine,
    tune,
    validate,
)

OPERATORS = [
    {"human": "noisy-leader", "reference": "time"},
    {"human": "noisy-pusher", "reference": "path"},
]
HUMAN = {"stiffness": ("rel", 0.2), "damping": ("rel", 0.2)}


def scenario_set(
    name: str, seeds: tuple[int, int], n: int, draw_seed: int, fast: bool, ideal: bool = False
) -> ScenarioSet:
    """The grid encoder x operator on the ellipse, ``n`` draws around each point."""
    base = Scenario(name, "ellipse", links=3, t_f=2.0 if fast else None)
    cut = 30.0  # the prototype's filter, Hz
    sensing: list = [{"counts_per_rev": r, "cutoff_hz": cut} for r in (16384, 4096)]
    grid = ScenarioSet.grid(
        base, sensing=sensing + (["ideal"] if ideal else []), operator=OPERATORS
    )
    if fast:
        grid = grid[:2]
    out = ScenarioSet()
    for k, point in enumerate(grid):
        out = out + ScenarioSet.sample(point, {"seed": seeds, **HUMAN}, n, draw_seed + k)
    return out


def main() -> None:
    """Run the tuning and the validation; print (and optionally write) the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--method", choices=["cma", "coordinate"], default="cma")
    ap.add_argument("--budget-per-scenario", type=int, default=None)
    ap.add_argument("--draws", type=int, default=2, help="draws per grid point and set")
    ap.add_argument("--ideal", action="store_true", help="exact sensing in the grid too")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    n = 1 if args.fast else args.draws
    train = scenario_set("train", (0, 499), n, 1, args.fast, args.ideal)
    held_out = scenario_set("held", (500, 999), n, 2, args.fast, args.ideal)
    vr3 = get_controller("velocity-ratio", n_links=3)
    lo_hi = GAIN_BOUNDS["velocity-ratio"]
    variables = gain_variables(vr3.gain_names, list(vr3.gains), [lo_hi[0]] * 3 + [lo_hi[2]] * 3)
    requirements = Requirements(aggregate="cvar", cvar_alpha=0.25)
    if args.fast:
        requirements = Requirements(
            aggregate="cvar", cvar_alpha=0.25, w_uncovered=0.0, w_incomplete=0.0
        )
    problem = TuningProblem("velocity-ratio", variables, train, held_out, requirements)
    per = args.budget_per_scenario or (13 if args.fast else 100)
    budget = per * len(train)
    engine = get_engine("threads")
    t0 = time.perf_counter()
    res = tune(problem, args.method, budget=budget, engine=engine, seed=0)
    wall = time.perf_counter() - t0
    print(
        f"{len(train)} training, {len(held_out)} held-out scenarios; {args.method}: "
        f"{res.n_simulations} runs in {wall:.1f} s, objective {res.fun0:.4g} -> {res.fun:.4g}"
    )
    print(dict(zip(res.names, [round(float(v), 5) for v in res.x], strict=True)))
    report = validate(
        problem, {"start (defaults)": problem.x0, f"tuned ({args.method})": res.x}, engine=engine
    )
    engine.close()
    print(report.table())
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(
                {
                    "wall_s": wall,
                    "result": res.to_dict(),
                    "report": report.sets,
                    "candidates": report.candidates,
                },
                fh,
                indent=1,
            )


if __name__ == "__main__":
    main()
