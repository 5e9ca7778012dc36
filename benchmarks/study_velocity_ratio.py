"""Velocity-ratio law beyond the paper's paths: straight segments, pushing humans, start-up.

Usage: ``python benchmarks/study_velocity_ratio.py [--fast] [--out FILE.json]``

Straight 120 mm segments (cubic splines through two waypoints) at several positions and
directions inside the workspace; pushing humans (``pusher`` 0.5 N and 1.5 N, the
``noisy-pusher``) with the path-indexed reference, and the ``leader`` with the paper's
time-indexed one; encoders of 16384, 4096 and 2000 counts/rev (30 Hz velocity filter).
For each law and gain set it reports over all runs: task completion
(:func:`cobot_design.simulation.result.task_completed`: end reached, max path error <=
20 mm), runs that never start (progress < 5 % of the segment by the end: "stalled"),
the median time to 5 % progress, median RMS and max path error (mm), and the peak motor
speed (rad/s).

Laws: ``velocity-ratio`` (Eq. 10, consistent reading), ``velocity-ratio-no-omega``, the
start-up option with and without Omega (``derivations/velocity_ratio_startup.md``), and
the Cartesian ``J^-1`` baseline ``cartesian``. Gain sets: each law's defaults, the
shipped circle retune (``cobot_design.experiments.gains.RETUNED_GAINS``; a start-up
variant takes its base law's), and the provisional gains
``PROVISIONAL_GAINS_STARTUP`` for every velocity-ratio law (so the start-up option and
the gains are judged apart).

``--fast`` runs 9 segments, 2 humans and 2 encoders (a sixth of the runs);
``--holdout`` uses 18 other segments (other positions and directions), on which nothing
was chosen.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict

import numpy as np

import cobot_design as cd
from cobot_design.control.registry import get_controller
from cobot_design.control.velocity_ratio import PROVISIONAL_GAINS_STARTUP
from cobot_design.experiments.gains import RETUNED_GAINS
from cobot_design.paths.curves import waypoint_spline
from cobot_design.simulation.human import get_human
from cobot_design.simulation.result import task_completed
from cobot_design.simulation.sensors import Sensors

CENTRES = [(0.3, 0.2), (0.35, -0.1), (0.2, 0.3), (0.4, 0.0), (0.25, -0.25), (0.45, 0.15)]
ANGLES_DEG = [0.0, 60.0, 120.0]
#: Held-out segments (``--holdout``): no position or direction shared with the above, on
#: which the start-up defaults and the provisional gains were not chosen.
HOLDOUT_CENTRES = [
    (0.32, 0.1),
    (0.28, -0.15),
    (0.15, 0.25),
    (0.42, -0.12),
    (0.22, 0.38),
    (0.38, 0.22),
]
HOLDOUT_ANGLES_DEG = [30.0, 90.0, 150.0]
HALF_LENGTH = 0.06  # m
SEGMENT_T_F = 10.0  # s, the time-indexed (leader) traversal of 120 mm
PUSHER_T_F = 15.0  # s: 0.5 N against 30 N s/m moves ~17 mm/s, 120 mm in ~7 s
LEADER_T_F = 11.0  # s
COUNTS = [16384, 4096, 2000]
LAWS = [
    "velocity-ratio",
    "velocity-ratio-no-omega",
    "velocity-ratio-startup",
    "velocity-ratio-no-omega-startup",
    "cartesian",
]
START_FRACTION = 0.05


def segments(fast: bool, holdout: bool = False) -> list[tuple[str, np.ndarray]]:
    """Straight segments ``(label, 2 x 2 waypoints)``, m."""
    centres = HOLDOUT_CENTRES if holdout else CENTRES
    centres = centres[::2] if fast else centres
    out = []
    for c in centres:
        for a in HOLDOUT_ANGLES_DEG if holdout else ANGLES_DEG:
            d = HALF_LENGTH * np.array([np.cos(np.deg2rad(a)), np.sin(np.deg2rad(a))])
            out.append((f"c({c[0]:.2f},{c[1]:.2f})@{a:.0f}", np.array([c - d, c + d])))
    return out


def humans(fast: bool) -> list[tuple[object, str, float]]:
    """``(human, reference mode, duration)``: pushers path-indexed, the leader time-indexed."""
    pushers = [
        (get_human("pusher"), "path", PUSHER_T_F),
        (get_human("noisy-pusher", seed=1), "path", PUSHER_T_F),
    ]
    if fast:
        return pushers
    return pushers + [
        (get_human("pusher").with_(name="pusher-1.5N", push_force=1.5), "path", PUSHER_T_F),
        (get_human("leader"), "time", LEADER_T_F),
    ]


def gain_sets(law: str) -> dict[str, list[float] | None]:
    """The gain sets a law is run with (see the module notes)."""
    base = law.replace("-startup", "")
    sets: dict[str, list[float] | None] = {"default": None}
    if base in RETUNED_GAINS["circle"]:
        sets["circle-retune"] = RETUNED_GAINS["circle"][base]
    if law.startswith("velocity-ratio"):
        sets["provisional"] = list(PROVISIONAL_GAINS_STARTUP)
    return sets


def one_run(curve, law, gains, human, reference, t_f, counts) -> dict:
    """Figures of one run (module notes)."""
    r = cd.simulate(
        curve,
        get_controller(law),
        human,
        gains=gains,
        sensors=Sensors.encoder(counts),
        reference=reference,
        t_f=t_f,
    )
    m = r.metrics
    moved = r.progress - r.progress[0]
    started = np.flatnonzero(moved >= START_FRACTION * (curve.s1 - curve.s0))
    return {
        "completed": bool(task_completed(m, r.status)),
        "stalled": started.size == 0,
        "start_time_s": float(r.t[started[0]]) if started.size else None,
        "rms_mm": float(m["rms_path_error_mm"]),
        "max_mm": float(m["max_path_error_mm"]),
        "peak_motor_rad_s": float(m["peak_motor_speed_rad_s"]),
        "status": r.status,
    }


def summarise(rows: list[dict]) -> dict:
    """Aggregates of one (law, gain set) over its runs."""
    starts = [r["start_time_s"] for r in rows if r["start_time_s"] is not None]
    return {
        "runs": len(rows),
        "completed": sum(r["completed"] for r in rows),
        "stalled": sum(r["stalled"] for r in rows),
        "median_start_s": float(np.median(starts)) if starts else float("nan"),
        "max_start_s": float(np.max(starts)) if starts else float("nan"),
        "median_rms_mm": float(np.median([r["rms_mm"] for r in rows])),
        "median_max_mm": float(np.median([r["max_mm"] for r in rows])),
        "peak_motor_rad_s": float(np.max([r["peak_motor_rad_s"] for r in rows])),
    }


def print_tables(rows: dict[tuple[str, str], list[dict]], human_names: list[str]) -> None:
    """The summary table (markdown) and the completions per human."""
    print(
        "| law | gains | completed | stalled | start median/max s | RMS mm (median) "
        "| max mm (median) | peak motor rad/s | pushers completed |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (law, gname), rs in rows.items():
        s = summarise(rs)
        push = [r for r in rs if r["human"] != "leader"]
        pc = sum(r["completed"] for r in push)
        print(
            f"| {law} | {gname} | {s['completed']}/{s['runs']} "
            f"({100 * s['completed'] / s['runs']:.1f} %) | {s['stalled']} "
            f"| {s['median_start_s']:.2f}/{s['max_start_s']:.2f} | {s['median_rms_mm']:.2f} "
            f"| {s['median_max_mm']:.1f} | {s['peak_motor_rad_s']:.2f} "
            f"| {pc}/{len(push)} ({100 * pc / max(1, len(push)):.1f} %) |"
        )
    print("\nCompleted per human (law, gains: " + ", ".join(human_names) + ")")
    for law, gname in rows:
        per = [[r for r in rows[(law, gname)] if r["human"] == h] for h in human_names]
        print(
            f"  {law:34s} {gname:14s} "
            + "  ".join(f"{sum(r['completed'] for r in p)}/{len(p)}" for p in per)
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="a tenth of the runs")
    ap.add_argument("--holdout", action="store_true", help="the held-out segments")
    ap.add_argument("--out", help="write every run's figures to this JSON file")
    ap.add_argument("--from-json", help="print the tables of a saved --out file and exit")
    args = ap.parse_args()
    if args.from_json:
        with open(args.from_json, encoding="utf-8") as f:
            saved = json.load(f)
        rows = {tuple(k.split("|")): v for k, v in saved.items()}
        names = list(dict.fromkeys(r["human"] for v in rows.values() for r in v))
        print_tables(rows, names)
        return
    segs = [
        (label, waypoint_spline(p, t_f=SEGMENT_T_F, name="segment"))
        for label, p in segments(args.fast, args.holdout)
    ]
    hs = humans(args.fast)
    counts = COUNTS[:2] if args.fast else COUNTS
    rows: dict[tuple[str, str], list[dict]] = defaultdict(list)
    t0 = time.perf_counter()
    for law in LAWS:
        for gname, gains in gain_sets(law).items():
            for label, curve in segs:
                for human, reference, t_f in hs:
                    for cpr in counts:
                        row = one_run(curve, law, gains, human, reference, t_f, cpr)
                        row.update(segment=label, human=human.name, counts=cpr)
                        rows[(law, gname)].append(row)
    elapsed = time.perf_counter() - t0
    n = sum(len(v) for v in rows.values())
    print(
        f"{n} runs in {elapsed:.0f} s; {len(segs)} segments x {len(hs)} humans x "
        f"{len(counts)} encoders per row"
    )
    print_tables(rows, [h.name for h, _, _ in hs])
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            json.dump({f"{k[0]}|{k[1]}": v for k, v in rows.items()}, f, indent=1)


if __name__ == "__main__":
    main()
