"""Why gains fail on unseen tasks: every failing run of bench_generalisation, classified.

    python benchmarks/study_failures.py [--n 120] [--seed 7] [--segments]
        [--controller C] [--gains K11,K12,K21,K22] [--extra-time S] [--plot DIR]
        [--json out.json] [--no-trace] [--steady-durations]

Draws the tasks of ``benchmarks/bench_generalisation.py`` (same generator, any seed: use
one other than the official 20261224 while developing), runs one gain set on all of
them, re-simulates each failing task alone to read its trace, and classifies it:

- ``stall-start``: progress below 5 % at the end;
- ``error``: path error above 20 mm at some sample (with the progress at which it first
  happened);
- ``stall-mid``: end not reached, error within bound, progress stopped (less than 2 %
  of the path in the last quarter of the run);
- ``slow``: end not reached, error within bound, still moving at the end (the duration
  was too short for the speed reached).

Prints one line per failing task and the counts by class, path family, human model and
reference, encoder, and by the stall index ``kappa`` at the path's start (Eq. (S4) of
derivations/velocity_ratio_startup.md: how much of a push along the path the
motor-stopped gear lets through). ``--extra-time`` re-runs each failure that many seconds
longer and counts those that then complete; ``--steady-durations`` runs the tasks with
the durations of the steady traversal only (before the start-up allowance of
``paths.generate.traversal_duration``); ``--plot`` writes a PNG per failing run
(progress, path error, motor speed, joint velocities against time). What the study found
is in section 5 of that derivation.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_generalisation import score, unseen_tasks  # noqa: E402

from cobot_design.control.defaults import RECOMMENDED_CONTROLLER  # noqa: E402
from cobot_design.control.registry import get_controller  # noqa: E402
from cobot_design.simulation import simulate  # noqa: E402
from cobot_design.tuning import ScenarioSet, get_engine  # noqa: E402

STALL_PROGRESS = 0.05
MAX_ERR_MM = 20.0


def _span(res) -> float:
    """The generated path's length, m (its spline's parameter is about the arc length)."""
    from cobot_design.paths.generate import generated_path

    return float(generated_path(res.metadata["path"]).length)


def classify(res) -> dict:
    """Class and details of one failing run's trace."""
    t = np.asarray(res.t)
    m = res.metrics
    s = np.asarray(res.progress)
    # fraction of the path's parameter range (the metric's scale when the run moved forward)
    prog = s * (m["progress"] / s.max()) if s.max() > 0 else s / _span(res)
    err = 1e3 * np.asarray(res.path_error)
    rec = {
        "progress": float(prog[-1]),
        "max_err_mm": float(np.max(err)),
        "t_f": float(t[-1]),
        "status": res.status,
        "peak_motor": float(m.get("peak_motor_speed_rad_s", np.nan)),
    }
    over = np.flatnonzero(err > MAX_ERR_MM)
    if over.size:
        k = int(over[0])
        rec["cls"] = "error"
        rec["t_err"] = float(t[k])
        rec["prog_at_err"] = float(prog[k])
    elif prog[-1] < STALL_PROGRESS:
        rec["cls"] = "stall-start"
    else:
        q = int(0.75 * len(t))
        rec["cls"] = "stall-mid" if prog[-1] - prog[q] < 0.02 else "slow"
    return rec


def stall_index(sc) -> float:
    """``kappa`` at the path's start (derivations/velocity_ratio_startup.md, Eq. S4).

    The cosine of the angle between the path's tangent and the end-effector direction
    ``J n`` that the gear admits with the motor at rest: the fraction of a push along the
    path that moves the arm before the motor turns
    (:func:`cobot_design.paths.generate.start_stall_index`, for the task's robot).
    """
    from cobot_design.paths.generate import start_stall_index

    return start_stall_index(sc.path, sc.robot())


def steady_durations(tasks: ScenarioSet) -> ScenarioSet:
    """The tasks with the durations of the steady traversal only (no start allowance).

    ``traversal_duration(..., start=False)``: the durations before the start-up
    allowance of section 6 of the derivation, for the old-against-new comparison.
    """
    from dataclasses import replace

    from cobot_design.paths.generate import generated_path, traversal_duration

    return ScenarioSet(
        replace(
            sc,
            t_f=traversal_duration(
                generated_path(sc.path), sc.make_human(), start=False, robot=sc.robot()
            ),
        )
        for sc in tasks
    )


def describe(sc) -> dict:
    """The task's drawn factors."""
    hp = dict(sc.human_params)
    return {
        "family": sc.path.split(":")[1],
        "human": sc.human,
        "reference": sc.reference,
        "mode": ("pusher" if "push" in sc.human else f"leader-{sc.reference}"),
        "resolution": sc.resolution,
        "pace": hp.get("pace"),
        "push": hp.get("push_force"),
        "noise": hp.get("noise_std"),
        "duration": sc.duration,
    }


def plot(res, title: str, out: Path) -> None:
    """Progress, path error and motor speeds of one run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    t = res.t
    ax[0].plot(t, res.progress)
    ax[0].set_ylabel("progress s")
    ax[1].plot(t, 1e3 * res.path_error)
    ax[1].axhline(MAX_ERR_MM, color="r", lw=0.5)
    ax[1].set_ylabel("path error mm")
    ax[2].plot(t, res.w_s_cmd, label="cmd")
    ax[2].plot(t, res.w_s, label="w_s")
    ax[2].legend()
    ax[2].set_ylabel("motor rad/s")
    ax[3].plot(t, res.dq_meas, lw=0.6)
    ax[3].plot(t, res.dq_d, "--", lw=0.6)
    ax[3].set_ylabel("dq meas, dq_d")
    ax[3].set_xlabel("t s")
    ax[0].set_title(title, fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=120)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--segments", action="store_true", help="pushed segments set (seed + 1)")
    ap.add_argument("--controller", default=RECOMMENDED_CONTROLLER)
    ap.add_argument("--gains", help="comma-separated gains (default: the controller's)")
    ap.add_argument("--plot", type=Path)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--no-trace", action="store_true", help="do not re-run failures")
    ap.add_argument(
        "--steady-durations",
        action="store_true",
        help="durations without the start-up allowance (traversal_duration(start=False))",
    )
    ap.add_argument(
        "--extra-time",
        type=float,
        default=0.0,
        help="also re-run each failure this many seconds longer (s) and say if it completes",
    )
    args = ap.parse_args(argv)
    ctrl = get_controller(args.controller)
    values = ctrl.gains if args.gains is None else [float(v) for v in args.gains.split(",")]
    gains = dict(zip(ctrl.gain_names, map(float, values), strict=True))
    tasks = (
        unseen_tasks(args.n, args.seed + 1, segments_only=True)
        if args.segments
        else unseen_tasks(args.n, args.seed)
    )
    if args.steady_durations:
        tasks = steady_durations(tasks)
    engine = get_engine("threads")
    try:
        s = score(args.controller, gains, tasks, engine)
    finally:
        engine.close()
    print(
        f"{args.controller} {gains}: {s['n_task_completed']}/{s['n']} "
        f"({100 * s['task_completed_rate']:.1f} %), "
        f"median RMS {s['median_rms_mm_task_completed']} mm"
    )
    by_name = {sc.name: sc for sc in tasks}
    records = []
    for name in s["failed"]:
        sc = by_name[name]
        rec = {"name": name, "path": sc.path, **describe(sc)}
        if not args.no_trace:
            res = simulate(controller=args.controller, gains=gains, **sc.simulate_kwargs())
            rec.update(classify(res))
            if args.extra_time > 0:
                kw = sc.simulate_kwargs()
                kw["t_f"] = kw["t_f"] + args.extra_time
                longer = simulate(controller=args.controller, gains=gains, **kw)
                rec["completes_with_extra_time"] = bool(longer.task_completed())
            if args.plot:
                args.plot.mkdir(parents=True, exist_ok=True)
                plot(res, f"{name} {sc.path} {rec['mode']} {rec}", args.plot / f"{name}.png")
        records.append(rec)
        print(
            f"  {name:5s} {rec['path']:28s} {rec['mode']:13s} res {rec['resolution']:5d} "
            f"pace {rec['pace'] or 0:4.2f} push {rec['push'] or 0:4.2f} noise {rec['noise']:4.2f} "
            f"T {rec['duration']:6.1f} -> {rec.get('cls', '?'):11s} prog "
            f"{rec.get('progress', np.nan):5.2f} maxerr {rec.get('max_err_mm', np.nan):7.1f} "
            f"at prog {rec.get('prog_at_err', np.nan):5.2f}"
            + (f" longer: {rec['completes_with_extra_time']}" if args.extra_time > 0 else ""),
            flush=True,
        )
    all_desc = [describe(sc) for sc in tasks]
    if args.extra_time > 0:
        by_cls = Counter(r["cls"] for r in records if r.get("completes_with_extra_time"))
        print(f"complete with {args.extra_time:g} s more: {dict(by_cls)}")
    for key in ("cls", "family", "mode", "resolution"):
        fails = Counter(r.get(key) for r in records)
        total = Counter(d.get(key) for d in all_desc) if key != "cls" else None
        items = sorted(fails.items(), key=str)
        text = ", ".join(f"{k}: {v}" + (f"/{total[k]}" if total else "") for k, v in items)
        print(f"failures by {key}: {text}")
    kappa = np.array([stall_index(sc) for sc in tasks])
    failed = np.array([sc.name in set(s["failed"]) for sc in tasks])
    edges = (0.0, 0.1, 0.2, 0.4, 0.7, 1.0001)
    text = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        inside = (kappa >= lo) & (kappa < hi)
        n_fail, n_in = int(failed[inside].sum()), int(inside.sum())
        text.append(f"[{lo:.1f}, {min(hi, 1):.1f}): {n_fail}/{n_in}")
    print("failures by stall index kappa at the start: " + ", ".join(text))
    for rec in records:
        rec["kappa_start"] = float(kappa[[sc.name for sc in tasks].index(rec["name"])])
    if args.json:
        args.json.write_text(json.dumps({"score": s, "failures": records}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
