"""Reproduce the paper's two experiments: every controller on the circle and the ellipse.

:func:`reproduce` runs the controllers of :func:`~.setup.reproduction_controllers` on
each experiment with a sensing preset, plus an optional robustness study (encoder
resolutions x human models x noise seeds); :func:`write_reproduction` writes the
figures (the paper's Figs. 4-11), a Markdown report and a JSON summary, atomically.
"""

from __future__ import annotations

import functools
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write, atomic_write_text
from ..params import CobotParams
from ..paths.presets import get_experiment
from ..simulation import simulate_batch
from ..simulation.human import get_human
from ..simulation.result import TASK_MAX_PATH_ERROR_MM, SimulationResult, task_completed
from .setup import (
    EXPERIMENTS,
    ControllerSpec,
    Experiment,
    as_experiment,
    reproduction_controllers,
    sensing_preset,
)

__all__ = [
    "Reproduction",
    "reproduce",
    "write_reproduction",
    "JSON_FIELDS",
]

#: Metrics copied into the JSON summary for every (experiment, controller).
JSON_FIELDS = (
    "rms_path_error_mm",
    "max_path_error_mm",
    "peak_motor_speed_rad_s",
    "peak_motor_command_rad_s",
    "rms_motor_speed_rad_s",
    "end_reached",
    "progress",
    "min_abs_det_J",
    "max_gear_residual",
    "human_energy_J",
    "motor_energy_J",
    "speed_saturated_fraction",
)

#: Robustness study defaults: encoder resolutions (None = ideal) and (human, reference)
#: pairs: the leader follows the clock (time-indexed reference, as the paper), the pusher
#: sets its own pace, so it is paired with the path-indexed reference (docs/design-notes.md 4.8).
ROBUSTNESS_ENCODERS: tuple[int | None, ...] = (16384, 4096, 2000)
#: Time allowance of path-indexed robustness runs, relative to the path's nominal duration.
PATH_INDEXED_SLACK = 1.25
ROBUSTNESS_HUMANS: tuple[tuple[str, str], ...] = (
    ("noisy-leader", "time"),
    ("noisy-pusher", "path"),
)


@dataclass(frozen=True)
class Reproduction:
    """Outcome of :func:`reproduce`.

    Attributes
    ----------
    results : dict
        ``results[experiment][label]`` is the :class:`SimulationResult` of that run.
    specs : dict
        ``specs[experiment]`` lists the :class:`ControllerSpec` used.
    sensing : str
        Sensing preset name.
    t_f : dict
        Duration of each experiment's runs, s (shortened in fast mode).
    robustness : list of dict
        One row per (experiment, controller, encoder, human): task-completed rate and error
        statistics over the seeds.
    elapsed : float
        Wall time, s.
    fast : bool
        Shortened runs: ``end_reached`` then means the end effector is within the
        end tolerance ``end_tol`` (5 mm) of the reference point at the end of the shortened
        run, without divergence (the full path cannot be finished in 12 s).

    Notes
    -----
    In the summary, ``status`` is the run's physical outcome (``"ok"``, ``"saturated"``,
    ``"diverged"``), ``end_reached`` the simulation's metric of that name (end of the
    path reached within 5 mm) or the shortened-run check above, and ``task_completed``
    :func:`~cobot_design.simulation.result.task_completed`: ``end_reached`` with the
    maximum path error within
    :data:`~cobot_design.simulation.vocabulary.TASK_MAX_PATH_ERROR_MM`, the task, not only
    its end point.
    """

    results: dict[str, dict[str, SimulationResult]]
    specs: dict[str, list[ControllerSpec]]
    sensing: str
    t_f: dict[str, float]
    robustness: list[dict[str, Any]] = field(default_factory=list)
    elapsed: float = 0.0
    fast: bool = False

    def summary(self) -> dict[str, Any]:
        """JSON-ready ``{experiment: {label: {metric: value, ..., "status": ...}}}``.

        Returns
        -------
        dict of str to Any
            Per experiment and controller label, the metrics, status and message.
        """
        out: dict[str, Any] = {}
        for exp, runs in self.results.items():
            out[exp] = {}
            specs = {s.label: s for s in self.specs[exp]}
            for label, r in runs.items():
                entry = {k: _plain(r.metrics.get(k)) for k in JSON_FIELDS}
                reached = _reached_run_end(r) if self.fast else bool(entry["end_reached"])
                entry["end_reached"] = reached
                entry["task_completed"] = task_completed(
                    {**r.metrics, "end_reached": reached}, r.status
                )
                entry["task_basis"] = (
                    f"end of the shortened run ({self.t_f[exp]:.1f} s)"
                    if self.fast
                    else "end of the path"
                ) + f", path error <= {TASK_MAX_PATH_ERROR_MM:g} mm throughout"
                entry["status"] = r.status
                entry["message"] = r.message
                spec = specs[label]
                names = spec.controller.gain_names
                entry["gains"] = {k: float(v) for k, v in zip(names, spec.gains, strict=True)}
                entry["gain_source"] = spec.gain_source
                out[exp][label] = entry
        return out


def _reached_run_end(r: SimulationResult, tol_m: float = 5e-3) -> bool:
    """Whether a run ended within ``tol_m`` of its reference point without diverging."""
    if r.status == "diverged" or r.t.size == 0:
        return False
    return bool(np.linalg.norm(r.X[-1] - r.X_d[-1]) <= tol_m)


def _plain(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return v


def _robustness_rows(
    experiment: Experiment,
    specs: Sequence[ControllerSpec],
    sensing: str,
    t_f: float | None,
    seeds: int,
    encoders: Sequence[int | None],
    humans: Sequence[tuple[str, str]],
    say: Callable[[str], None],
) -> list[dict[str, Any]]:
    rows = []
    for spec in specs:
        if spec.gain_source == "paper":
            continue
        for cpr in encoders:
            settings = sensing_preset("ideal") if cpr is None else sensing_preset(sensing, cpr)
            for hname, reference in humans:
                # A human on its own pace gets PATH_INDEXED_SLACK x the nominal time to finish
                # (the pusher's speed is close to the reference's: no slack, no completion).
                duration = get_experiment(experiment).t_f if t_f is None else t_f
                if reference == "path" and t_f is None:
                    duration *= PATH_INDEXED_SLACK
                people = [get_human(hname, seed=s) for s in range(seeds)]
                runs = simulate_batch(
                    experiment,
                    spec.controller,
                    people,
                    reference=reference,
                    gains=[spec.gains] * seeds,
                    t_f=duration,
                    log_every=100,
                    **settings,
                )
                rms = np.array([r.metrics.get("rms_path_error_mm", np.nan) for r in runs])
                peak = np.array([r.metrics.get("peak_motor_speed_rad_s", np.nan) for r in runs])
                done = np.array([r.task_completed() for r in runs])
                rows.append(
                    {
                        "experiment": experiment,
                        "controller": spec.label,
                        "encoder_counts_per_rev": cpr,
                        "human": hname,
                        "reference": reference,
                        "seeds": seeds,
                        "task_completed_rate": float(done.mean()),
                        "rms_path_error_mm_median": float(np.nanmedian(rms)),
                        "rms_path_error_mm_max": float(np.nanmax(rms)),
                        "peak_motor_speed_rad_s_median": float(np.nanmedian(peak)),
                        "statuses": sorted({r.status for r in runs}),
                    }
                )
            say(f"robustness {experiment} {spec.label} encoder={cpr or 'ideal'} done")
    return rows


def reproduce(
    experiments: Sequence[str] = EXPERIMENTS,
    *,
    sensing: str = "prototype",
    fast: bool = False,
    robustness: bool = True,
    seeds: int = 10,
    encoders: Sequence[int | None] = ROBUSTNESS_ENCODERS,
    humans: Sequence[tuple[str, str]] = ROBUSTNESS_HUMANS,
    progress: Callable[[str], None] | None = None,
    gains: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
) -> Reproduction:
    """Run every controller of the reproduction on the paper's experiments.

    Parameters
    ----------
    experiments : sequence of {"circle", "ellipse"}
    sensing : {"prototype", "ideal"}
        Sensing preset of the main comparison (:func:`~.setup.sensing_preset`).
    fast : bool
        Shorten runs (circle 12 s, ellipse 12 s: past the ellipse's singular point at
        t = 10 s) and the robustness study (3 seeds), for tests and quick looks.
    robustness : bool
        Also run the robustness study.
    seeds : int
        Noise seeds per robustness cell.
    encoders : sequence of int or None
        Encoder resolutions (counts/rev) of the robustness study; ``None`` is ideal.
    humans : sequence of (str, str)
        ``(human preset, reference mode)`` pairs of the robustness study (seeded).
    progress : callable, optional
        Receives one-line progress messages (the CLI prints them).
    gains : mapping, optional
        ``gains[experiment][controller] = {gain name: value}``: gains replacing the
        retuned ones of those controllers in that experiment (e.g. read from
        ``cobot-design tune``'s ``gains.json``); see
        :func:`~.setup.reproduction_controllers`.

    Returns
    -------
    Reproduction
    """
    say = progress or (lambda msg: None)
    checked = [as_experiment(e) for e in experiments]
    if int(seeds) < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds!r}")
    t0 = time.perf_counter()
    results: dict[str, dict[str, SimulationResult]] = {}
    specs_all: dict[str, list[ControllerSpec]] = {}
    t_fs: dict[str, float] = {}
    rows: list[dict[str, Any]] = []
    for exp in checked:
        specs = reproduction_controllers(exp, gains=(gains or {}).get(exp))
        specs_all[exp] = specs
        settings = sensing_preset(sensing)
        t_f = 12.0 if fast else None
        if t_f is not None:
            settings["t_f"] = t_f
        results[exp] = {}
        for i, spec in enumerate(specs, start=1):
            (r,) = simulate_batch(exp, spec.controller, "leader", gains=[spec.gains], **settings)
            results[exp][spec.label] = r
            say(
                f"[{exp} {i}/{len(specs)}] {spec.label}: simulation status {r.status}, RMS "
                f"{r.metrics.get('rms_path_error_mm', float('nan')):.2f} mm, peak w_s "
                f"{r.metrics.get('peak_motor_speed_rad_s', float('nan')):.1f} rad/s"
            )
        t_fs[exp] = float(get_experiment(exp).t_f if t_f is None else t_f)
        if robustness:
            rows += _robustness_rows(
                exp, specs, sensing, t_f, 3 if fast else seeds, encoders, humans, say
            )
    return Reproduction(results, specs_all, sensing, t_fs, rows, time.perf_counter() - t0, fast)


def _fmt(v: Any, nd: int = 2) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.{nd}f}" if np.isfinite(v) else str(v)
    return str(v)


def _verdict(ok: bool) -> str:
    return "reproduces" if ok else "does not reproduce"


def _findings(rep: Reproduction) -> list[str]:
    """Verdicts on the paper's claims and the issue's thresholds, then the numbers."""
    s = rep.summary()
    limit = 100.0
    for runs in rep.results.values():
        for r in runs.values():
            limit = float(r.metadata.get("motor", {}).get("speed_limit", limit))
            break
        break
    basis = " (shortened runs: the task judged at the end of the run)" if rep.fast else ""
    c, e = s.get("circle", {}), s.get("ellipse", {})
    lines = _circle_findings(c, basis) if c else []
    if e:
        lines += _ellipse_findings(c, e, limit)
    return lines + _per_controller(s)


def _peak(entry: dict[str, Any]) -> str:
    return f"{_fmt(entry['peak_motor_speed_rad_s'])} rad/s"


def _rms(entry: dict[str, Any]) -> str:
    return f"{_fmt(entry['rms_path_error_mm'])} mm"


def _circle_findings(c: dict[str, dict[str, Any]], basis: str) -> list[str]:
    """The circle's verdicts: every controller's task, Fig. 7's magnitudes."""
    lines: list[str] = []
    missed = [k for k, v in c.items() if not v["task_completed"]]
    lines.append(
        f"- Every controller completes the task on the circle{basis}: "
        + (
            "yes."
            if not missed
            else "no; task not completed: "
            + ", ".join(
                f"{k} (status {c[k]['status']}, RMS {_rms(c[k])}, max "
                f"{_fmt(c[k]['max_path_error_mm'])} mm)"
                for k in missed
            )
            + "."
        )
    )
    if "velocity-ratio" in c:
        v = c["velocity-ratio"]
        ok = v["task_completed"] and v["rms_path_error_mm"] <= 5.0
        lines.append(
            f"- Circle, velocity-ratio completes the task with RMS path error <= 5 mm: "
            f"{_verdict(ok)} (task completed {_fmt(v['task_completed'])}, RMS {_rms(v)})."
        )
    if "velocity-ratio" in c and "classical" in c:
        v, k = c["velocity-ratio"], c["classical"]
        ratio = k["peak_motor_speed_rad_s"] / max(v["peak_motor_speed_rad_s"], 1e-12)
        lines.append(
            f"- Circle, the paper's two controllers' motor commands of the same magnitude "
            f"(Fig. 7; within a factor 2): {_verdict(0.5 <= ratio <= 2.0)}: classical "
            f"(Eqs. 2-3 as printed) peaks at {_peak(k)} ({k['status']}), velocity-ratio "
            f"at {_peak(v)} ({v['status']})."
        )
        if "cartesian" in c:
            b = c["cartesian"]
            rb = b["peak_motor_speed_rad_s"] / max(v["peak_motor_speed_rad_s"], 1e-12)
            lines.append(
                f"  With the well-posed Cartesian baseline (J^-1) instead: "
                f"{'same magnitude' if 0.5 <= rb <= 2.0 else 'not the same magnitude'} "
                f"({_peak(b)}, task completed {_fmt(b['task_completed'])})."
            )
    return lines


def _ellipse_findings(
    c: dict[str, dict[str, Any]], e: dict[str, dict[str, Any]], limit: float
) -> list[str]:
    """The ellipse's verdicts: velocity-ratio at the singular pose, the J^-1 laws there."""
    lines: list[str] = []
    if "velocity-ratio" in e:
        v = e["velocity-ratio"]
        ok = (
            v["task_completed"]
            and v["rms_path_error_mm"] <= 10.0
            and v["peak_motor_speed_rad_s"] <= 0.1 * limit
        )
        lines.append(
            f"- Ellipse, velocity-ratio completes the task with RMS path error <= 10 mm and "
            f"peak motor speed well inside the {limit:g} rad/s limit (<= 10%): {_verdict(ok)} "
            f"(task completed {_fmt(v['task_completed'])}, RMS {_rms(v)}, peak {_peak(v)})."
        )
    if "classical" in e:
        k = e["classical"]
        on_circle = c.get("classical", {}).get("task_completed")
        lines.append(
            f"- Ellipse, the classical controller does not achieve the task: "
            f"{_verdict(not k['task_completed'])} (task completed "
            f"{_fmt(k['task_completed'])}, status {k['status']}, RMS {_rms(k)}, peak {_peak(k)})"
            + (
                "; but Eqs. 2-3 as printed fail on the singularity-free circle too, so "
                "this is no evidence about the singularity."
                if on_circle is False
                else "."
            )
        )
    if "cartesian" in e:
        b = e["cartesian"]
        bc = c.get("cartesian")
        lines.append(
            f"- Ellipse, the well-posed Cartesian baseline through J^-1 at the singular "
            f"pose: task completed {_fmt(b['task_completed'])}, status {b['status']}, "
            f"peak motor speed "
            f"{_peak(b)}"
            + (f" ({_peak(bc)} on the circle)" if bc else "")
            + (f" vs velocity-ratio {_peak(e['velocity-ratio'])}" if "velocity-ratio" in e else "")
            + "."
        )
    return lines


def _per_controller(s: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    """The numbers of the paper's two controllers and the baseline, per experiment."""
    lines: list[str] = []
    lines.append("\nPer controller:\n")
    for exp, runs in s.items():
        for label in ("velocity-ratio", "classical", "cartesian"):
            if label in runs:
                en = runs[label]
                lines.append(
                    f"- {exp}, {label}: status {en['status']}, task completed "
                    f"{_fmt(en['task_completed'])} (end reached {_fmt(en['end_reached'])}), "
                    f"RMS path error {_fmt(en['rms_path_error_mm'])} mm (max "
                    f"{_fmt(en['max_path_error_mm'])}), peak motor speed "
                    f"{_fmt(en['peak_motor_speed_rad_s'])} rad/s."
                )
    return lines


def report_markdown(rep: Reproduction) -> str:
    """The reproduction report (Markdown)."""
    s = rep.summary()
    out = ["# Reproduction of the paper's experiments\n"]
    out.append(
        f"Sensing preset: `{rep.sensing}`; human: `leader` (300 N/m, 30 N s/m toward "
        f"X_d(t)); run time {rep.elapsed:.1f} s. Durations: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in rep.t_f.items())
        + ". Generated by `cobot-design reproduce`.\n"
    )
    out.append(
        "`status` is the run's physical outcome (`ok`: within the motor limits, "
        "`saturated`: a motor limit was hit, `diverged`: stopped early); `task_completed` "
        f"is the task: the end of the path reached and the path error <= "
        f"{TASK_MAX_PATH_ERROR_MM:g} mm throughout.\n"
    )
    if not rep.robustness:
        out.append("Robustness study: not run.\n")
    out.append("## Findings (computed from the runs below)\n")
    out += _findings(rep)
    cols = (
        "status",
        "task_completed",
        "rms_path_error_mm",
        "max_path_error_mm",
        "peak_motor_speed_rad_s",
        "min_abs_det_J",
        "gain_source",
    )
    for exp, runs in s.items():
        out.append(f"\n## {exp}\n")
        out.append("| controller | " + " | ".join(cols) + " |")
        out.append("|---" * (len(cols) + 1) + "|")
        for label, e in runs.items():
            nd = {"min_abs_det_J": 5}
            out.append(f"| {label} | " + " | ".join(_fmt(e[c], nd.get(c, 2)) for c in cols) + " |")
    if rep.robustness:
        out.append("\n## Robustness (retuned or gains-file gains; seeds of human force noise)\n")
        out.append(
            "| path | controller | encoder | human | reference | task completed | "
            "RMS median mm | RMS max mm | peak w_s median rad/s |"
        )
        out.append("|---|---|---|---|---|---|---|---|---|")
        for row in rep.robustness:
            enc = row["encoder_counts_per_rev"] or "ideal"
            out.append(
                f"| {row['experiment']} | {row['controller']} | {enc} | {row['human']} | "
                f"{row['reference']} | "
                f"{row['task_completed_rate']:.0%} | {row['rms_path_error_mm_median']:.2f} | "
                f"{row['rms_path_error_mm_max']:.2f} | "
                f"{row['peak_motor_speed_rad_s_median']:.1f} |"
            )
    return "\n".join(out) + "\n"


def write_reproduction(
    rep: Reproduction,
    out_dir: str | os.PathLike[str],
    json_path: str | os.PathLike[str] | None = None,
) -> dict[str, Path]:
    """Write figures (PNG), ``report.md``, the JSON summary and ``robustness.json``.

    The JSON summary has exactly the shape ``{experiment: {controller: {...}}}``; run
    settings and the robustness table go to ``out_dir/robustness.json``, written only
    when the robustness study ran (an existing one is left as it is). Every file is
    written atomically.

    Parameters
    ----------
    rep : Reproduction
    out_dir : path-like
        Output folder (created).
    json_path : path-like, optional
        JSON summary file; default ``out_dir/reproduction.json``.

    Returns
    -------
    dict of str to pathlib.Path
        Every written file by key.
    """
    from .figures import paper_figures

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    p = CobotParams()
    import matplotlib.pyplot as plt

    for exp, runs in rep.results.items():
        sources = {s.label: s.gain_source for s in rep.specs[exp]}
        figs = paper_figures(as_experiment(exp), runs, reach=p.L1 + p.L2, gain_sources=sources)
        for stem, fig in figs.items():
            save_png = functools.partial(fig.savefig, format="png", dpi=110)
            written[stem] = atomic_write(out_dir / f"{stem}.png", save_png)
            plt.close(fig)
    written["report"] = atomic_write_text(out_dir / "report.md", report_markdown(rep))
    jp = Path(json_path) if json_path is not None else out_dir / "reproduction.json"
    written["json"] = atomic_write_text(jp, json.dumps(rep.summary(), indent=2) + "\n")
    if rep.robustness:  # no study (``robustness=False``): no empty robustness.json
        meta = {
            "sensing": rep.sensing,
            "t_f": rep.t_f,
            "elapsed_s": rep.elapsed,
            "fast": rep.fast,
            "robustness": rep.robustness,
        }
        written["robustness"] = atomic_write_text(
            out_dir / "robustness.json", json.dumps(meta, indent=2, default=str) + "\n"
        )
    return written
