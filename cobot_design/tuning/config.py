"""Tuning configuration files (TOML) for ``cobot-design tune``.

A configuration names the controller, its design variables, the training and held-out
scenario sets, the requirements and the search settings; :func:`load_config` reads and
validates one (every unknown key, empty set, bound not containing its start is an error
naming it), :meth:`TuneConfig.to_problem` gives the
:class:`~cobot_design.tuning.problem.TuningProblem`. The example shipped with the
toolbox, ``example_tune.toml`` beside this module (:data:`EXAMPLE_CONFIG`,
``cobot-design tune --print-example``), documents every key in comments.

Top-level keys (``controller``, ``variables`` and ``train`` are required)::

    controller = "velocity-ratio"     # a registered controller
    description = "..."               # free text, recorded only
    method = "racing"                 # default of --method: racing | gradient | cma | coordinate
    budget = 200                      # default of --budget: design-vector evaluations
    seed = 0                          # seed of the search (CMA-ES sampling)
    scheduler = "threads"             # default of --scheduler: threads[:N] | local:N | tcp://...
    log_every = 100                   # log decimation of the runs (metrics use every sample)
    [fixed_gains]                     # gains that are not tuned: {name = value}
    [variables.K11]                   # one table per design variable, in vector order:
    lower = 1e-3                      #   bounds and start, SI units of the gain
    upper = 20.0
    start = 0.0752
    scale = "log"                     #   "log" (default) or "linear"
    kind = "gain"                     #   "gain" (default) or "param" (a robot parameter)
    [train] / [held_out]              # scenario sets (below)
    [split]                           # or: held_out_fraction, seed: split [train] instead
    [requirements]                    # fields of Requirements (weights, aggregate, ...)

A scenario set table (``[train]``, ``[held_out]``) builds its scenarios from

- ``base``: the fields of a :class:`~cobot_design.tuning.scenarios.Scenario` (``path``,
  ``human``, ``human_params``, ``seed``, ``sensing``, ``reference``, ``t_f``,
  ``params``, ``links``; ``name`` defaults to the table's name);
- ``grid``: axes of :meth:`ScenarioSet.grid` (``{axis = [values]}``), their product;
- ``ranges`` with ``n`` and ``seed``: ``n`` scenarios drawn by
  :meth:`ScenarioSet.sample` around each grid point (around ``base`` without a grid;
  draw seed ``seed + k`` at the ``k``-th grid point);
- ``scenarios``: explicit scenarios (an array of tables), appended.

With none of ``grid``, ``ranges`` and ``scenarios`` the set is ``base`` alone.
"""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .._validate import unknown_keys
from .problem import TuningProblem
from .requirements import Requirements
from .scenarios import Scenario, ScenarioSet
from .variables import DesignVariable

__all__ = ["TuneConfig", "load_config", "parse_config", "EXAMPLE_CONFIG", "METHODS"]

#: The example configuration shipped with the toolbox (the paper's robot).
EXAMPLE_CONFIG = Path(__file__).with_name("example_tune.toml")
#: Tuning methods by name (``cobot-design tune --method``).
METHODS = ("racing", "gradient", "cma", "coordinate")

_TOP = (
    "controller",
    "description",
    "method",
    "budget",
    "seed",
    "scheduler",
    "log_every",
    "fixed_gains",
    "variables",
    "train",
    "held_out",
    "split",
    "requirements",
)
_SET = ("base", "grid", "ranges", "n", "seed", "scenarios")
_SPLIT = ("held_out_fraction", "seed")
_VAR = ("lower", "upper", "start", "scale", "kind")


def _unknown(where: str, data: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    unknown = unknown_keys(data, allowed, order="given")
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {list(allowed)}")


def _table(where: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a table, got {value!r}")
    return value


def _int(where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{where} must be an integer >= {minimum}, got {value!r}")
    return value


def _scenario_set(where: str, spec: Any) -> ScenarioSet:
    """Build one scenario set table (module notes)."""
    spec = _table(where, spec)
    _unknown(where, spec, _SET)
    name = where.strip("[]").split(".")[-1]
    base_d = dict(_table(f"{where}.base", spec.get("base", {})))
    base_d.setdefault("name", name)
    base_d.setdefault("path", "circle")
    try:
        base = Scenario.from_dict(base_d)
    except ValueError as exc:
        raise ValueError(f"{where}.base: {exc}") from None
    has_grid, has_ranges = "grid" in spec, "ranges" in spec
    if has_ranges != ("n" in spec):
        raise ValueError(
            f"{where}: 'ranges' and 'n' go together (n scenarios drawn from "
            f"the ranges), got {'ranges' if has_ranges else 'n'} alone"
        )
    if "seed" in spec and not has_ranges:
        raise ValueError(
            f"{where}: 'seed' is the seed of the draw from 'ranges', which "
            f"is missing (a noise seed goes into base or grid)"
        )
    try:
        points = (
            ScenarioSet.grid(base, **dict(_table(f"{where}.grid", spec["grid"])))
            if has_grid
            else ScenarioSet([base])
        )
        if has_ranges:
            n = _int(f"{where}.n", spec["n"], 1)
            seed = _int(f"{where}.seed", spec.get("seed", 0), 0)
            ranges = _table(f"{where}.ranges", spec["ranges"])
            drawn = ScenarioSet()
            for k, point in enumerate(points):
                drawn = drawn + ScenarioSet.sample(point, ranges, n, seed + k)
            points = drawn
        explicit = spec.get("scenarios")
        if explicit is not None:
            if not isinstance(explicit, list) or not explicit:
                raise ValueError(
                    f"'scenarios' must be a non-empty array of tables, got {explicit!r}"
                )
            listed = ScenarioSet.from_list(explicit)
            points = listed if not (has_grid or has_ranges) else points + listed
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    if len(points) == 0:
        raise ValueError(f"{where}: the scenario set is empty")
    return points


def _variables(where: str, spec: Any) -> tuple[DesignVariable, ...]:
    spec = _table(where, spec)
    if not spec:
        raise ValueError(f"{where}: at least one design variable is needed")
    out = []
    for name, v in spec.items():
        w = f"{where}.{name}"
        v = _table(w, v)
        _unknown(w, v, _VAR)
        for k in ("lower", "upper", "start"):
            if k not in v:
                raise ValueError(f"{w}: {k!r} is required")
        try:
            out.append(DesignVariable.from_dict({"name": name, **v}))
        except ValueError as exc:
            raise ValueError(f"{w}: {exc}") from None
    return tuple(out)


@dataclass(frozen=True)
class TuneConfig:
    """A validated tuning configuration (module notes).

    Attributes
    ----------
    controller : str
        Registered controller name.
    variables : tuple of DesignVariable
        Design variables, in vector order.
    train : ScenarioSet
        Scenarios tuned on (non-empty).
    held_out : ScenarioSet
        Scenarios validated on (non-empty), no noise seed shared with ``train``.
    requirements : Requirements
    fixed_gains : dict of str to float
        Gains that are not design variables.
    method : str
        Default method, one of :data:`METHODS`.
    budget : int
        Default budget (design-vector evaluations).
    seed : int
        Seed of the search.
    scheduler : str
        Default engine spec (:func:`~cobot_design.tuning.engines.get_engine`).
    log_every : int
        Log decimation of the runs.
    description : str
        Free text.
    source : str
        Where the configuration came from (file name), for messages.
    """

    controller: str
    variables: tuple[DesignVariable, ...]
    train: ScenarioSet
    held_out: ScenarioSet
    requirements: Requirements = field(default_factory=Requirements)
    fixed_gains: dict[str, float] = field(default_factory=dict)
    method: str = "racing"
    budget: int = 200
    seed: int = 0
    scheduler: str = "threads"
    log_every: int = 100
    description: str = ""
    source: str = "<config>"

    def to_problem(self) -> TuningProblem:
        """The tuning problem of this configuration.

        Returns
        -------
        TuningProblem
        """
        return TuningProblem(
            controller=self.controller,
            variables=self.variables,
            train=self.train,
            held_out=self.held_out,
            requirements=self.requirements,
            log_every=self.log_every,
            fixed_gains=self.fixed_gains,
        )

    def digest(self) -> str:
        """SHA-256 of what determines the search: the problem, the method and the seed.

        The budget is left out, so that a resumed search may be given more evaluations.

        Returns
        -------
        str
            Hex digest.
        """
        data = {"problem": self.to_problem().to_dict(), "method": self.method, "seed": self.seed}
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def with_overrides(
        self, method: str | None = None, budget: int | None = None, scheduler: str | None = None
    ) -> TuneConfig:
        """A copy with the command line's ``--method``, ``--budget``, ``--scheduler``.

        Parameters
        ----------
        method : str, optional
        budget : int, optional
        scheduler : str, optional

        Returns
        -------
        TuneConfig
        """
        out = self
        if method is not None:
            out = replace(out, method=_method("--method", method))
        if budget is not None:
            out = replace(out, budget=_int("--budget", budget, 1))
        if scheduler is not None:
            out = replace(out, scheduler=_scheduler("--scheduler", scheduler))
        return out


def _method(where: str, value: Any) -> str:
    if value not in METHODS:
        raise ValueError(f"{where} must be one of {list(METHODS)}, got {value!r}")
    return value


def _scheduler(where: str, value: Any) -> str:
    ok = isinstance(value, str) and (
        value == "threads" or value.startswith(("threads:", "local:", "tcp://"))
    )
    if not ok:
        raise ValueError(
            f"{where} must be 'threads', 'threads:N', 'local:N' or "
            f"'tcp://host:port', got {value!r}"
        )
    return value


def parse_config(data: Mapping[str, Any], source: str = "<config>") -> TuneConfig:
    """Validate a configuration given as a mapping (the parsed TOML).

    Parameters
    ----------
    data : mapping
        Top-level keys of the module notes.
    source : str
        Name used in messages (the file's).

    Returns
    -------
    TuneConfig

    Raises
    ------
    ValueError
        ``"{source}: ..."`` naming the first problem: an unknown key, a missing required
        key, an empty scenario set, a start outside its bounds, seeds shared between the
        sets, a bad value.
    """
    data = _table(source, data)
    _unknown(source, data, _TOP)
    for k in ("controller", "variables", "train"):
        if k not in data:
            raise ValueError(f"{source}: {k!r} is required")
    if "held_out" in data and "split" in data:
        raise ValueError(f"{source}: give [held_out] or [split], not both")
    if "held_out" not in data and "split" not in data:
        raise ValueError(f"{source}: a held-out set is required: [held_out] or [split]")
    try:
        controller = data["controller"]
        if not isinstance(controller, str):
            raise ValueError(f"controller must be a registered name, got {controller!r}")
        variables = _variables("[variables]", data["variables"])
        train = _scenario_set("[train]", data["train"])
        if "split" in data:
            split = _table("[split]", data["split"])
            _unknown("[split]", split, _SPLIT)
            if "held_out_fraction" not in split:
                raise ValueError("[split]: 'held_out_fraction' is required")
            try:
                train, held_out = train.split(split["held_out_fraction"], split.get("seed", 0))
            except ValueError as exc:
                raise ValueError(f"[split]: {exc}") from None
        else:
            held_out = _scenario_set("[held_out]", data["held_out"])
        req = _table("[requirements]", data.get("requirements", {}))
        try:
            requirements = Requirements.from_dict(req)
        except ValueError as exc:
            raise ValueError(f"[requirements]: {exc}") from None
        fixed = dict(_table("[fixed_gains]", data.get("fixed_gains", {})))
        description = data.get("description", "")
        if not isinstance(description, str):
            raise ValueError(f"description must be a string, got {description!r}")
        cfg = TuneConfig(
            controller=controller,
            variables=variables,
            train=train,
            held_out=held_out,
            requirements=requirements,
            fixed_gains=fixed,
            method=_method("method", data.get("method", "racing")),
            budget=_int("budget", data.get("budget", 200), 1),
            seed=_int("seed", data.get("seed", 0), 0),
            scheduler=_scheduler("scheduler", data.get("scheduler", "threads")),
            log_every=_int("log_every", data.get("log_every", 100), 1),
            description=description,
            source=source,
        )
        cfg.to_problem()  # controller, gain names, shared seeds, fixed gains
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    return cfg


def load_config(path: str | os.PathLike[str]) -> TuneConfig:
    """Read and validate a TOML tuning configuration (module notes).

    Parameters
    ----------
    path : path-like
        The ``.toml`` file.

    Returns
    -------
    TuneConfig

    Raises
    ------
    ValueError
        Unreadable file, TOML syntax error, or an invalid configuration (see
        :func:`parse_config`), naming the file and the problem.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read config {str(p)!r}: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p.name}: not valid TOML: {exc}") from None
    return parse_config(data, p.name)
