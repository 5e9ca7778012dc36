"""The reference rows of the ``tune`` report: the paper's and the shipped retuned gains.

``cobot-design tune`` scores, besides its chosen design and the start, the gains the
paper gives for its laws (Sect. 3.1.1 circle, 3.1.2 ellipse) and the toolbox's shipped
retune, on the same sets; each row of the report says what it is and every gain it runs.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["PAPER_LAWS", "PAPER_SECTIONS", "design_values", "reference_candidates", "row_sources"]


#: Laws the paper has, with its gains (Sect. 3.1.1 circle, 3.1.2 ellipse): Eq. 10 (read
#: as the toolbox does, and as printed) and the classical law (Eqs. 2-3).
PAPER_LAWS = {
    "velocity-ratio": "velocity-ratio",
    "velocity-ratio-as-printed": "velocity-ratio",
    "classical": "classical",
}
PAPER_SECTIONS = {"circle": "Sect. 3.1.1", "ellipse": "Sect. 3.1.2"}


def reference_candidates(cfg: Any) -> dict[str, tuple[list[float], str]]:
    """The paper's and the shipped retuned gains as design vectors, and what each is.

    They are gains of the paper's 2-link layout: a chain's tuning (N > 2 links) has
    none, nor does a controller whose gains they do not name. A variant of Eq. 10 the
    paper does not have (e.g. without Omega, with the start-up term) is compared with
    the paper's velocity-ratio gains under the label ``paper-gains``, not ``paper``.
    Each entry is ``label: (x, description)``, the description naming the gains' source
    and the law they run with (:func:`row_sources` adds the values).

    Parameters
    ----------
    cfg : TuneConfig
        The tuning configuration (its controller, sets and variables).

    Returns
    -------
    dict of str to (list of float, str)
        ``label: (x, description)``; empty for a chain or a controller without such gains.
    """
    from ..control import PAPER_GAINS_CLASSICAL, PAPER_GAINS_VELOCITY_RATIO
    from ..control.registry import get_controller
    from ..experiments.gains import RETUNED_GAINS

    if (cfg.train.links | cfg.held_out.links) != {2}:
        return {}
    names = get_controller(cfg.controller).gain_names
    paths = sorted({s.path for s in (*cfg.train, *cfg.held_out)} & {"circle", "ellipse"})
    paper_law = PAPER_LAWS.get(cfg.controller)
    if paper_law is None and cfg.controller.startswith("velocity-ratio"):
        paper_law = "velocity-ratio"  # a variant of Eq. 10: the paper's gains of Eq. 10
    tables = {"velocity-ratio": PAPER_GAINS_VELOCITY_RATIO, "classical": PAPER_GAINS_CLASSICAL}
    paper_table = tables.get(paper_law or "")
    own = cfg.controller in PAPER_LAWS
    tuned = [v.name for v in cfg.variables if v.kind == "gain"]
    # the gains a reference sets: the tuned ones (the others are as in every row)
    which = "gains" if len(tuned) == len(names) else ", ".join(tuned)
    out: dict[str, tuple[list[float], str]] = {}
    for source in ("paper", "retuned"):
        for exp in paths:
            vec: Iterable[float] | None
            if source == "retuned":
                vec = RETUNED_GAINS.get(exp, {}).get(cfg.controller)
                what = f"the shipped retuned {which} of {cfg.controller} for the {exp}"
            else:
                vec = None if paper_table is None else paper_table.get(exp)
                what = f"the paper's {which} of {paper_law} for the {exp} ({PAPER_SECTIONS[exp]})"
                if not own:
                    what += f", run with {cfg.controller} (a law the paper does not have)"
            if vec is None:
                continue
            values = [float(v) for v in vec]
            if len(values) != len(names):
                continue
            by_name = dict(zip(names, values, strict=True))
            x = [by_name[v.name] if v.kind == "gain" else v.start for v in cfg.variables]
            label = source if source == "retuned" or own else "paper-gains"
            label = f"{label}:{exp}" if len(paths) > 1 else label
            out[label] = (x, what)
    return out


def design_values(problem: Any, x: Any) -> str:
    """``name=value, ...``: every gain a design runs (fixed and default ones included).

    Parameters
    ----------
    problem : TuningProblem
        The problem whose design vector ``x`` is.
    x : array_like
        One design vector.

    Returns
    -------
    str
        The gains and parameters, ``name=value`` to 4 significant digits.
    """
    import numpy as np

    gains, params = problem.expand(np.atleast_2d(np.asarray(x, dtype=float)))
    pairs = [*zip(problem.gain_names, gains[0].tolist(), strict=True), *params[0].items()]
    return ", ".join(f"{k}={float(v):.4g}" for k, v in pairs)


def row_sources(job: Any, sel: Any, refs: dict[str, tuple[list[float], str]]) -> dict[str, str]:
    """What each row of the tuning report is and the gains it runs (``sources``).

    Parameters
    ----------
    job : object
        The run's job (its ``cfg``, ``problem`` and per-structure ``problems``).
    sel : Selection
        The chosen design.
    refs : dict
        The reference rows, from :func:`reference_candidates`.

    Returns
    -------
    dict of str to str
        Row label to its description and gains.
    """
    cfg, problem = job.cfg, job.problem
    return {
        "tuned": f"the chosen design ({sel.label} of the {cfg.method} search), law "
        f"{sel.structure}: {design_values(job.problems[sel.structure], sel.x)}",
        "start": f"the search's start design (the [variables] start values), law "
        f"{cfg.controller}: {design_values(problem, problem.x0)}",
        **{k: f"{what}: {design_values(problem, x)}" for k, (x, what) in refs.items()},
    }
