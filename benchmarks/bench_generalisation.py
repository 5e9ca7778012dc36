"""Gains on tasks nobody tuned them on: completion over unseen paths, humans and encoders.

    python benchmarks/bench_generalisation.py [--n 240] [--fast] [--gains-file F ...]
        [--json out.json]

Draws a seeded set of tasks that no shipped configuration, test or tuning run uses:

- paths generated inside the paper robot's workspace (every family of
  :mod:`cobot_design.paths.generate`) with path seeds from 100000 up (the shipped example
  draws 0-29999);
- humans with parameters off every preset: leaders of stiffness 150-600 N/m, damping
  15-60 N s/m and force noise 0-2 N, half on the time-indexed reference at a pace within
  +-10 % of the clock, half on the path-indexed one at a pace of 0.7-1.4 (a leader
  slower or faster than a time-indexed reference is pulled off the path by design, the
  reason the path-indexed mode exists); pushers of 0.3-2 N with noise 0-1.5 N on the
  path-indexed reference;
- encoders of 16384, 8192, 4096, 3000 and 2000 counts/rev (8192 and 3000 appear nowhere
  else), velocities by the 30 Hz filtered difference;
- masses and joint friction within +-10 % of Table 1;

plus a second set of straight segments pushed by pushers only. Each gain set is run on
every task (one compiled loop per structure, threads) and scored by the toolbox's one
task test (:func:`cobot_design.simulation.result.task_completed`: end reached, path
error <= 20 mm throughout), with the median RMS path error of the completed runs and
the count of runs that stalled (progress below 5 %).

The gain sets: the paper's velocity-ratio gains, the shipped circle retunes of
velocity-ratio, velocity-ratio-no-omega and the Cartesian J^-1 baseline, the default
gains of every velocity-ratio law registered, and any ``--gains-file`` (``tune``'s
``gains.json``). Completion rates are measured, not timed: the machine's load does not
change them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # _machine, when loaded by path

from _machine import machine_record  # noqa: E402

from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO  # noqa: E402
from cobot_design.control.registry import get_controller  # noqa: E402
from cobot_design.experiments.beyond import (  # noqa: E402, F401  (tools/ read them here)
    ENCODERS,
    STALL_PROGRESS,
    score,
    unseen_tasks,
)
from cobot_design.experiments.gains import RETUNED_GAINS  # noqa: E402
from cobot_design.tuning import (  # noqa: E402
    get_engine,
)
from cobot_design.tuning.gains_file import read_gains_file  # noqa: E402


def gain_sets(files: list[str]) -> dict[str, tuple[str, dict[str, float]]]:
    """Label -> (controller, gains by name)."""

    def named(ctrl: str, values) -> dict[str, float]:
        names = get_controller(ctrl).gain_names
        return dict(zip(names, map(float, values), strict=True))

    vr = "velocity-ratio"
    sets = {
        "velocity-ratio, paper circle gains": (
            vr,
            named(vr, PAPER_GAINS_VELOCITY_RATIO["circle"]),
        ),
        "velocity-ratio, shipped circle retune": (vr, named(vr, RETUNED_GAINS["circle"][vr])),
        "velocity-ratio-no-omega, shipped circle retune": (
            "velocity-ratio-no-omega",
            named("velocity-ratio-no-omega", RETUNED_GAINS["circle"]["velocity-ratio-no-omega"]),
        ),
        "cartesian (J^-1), shipped circle retune": (
            "cartesian",
            named("cartesian", RETUNED_GAINS["circle"]["cartesian"]),
        ),
    }
    for ctrl in ("velocity-ratio-startup", "velocity-ratio-no-omega-startup"):
        c = get_controller(ctrl)
        sets[f"{ctrl}, default gains"] = (ctrl, named(ctrl, c.gains))
    for f in files:
        gf = read_gains_file(f)
        full = dict(
            zip(
                get_controller(gf.controller).gain_names,
                get_controller(gf.controller).gains,
                strict=True,
            )
        )
        full.update(gf.gains)
        sets[f"{gf.controller}, {f}"] = (gf.controller, full)
    return sets


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=240, help="unseen tasks (default 240)")
    ap.add_argument("--segments", type=int, default=60, help="pushed straight segments")
    ap.add_argument("--seed", type=int, default=20261224)
    ap.add_argument("--fast", action="store_true", help="40 tasks and 20 segments")
    ap.add_argument("--gains-file", action="append", default=[], help="a gains.json")
    ap.add_argument("--json", type=Path, help="write the table as JSON")
    args = ap.parse_args(argv)
    n, n_seg = (40, 20) if args.fast else (args.n, args.segments)
    tasks = unseen_tasks(n, args.seed)
    segments = unseen_tasks(n_seg, args.seed + 1, segments_only=True)
    engine = get_engine("threads")
    rows = {}
    t0 = time.perf_counter()
    try:
        for label, (ctrl, gains) in gain_sets(args.gains_file).items():
            rows[label] = {
                "controller": ctrl,
                "gains": gains,
                "unseen": score(ctrl, gains, tasks, engine),
                "pushed_segments": score(ctrl, gains, segments, engine),
            }
            u, s = rows[label]["unseen"], rows[label]["pushed_segments"]
            med = u["median_rms_mm_task_completed"]
            med_text = "-" if med is None else f"{med:.3f}"
            print(
                f"{label:62s} unseen {100 * u['task_completed_rate']:5.1f} % "
                f"({u['n_task_completed']}/{u['n']}, median RMS {med_text} mm, "
                f"stalled {u['stalled']})  pushed segments "
                f"{100 * s['task_completed_rate']:5.1f} % "
                f"({s['n_task_completed']}/{s['n']}, stalled {s['stalled']})",
                flush=True,
            )
    finally:
        engine.close()
    print(f"({n} unseen tasks, {n_seg} pushed segments, {time.perf_counter() - t0:.0f} s)")
    if args.json:
        record = {
            **machine_record("bench_generalisation"),
            "n_tasks": n,
            "n_segments": n_seg,
            "seed": args.seed,
            "rows": rows,
        }
        args.json.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
