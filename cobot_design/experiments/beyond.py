"""Beyond the paper's paths: every compared law on tasks no configuration of the toolbox uses.

The paper shows its claims on two paths. :func:`study_beyond` runs the laws of
:func:`beyond_laws` (the velocity-ratio law with and without Omega, with and without the
start-up term; the Cartesian ``J^-1`` baseline, its damped-least-squares variant and the
classical law) on :func:`unseen_tasks`: a seeded draw of paths generated inside the
paper robot's workspace (every family of :mod:`cobot_design.paths.generate`, path seeds
from 100000 up, where the shipped tuning example draws 0-29999), leaders of 150-600 N/m,
15-60 N s/m and 0-2 N of force noise (half on the time-indexed reference within +-10 %
of its pace, half on the path-indexed one at 0.7-1.4 times it), pushers of 0.3-2 N on
the path-indexed reference, encoders of 16384, 8192, 4096, 3000 and 2000 counts/rev
(30 Hz filtered difference), masses and joint friction within +-10 % of Table 1; plus
straight segments pushed by pushers only. A task is completed when the end is reached
with the path error within 20 mm throughout
(:func:`cobot_design.simulation.result.task_completed`); a run *stalls* below 5 %
progress. Runs that pass within 1 degree of ``q2 = 0`` (``|det J| < L1 L2 sin 1 deg``,
the paper robot's ``det J = L1 L2 sin q2``, ``derivations/paper_cobot.md``) are the
near-singular runs, on which the study counts motor saturation: the paper's central
claim is that the joint-space law needs no Jacobian inverse there.

:func:`write_beyond` writes ``beyond.json``, ``beyond.md`` (the table and the verdicts)
and ``beyond.png``, atomically. ``cobot-design reproduce --beyond`` runs it after the
reproduction; ``benchmarks/bench_generalisation.py`` scores gain sets on the same draw.
"""

from __future__ import annotations

import io
import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._io import atomic_write, atomic_write_text
from .._validate import unknown_keys
from ..control.registry import get_controller
from ..params import CobotParams
from ..paths.generate import FAMILIES
from ..tuning import DesignVariable, Scenario, ScenarioSet, TuningProblem, get_engine
from .gains import RETUNED_GAINS

__all__ = [
    "BEYOND_CONTROLLERS",
    "BeyondStudy",
    "ENCODERS",
    "STALL_PROGRESS",
    "TASK_SEED",
    "beyond_laws",
    "score",
    "study_beyond",
    "unseen_tasks",
    "write_beyond",
]

#: Encoder resolutions of the draw, counts/rev (8192 and 3000 appear nowhere else).
ENCODERS = (16384, 8192, 4096, 3000, 2000)
#: Progress below which a run counts as stalled.
STALL_PROGRESS = 0.05
#: The seed of the reported draw (development used other seeds: docs/reproducing.md).
TASK_SEED = 20261224
#: ``|sin q2|`` below which a run is near the singular pose (1 degree).
NEAR_SINGULAR_SIN_Q2 = math.sin(math.radians(1.0))
#: The compared controllers, in the table's order (:func:`beyond_laws`).
BEYOND_CONTROLLERS = (
    "velocity-ratio",
    "velocity-ratio-no-omega",
    "velocity-ratio-startup",
    "velocity-ratio-no-omega-startup",
    "cartesian",
    "cartesian-dls",
    "classical",
)


def _table1() -> dict[str, float]:
    p = CobotParams()
    return {k: getattr(p, k) for k in ("m1", "m2", "b1", "b2")}


def unseen_tasks(n: int, seed: int, segments_only: bool = False) -> ScenarioSet:
    """``n`` tasks drawn with ``seed`` (module notes); pushed segments only if asked.

    Parameters
    ----------
    n : int
        Number of tasks (>= 1).
    seed : int
        Seed of the draw.
    segments_only : bool
        Straight segments pushed by pushers only.

    Returns
    -------
    ScenarioSet
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    rng = np.random.default_rng(seed)
    families = ("segment",) if segments_only else FAMILIES
    table1 = _table1()
    out = []
    for i in range(n):
        family = families[int(rng.integers(len(families)))]
        path = f"generated:{family}:{100000 + int(rng.integers(900000))}"
        pusher = segments_only or bool(rng.random() < 0.5)
        sensing = {"counts_per_rev": int(rng.choice(ENCODERS)), "cutoff_hz": 30.0}
        params = {k: v * (1 + rng.uniform(-0.1, 0.1)) for k, v in table1.items()}
        if pusher:
            noise = float(rng.uniform(0.0, 1.5))
            human = "noisy-pusher" if noise > 0 else "pusher"
            hp = {"push_force": float(rng.uniform(0.3, 2.0)), "noise_std": noise}
            reference: Literal["time", "path"] = "path"
        else:
            human = "noisy-leader"
            # a leader on the clock keeps its pace within +-10 %; one of another pace
            # follows a path-indexed reference (a time-indexed one fights it by design)
            reference = "time" if rng.random() < 0.5 else "path"
            pace = rng.uniform(0.9, 1.1) if reference == "time" else rng.uniform(0.7, 1.4)
            hp = {
                "stiffness": float(rng.uniform(150.0, 600.0)),
                "damping": float(rng.uniform(15.0, 60.0)),
                "pace": float(pace),
                "noise_std": float(rng.uniform(0.0, 2.0)),
            }
        out.append(
            Scenario(
                f"u{i}",
                path,
                human=human,
                human_params=hp,
                seed=int(rng.integers(10**6, 2 * 10**6)),
                sensing=sensing,
                reference=reference,
                params=params,
            )
        )
    return ScenarioSet(out)


def score(controller: str, gains: Mapping[str, float], tasks: ScenarioSet, engine: Any) -> dict:
    """Task completion and errors of one law and gain set over ``tasks``.

    Parameters
    ----------
    controller : str
        A registered controller.
    gains : mapping
        Its gains by name.
    tasks : ScenarioSet
        The tasks (:func:`unseen_tasks`).
    engine : Engine
        Where the runs go (:func:`cobot_design.tuning.get_engine`).

    Returns
    -------
    dict
        ``task_completed_rate``, ``n_task_completed``, ``n``, the medians over completed
        runs of the RMS and max path error (mm), ``stalled``, the median peak motor speed
        (rad/s), and over the near-singular runs (module notes) their count, median peak
        motor speed and how many hit the speed limit; ``failed``: the failed tasks' names.
    """
    names = list(gains)
    variables = tuple(DesignVariable(k, -1e9, 1e9, v, scale="linear") for k, v in gains.items())
    problem = TuningProblem(controller, variables, tasks, log_every=1000)
    ev = problem.evaluate(np.array([[gains[k] for k in names]]), engine=engine)
    m, done = ev.metrics[0], ev.task_completed[0]
    ok = [r for r, d in zip(m, done, strict=True) if d]
    p = CobotParams()
    near = [
        r for r in m if (r.get("min_abs_det_J") or np.inf) < p.L1 * p.L2 * NEAR_SINGULAR_SIN_Q2
    ]

    def median(rows: list[dict], key: str) -> float | None:
        v = [r[key] for r in rows if r.get(key) is not None]
        return float(np.median(v)) if v else None

    return {
        "task_completed_rate": float(done.mean()),
        "n_task_completed": int(done.sum()),
        "n": int(done.size),
        "median_rms_mm_task_completed": median(ok, "rms_path_error_mm"),
        "median_max_mm_task_completed": median(ok, "max_path_error_mm"),
        "stalled": sum(1 for r in m if (r.get("progress") or 0.0) < STALL_PROGRESS),
        "median_peak_motor_rad_s": median(m, "peak_motor_speed_rad_s"),
        "near_singular": len(near),
        "near_singular_median_peak_motor_rad_s": median(near, "peak_motor_speed_rad_s"),
        "near_singular_saturated": sum(
            1 for r in near if (r.get("speed_saturated_fraction") or 0.0) > 0
        ),
        "failed": [tasks[j].name for j in range(len(tasks)) if not done[j]],
    }


def beyond_laws(
    gains: Mapping[str, Mapping[str, float]] | None = None,
) -> dict[str, tuple[str, dict[str, float]]]:
    """The compared laws: label -> (controller, gains by name).

    The velocity-ratio law (Eq. 10) with and without Omega, the Cartesian ``J^-1``
    baseline, its damped least squares and the classical law with their shipped circle
    retunes (:data:`~.gains.RETUNED_GAINS`); the start-up variants with their default
    gains (``velocity-ratio-no-omega-startup`` is the recommended configuration).

    Parameters
    ----------
    gains : mapping, optional
        ``gains[controller] = {gain name: value}`` replace the shipped gains of those
        controllers (one of :data:`BEYOND_CONTROLLERS`; the gains not named keep their
        shipped values); their label ends in ``", gains file"``.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        For a controller of ``gains`` the study does not compare, or an unknown gain name.
    """
    gains = dict(gains or {})
    for ctrl in gains:
        if ctrl not in BEYOND_CONTROLLERS:
            raise ValueError(
                f"controller {ctrl!r} is not compared beyond the paper's paths; "
                f"those are {list(BEYOND_CONTROLLERS)}"
            )

    def named(ctrl: str, values: Any) -> dict[str, float]:
        c = get_controller(ctrl)
        return dict(zip(c.gain_names, map(float, values), strict=True))

    out: dict[str, tuple[str, dict[str, float]]] = {}
    for ctrl in BEYOND_CONTROLLERS:
        if ctrl.endswith("-startup"):
            shipped, source = named(ctrl, get_controller(ctrl).gains), "default gains"
        else:
            shipped, source = named(ctrl, RETUNED_GAINS["circle"][ctrl]), "circle retune"
        if ctrl in gains:
            unknown = unknown_keys(gains[ctrl], shipped)
            if unknown:
                raise ValueError(f"gains of {ctrl!r}: unknown gain names {unknown}")
            shipped = {**shipped, **{k: float(v) for k, v in gains[ctrl].items()}}
            source = "gains file"
        out[f"{ctrl}, {source}"] = (ctrl, shipped)
    return out


@dataclass
class BeyondStudy:
    """Every law of :func:`beyond_laws` scored on the unseen tasks and pushed segments.

    Attributes
    ----------
    n_tasks, n_segments, seed : int
        Size and seed of the draw (segments: ``seed + 1``).
    rows : dict
        Label -> ``controller``, ``gains``, ``unseen`` and ``pushed_segments``
        (:func:`score`).
    wall_s : float
        Time the study took, s.
    """

    n_tasks: int
    n_segments: int
    seed: int
    rows: dict[str, dict[str, Any]]
    wall_s: float

    def table_markdown(self) -> str:
        """The table: completion, errors, stalls and motor near the singular pose.

        Returns
        -------
        str
        """

        def f(v: float | None, nd: int = 2) -> str:
            return "-" if v is None else f"{v:.{nd}f}"

        lines = [
            "| law, gains | unseen tasks | median RMS / max (mm) | stalled | near-singular "
            "runs saturated | their median peak motor (rad/s) | pushed segments |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
        for label, row in self.rows.items():
            u, s = row["unseen"], row["pushed_segments"]
            lines.append(
                f"| {label} | {100 * u['task_completed_rate']:.1f} % | "
                f"{f(u['median_rms_mm_task_completed'])} / "
                f"{f(u['median_max_mm_task_completed'])} | {u['stalled']} | "
                f"{u['near_singular_saturated']} of {u['near_singular']} | "
                f"{f(u['near_singular_median_peak_motor_rad_s'], 1)} | "
                f"{100 * s['task_completed_rate']:.1f} % |"
            )
        return "\n".join(lines)

    def verdicts(self) -> list[str]:
        """The paper's claims beyond its paths, each with the measured numbers.

        Returns
        -------
        list of str
        """
        rows = self.rows
        by_ctrl = {r["controller"]: r["unseen"] for r in rows.values()}
        rec, jinv = by_ctrl["velocity-ratio-no-omega-startup"], by_ctrl["cartesian"]
        vr = [r["unseen"] for k, r in rows.items() if k.startswith("velocity-ratio-no-omega")]
        vr_omega = [
            r["unseen"]
            for k, r in rows.items()
            if k.startswith("velocity-ratio") and not k.startswith("velocity-ratio-no-omega")
        ]
        jl = [r["unseen"] for k, r in rows.items() if k.startswith(("cartesian", "classical"))]

        def share(group: list[dict]) -> str:
            n = sum(u["near_singular"] for u in group)
            sat = sum(u["near_singular_saturated"] for u in group)
            return f"{sat} of {n}" if n else "none of 0"

        as_many = rec["n_task_completed"] >= jinv["n_task_completed"]
        return [
            "Completion without a Jacobian inverse: the recommended velocity-ratio "
            f"configuration completes {100 * rec['task_completed_rate']:.1f} % of the "
            "unseen tasks, the Cartesian J^-1 baseline "
            f"{100 * jinv['task_completed_rate']:.1f} %: "
            f"{'at least as many' if as_many else 'fewer'}.",
            "Motor near the singular pose: the velocity-ratio laws without Omega hit the "
            f"speed limit in {share(vr)} near-singular runs, with Omega in {share(vr_omega)}, "
            f"the Jacobian-based laws (J^-1, DLS, classical) in {share(jl)}.",
            f"No stall at the start: {rec['stalled']} of {rec['n']} unseen tasks stall "
            "with the recommended configuration" + (" (not met)." if rec["stalled"] else "."),
        ]


def study_beyond(
    n: int = 240,
    segments: int = 60,
    seed: int = TASK_SEED,
    *,
    fast: bool = False,
    progress: Callable[[str], None] | None = None,
    gains: Mapping[str, Mapping[str, float]] | None = None,
) -> BeyondStudy:
    """Score every law of :func:`beyond_laws` on unseen tasks and pushed segments.

    Parameters
    ----------
    n, segments : int
        Unseen tasks and pushed straight segments (>= 1 each).
    seed : int
        Seed of the draw.
    fast : bool
        12 tasks and 6 segments, for tests and quick looks.
    progress : callable, optional
        Called with a line per law.
    gains : mapping, optional
        Gains replacing the shipped ones of some laws (:func:`beyond_laws`).

    Returns
    -------
    BeyondStudy
    """
    laws = beyond_laws(gains)  # checked before the work
    if fast:
        n, segments = 12, 6
    tasks = unseen_tasks(n, seed)
    pushed = unseen_tasks(segments, seed + 1, segments_only=True)
    engine = get_engine("threads")
    rows: dict[str, dict[str, Any]] = {}
    t0 = time.perf_counter()
    try:
        for label, (ctrl, law_gains) in laws.items():
            rows[label] = {
                "controller": ctrl,
                "gains": law_gains,
                "unseen": score(ctrl, law_gains, tasks, engine),
                "pushed_segments": score(ctrl, law_gains, pushed, engine),
            }
            if progress is not None:
                u = rows[label]["unseen"]
                progress(f"beyond the paper's paths: {label}: {u['n_task_completed']}/{n}")
    finally:
        engine.close()
    return BeyondStudy(n, segments, int(seed), rows, time.perf_counter() - t0)


def _figure(study: BeyondStudy) -> bytes:
    """Completion per law on the unseen tasks and the pushed segments (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(study.rows)
    unseen = [100 * study.rows[k]["unseen"]["task_completed_rate"] for k in labels]
    pushed = [100 * study.rows[k]["pushed_segments"]["task_completed_rate"] for k in labels]
    y = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(8.5, 0.55 * len(labels) + 1.6), layout="constrained")
    ax.barh(y - 0.2, unseen, 0.4, label=f"{study.n_tasks} unseen tasks")
    ax.barh(y + 0.2, pushed, 0.4, label=f"{study.n_segments} pushed segments")
    ax.set_yticks(y, labels)
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("tasks completed (%): end reached, path error <= 20 mm")
    fig.legend(loc="outside lower center", ncol=2, frameon=False)  # covers no bar
    ax.set_title(f"Beyond the paper's paths (draw seed {study.seed})", fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def write_beyond(study: BeyondStudy, out: str | Path) -> dict[str, Path]:
    """Write ``beyond.json``, ``beyond.md`` and ``beyond.png`` into ``out``, atomically.

    Parameters
    ----------
    study : BeyondStudy
    out : str or Path
        An existing folder.

    Returns
    -------
    dict of str to Path
        ``json``, ``report`` and ``figure``.
    """
    out = Path(out)
    record = {
        "n_tasks": study.n_tasks,
        "n_segments": study.n_segments,
        "seed": study.seed,
        "wall_s": study.wall_s,
        "rows": study.rows,
    }
    files = {k: out / f"beyond.{ext}" for k, ext in (("json", "json"), ("report", "md"))}
    files["figure"] = out / "beyond.png"
    atomic_write_text(files["json"], json.dumps(record, indent=2) + "\n")
    text = (
        "# Beyond the paper's paths\n\n"
        f"{study.n_tasks} unseen tasks and {study.n_segments} pushed straight segments "
        f"(draw seed {study.seed}; cobot_design.experiments.beyond), {study.wall_s:.0f} s.\n\n"
        + study.table_markdown()
        + "\n\n"
        + "\n".join(f"- {v}" for v in study.verdicts())
        + "\n"
    )
    atomic_write_text(files["report"], text)
    png = _figure(study)
    atomic_write(files["figure"], lambda f: f.write(png))
    return files
