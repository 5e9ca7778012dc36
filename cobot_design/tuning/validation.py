"""Validation of candidate designs on the training and held-out scenario sets.

:func:`validate` simulates each candidate (e.g. ``"paper"``, ``"retuned"``,
``"tuned"``) on every scenario of both sets of a :class:`TuningProblem` and reports, per
candidate and set, the aggregate cost and objective, the task-completion rate (overall
and per path), and per scenario the cost, constraint, completion, status and the main
metrics. Candidates are compared on the same runs: same scenarios, same seeds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .engines import Engine, get_engine
from .problem import Evaluation, TuningProblem

__all__ = ["validate", "ValidationReport", "REPORTED_METRICS"]

#: Metrics copied into the report for every run.
REPORTED_METRICS = (
    "rms_path_error_mm",
    "max_path_error_mm",
    "progress",
    "completed",
    "peak_motor_speed_rad_s",
    "rms_motor_speed_rad_s",
    "speed_saturated_fraction",
)


def _summary(problem: TuningProblem, ev: Evaluation, i: int, scenarios) -> dict[str, Any]:
    rows = []
    by_path: dict[str, list[bool]] = {}
    for j, s in enumerate(scenarios):
        m = ev.metrics[i][j]
        done = bool(ev.completed[i, j])
        by_path.setdefault(s.path, []).append(done)
        rows.append(
            {
                "scenario": s.name,
                "path": s.path,
                "human": s.human,
                "seed": s.seed,
                "resolution": s.resolution,
                "cost": float(ev.costs[i, j]),
                "constraint": float(ev.constraints[i, j]),
                "task_completed": done,
                "status": m.get("status"),
                **{k: m.get(k) for k in REPORTED_METRICS},
            }
        )
    return {
        "n_scenarios": len(rows),
        "aggregate": float(ev.aggregate[i]),
        "objective": float(ev.objective[i]),
        "max_constraint": float(ev.max_constraint[i]),
        "mean_cost": float(ev.costs[i].mean()),
        "worst_cost": float(ev.costs[i].max()),
        "completion_rate": float(ev.completed[i].mean()),
        "completion_rate_by_path": {k: float(np.mean(v)) for k, v in by_path.items()},
        "scenarios": rows,
    }


@dataclass(frozen=True)
class ValidationReport:
    """Outcome of :func:`validate`.

    Attributes
    ----------
    names : tuple of str
        Design variable names.
    candidates : dict of str to list of float
        The design vectors compared, by label.
    sets : dict
        ``sets[label]["train" | "held_out"]``: ``n_scenarios``, ``aggregate``,
        ``objective``, ``max_constraint``, ``mean_cost``, ``worst_cost``,
        ``completion_rate``, ``completion_rate_by_path`` and ``scenarios`` (one dict per
        run: ``scenario``, ``path``, ``human``, ``seed``, ``resolution``, ``cost``,
        ``constraint``, ``task_completed``, ``status`` and :data:`REPORTED_METRICS`).
        A set without scenarios is left out.
    requirements : dict
        The requirements used.
    """

    names: tuple[str, ...]
    candidates: dict[str, list[float]]
    sets: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    requirements: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict.

        Returns
        -------
        dict
        """
        return {
            "names": list(self.names),
            "candidates": self.candidates,
            "sets": self.sets,
            "requirements": self.requirements,
        }

    def table(self) -> str:
        """One line per candidate and set: aggregate cost and completion rate.

        Returns
        -------
        str
        """
        lines = []
        for label, sets in self.sets.items():
            for name, s in sets.items():
                by_path = ", ".join(
                    f"{k} {v:.0%}" for k, v in s["completion_rate_by_path"].items()
                )
                lines.append(
                    f"{label:>12} {name:>8}: cost {s['aggregate']:.4g} "
                    f"(objective {s['objective']:.4g}), task completed "
                    f"{s['completion_rate']:.0%} ({by_path})"
                )
        return "\n".join(lines)


def validate(
    problem: TuningProblem,
    candidates: Mapping[str, Any],
    engine: Engine | str | None = None,
) -> ValidationReport:
    """Simulate candidate designs on the training and held-out sets (module notes).

    Parameters
    ----------
    problem : TuningProblem
    candidates : mapping of str to array_like or mapping
        Design vectors by label: arrays of ``len(problem.variables)`` values, or mappings
        from every design-variable name to its value.
    engine : Engine or str, optional
        Where the runs go (:func:`~cobot_design.tuning.engines.get_engine`).

    Returns
    -------
    ValidationReport

    Raises
    ------
    ValueError
        No candidates, a candidate of the wrong size or missing/unknown names.
    """
    if not isinstance(candidates, Mapping) or not candidates:
        raise ValueError("candidates must be a non-empty mapping of label to design vector")
    labels = list(candidates)
    X = []
    for label in labels:
        c = candidates[label]
        if isinstance(c, Mapping):
            missing = [n for n in problem.names if n not in c]
            extra = sorted(set(c) - set(problem.names))
            if missing or extra:
                raise ValueError(f"candidate {label!r}: missing {missing}, unknown {extra}")
            c = [c[n] for n in problem.names]
        a = np.asarray(c, dtype=float).ravel()
        if a.size != len(problem.variables):
            raise ValueError(
                f"candidate {label!r} has {a.size} values; the problem has "
                f"{len(problem.variables)} design variables {list(problem.names)}"
            )
        X.append(a)
    X = problem.check_X(np.array(X))
    own = engine is None or isinstance(engine, str)
    eng = get_engine(engine)
    sets: dict[str, dict[str, dict[str, Any]]] = {label: {} for label in labels}
    try:
        for name, scen in (("train", problem.train), ("held_out", problem.held_out)):
            if len(scen) == 0:
                continue
            ev = problem.evaluate(X, scen, engine=eng)
            for i, label in enumerate(labels):
                sets[label][name] = _summary(problem, ev, i, scen)
    finally:
        if own:
            eng.close()
    return ValidationReport(
        names=problem.names,
        candidates={k: X[i].tolist() for i, k in enumerate(labels)},
        sets=sets,
        requirements=problem.requirements.to_dict(),
    )
