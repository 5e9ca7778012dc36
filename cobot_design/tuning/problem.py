"""A tuning problem: controller, design variables, scenario sets, requirements.

:meth:`TuningProblem.evaluate` simulates ``k`` design vectors on every scenario of a set.
The unit of work is one scenario with all ``k`` gain vectors (one
:func:`~cobot_design.simulation.simulate_batch` call, one compiled loop; rows whose robot
parameters differ, in co-design, are separate calls of the same loop): the task is plain
data (the scenario's dict, the gains as lists) and the answer is the runs' metrics
dicts, never their logs, so it travels cheaply to and from Dask workers
(:func:`run_scenario`). Costs depend only on the tasks: the same for every engine and
number of workers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import real, unknown_keys
from ..control.registry import get_controller
from .engines import Engine, get_engine
from .requirements import Requirements
from .scenarios import Scenario, ScenarioSet, check_held_out
from .variables import DesignVariable, check_variables
from .worker_results import check_batch

__all__ = ["TuningProblem", "Evaluation", "run_scenario"]


def _plain(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None  # JSON has no inf/nan; the requirements treat None as missing
    return v


def _split_tasks(tasks: Sequence[Mapping[str, Any]], parts: int) -> list[dict[str, Any]]:
    """Each task cut into ``parts`` tasks of consecutive gain vectors (in order)."""
    out = []
    for task in tasks:
        k = len(task["gains"])
        cuts = [round(i * k / parts) for i in range(parts + 1)]
        params = task.get("params") or [{}] * k
        for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
            out.append({**task, "gains": task["gains"][lo:hi], "params": params[lo:hi]})
    return out


def run_scenario(task: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Simulate one scenario for ``k`` gain vectors and return their metrics (a worker's job).

    Parameters
    ----------
    task : mapping
        ``scenario`` (:meth:`Scenario.to_dict`), ``controller`` (registered name),
        ``gains`` (``k`` lists of every gain), ``params`` (``k`` dicts of robot parameter
        overrides, applied on top of the scenario's), ``log_every`` (int).

    Returns
    -------
    list of dict
        Per gain vector, the run's metrics
        (:func:`~cobot_design.simulation.result.compute_metrics`) plus ``status`` and
        ``message``, plain JSON values (non-finite numbers become ``None``).
    """
    from ..params import CobotParams
    from ..simulation import simulate_batch

    scenario = Scenario.from_dict(task["scenario"])
    gains = [list(map(float, g)) for g in task["gains"]]
    params = task.get("params") or [{}] * len(gains)
    if len(params) != len(gains):
        raise ValueError(f"task has {len(gains)} gain vectors but {len(params)} params")
    settings = scenario.run_settings()  # its human is every run's
    base = dict(scenario.params)
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(params):
        groups.setdefault(tuple(sorted(p.items())), []).append(i)
    out: list[dict[str, Any] | None] = [None] * len(gains)
    for key, rows in groups.items():
        if scenario.links > 2 and key:
            raise ValueError(
                f"scenario {scenario.name!r} is a chain of {scenario.links} links: "
                f"no robot parameter overrides, got {dict(key)!r}"
            )
        robot = scenario.robot() if scenario.links > 2 else CobotParams(**{**base, **dict(key)})
        runs = simulate_batch(
            scenario.path,
            task["controller"],
            settings=settings,
            params=robot,
            gains=[gains[i] for i in rows],
            log_every=int(task["log_every"]),
            workers=1,
        )
        for i, r in zip(rows, runs, strict=True):
            m = {k: _plain(v) for k, v in r.metrics.items()}
            m["status"] = r.status
            m["message"] = r.message
            out[i] = m
    return out  # type: ignore[return-value]  # every row was filled above


@dataclass(frozen=True)
class Evaluation:
    """Outcome of :meth:`TuningProblem.evaluate` for ``k`` design vectors and ``n`` scenarios.

    Attributes
    ----------
    X : numpy.ndarray, (k, n_vars)
        The design vectors.
    scenarios : tuple of str
        Scenario names, in column order.
    costs : numpy.ndarray, (k, n)
        Run costs (:meth:`Requirements.run_cost`), finite.
    constraints : numpy.ndarray, (k, n)
        Run constraints (:meth:`Requirements.constraint`), ``<= 0`` feasible.
    task_completed : numpy.ndarray of bool, (k, n)
        Whether each run completed the task (:meth:`Requirements.task_completed`;
        the words: :mod:`cobot_design.simulation.vocabulary`).
    metrics : list of list of dict
        ``metrics[i][j]``: metrics of design vector ``i`` on scenario ``j``.
    aggregate : numpy.ndarray, (k,)
        Aggregate of the costs over the scenarios (no constraint penalty).
    max_constraint : numpy.ndarray, (k,)
        Worst constraint over the scenarios.
    objective : numpy.ndarray, (k,)
        Aggregate of the penalised costs (:meth:`Requirements.penalised`): what the
        methods without constraint handling minimise.
    """

    X: np.ndarray
    scenarios: tuple[str, ...]
    costs: np.ndarray
    constraints: np.ndarray
    task_completed: np.ndarray
    metrics: list[list[dict[str, Any]]]
    aggregate: np.ndarray
    max_constraint: np.ndarray
    objective: np.ndarray

    @property
    def n_simulations(self) -> int:
        """Runs simulated, ``k * n``."""
        return int(self.costs.size)

    @property
    def task_completed_rate(self) -> np.ndarray:
        """Fraction of the scenarios whose task was completed, per design vector, (k,)."""
        return self.task_completed.mean(axis=1)


@dataclass(frozen=True)
class TuningProblem:
    """What to tune, on what, against what (module notes).

    Parameters
    ----------
    controller : str
        A registered controller name (:data:`~cobot_design.control.registry.CONTROLLERS`).
    variables : tuple of DesignVariable
        Design variables: gains of the controller and robot parameters.
    train : ScenarioSet
        Scenarios tuned on (non-empty).
    held_out : ScenarioSet
        The test set: scenarios only reported on, never used for a choice (may be
        empty); none may repeat a training or validation run
        (:func:`~cobot_design.tuning.scenarios.check_held_out`: the same path, human and
        noise seed, a noise-free human's seed not counting).
    requirements : Requirements
        Cost, constraint and aggregate.
    log_every : int
        Log decimation of the runs (the metrics always use every sample).
    fixed_gains : mapping of str to float
        Values of gains that are not design variables (the controller's defaults
        otherwise).
    validation : ScenarioSet
        Scenarios that choose among candidate designs and structures
        (:mod:`~cobot_design.tuning.selection`; may be empty); shares no noise seed with
        ``train`` or ``held_out``.

    Raises
    ------
    ValueError
        Unknown controller, gain or parameter names, empty training set, a held-out
        scenario that repeats a training one (naming both).
    """

    controller: str
    variables: tuple[DesignVariable, ...]
    train: ScenarioSet
    held_out: ScenarioSet = field(default_factory=ScenarioSet)
    requirements: Requirements = field(default_factory=Requirements)
    log_every: int = 100
    fixed_gains: Mapping[str, float] = field(default_factory=dict)
    validation: ScenarioSet = field(default_factory=ScenarioSet)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.controller, str):
            raise ValueError(f"controller must be a registered name, got {self.controller!r}")
        for k in ("train", "held_out", "validation"):
            v = getattr(self, k)
            if not isinstance(v, ScenarioSet):
                set_(self, k, ScenarioSet(v))
        if len(self.train) == 0:
            raise ValueError("the training scenario set is empty")
        links = self.train.links | self.held_out.links | self.validation.links
        if len(links) > 1:  # the gain vector's layout depends on N
            raise ValueError(
                f"the scenarios mix robots of {sorted(links)} links; one "
                f"problem tunes one controller layout"
            )
        n_links = links.pop()
        ctrl = get_controller(self.controller, n_links=n_links)
        set_(self, "variables", tuple(self.variables))
        check_variables(self.variables, ctrl.gain_names)
        if n_links > 2 and any(v.kind == "param" for v in self.variables):
            raise ValueError(
                f"robot-parameter design variables are Table 1's symbols; the "
                f"scenarios are chains of {n_links} links"
            )
        # a held-out run that repeats a run of an earlier set (same path, human and noise
        # seed; a noise-free human's seed does not count) would check on data already used
        check_held_out(self.train, self.validation, ("training", "validation"))
        check_held_out(self.train, self.held_out, ("training", "test"))
        check_held_out(self.validation, self.held_out, ("validation", "test"))
        if not isinstance(self.requirements, Requirements):
            raise ValueError(f"requirements must be a Requirements, got {self.requirements!r}")
        le = self.log_every
        if isinstance(le, bool) or not float(le).is_integer() or le < 1:
            raise ValueError(f"log_every must be a positive integer, got {le!r}")
        set_(self, "log_every", int(le))
        fixed = dict(self.fixed_gains)
        for k, v in fixed.items():
            if k not in ctrl.gain_names:
                raise ValueError(
                    f"fixed gain {k!r} is not a gain of {self.controller!r}; its "
                    f"gains are {list(ctrl.gain_names)}"
                )
            if any(d.name == k and d.kind == "gain" for d in self.variables):
                raise ValueError(f"gain {k!r} is both fixed and a design variable")
            fixed[k] = real(f"fixed gain {k}", v)
        set_(self, "fixed_gains", fixed)
        set_(self, "_gain_names", tuple(ctrl.gain_names))
        set_(self, "_default_gains", np.asarray(ctrl.gain_vector(None), dtype=float))

    # -- the design vector ------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """Design variable names, in vector order."""
        return tuple(v.name for v in self.variables)

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Every gain of the controller, in its order."""
        return self._gain_names  # type: ignore[attr-defined]  # set in __post_init__

    @property
    def x0(self) -> np.ndarray:
        """Starting design vector."""
        return np.array([v.start for v in self.variables])

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """``(lower, upper)`` per design variable."""
        return [(v.lower, v.upper) for v in self.variables]

    def check_X(self, X: Any) -> np.ndarray:
        """Design vectors as a ``(k, n_vars)`` finite array.

        Parameters
        ----------
        X : array_like, (n_vars,) or (k, n_vars)

        Returns
        -------
        numpy.ndarray, (k, n_vars)
        """
        a = np.array(X, dtype=float, ndmin=2)
        if a.ndim != 2 or a.shape[1] != len(self.variables):
            raise ValueError(
                f"design vectors must have shape (k, {len(self.variables)}), got {np.shape(X)}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"design vectors must be finite, got {a.tolist()!r}")
        return a

    def expand(self, X: Any) -> tuple[np.ndarray, list[dict[str, float]]]:
        """Full gain vectors and robot-parameter overrides of design vectors.

        Parameters
        ----------
        X : array_like, (k, n_vars)

        Returns
        -------
        gains : numpy.ndarray, (k, n_gains)
            Every gain of the controller: design variables, then ``fixed_gains``, then
            the controller's defaults.
        params : list of dict
            Per row, the ``"param"`` design variables by symbol name.
        """
        X = self.check_X(X)
        base = self._default_gains.copy()  # type: ignore[attr-defined]  # __post_init__
        idx = {n: i for i, n in enumerate(self.gain_names)}
        for k, value in self.fixed_gains.items():
            base[idx[k]] = value
        G = np.tile(base, (X.shape[0], 1))
        params: list[dict[str, float]] = [{} for _ in range(X.shape[0])]
        for j, v in enumerate(self.variables):
            if v.kind == "gain":
                G[:, idx[v.name]] = X[:, j]
            else:
                for i in range(X.shape[0]):
                    params[i][v.name] = float(X[i, j])
        return G, params

    def tasks(self, X: Any, scenarios: ScenarioSet) -> list[dict[str, Any]]:
        """The engine tasks of an evaluation: one per scenario (:func:`run_scenario`).

        Parameters
        ----------
        X : array_like, (k, n_vars)
        scenarios : ScenarioSet

        Returns
        -------
        list of dict
        """
        G, params = self.expand(X)
        g = G.tolist()
        return [
            {
                "scenario": s.to_dict(),
                "controller": self.controller,
                "gains": g,
                "params": params,
                "log_every": self.log_every,
            }
            for s in scenarios
        ]

    # -- evaluation ---------------------------------------------------------------------
    def evaluate(
        self, X: Any, scenarios: ScenarioSet | None = None, engine: Engine | str | None = None
    ) -> Evaluation:
        """Simulate design vectors on scenarios and score them (module notes).

        Parameters
        ----------
        X : array_like, (k, n_vars) or (n_vars,)
            Design vectors.
        scenarios : ScenarioSet, optional
            Default: the training set.
        engine : Engine or str, optional
            Where the runs go (:func:`~cobot_design.tuning.engines.get_engine`; a spec
            string starts an engine for this call only).

        Returns
        -------
        Evaluation
        """
        X = self.check_X(X)
        scenarios = self.train if scenarios is None else scenarios
        if not isinstance(scenarios, ScenarioSet):
            scenarios = ScenarioSet(scenarios)
        if len(scenarios) == 0:
            raise ValueError("cannot evaluate on an empty scenario set")
        own = not isinstance(engine, Engine) or isinstance(engine, str)
        eng = get_engine(engine)
        try:
            tasks = self.tasks(X, scenarios)
            # fewer scenarios than workers: split each one's gain vectors, so that a
            # generation keeps every worker busy (a run's result does not depend on its
            # batch)
            parts = min(X.shape[0], -(-int(getattr(eng, "workers", 1)) // len(tasks)))
            split = _split_tasks(tasks, parts)
            # a worker's answer is checked before it enters a cost (worker_results)
            pieces = check_batch(eng.map(run_scenario, split), split, eng)
            per_scenario: list[list[dict[str, Any]]] = [
                [dict(r) for piece in pieces[j * parts : (j + 1) * parts] for r in piece]
                for j in range(len(tasks))
            ]
        finally:
            if own:
                eng.close()
        return self.score(X, scenarios, per_scenario)

    def score(
        self, X: Any, scenarios: Sequence[Scenario], per_scenario: Sequence[Sequence[dict]]
    ) -> Evaluation:
        """An :class:`Evaluation` from the metrics :func:`run_scenario` returned.

        Parameters
        ----------
        X : array_like, (k, n_vars)
        scenarios : sequence of Scenario
        per_scenario : sequence of sequence of dict
            ``per_scenario[j][i]``: metrics of design vector ``i`` on scenario ``j``.

        Returns
        -------
        Evaluation
        """
        X = self.check_X(X)
        k, n = X.shape[0], len(scenarios)
        req = self.requirements
        metrics = [[per_scenario[j][i] for j in range(n)] for i in range(k)]
        costs = np.array([[req.run_cost(m) for m in row] for row in metrics]).reshape(k, n)
        cons = np.array([[req.constraint(m) for m in row] for row in metrics]).reshape(k, n)
        done = np.array(
            [[req.task_completed(m) for m in row] for row in metrics], dtype=bool
        ).reshape(k, n)
        return Evaluation(
            X=X,
            scenarios=tuple(s.name for s in scenarios),
            costs=costs,
            constraints=cons,
            task_completed=done,
            metrics=metrics,
            aggregate=np.atleast_1d(req.aggregate_costs(costs)),
            max_constraint=np.atleast_1d(req.aggregate_constraints(cons)),
            objective=np.atleast_1d(req.aggregate_costs(req.penalised(costs, cons))),
        )

    # -- plain data -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description (round-trips through :meth:`from_dict`).

        Returns
        -------
        dict
        """
        return {
            "controller": self.controller,
            "variables": [v.to_dict() for v in self.variables],
            "train": self.train.to_list(),
            "held_out": self.held_out.to_list(),
            "requirements": self.requirements.to_dict(),
            "log_every": self.log_every,
            "fixed_gains": dict(self.fixed_gains),
            "validation": self.validation.to_list(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TuningProblem:
        """Build from :meth:`to_dict`'s form (unknown keys are errors, naming them).

        Parameters
        ----------
        data : mapping

        Returns
        -------
        TuningProblem
        """
        allowed = [
            "controller",
            "variables",
            "train",
            "held_out",
            "requirements",
            "log_every",
            "fixed_gains",
            "validation",
        ]
        unknown = unknown_keys(data, allowed)
        if unknown:
            raise ValueError(f"unknown tuning-problem key(s) {unknown}; allowed: {allowed}")
        for k in ("controller", "variables", "train"):
            if k not in data:
                raise ValueError(f"tuning problem needs {k!r}")
        return cls(
            controller=data["controller"],
            variables=tuple(DesignVariable.from_dict(v) for v in data["variables"]),
            train=ScenarioSet.from_list(data["train"]),
            held_out=ScenarioSet.from_list(data.get("held_out", [])),
            requirements=Requirements.from_dict(data.get("requirements", {})),
            log_every=data.get("log_every", 100),
            fixed_gains=data.get("fixed_gains", {}),
            validation=ScenarioSet.from_list(data.get("validation", [])),
        )
