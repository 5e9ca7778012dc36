"""Honest selection: the written design is the best candidate on the validation set.

Three scenario sets play three roles: the *training* set is searched on
(:func:`~cobot_design.tuning.methods.tune`), the *validation* set chooses among the
candidate designs and controller structures (this module), the *test* set
(:attr:`TuningProblem.held_out`) is evaluated once the choice is made, for the report
only (:mod:`~cobot_design.tuning.validation`); nothing here reads it.

The candidates of a structure (:func:`search_candidates`) are its search's best design,
its start design and the last incumbents along the search's history (the best design
after an iteration, where it changed). :func:`select` scores every candidate of every
structure on the validation set (one batched evaluation per structure; the same
scenarios and noise seeds for all) by the objective the search minimises there (the
aggregate of the penalised run costs, :attr:`Evaluation.objective`) and picks the
lowest; ties go to the start design of the first structure, then to the earlier
candidate. The start design of the first structure is always a candidate, so the choice
is never worse on validation than the start; when no other candidate beats it, the start
is the choice and :attr:`Selection.message` says so. Without validation scenarios the
candidates are scored on the training set (:attr:`Selection.set_name` ``"train"``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import unknown_keys
from .engines import Engine, get_engine
from .methods import TuningResult
from .problem import TuningProblem

__all__ = ["Selection", "search_candidates", "select"]


def search_candidates(result: TuningResult, max_incumbents: int = 4) -> dict[str, np.ndarray]:
    """The candidate designs of one search: best, start and the last incumbents.

    Parameters
    ----------
    result : TuningResult
    max_incumbents : int
        Incumbents kept (the last ones, distinct from the best and the start), >= 0.

    Returns
    -------
    dict of str to numpy.ndarray
        ``"best"``, ``"start"`` (the same vector when the search never improved on it)
        and ``"incumbent@<runs>"`` (the simulated runs after which it was the best), in
        that order; no incumbent repeats another candidate's vector.
    """
    if isinstance(max_incumbents, bool) or not isinstance(max_incumbents, int):
        raise ValueError(f"max_incumbents must be an integer >= 0, got {max_incumbents!r}")
    if max_incumbents < 0:
        raise ValueError(f"max_incumbents must be an integer >= 0, got {max_incumbents!r}")
    # the start is always a candidate, also when it is the best (the tie goes to it)
    out = {"best": np.asarray(result.x, dtype=float), "start": np.asarray(result.x0, dtype=float)}
    seen = [out["best"].tolist(), out["start"].tolist()]
    found: list[tuple[str, np.ndarray]] = []
    for h in reversed(result.history):
        x = h.get("best_x")
        if x is None or list(map(float, x)) in seen:
            continue
        seen.append(list(map(float, x)))
        found.append((f"incumbent@{h['n_simulations']}", np.asarray(x, dtype=float)))
        if len(found) >= max_incumbents:
            break
    out.update(reversed(found))
    return out


@dataclass(frozen=True)
class Selection:
    """Outcome of :func:`select`.

    Attributes
    ----------
    structure : str
        The chosen controller structure.
    label : str
        The chosen candidate's label (``"best"``, ``"start"``, ``"incumbent@N"``).
    x : numpy.ndarray
        The chosen design vector.
    set_name : str
        ``"validation"``, or ``"train"`` when the problem has no validation scenarios.
    scores : list of dict
        Per candidate, in evaluation order: ``structure``, ``label``, ``x``,
        ``objective``, ``aggregate``, ``max_constraint``, ``task_completed_rate`` on
        ``set_name``.
    start_structure : str
        The structure of the start design the choice is compared with.
    start_beaten : bool
        Whether the choice has a lower objective than that start design.
    message : str
        One line: what was chosen and why, with the numbers.
    structures : dict
        Per structure, its best candidate's ``label``, ``objective`` and
        ``task_completed_rate``.
    structure_message : str
        With several structures, one line naming the chosen one and each one's best
        objective and task-completed rate; ``""`` otherwise.
    """

    structure: str
    label: str
    x: np.ndarray
    set_name: str
    scores: list[dict[str, Any]]
    start_structure: str
    start_beaten: bool
    message: str
    structures: dict[str, dict[str, Any]] = field(default_factory=dict)
    structure_message: str = ""

    @property
    def start_score(self) -> dict[str, Any]:
        """The score of the start design of :attr:`start_structure`."""
        return next(
            s for s in self.scores if s["structure"] == self.start_structure and s["start"]
        )

    @property
    def chosen_score(self) -> dict[str, Any]:
        """The score of the chosen candidate."""
        return next(
            s for s in self.scores if s["structure"] == self.structure and s["label"] == self.label
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict.

        Returns
        -------
        dict
        """
        return {
            "set": self.set_name,
            "structure": self.structure,
            "label": self.label,
            "x": self.x.tolist(),
            "start_structure": self.start_structure,
            "start_beaten": self.start_beaten,
            "message": self.message,
            "structures": self.structures,
            "structure_message": self.structure_message,
            "candidates": self.scores,
        }


def select(
    problems: Mapping[str, TuningProblem],
    candidates: Mapping[str, Mapping[str, Any]],
    *,
    start_structure: str | None = None,
    engine: Engine | str | None = None,
) -> Selection:
    """Choose the design and structure with the lowest validation objective (module notes).

    Parameters
    ----------
    problems : mapping of str to TuningProblem
        The problem of each structure (same design variables and validation set).
    candidates : mapping of str to mapping of str to array_like
        Per structure, design vectors by label; each structure's ``"start"`` is its start
        design (:func:`search_candidates` gives these).
    start_structure : str, optional
        The structure whose start design the choice must not be worse than (default:
        the first of ``problems``); its ``"start"`` candidate is required.
    engine : Engine or str, optional
        Where the runs go.

    Returns
    -------
    Selection

    Raises
    ------
    ValueError
        No problems, candidates of a structure without a problem, no start candidate of
        ``start_structure``, or problems whose training or validation sets differ.
        (A structure without candidates is not scored.)
    """
    start_structure = _check_problems(problems, candidates, start_structure)
    names = list(problems)
    use_validation = len(problems[names[0]].validation) > 0
    set_name = "validation" if use_validation else "train"
    # the start structure first, its start first: ties keep the start
    order = [start_structure] + [s for s in names if s != start_structure]
    scores = _scores(problems, candidates, order, use_validation, engine)
    best = scores[0]
    for sc in scores[1:]:
        if sc["objective"] < best["objective"]:
            best = sc
    start = scores[0]
    per_structure: dict[str, dict[str, Any]] = {}
    for sc in scores:
        cur = per_structure.get(sc["structure"])
        if cur is None or sc["objective"] < cur["objective"]:
            per_structure[sc["structure"]] = {
                "label": sc["label"],
                "objective": sc["objective"],
                "task_completed_rate": sc["task_completed_rate"],
            }
    beaten = best["objective"] < start["objective"]
    where = set_name if use_validation else "training (no validation set)"
    message, structure_message = _messages(scores, per_structure, best, beaten, where)
    return Selection(
        structure=best["structure"],
        label=best["label"],
        x=np.asarray(best["x"], dtype=float),
        set_name=set_name,
        scores=scores,
        start_structure=start_structure,
        start_beaten=bool(beaten),
        message=message,
        structures=per_structure,
        structure_message=structure_message,
    )


def _check_problems(
    problems: Mapping[str, TuningProblem],
    candidates: Mapping[str, Mapping[str, Any]],
    start_structure: str | None,
) -> str:
    """Refuse what :func:`select` refuses; the start structure (default: the first)."""
    if not problems:
        raise ValueError("select needs at least one structure's problem")
    names = list(problems)
    start_structure = names[0] if start_structure is None else start_structure
    if start_structure not in problems:
        raise ValueError(f"start structure {start_structure!r} is not one of {names}")
    unknown = unknown_keys(candidates, problems)
    if unknown:
        raise ValueError(f"candidates of structure(s) {unknown} that have no problem")
    if "start" not in candidates.get(start_structure, {}):
        raise ValueError(f"structure {start_structure!r} needs a 'start' candidate")
    first = problems[names[0]]
    for s in names[1:]:
        if problems[s].validation != first.validation or problems[s].train != first.train:
            raise ValueError(
                f"structure {s!r} has other training or validation scenarios than {names[0]!r}"
            )
    return start_structure


def _scores(
    problems: Mapping[str, TuningProblem],
    candidates: Mapping[str, Mapping[str, Any]],
    order: list[str],
    use_validation: bool,
    engine: Engine | str | None,
) -> list[dict[str, Any]]:
    """The score of every candidate, structure by structure in ``order``, start first."""
    own = engine is None or isinstance(engine, str)
    eng = get_engine(engine)
    scores: list[dict[str, Any]] = []
    try:
        for s in order:
            cands = dict(candidates.get(s, {}))
            if not cands:
                continue
            labels = sorted(cands, key=lambda k: k != "start")  # the start first, if any
            p = problems[s]
            X = p.check_X(np.array([np.asarray(cands[k], dtype=float).ravel() for k in labels]))
            ev = p.evaluate(X, p.validation if use_validation else p.train, engine=eng)
            for i, k in enumerate(labels):
                scores.append(
                    {
                        "structure": s,
                        "label": k,
                        "start": k == "start",
                        "x": X[i].tolist(),
                        "objective": float(ev.objective[i]),
                        "aggregate": float(ev.aggregate[i]),
                        "max_constraint": float(ev.max_constraint[i]),
                        "task_completed_rate": float(ev.task_completed_rate[i]),
                    }
                )
    finally:
        if own:
            eng.close()
    return scores


def _messages(
    scores: list[dict[str, Any]],
    per_structure: dict[str, dict[str, Any]],
    best: dict[str, Any],
    beaten: bool,
    where: str,
) -> tuple[str, str]:
    """:attr:`Selection.message` and :attr:`Selection.structure_message`."""
    start = scores[0]
    if not beaten:
        others = [sc["objective"] for sc in scores[1:]]
        runner = f"{min(others):.4g}" if others else "none"
        message = (
            f"the search did not beat the start design on {where}: objective "
            f"{start['objective']:.4g} (start, {start['task_completed_rate']:.0%} completed) vs "
            f"{runner} (best other candidate); the start design is recommended"
        )
    else:
        message = (
            f"chosen on {where}: {best['structure']} {best['label']}, objective "
            f"{best['objective']:.4g} ({best['task_completed_rate']:.0%} completed) vs the start "
            f"{start['objective']:.4g} ({start['task_completed_rate']:.0%})"
        )
    structure_message = ""
    if len(per_structure) > 1:
        rows = ", ".join(
            f"{s} {v['objective']:.4g} ({v['task_completed_rate']:.0%} completed)"
            for s, v in per_structure.items()
        )
        structure_message = (
            f"structure {best['structure']} chosen on {where}: best objective per structure {rows}"
        )
    return message, structure_message
