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
aggregate of the penalised run costs, :attr:`Evaluation.objective`).

A candidate replaces the start design of the first structure only if its lower objective
is *significant*: a paired bootstrap over the validation scenarios
(:func:`~cobot_design.tuning.significance.improvement_p_value`) gives ``p``, the chance
of its advantage when it has none, and ``p`` must be at most ``alpha / m``, ``m`` the
number of candidates compared with the start (a Bonferroni correction: the more
candidates are tried, the likelier one of them wins by luck; derivations/
selection_significance.md). Among the candidates that pass, the lowest objective is
chosen; ties go to the earlier candidate. When none passes, the start is the choice and
:attr:`Selection.message` says so, naming the best other candidate and its ``p``. So the
choice is never worse on validation than the start. ``alpha = 1`` turns the test off
(the lowest objective wins). Without validation scenarios the candidates are scored on
the training set (:attr:`Selection.set_name` ``"train"``), with the same test.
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
from .significance import DEFAULT_ALPHA, DEFAULT_N_BOOT, improvement_p_value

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
        ``set_name``, and ``p_not_better`` (:func:`improvement_p_value` against the
        start; ``None`` for the start itself) and ``significant`` (whether ``p`` passes
        the corrected level).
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
    alpha : float
        Significance level of the test before the correction.
    level : float
        The corrected level ``alpha / m`` each candidate's ``p`` is compared with.
    n_boot : int
        Bootstrap resamples of the test.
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
    alpha: float = DEFAULT_ALPHA
    level: float = DEFAULT_ALPHA
    n_boot: int = DEFAULT_N_BOOT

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
            "significance": {
                "test": "paired bootstrap over the scenarios, one-sided, Bonferroni",
                "alpha": self.alpha,
                "level": self.level,
                "n_boot": self.n_boot,
            },
            "candidates": self.scores,
        }


def select(
    problems: Mapping[str, TuningProblem],
    candidates: Mapping[str, Mapping[str, Any]],
    *,
    start_structure: str | None = None,
    engine: Engine | str | None = None,
    alpha: float = DEFAULT_ALPHA,
    n_boot: int = DEFAULT_N_BOOT,
) -> Selection:
    """Choose the design and structure with the lowest significant validation objective.

    The module notes say how: a candidate replaces the start only if a paired bootstrap
    over the scenarios finds its advantage significant at ``alpha / m``.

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
    alpha : float
        Significance level in (0, 1], before the correction for the number of candidates;
        1 turns the test off.
    n_boot : int
        Bootstrap resamples, >= 1.

    Returns
    -------
    Selection

    Raises
    ------
    ValueError
        No problems, candidates of a structure without a problem, no start candidate of
        ``start_structure``, problems whose training or validation sets differ, or
        ``alpha``/``n_boot`` out of range. (A structure without candidates is not scored.)
    """
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0 < alpha <= 1:
        raise ValueError(f"alpha must be a number in (0, 1], got {alpha!r}")
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 1:
        raise ValueError(f"n_boot must be an integer >= 1, got {n_boot!r}")
    start_structure = _check_problems(problems, candidates, start_structure)
    names = list(problems)
    use_validation = len(problems[names[0]].validation) > 0
    set_name = "validation" if use_validation else "train"
    # the start structure first, its start first: ties keep the start
    order = [start_structure] + [s for s in names if s != start_structure]
    scores, penalised = _scores(problems, candidates, order, use_validation, engine)
    start = scores[0]
    aggregate = problems[start_structure].requirements.aggregate_costs
    m = max(1, len(scores) - 1)
    level = float(alpha) / m
    best = start
    for sc, pen in zip(scores[1:], penalised[1:], strict=True):
        p = improvement_p_value(pen, penalised[0], aggregate, n_boot=n_boot)
        sc["p_not_better"] = p
        sc["significant"] = bool(sc["objective"] < start["objective"] and p <= level)
        if sc["significant"] and sc["objective"] < best["objective"]:
            best = sc
    start["p_not_better"], start["significant"] = None, False
    per_structure: dict[str, dict[str, Any]] = {}
    for sc in scores:
        cur = per_structure.get(sc["structure"])
        if cur is None or sc["objective"] < cur["objective"]:
            per_structure[sc["structure"]] = {
                "label": sc["label"],
                "objective": sc["objective"],
                "task_completed_rate": sc["task_completed_rate"],
            }
    beaten = best is not start
    where = set_name if use_validation else "training (no validation set)"
    message, structure_message = _messages(scores, per_structure, best, beaten, where, level)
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
        alpha=float(alpha),
        level=level,
        n_boot=n_boot,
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
) -> tuple[list[dict[str, Any]], list[np.ndarray]]:
    """Every candidate's score and penalised run costs, by structure in ``order``, start first."""
    own = engine is None or isinstance(engine, str)
    eng = get_engine(engine)
    scores: list[dict[str, Any]] = []
    penalised: list[np.ndarray] = []
    try:
        for s in order:
            cands = dict(candidates.get(s, {}))
            if not cands:
                continue
            labels = sorted(cands, key=lambda k: k != "start")  # the start first, if any
            p = problems[s]
            X = p.check_X(np.array([np.asarray(cands[k], dtype=float).ravel() for k in labels]))
            ev = p.evaluate(X, p.validation if use_validation else p.train, engine=eng)
            pen = p.requirements.penalised(ev.costs, ev.constraints)
            for i, k in enumerate(labels):
                penalised.append(np.asarray(pen[i], dtype=float))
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
    return scores, penalised


def _messages(
    scores: list[dict[str, Any]],
    per_structure: dict[str, dict[str, Any]],
    best: dict[str, Any],
    beaten: bool,
    where: str,
    level: float,
) -> tuple[str, str]:
    """:attr:`Selection.message` and :attr:`Selection.structure_message`."""
    start = scores[0]
    lowest = min(scores, key=lambda sc: sc["objective"])
    if not beaten and lowest is not start and lowest["objective"] < start["objective"]:
        message = (
            f"the search did not beat the start design significantly on {where}: "
            f"{lowest['structure']} {lowest['label']} {lowest['objective']:.4g} "
            f"({lowest['task_completed_rate']:.0%} completed) vs the start "
            f"{start['objective']:.4g} ({start['task_completed_rate']:.0%}), paired bootstrap "
            f"p = {lowest['p_not_better']:.3g} > {level:.3g} over {len(scores) - 1} "
            f"candidate(s); the start design is recommended"
        )
    elif not beaten:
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
            f"{start['objective']:.4g} ({start['task_completed_rate']:.0%}), paired bootstrap "
            f"p = {best['p_not_better']:.3g} <= {level:.3g}"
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
