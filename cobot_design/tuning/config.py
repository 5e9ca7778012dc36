"""Tuning configuration files (TOML) for ``cobot-design tune``.

A configuration names the controller (and the structures compared with it), its design
variables, the training, validation and test scenario sets, the requirements and the
search settings; :func:`load_config` reads and
validates one (every unknown key, empty set, bound not containing its start is an error
naming it), :meth:`TuneConfig.to_problem` gives the
:class:`~cobot_design.tuning.problem.TuningProblem`. The example shipped with the
toolbox, ``example_tune.toml`` beside this module (:data:`EXAMPLE_CONFIG`,
``cobot-design tune --print-example``), documents every key in comments.

Top-level keys (``controller``, ``variables`` and ``train`` are required)::

    controller = "velocity-ratio"     # a registered controller (the start design's)
    structures = ["velocity-ratio", "velocity-ratio-no-omega"]
                                      # controllers with the same gains, each tuned on an
                                      # equal share of the budget and chosen among on the
                                      # validation set (default: [controller])
    description = "..."               # free text, recorded only
    method = "racing"                 # default of --method: a registered method (racing,
                                      #   gradient, cma, coordinate, ...)
    budget = 200                      # default of --budget: design-vector evaluations
    seed = 0                          # seed of the search (CMA-ES sampling)
    scheduler = "threads"             # default of --scheduler: threads[:N] | local:N (a
                                      #   file cannot name a tcp:// scheduler: connecting
                                      #   runs its code; --scheduler can)
    robot = "myrobot.toml"            # a parameter file (cobot_design.params, 2 links),
                                      #   relative to this file's folder: every scenario's
                                      #   robot, under the sets' own params overrides
    [base]                            # scenario fields shared by every set (below), under
                                      #   each set's base (params, human_params merged)
    log_every = 100                   # log decimation of the runs (metrics use every sample)
    [fixed_gains]                     # gains that are not tuned: {name = value}
    [variables.K11]                   # one table per design variable, in vector order:
    lower = 1e-3                      #   bounds and start, SI units of the gain
    upper = 20.0
    start = 0.0752
    scale = "log"                     #   "log" (default) or "linear"
    kind = "gain"                     #   "gain" (default) or "param" (a robot parameter)
    [train]                           # scenario sets (below): searched on,
    [validation]                      #   chosen among candidates on (optional: without
                                      #   it the choice is made on [train], said so),
    [test]                            #   reported only; [held_out] is its old name
    [split]                           # or: test_fraction (old name held_out_fraction),
                                      #   validation_fraction (of what the test split
                                      #   leaves), seed, by (seed, path, human): split
                                      #   [train] instead
    [requirements]                    # fields of Requirements (weights, aggregate, ...)

A waypoint file named anywhere in a configuration file (``path = "my_path.csv"``) is
read relative to that file's folder. The checkpoint's digest covers every such file's
content, so an edited file is a new problem for ``--resume``.

A scenario set table (``[train]``, ``[validation]``, ``[test]``) builds its scenarios from

- ``base``: the fields of a :class:`~cobot_design.tuning.scenarios.Scenario` (``path``,
  ``human``, ``human_params``, ``seed``, ``sensing``, ``reference``, ``t_f``,
  ``params``, ``links``; ``name`` defaults to the table's name);
- ``grid``: axes of :meth:`ScenarioSet.grid` (``{axis = [values]}``), their product;
- ``ranges`` with ``n`` and ``seed``: ``n`` scenarios drawn by
  :meth:`ScenarioSet.sample` around each grid point (around ``base`` without a grid;
  draw seed ``seed + k`` at the ``k``-th grid point);
- ``scenarios``: explicit scenarios (an array of tables), appended.

With none of ``grid``, ``ranges`` and ``scenarios`` the set is ``base`` alone. Generated
paths are drawn by a ``path`` range (:mod:`~cobot_design.tuning.scenarios`), e.g.
``[train.ranges.path.generate]`` with ``families = ["loop", "segment"]`` and
``seed = [0, 999]``. ``[split]`` takes ``by``: ``"seed"`` (default), ``"path"``,
``"human"`` or a list of them (:meth:`ScenarioSet.split`).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .._io import read_toml_file
from .._validate import unknown_keys
from ..paths.registry import is_path_name, path_fingerprint
from ..simulation.vocabulary import read_renamed
from .method_registry import METHODS, get_method
from .problem import TuningProblem
from .requirements import Requirements
from .scenarios import Scenario, ScenarioSet
from .variables import DesignVariable

__all__ = ["TuneConfig", "load_config", "parse_config", "EXAMPLE_CONFIG", "METHODS"]

#: The example configuration shipped with the toolbox (the paper's robot).
EXAMPLE_CONFIG = Path(__file__).with_name("example_tune.toml")
#: Most scenarios one set of a configuration may hold (grid points x n, plus listed ones).
MAX_SCENARIOS = 20_000
#: Largest tuning config read, bytes (a config is a few KB; the reader refuses FIFOs and
#: devices, and files larger than this, before parsing).
MAX_CONFIG_BYTES = 1 << 20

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
    "validation",
    "test",
    "held_out",
    "split",
    "requirements",
    "structures",
    "robot",
    "base",
)
_SET = ("base", "grid", "ranges", "n", "seed", "scenarios")
_SPLIT = ("test_fraction", "held_out_fraction", "validation_fraction", "seed", "by")
_VAR = ("lower", "upper", "start", "scale", "kind")


def _unknown(where: str, data: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    unknown = unknown_keys(data, allowed, order="given")
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {list(allowed)}")


def _table(where: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a table, got {value!r}")
    return value


#: Largest integer a configuration may give (seeds, counts, budgets): a 400-digit seed
#: reached the random generator and ended in an OverflowError (exit 1).
MAX_CONFIG_INT = 2**63 - 1


def _int(where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{where} must be an integer >= {minimum}, got {value!r}")
    if value > MAX_CONFIG_INT:
        raise ValueError(f"{where} must be at most 2**63 - 1, got {value.bit_length()} bits")
    return value


_MERGED = ("params", "human_params")  # base entries merged key by key, the set's winning


def _merged_base(shared: Mapping[str, Any], own: Mapping[str, Any]) -> dict[str, Any]:
    """A set's ``base`` over the top-level ``[base]`` (and the robot file's params)."""
    out = {**shared, **own}
    for k in _MERGED:
        if k in shared or k in own:
            out[k] = {**dict(shared.get(k) or {}), **dict(own.get(k) or {})}
    return out


def _resolve_paths(obj: Any, root: Path | None) -> Any:
    """Every waypoint file named under a ``path`` key, relative to ``root``."""
    if root is None:
        return obj

    def one(v: Any) -> Any:
        if isinstance(v, str):
            if is_path_name(v) or os.path.isabs(v):
                return v
            return str(root / v)
        if isinstance(v, list):
            return [one(x) for x in v]
        return _resolve_paths(v, root) if isinstance(v, Mapping) else v

    if isinstance(obj, Mapping):
        return {k: (one(v) if k == "path" else _resolve_paths(v, root)) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_resolve_paths(x, root) for x in obj]
    return obj


def _scenario_set(
    where: str,
    spec: Any,
    shared: Mapping[str, Any] | None = None,
    root: Path | None = None,
) -> ScenarioSet:
    """Build one scenario set table (module notes) over the shared base."""
    spec = _resolve_paths(_table(where, spec), root)
    _unknown(where, spec, _SET)
    name = where.strip("[]").split(".")[-1]
    base_d = _merged_base(shared or {}, _table(f"{where}.base", spec.get("base", {})))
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
    grid = dict(_table(f"{where}.grid", spec["grid"])) if has_grid else {}
    size = 1  # checked before anything is built: n = 10**9 never finished loading
    for v in grid.values():
        size *= len(v) if isinstance(v, list) and v else 1
    if has_ranges:
        size *= _int(f"{where}.n", spec["n"], 1)
    size += len(spec.get("scenarios") or []) if isinstance(spec.get("scenarios"), list) else 0
    if size > MAX_SCENARIOS:
        raise ValueError(
            f"{where}: {size} scenarios (grid points x n) is more than {MAX_SCENARIOS}; "
            f"a tuning set that large would not finish loading, let alone tuning"
        )
    try:
        points = ScenarioSet.grid(base, **grid) if has_grid else ScenarioSet([base])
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
        Registered controller name: the structure of the start design.
    variables : tuple of DesignVariable
        Design variables, in vector order.
    train : ScenarioSet
        Scenarios tuned on (non-empty).
    held_out : ScenarioSet
        The test set (``[test]``, old name ``[held_out]``): reported only (non-empty), no
        noise seed shared with ``train`` or ``validation``; also :attr:`test`.
    requirements : Requirements
    fixed_gains : dict of str to float
        Gains that are not design variables.
    method : str
        Default method, a name of
        :data:`~cobot_design.tuning.method_registry.METHODS`.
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
    validation : ScenarioSet
        Scenarios the candidate designs and structures are chosen on (may be empty: then
        the choice is made on ``train``, and the run says so).
    structures : tuple of str
        Controllers with the gain names of ``controller`` (``controller`` among them),
        each tuned and compared on ``validation``; empty means ``(controller,)``.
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
    validation: ScenarioSet = field(default_factory=ScenarioSet)
    structures: tuple[str, ...] = ()

    @property
    def test(self) -> ScenarioSet:
        """The test set (the field ``held_out``)."""
        return self.held_out

    @property
    def structure_names(self) -> tuple[str, ...]:
        """The structures compared: :attr:`structures`, or ``(controller,)``."""
        return tuple(self.structures) or (self.controller,)

    def structure_budgets(self) -> dict[str, int]:
        """The budget's share of each structure: equal shares, the remainder to the first.

        Returns
        -------
        dict of str to int
            Simulated runs per structure, summing to :attr:`budget`.
        """
        names = self.structure_names
        q, r = divmod(self.budget, len(names))
        return {s: q + (1 if i < r else 0) for i, s in enumerate(names)}

    def problems(self) -> dict[str, TuningProblem]:
        """The tuning problem of each structure (:meth:`to_problem`), in order.

        Returns
        -------
        dict of str to TuningProblem
        """
        return {s: self.to_problem(s) for s in self.structure_names}

    def to_problem(self, structure: str | None = None) -> TuningProblem:
        """The tuning problem of this configuration.

        Parameters
        ----------
        structure : str, optional
            One of :attr:`structure_names` (default ``controller``).

        Returns
        -------
        TuningProblem
        """
        if structure is None:
            structure = self.controller
        elif structure not in self.structure_names:
            raise ValueError(f"structure {structure!r} is not one of {list(self.structure_names)}")
        return TuningProblem(
            controller=structure,
            variables=self.variables,
            train=self.train,
            held_out=self.held_out,
            requirements=self.requirements,
            log_every=self.log_every,
            fixed_gains=self.fixed_gains,
            validation=self.validation,
        )

    def digest(self) -> str:
        """SHA-256 of what determines the run: problem, structures, method, seed, inputs.

        The inputs are the content of every waypoint file the scenarios read (an edited
        file is another problem), the curve of every path they name that is registered
        besides the paper's (:func:`~cobot_design.paths.registry.path_fingerprint`) and
        the package version.

        The problem holds its three scenario sets. The budget is left out, so that a
        resumed search may be given more evaluations.

        Returns
        -------
        str
            Hex digest.
        """
        from .._version import __version__

        inputs = {}  # the content of every waypoint file, not only its name
        for s in (*self.train, *self.validation, *self.held_out):
            if s.path in inputs:
                continue
            if is_path_name(s.path):  # a registered path's curve (None: fixed by its name)
                fingerprint = path_fingerprint(s.path)
                if fingerprint is not None:
                    inputs[s.path] = fingerprint
            elif Path(s.path).is_file():
                inputs[s.path] = hashlib.sha256(Path(s.path).read_bytes()).hexdigest()
        data = {
            "problem": self.to_problem().to_dict(),
            "structures": list(self.structure_names),
            "method": self.method,
            "seed": self.seed,
            "inputs": inputs,
            "version": __version__,
        }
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
    return get_method(value, where).name


def _scheduler(where: str, value: Any, from_file: bool = False) -> str:
    """A checked engine spec, the whole of it, naming ``where``.

    ``threads:0`` and ``local:99999`` were refused deep in the engine naming no option,
    or started processes until the machine stalled.
    """
    from .engines import MAX_WORKERS

    m = re.fullmatch(r"(threads|local):(\d+)", value) if isinstance(value, str) else None
    ok = isinstance(value, str) and (
        value == "threads"
        or m is not None
        or re.fullmatch(r"(tcp|tls)://[^\s:/]+:\d+", value) is not None
    )
    if not ok:
        raise ValueError(
            f"{where} must be 'threads', 'threads:N', 'local:N', 'tcp://host:port' or "
            f"'tls://host:port', got {value!r}"
        )
    if m is not None and not 1 <= int(m.group(2)) <= MAX_WORKERS:
        raise ValueError(f"{where} = {value!r}: the number of workers must be 1 to {MAX_WORKERS}")
    if from_file and value.startswith(("tcp://", "tls://")):
        raise ValueError(
            f"{where} = {value!r}: a configuration file cannot name a remote scheduler "
            f"(connecting to one runs the code it sends); give --scheduler on the "
            f"command line, or the engine in Python"
        )
    return value


def _robot_params(value: Any, root: Path | None) -> dict[str, float]:
    """The ``robot`` key: a parameter file (relative to the config's folder), by symbol."""
    from ..params import CobotParams, load_params

    if not isinstance(value, str) or not value:
        raise ValueError(f"robot must be the name of a parameter file, got {value!r}")
    path = Path(value) if root is None or os.path.isabs(value) else root / value
    try:
        robot = load_params(path)
    except ValueError as exc:
        raise ValueError(f"robot: {exc}") from None
    if not isinstance(robot, CobotParams):
        raise ValueError(
            f"robot {value!r} is a chain of {robot.n_links} links: tuning scenarios take "
            f"Table 1's 2-link symbols only (a chain runs as links = N, example_chain)"
        )
    return {k: float(v) for k, v in robot.symbol_values().items()}


def _structures(value: Any, controller: str) -> tuple[str, ...]:
    """The ``structures`` key: distinct registered names, ``controller`` among them."""
    if value is None:
        return ()
    if (
        not isinstance(value, list)
        or not value
        or not all(isinstance(v, str) for v in value)
        or len(set(value)) != len(value)
    ):
        raise ValueError(
            f"structures must be a non-empty list of distinct controller names, got {value!r}"
        )
    if controller not in value:
        raise ValueError(
            f"structures {value!r} must include the controller {controller!r} (the start "
            f"design's structure)"
        )
    return tuple(value)


def _split(spec: Any, train: ScenarioSet) -> tuple[ScenarioSet, ScenarioSet, ScenarioSet]:
    """The ``[split]`` table: training, validation (maybe empty) and test sets."""
    split = _table("[split]", spec)
    _unknown("[split]", split, _SPLIT)
    if "test_fraction" in split and "held_out_fraction" in split:
        raise ValueError("[split]: give 'test_fraction' or 'held_out_fraction' (its old name)")
    key = "test_fraction" if "test_fraction" in split else "held_out_fraction"
    if key not in split:
        raise ValueError("[split]: 'test_fraction' (old name 'held_out_fraction') is required")
    seed = split.get("seed", 0)
    by = split.get("by", "seed")
    try:
        train, test = train.split(split[key], seed, by)
        validation = ScenarioSet()
        if "validation_fraction" in split:
            train, validation = train.split(split["validation_fraction"], seed, by)
    except ValueError as exc:
        raise ValueError(f"[split]: {exc}") from None
    return train, validation, test


def parse_config(
    data: Mapping[str, Any], source: str = "<config>", root: str | os.PathLike[str] | None = None
) -> TuneConfig:
    """Validate a configuration given as a mapping (the parsed TOML).

    Parameters
    ----------
    data : mapping
        Top-level keys of the module notes.
    source : str
        Name used in messages (the file's).
    root : path-like, optional
        Folder that relative waypoint files and the ``robot`` file are read from (the
        configuration file's; default: the working directory). A configuration read
        from a file (``root`` given) cannot name a ``tcp://`` scheduler.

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
    _check_sets(source, data)
    if isinstance(data.get("requirements"), Mapping):  # old key names: warned, file named
        reqs = read_renamed(data["requirements"], f"{source} [requirements]")
        data = {**data, "requirements": reqs}
    try:
        controller = data["controller"]
        if not isinstance(controller, str):
            raise ValueError(f"controller must be a registered name, got {controller!r}")
        structures = _structures(data.get("structures"), controller)
        variables = _variables("[variables]", data["variables"])
        train, validation, held_out = _scenario_sets(data, root)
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
            scheduler=_scheduler(
                "scheduler", data.get("scheduler", "threads"), from_file=root is not None
            ),
            log_every=_int("log_every", data.get("log_every", 100), 1),
            description=description,
            source=source,
            validation=validation,
            structures=structures,
        )
        _check_structures(cfg)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    return cfg


def _check_sets(source: str, data: Mapping[str, Any]) -> None:
    """The required keys, and one test set: ``[test]`` (or ``[held_out]``) or ``[split]``."""
    for k in ("controller", "variables", "train"):
        if k not in data:
            raise ValueError(f"{source}: {k!r} is required")
    if "held_out" in data and "test" in data:
        raise ValueError(f"{source}: give [test] or [held_out] (its old name), not both")
    given = [f"[{k}]" for k in ("test", "held_out", "validation") if k in data]
    if given and "split" in data:
        raise ValueError(f"{source}: give {' and '.join(given)} or [split], not both")
    if not given and "split" not in data:
        raise ValueError(
            f"{source}: a test set is required: [test] (old name [held_out]) or [split]"
        )
    if "split" not in data and "validation" in data and len(given) == 1:
        raise ValueError(f"{source}: a test set is required: [test] (old name [held_out])")


def _scenario_sets(
    data: Mapping[str, Any], root: str | os.PathLike[str] | None
) -> tuple[ScenarioSet, ScenarioSet, ScenarioSet]:
    """The training, validation and test sets (``[base]`` and the robot under each)."""
    where = None if root is None else Path(root)
    shared = dict(_resolve_paths(_table("[base]", data.get("base", {})), where))
    if "robot" in data:  # the robot file's parameters under every set's own
        shared["params"] = {
            **_robot_params(data["robot"], where),
            **dict(shared.get("params") or {}),
        }
    train = _scenario_set("[train]", data["train"], shared, where)
    validation = ScenarioSet()
    if "split" in data:
        train, validation, held_out = _split(data["split"], train)
    else:
        key = "test" if "test" in data else "held_out"
        held_out = _scenario_set(f"[{key}]", data[key], shared, where)
        if "validation" in data:
            validation = _scenario_set("[validation]", data["validation"], shared, where)
    return train, validation, held_out


def _check_structures(cfg: TuneConfig) -> None:
    """Every structure builds a problem with the gains of the configuration's controller."""
    controller = cfg.controller
    gains = {controller: cfg.to_problem().gain_names}  # names, seeds, fixed gains
    for s in cfg.structure_names:
        try:
            gains[s] = cfg.to_problem(s).gain_names
        except ValueError as exc:
            raise ValueError(f"structures: {s!r}: {exc}") from None
    for s, names in gains.items():
        if names != gains[controller]:
            raise ValueError(
                f"structures: {s!r} has the gains {list(names)}, not those of "
                f"{controller!r} {list(gains[controller])}"
            )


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
    data = read_toml_file(p, "tuning config", MAX_CONFIG_BYTES)  # regular, small, shallow
    return parse_config(data, p.name, root=p.resolve().parent)
