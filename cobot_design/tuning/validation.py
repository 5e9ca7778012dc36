"""Reports on candidate designs: the three scenario sets, and fragility of the gains.

:func:`validate` simulates each candidate (e.g. ``"paper"``, ``"retuned"``,
``"tuned"``) on every scenario of the sets of a :class:`TuningProblem` (``"train"``,
``"validation"``, ``"test"``: its ``held_out``; an empty set is left out) and reports,
per candidate and set, the aggregate cost and objective, the ``task_completed_rate``
(overall and per path; thresholded, :meth:`Requirements.task_completed`), and per
scenario the cost, constraint, ``task_completed``, status and the main metrics (among
them ``end_reached``; the words: :mod:`cobot_design.simulation.vocabulary`). Candidates are
compared on the same runs: same scenarios, same seeds. The report chooses nothing: the
choice is made on the validation set by :mod:`~cobot_design.tuning.selection` before.

:func:`fragility` measures how much a design's task-completed rate and cost move when one
gain at a time is scaled by ``1 +- step`` (default steps 1 % and 5 %, both signs), on one set.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .engines import Engine, get_engine
from .problem import Evaluation, TuningProblem

__all__ = ["validate", "fragility", "ValidationReport", "REPORTED_METRICS", "SETS"]

#: Report names of the scenario sets and the :class:`TuningProblem` fields they come from.
SETS = {"train": "train", "validation": "validation", "test": "held_out"}

#: Metrics copied into the report for every run.
REPORTED_METRICS = (
    "rms_path_error_mm",
    "max_path_error_mm",
    "progress",
    "end_reached",
    "peak_motor_speed_rad_s",
    "rms_motor_speed_rad_s",
    "speed_saturated_fraction",
)


def _summary(problem: TuningProblem, ev: Evaluation, i: int, scenarios) -> dict[str, Any]:
    rows = []
    by_path: dict[str, list[bool]] = {}
    for j, s in enumerate(scenarios):
        m = ev.metrics[i][j]
        done = bool(ev.task_completed[i, j])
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
        "task_completed_rate": float(ev.task_completed[i].mean()),
        "task_completed_rate_by_path": {k: float(np.mean(v)) for k, v in by_path.items()},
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
        ``sets[label]["train" | "validation" | "test"]``: ``n_scenarios``, ``aggregate``,
        ``objective``, ``max_constraint``, ``mean_cost``, ``worst_cost``,
        ``task_completed_rate``, ``task_completed_rate_by_path`` and ``scenarios`` (one dict per
        run: ``scenario``, ``path``, ``human``, ``seed``, ``resolution``, ``cost``,
        ``constraint``, ``task_completed``, ``status`` and :data:`REPORTED_METRICS`).
        A set without scenarios is left out.
    requirements : dict
        The requirements used.
    sources : dict of str to str
        What each candidate is, by label: which gains, from where, run with which law
        (e.g. ``"start"``: the search's start design); :meth:`table` prints them under
        the rows. Empty when the caller gave none.
    """

    names: tuple[str, ...]
    candidates: dict[str, list[float]]
    sets: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    requirements: dict[str, Any] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)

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
            "sources": self.sources,
        }

    def table(self) -> str:
        """One line per candidate and set: aggregate cost and task-completed rate.

        Then, for the candidates :attr:`sources` describes, one line each saying what
        the row is (which gains, run with which law).

        Returns
        -------
        str
        """
        lines = []
        for label, sets in self.sets.items():
            for name, s in sets.items():
                by_path = ", ".join(
                    f"{k} {v:.0%}" for k, v in s["task_completed_rate_by_path"].items()
                )
                lines.append(
                    f"{label:>12} {name:>10}: cost {s['aggregate']:.4g} "
                    f"(objective {s['objective']:.4g}), task completed "
                    f"{s['task_completed_rate']:.0%} ({by_path})"
                )
        lines += [
            f"{label:>12}: {self.sources[label]}" for label in self.sets if label in self.sources
        ]
        return "\n".join(lines)


def validate(
    problem: TuningProblem,
    candidates: Mapping[str, Any],
    engine: Engine | str | None = None,
) -> ValidationReport:
    """Simulate candidate designs on the training, validation and test sets (module notes).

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
    vectors = []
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
        vectors.append(a)
    X = problem.check_X(np.array(vectors))
    own = engine is None or isinstance(engine, str)
    eng = get_engine(engine)
    sets: dict[str, dict[str, dict[str, Any]]] = {label: {} for label in labels}
    try:
        for name, attr in SETS.items():
            scen = getattr(problem, attr)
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


def fragility(
    problem: TuningProblem,
    x: Any,
    scenarios: Any = None,
    *,
    steps: tuple[float, ...] = (0.01, 0.05),
    engine: Engine | str | None = None,
) -> dict[str, Any]:
    """Completion and cost of a design with one gain at a time scaled by ``1 +- step``.

    Every design variable of kind ``"gain"`` is multiplied by ``1 + step`` and by
    ``1 - step`` for each step, the others held; all the runs are one batched
    evaluation (the same scenarios and seeds as the design's own runs).

    Parameters
    ----------
    problem : TuningProblem
    x : array_like, (n_vars,)
        The design.
    scenarios : ScenarioSet, optional
        Default: the test set (``problem.held_out``).
    steps : tuple of float
        Relative steps, each in (0, 1).
    engine : Engine or str, optional

    Returns
    -------
    dict
        ``base`` (``aggregate``, ``objective``, ``task_completed_rate`` of ``x``),
        ``steps``, ``perturbations`` (per gain and signed step: ``variable``,
        ``relative``, ``value``, ``aggregate``, ``task_completed_rate``, ``d_aggregate``,
        ``d_task_completed_rate``), and ``worst`` per step (``"1%"``...): the largest cost
        increase and task-completed-rate drop with the perturbation that caused each.
    """
    x = problem.check_X(x)[0]
    scen = problem.held_out if scenarios is None else scenarios
    steps = tuple(float(v) for v in steps)
    if not steps or not all(0 < v < 1 for v in steps):
        raise ValueError(f"steps must be fractions in (0, 1), got {steps!r}")
    gains = [j for j, v in enumerate(problem.variables) if v.kind == "gain"]
    if not gains:
        raise ValueError("fragility needs at least one gain among the design variables")
    rows, X = [], [x]
    for j in gains:
        for st in steps:
            for sign in (1.0, -1.0):
                xp = x.copy()
                xp[j] *= 1.0 + sign * st
                X.append(xp)
                rows.append((problem.variables[j].name, sign * st, float(xp[j])))
    ev = problem.evaluate(np.array(X), scen, engine=engine)
    base_c, base_r = float(ev.aggregate[0]), float(ev.task_completed_rate[0])
    pert: list[dict[str, Any]] = [
        {
            "variable": name,
            "relative": rel,
            "value": value,
            "aggregate": float(ev.aggregate[i + 1]),
            "task_completed_rate": float(ev.task_completed_rate[i + 1]),
            "d_aggregate": float(ev.aggregate[i + 1]) - base_c,
            "d_task_completed_rate": float(ev.task_completed_rate[i + 1]) - base_r,
        }
        for i, (name, rel, value) in enumerate(rows)
    ]
    worst = {}
    for st in steps:
        sub = [p for p in pert if abs(abs(p["relative"]) - st) < 1e-12]
        c = max(sub, key=lambda p: p["d_aggregate"])
        r = min(sub, key=lambda p: p["d_task_completed_rate"])
        worst[f"{100 * st:g}%"] = {
            "d_aggregate": c["d_aggregate"],
            "d_aggregate_at": f"{c['variable']} {100 * c['relative']:+g}%",
            "d_task_completed_rate": r["d_task_completed_rate"],
            "d_task_completed_rate_at": f"{r['variable']} {100 * r['relative']:+g}%",
        }
    return {
        "n_scenarios": len(ev.scenarios),
        "base": {
            "aggregate": base_c,
            "objective": float(ev.objective[0]),
            "task_completed_rate": base_r,
        },
        "steps": list(steps),
        "perturbations": pert,
        "worst": worst,
    }
