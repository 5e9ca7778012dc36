"""Scenarios: everything a simulated run takes except the gains, and sets of them.

A :class:`Scenario` fixes the path, the human (preset, parameter overrides, noise seed),
the sensing, the reference mode, the duration and the robot parameters of one run; a
tuner evaluates each candidate gain vector on every scenario of a :class:`ScenarioSet`.
Scenarios are plain data (JSON/TOML-safe through :meth:`Scenario.to_dict`), so they can
be sent to worker processes and written into configuration files.

Sensing is a preset of :data:`~cobot_design.simulation.settings.SENSING_PRESETS` (the one
registry of sensing presets, :class:`~cobot_design.simulation.settings.SensingSettings`
by name; ``"prototype"`` is 16384 counts/rev and velocity differences through a 30 Hz
first-order filter, ``"ideal"`` exact angles and velocities) or explicit numbers
``{"counts_per_rev": ..., "cutoff_hz": ...}`` (velocity differences); every scenario
runs the controller at ``T_s = 1 ms`` with a 10 ms first-order motor servo limited to
100 rad/s and 1e4 rad/s^2 (the experiments' presets,
:func:`cobot_design.experiments.setup.sensing_preset`; a test checks they agree).

Axes of :meth:`ScenarioSet.grid` and ranges of :meth:`ScenarioSet.sample` are named by

- a scenario field: ``path``, ``human``, ``seed``, ``sensing``, ``reference``, ``t_f``;
- ``resolution``: the encoder's counts per revolution (the filter stays the base's,
  30 Hz when the base is ideal);
- a human parameter (a scalar parameter of a registered model's law,
  :func:`~cobot_design.simulation.human.human_parameter_names`: for the built-in
  ``stiffness``, ``damping``, ``hand_damping``, ``push_force``, ``noise_std``,
  ``pace``), set in ``human_params``;
- a robot parameter symbol (:class:`~cobot_design.params.CobotParams` fields ``m1``,
  ``I2``, ``b1``, ``r_r``, ...), set in ``params`` (absolute SI values);
- any other name, if every value is a mapping of the above: such an axis sets several
  fields together, e.g. ``operator=[{"human": "leader", "reference": "time"},
  {"human": "pusher", "reference": "path"}]``.

Range spellings of :meth:`ScenarioSet.sample` (Python / TOML):

- ``(lo, hi)`` or ``{"uniform": [lo, hi]}``: uniform in ``[lo, hi]`` (integers for
  ``seed`` and ``resolution``, both ends included);
- ``[a, b, c]`` or ``{"choice": [a, b, c]}``: one of the values, equally likely (in TOML
  a two-number array is a choice: write ``{"uniform": [lo, hi]}`` for a range);
- ``("rel", tol)`` or ``{"rel": tol}``: the drawn scenario's value (Table 1 for robot
  parameters, the drawn human's for human parameters) times ``1 + u``, ``u`` uniform in
  ``[-tol, tol]``; e.g. ``{"m1": ("rel", 0.1)}`` is the mass of link 1 within +-10%.
  Fields (``path``, ``human``, ...) and mapping axes are applied before the parameters,
  so ``{"human": "all", "push_force": {"rel": 0.2}}`` varies each drawn model's own
  push (a leader's 0 N stays 0 N), while a ``uniform`` range of a human parameter sets
  it on every model drawn;
- ``path``: ``{"generate": {"families": [...], "seed": [lo, hi], "margin": m, "scale":
  x}}`` draws generated paths (:mod:`cobot_design.paths.generate`): a family equally
  likely among ``families`` (default every one of
  :data:`~cobot_design.paths.generate.FAMILIES`), a path seed uniform in ``[lo, hi]``
  (integers, both ends included; required), and the optional margin (m) and scale; the
  robot of the path is the scenario's (``links``). The scenario's path is then the
  spec, e.g. ``"generated:arc:17"``;
- ``human``: ``"all"`` draws among every model of
  :data:`~cobot_design.simulation.human.HUMANS` except ``"none"`` (which applies no
  force and never completes a path), equally likely.

A path is a preset (``"circle"``, ``"ellipse"``), a generated-path spec
``"generated:<family>:<seed>[:key=value...]"`` (canonicalised: options sorted, defaults
left out) or a waypoint file. Without ``t_f`` a generated path's run lasts
:func:`~cobot_design.paths.generate.traversal_duration` of the path and the scenario's
human (its length at the human's predicted speed, times 1.25).

Held-out sets. :meth:`ScenarioSet.split` holds out whole groups of scenarios by noise
seed, path or human model (``by``), and :func:`check_held_out` (used by the tuning
problem) refuses a held-out scenario that *coincides* with a training one: the same
path and human (model and parameters) with the same noise seed, where the seed of a
noise-free human (``noise_std = 0``, e.g. the plain ``"leader"``) does not count.
Other encoders, masses or durations on a path and operator seen in training do not
make a scenario held out.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._validate import unknown_keys
from ..params import ChainParams, CobotParams, example_chain
from ..paths.generate import (
    FAMILIES,
    generated_path,
    is_generated,
    make_spec,
    parse_spec,
    traversal_duration,
)
from ..paths.ik_chain import chain_workspace
from ..paths.presets import PAPER_DURATIONS, PAPER_EXPERIMENTS
from ..simulation.human import HUMANS, Human, HumanModel, get_human, human_parameter_names
from ..simulation.sensors import Sensors
from ..simulation.settings import PRESETS, SENSING_PRESETS, RunSettings, SensingSettings

__all__ = [
    "Scenario",
    "ScenarioSet",
    "SENSING_PRESETS",
    "T_S",
    "MOTOR_SPEED_LIMIT",
    "MOTOR_ACCEL_LIMIT",
    "PATH_INDEXED_SLACK",
    "ROBOT_PARAMS",
    "SPLIT_AXES",
    "coinciding",
    "check_held_out",
]


#: Controller sample period of every scenario, s (the presets').
T_S = PRESETS["prototype"].timing.T_s
#: Motor speed limit, rad/s, and acceleration limit, rad/s^2 (the servo is 10 ms).
MOTOR_SPEED_LIMIT = PRESETS["prototype"].motor.speed_limit
MOTOR_ACCEL_LIMIT = PRESETS["prototype"].motor.accel_limit
#: Duration of a path-indexed run relative to the path's nominal one when ``t_f`` is not
#: given: a human on its own pace needs slack to finish (as the reproduction's robustness
#: study, :data:`cobot_design.experiments.reproduce.PATH_INDEXED_SLACK`).
PATH_INDEXED_SLACK = 1.25
#: Robot parameter symbols a scenario may override (Table 1 names).
ROBOT_PARAMS = tuple(f.name for f in fields(CobotParams))
_FIELDS = (
    "name",
    "path",
    "human",
    "human_params",
    "seed",
    "sensing",
    "reference",
    "t_f",
    "params",
    "links",
)
_INT_KEYS = ("seed", "resolution")
_SENSING_KEYS = ("counts_per_rev", "cutoff_hz")  # an explicit sensing, as SensingSettings
#: Axes :meth:`ScenarioSet.split` can hold out by.
SPLIT_AXES = ("seed", "path", "human")
_GENERATE_KEYS = ("families", "seed", "margin", "scale")


class FrozenMap(Mapping):
    """A read-only, hashable, picklable mapping of names to values (sorted by name).

    Parameters
    ----------
    data : mapping, optional
        The entries.
    """

    __slots__ = ("_items",)

    def __init__(self, data: Mapping[str, Any] | None = None) -> None:
        self._items = tuple(sorted(dict(data or {}).items()))

    def __getitem__(self, key: str) -> Any:
        for k, v in self._items:
            if k == key:
                return v
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return (k for k, _ in self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(self._items)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def __repr__(self) -> str:
        return repr(dict(self._items))

    def __reduce__(self):
        return (FrozenMap, (dict(self._items),))


def _int(name: str, value: Any, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, int) and abs(value) > 2**63 - 1:  # float() overflowed: exit 1
        raise ValueError(f"{name} must be at most 2**63 - 1, got {value.bit_length()} bits")
    if not float(value).is_integer():
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return v


def _real(name: str, value: Any) -> float:
    from .._validate import real

    return real(name, value)


def _sensing(name: str, value: Any) -> str | FrozenMap:
    if isinstance(value, str):
        if value not in SENSING_PRESETS:
            raise ValueError(
                f"{name} must be one of {sorted(SENSING_PRESETS)} or "
                f"{{'counts_per_rev': int, 'cutoff_hz': float}}, got {value!r}"
            )
        return value
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a preset name or a mapping, got {value!r}")
    if "resolution" in value:  # the key of configurations written before the rename
        if "counts_per_rev" in value:
            raise ValueError(
                f"{name} gives both 'resolution' and 'counts_per_rev'; keep 'counts_per_rev'"
            )
        warnings.warn(
            f"{name}: 'resolution' is now 'counts_per_rev' (as in SensingSettings and "
            f"[sensing] of settings files); read as counts_per_rev = "
            f"{value['resolution']!r}",
            FutureWarning,
            stacklevel=2,
        )
        value = {("counts_per_rev" if k == "resolution" else k): v for k, v in value.items()}
    unknown = unknown_keys(value, _SENSING_KEYS)
    if unknown:
        raise ValueError(
            f"unknown key {unknown[0]!r} in {name} (value {value[unknown[0]]!r}); "
            f"allowed: {sorted(_SENSING_KEYS)}"
        )
    for k in _SENSING_KEYS:
        if k not in value:
            raise ValueError(f"{name} needs {k!r}, got {dict(value)!r}")
    res = _int(f"{name}.counts_per_rev", value["counts_per_rev"], minimum=1)
    cut = _real(f"{name}.cutoff_hz", value["cutoff_hz"])
    if cut <= 0:
        raise ValueError(f"{name}.cutoff_hz must be positive, got {value['cutoff_hz']!r}")
    return FrozenMap({"counts_per_rev": res, "cutoff_hz": cut})


@dataclass(frozen=True)
class Scenario:
    """Everything one simulated run takes except the controller gains (module notes).

    Parameters
    ----------
    name : str
        Label (non-empty), used in reports.
    path : str
        A preset (``"circle"``, ``"ellipse"``), a generated-path spec
        ``"generated:<family>:<seed>[:key=value...]"``
        (:mod:`cobot_design.paths.generate`, kept in canonical form) or a waypoint file.
    human : str
        A preset of :func:`~cobot_design.simulation.human.get_human`.
    human_params : mapping of str to float
        Overrides of that human's parameters (any of
        :func:`~cobot_design.simulation.human.human_parameter_names`; built-in:
        ``stiffness`` N/m, ``damping`` and ``hand_damping`` N s/m, ``push_force`` N,
        ``noise_std`` N, ``pace``).
    seed : int or None
        Seed of the human's force noise (``None``: the preset's, 0). Only matters when
        the human's ``noise_std > 0`` (module notes: held-out sets).
    sensing : str or mapping
        A sensing preset (:data:`SENSING_PRESETS`: ``"ideal"``, ``"prototype"``, ...) or
        ``{"counts_per_rev": counts/rev, "cutoff_hz": Hz}`` (``resolution``, the former
        name of ``counts_per_rev``, is read with a ``FutureWarning``).
    reference : {"time", "path"}
        Time-indexed (the paper's) or path-indexed joint reference.
    t_f : float or None
        Duration, s; by default the path's (30 s circle, 20 s ellipse), times
        :data:`PATH_INDEXED_SLACK` for a path-indexed reference; for a generated path
        :func:`~cobot_design.paths.generate.traversal_duration` of the path and human.
    params : mapping of str to float
        Robot parameter overrides by symbol name (:data:`ROBOT_PARAMS`), absolute SI
        values, on top of Table 1 (:class:`~cobot_design.params.CobotParams`).
    links : int
        Number of links N: 2 is the paper's cobot (Table 1 with ``params``); N > 2 is
        the example chain :func:`~cobot_design.params.example_chain` ``(N)`` (the
        paper's reach and build), which takes no ``params`` overrides (they are
        Table 1's symbols). Its joint reference resolves the redundancy by the run
        settings' default (``"nominal"``, :mod:`cobot_design.paths.ik_chain`).

    Raises
    ------
    ValueError
        Naming the field and value (unknown human, parameter, sensing key, bad value).

    Examples
    --------
    >>> s = Scenario("c", "circle", human="pusher", reference="path", params={"m1": 0.7})
    >>> s.duration
    37.5
    >>> Scenario.from_dict(s.to_dict()) == s
    True
    """

    name: str
    path: str
    human: str = "leader"
    human_params: Mapping[str, float] = field(default_factory=dict)
    seed: int | None = None
    sensing: str | Mapping[str, float] = "prototype"
    reference: Literal["time", "path"] = "time"
    t_f: float | None = None
    params: Mapping[str, float] = field(default_factory=dict)
    links: int = 2

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"scenario name must be a non-empty string, got {self.name!r}")
        where = f"scenario {self.name!r}"
        if not isinstance(self.path, (str, Path)):
            raise ValueError(f"{where}: path must be a preset name or a file, got {self.path!r}")
        set_(self, "path", str(self.path))
        if is_generated(self.path):
            try:  # the draw itself (numpy only, cached): a bad margin fails here
                set_(self, "path", generated_path(self.path).name)
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
        elif self.path not in PAPER_EXPERIMENTS and not Path(self.path).is_file():
            raise ValueError(
                f"{where}: path must be one of {sorted(PAPER_EXPERIMENTS)}, a generated-"
                f"path spec ('generated:<family>:<seed>') or an existing waypoint file, "
                f"got {self.path!r}"
            )
        if not isinstance(self.human, str) or self.human not in HUMANS:
            raise ValueError(
                f"{where}: unknown human {self.human!r}; choose one of {sorted(HUMANS)}"
            )
        if not isinstance(self.human_params, Mapping):
            raise ValueError(f"{where}: human_params must be a mapping, got {self.human_params!r}")
        unknown = unknown_keys(self.human_params, human_parameter_names())
        if unknown:
            raise ValueError(
                f"{where}: unknown human parameter {unknown[0]!r} (value "
                f"{self.human_params[unknown[0]]!r}); allowed: "
                f"{list(human_parameter_names())}"
            )
        hp = {k: _real(f"{where}: human_params.{k}", v) for k, v in self.human_params.items()}
        set_(self, "human_params", FrozenMap(hp))
        if self.seed is not None:
            set_(self, "seed", _int(f"{where}: seed", self.seed, minimum=0))
        set_(self, "sensing", _sensing(f"{where}: sensing", self.sensing))
        if self.reference not in ("time", "path"):
            raise ValueError(
                f"{where}: reference must be 'time' or 'path', got {self.reference!r}"
            )
        if self.t_f is not None:
            t_f = _real(f"{where}: t_f", self.t_f)
            if t_f <= 0:
                raise ValueError(f"{where}: t_f must be positive, got {self.t_f!r}")
            set_(self, "t_f", t_f)
        if not isinstance(self.params, Mapping):
            raise ValueError(f"{where}: params must be a mapping, got {self.params!r}")
        unknown = unknown_keys(self.params, ROBOT_PARAMS)
        if unknown:
            raise ValueError(
                f"{where}: unknown robot parameter {unknown[0]!r} (value "
                f"{self.params[unknown[0]]!r}); allowed: {list(ROBOT_PARAMS)}"
            )
        pp = {k: _real(f"{where}: params.{k}", v) for k, v in self.params.items()}
        set_(self, "params", FrozenMap(pp))
        set_(self, "links", _int(f"{where}: links", self.links, minimum=2))
        if self.links > 2 and pp:
            raise ValueError(
                f"{where}: params {sorted(pp)} override Table 1's 2-link robot; a chain "
                f"scenario (links = {self.links}, example_chain) takes none"
            )
        try:  # validate the values by building the objects
            self.make_human()
            robot = self.robot()
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        if is_generated(self.path):  # drawn for a workspace inside this robot's
            spec = parse_spec(self.path)
            (a_in, a_out), (b_in, b_out) = chain_workspace(spec.robot()), chain_workspace(robot)
            if a_in < b_in - 1e-12 or a_out > b_out + 1e-12:
                raise ValueError(
                    f"{where}: path {self.path!r} is drawn in the workspace {a_in:.4g} .. "
                    f"{a_out:.4g} m of a {spec.links}-link robot, not inside this "
                    f"robot's {b_in:.4g} .. {b_out:.4g} m (give the spec links={self.links})"
                )

    # -- what a run takes -------------------------------------------------------------
    @property
    def resolution(self) -> int | None:
        """Encoder resolution, counts per revolution (``None``: exact angles)."""
        return self._sensing_settings().counts_per_rev

    @property
    def duration(self) -> float:
        """The run's duration, s (``t_f``, or the path's nominal one; class notes)."""
        if self.t_f is not None:
            return self.t_f
        if is_generated(self.path):  # numpy only: no CasADi graph built for a number
            human = self.make_human()
            if not isinstance(human, Human):  # the prediction is the impedance law's
                raise ValueError(
                    f"scenario {self.name!r}: give t_f; a generated path's duration is "
                    f"predicted for the {Human.law!r} law only, not {human.law!r}"
                )
            return traversal_duration(generated_path(self.path), human)
        if self.path in PAPER_EXPERIMENTS:
            base = PAPER_DURATIONS[self.path]  # no CasADi graph built for a number
        else:
            base = 20.0  # a waypoint file's default traversal time (simulate.resolve_path)
        return base * (PATH_INDEXED_SLACK if self.reference == "path" else 1.0)

    def make_human(self) -> HumanModel:
        """The human model of the run (preset, overrides, noise seed).

        Returns
        -------
        HumanModel
        """
        extra = dict(self.human_params)
        if self.seed is not None:
            extra["seed"] = self.seed
        return get_human(self.human, **extra)

    def robot(self) -> CobotParams | ChainParams:
        """Robot parameters: Table 1 with :attr:`params` applied, or the example chain.

        Returns
        -------
        CobotParams or ChainParams
            ``example_chain(links)`` for ``links > 2``.
        """
        if self.links > 2:
            return example_chain(self.links)
        return CobotParams(**dict(self.params))

    def sensors(self) -> Sensors:
        """The sensor model of :attr:`sensing`.

        Returns
        -------
        Sensors
        """
        return self._sensing_settings().sensors()

    def _sensing_settings(self) -> SensingSettings:
        if isinstance(self.sensing, str):
            return SENSING_PRESETS[self.sensing]
        spec = self.sensing
        return SensingSettings(int(spec["counts_per_rev"]), "difference", float(spec["cutoff_hz"]))

    def run_settings(self) -> RunSettings:
        """The run settings of this scenario.

        The presets' timing and motor with the scenario's sensing, human, reference mode
        and duration.

        Returns
        -------
        RunSettings
            For :func:`~cobot_design.simulation.simulate` ``(settings=...)``.
        """
        return PRESETS["prototype"].with_(
            sensing=self._sensing_settings(),
            human=self.make_human(),
            reference=self.reference,
            t_f=self.duration,
        )

    def simulate_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`~cobot_design.simulation.simulate` for this run.

        Returns
        -------
        dict
            ``path``, ``human`` (a :class:`~cobot_design.simulation.human.HumanModel`),
            ``params``, ``sensors``, ``motor``,
            ``T_s``, ``reference``, ``t_f`` (those of :meth:`run_settings`). For
            :func:`~cobot_design.simulation.simulate_batch` pass the human as
            ``humans=kw.pop("human")``.
        """
        run = self.run_settings()
        return {
            "path": self.path,
            "human": run.human,
            "params": self.robot(),
            "sensors": run.sensing.sensors(),
            "motor": run.motor.motor(),
            "T_s": run.timing.T_s,
            "reference": run.reference.mode,
            "t_f": run.timing.t_f,
        }

    # -- plain data ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON/TOML-safe description (``None`` entries are left out, as TOML has none).

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {
            "name": self.name,
            "path": self.path,
            "human": self.human,
            "human_params": dict(self.human_params),
            "sensing": self.sensing if isinstance(self.sensing, str) else dict(self.sensing),
            "reference": self.reference,
            "params": dict(self.params),
        }
        if self.seed is not None:
            out["seed"] = self.seed
        if self.t_f is not None:
            out["t_f"] = self.t_f
        if self.links != 2:
            out["links"] = self.links
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """Build from :meth:`to_dict`'s form, validated.

        Parameters
        ----------
        data : mapping
            Keys among the fields; ``name`` and ``path`` are required.

        Returns
        -------
        Scenario

        Raises
        ------
        ValueError
            Unknown keys (naming them), missing ``name``/``path``, bad values.
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"a scenario must be a mapping, got {data!r}")
        unknown = unknown_keys(data, _FIELDS)
        if unknown:
            raise ValueError(
                f"unknown scenario key(s) {unknown} in {dict(data)!r}; allowed: {list(_FIELDS)}"
            )
        for k in ("name", "path"):
            if k not in data:
                raise ValueError(f"scenario needs {k!r}, got {dict(data)!r}")
        return cls(**dict(data))

    def with_(self, key: str, value: Any) -> Scenario:
        """A copy with one axis set (a field, ``resolution``, a human or robot parameter).

        Parameters
        ----------
        key : str
            An axis name (module notes).
        value : Any
            Its value; a mapping sets several axes at once.

        Returns
        -------
        Scenario
        """
        if isinstance(value, Mapping) and key not in ("sensing", "human_params", "params"):
            s = self
            for k, v in value.items():
                s = s.with_(k, v)
            return s
        if key == "name":
            return replace(self, name=str(value))
        if key in _FIELDS:
            return replace(self, **{key: value})
        if key == "resolution":
            # the filter stays the base's (the prototype's without one: exact sensing)
            cut = self._sensing_settings().cutoff_hz or SENSING_PRESETS["prototype"].cutoff_hz
            assert cut is not None  # the prototype preset has a filter
            return replace(self, sensing={"counts_per_rev": value, "cutoff_hz": cut})
        if key in human_parameter_names():
            return replace(self, human_params={**self.human_params, key: value})
        if key in ROBOT_PARAMS:
            return replace(self, params={**self.params, key: value})
        raise ValueError(
            f"unknown scenario axis {key!r} (value {value!r}); use a scenario field "
            f"{list(_FIELDS[1:])}, 'resolution', a human parameter "
            f"{list(human_parameter_names())} or a robot parameter {list(ROBOT_PARAMS)}"
        )

    def value_of(self, key: str) -> Any:
        """The current value of an axis (the preset's / Table 1's when not overridden).

        Parameters
        ----------
        key : str
            An axis name (module notes).

        Returns
        -------
        Any
        """
        if key in _FIELDS:
            return getattr(self, key)
        if key == "resolution":
            return self.resolution
        if key in human_parameter_names():
            return getattr(self.make_human(), key)
        if key in ROBOT_PARAMS:
            robot = self.robot()
            if not isinstance(robot, CobotParams):
                raise ValueError(
                    f"robot parameter {key!r} is Table 1's; scenario "
                    f"{self.name!r} is a chain of {self.links} links"
                )
            return getattr(robot, key)
        raise ValueError(f"unknown scenario axis {key!r}")


def _label(value: Any) -> str:
    if isinstance(value, Mapping):
        return ",".join(f"{k}={_label(v)}" for k, v in value.items())
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _parse_generate(data: Any) -> dict[str, Any]:
    """Validate ``{"families": [...], "seed": [lo, hi], "margin": m, "scale": x}``."""
    where = "range of 'path': generate"
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} must be a mapping with 'seed' = [lo, hi], got {data!r}")
    unknown = unknown_keys(data, _GENERATE_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: unknown key {unknown[0]!r} (value {data[unknown[0]]!r}); "
            f"allowed: {list(_GENERATE_KEYS)}"
        )
    fams = data.get("families", list(FAMILIES))
    if isinstance(fams, str) or not isinstance(fams, (list, tuple)) or not fams:
        raise ValueError(f"{where}.families must be a non-empty list, got {fams!r}")
    for f in fams:
        if f not in FAMILIES:
            raise ValueError(
                f"{where}.families: unknown family {f!r}; choose among {list(FAMILIES)}"
            )
    if "seed" not in data:
        raise ValueError(f"{where} needs 'seed' = [lo, hi] (the path seeds drawn)")
    seeds = data["seed"]
    if not isinstance(seeds, (list, tuple)) or len(seeds) != 2:
        raise ValueError(f"{where}.seed must be [lo, hi], got {seeds!r}")
    lo, hi = (_int(f"{where}.seed", v, minimum=0) for v in seeds)
    if lo > hi:
        raise ValueError(f"{where}.seed must have lo <= hi, got {list(seeds)!r}")
    out: dict[str, Any] = {"families": list(fams), "seed": (lo, hi)}
    for k in ("margin", "scale"):
        if k in data:
            out[k] = _real(f"{where}.{k}", data[k])
    make_spec(out["families"][0], lo, **{k: out[k] for k in ("margin", "scale") if k in out})
    return out


def _parse_range(key: str, spec: Any) -> tuple[str, Any]:
    """Normalise a range spelling (module notes) to ("uniform"|"choice"|"rel"|"generate", data)."""
    if key == "path" and isinstance(spec, Mapping) and set(spec) == {"generate"}:
        return "generate", _parse_generate(spec["generate"])
    if key == "human" and spec == "all":
        return "choice", sorted(h for h in HUMANS if h != "none")
    if isinstance(spec, Mapping):
        if len(spec) != 1 or next(iter(spec)) not in ("uniform", "choice", "rel"):
            raise ValueError(
                f"range of {key!r} must be {{'uniform': [lo, hi]}}, "
                f"{{'choice': [...]}} or {{'rel': tol}}, got {dict(spec)!r}"
            )
        kind, data = next(iter(spec.items()))
    elif isinstance(spec, tuple) and len(spec) == 2 and spec[0] == "rel":
        kind, data = "rel", spec[1]
    elif isinstance(spec, list) and len(spec) == 2 and spec[0] == "rel":
        kind, data = "rel", spec[1]
    elif isinstance(spec, tuple):
        kind, data = "uniform", spec
    elif isinstance(spec, list):
        kind, data = "choice", spec
    else:
        raise ValueError(
            f"range of {key!r} must be (lo, hi), a list of choices or ('rel', tol), got {spec!r}"
            + (" (or {'generate': {...}} for a path)" if key == "path" else "")
            + (" (or 'all' for a human)" if key == "human" else "")
        )
    if kind == "uniform":
        if not isinstance(data, (list, tuple)) or len(data) != 2:
            raise ValueError(f"uniform range of {key!r} must be [lo, hi], got {data!r}")
        lo, hi = (_real(f"range of {key!r}", v) for v in data)
        if not lo <= hi:
            raise ValueError(f"range of {key!r} must have lo <= hi, got {list(data)!r}")
        if key in _INT_KEYS:
            lo, hi = _int(f"range of {key!r}", lo), _int(f"range of {key!r}", hi)
        return kind, (lo, hi)
    if kind == "choice":
        if not isinstance(data, (list, tuple)) or not data:
            raise ValueError(f"choices of {key!r} must be a non-empty list, got {data!r}")
        return kind, list(data)
    tol = _real(f"relative tolerance of {key!r}", data)
    if not 0 <= tol < 1:
        raise ValueError(f"relative tolerance of {key!r} must lie in [0, 1), got {data!r}")
    if key not in human_parameter_names() and key not in ROBOT_PARAMS and key != "t_f":
        raise ValueError(f"a relative range needs a numeric parameter, not {key!r}")
    return kind, tol


class ScenarioSet(Sequence):
    """An immutable sequence of :class:`Scenario` (unique names).

    Parameters
    ----------
    scenarios : iterable of Scenario
        The scenarios, in order.

    Raises
    ------
    ValueError
        Not scenarios, or two with the same name.
    """

    def __init__(self, scenarios: Iterable[Scenario] = ()) -> None:
        items = tuple(scenarios)
        for i, s in enumerate(items):
            if not isinstance(s, Scenario):
                raise ValueError(f"scenarios[{i}] must be a Scenario, got {s!r}")
        names = [s.name for s in items]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"scenario names must be unique; repeated: {dup}")
        self._items = items

    def __getitem__(self, i):
        if isinstance(i, slice):
            return ScenarioSet(self._items[i])
        return self._items[i]

    def __len__(self) -> int:
        return len(self._items)

    def __add__(self, other: ScenarioSet) -> ScenarioSet:
        return ScenarioSet((*self._items, *tuple(other)))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ScenarioSet) and self._items == other._items

    def __hash__(self) -> int:
        return hash(self._items)

    def __repr__(self) -> str:
        return f"ScenarioSet({len(self)} scenarios)"

    @property
    def seeds(self) -> set[int | None]:
        """The noise seeds used (``None`` for scenarios without one)."""
        return {s.seed for s in self._items}

    @property
    def links(self) -> set[int]:
        """The numbers of links of the scenarios' robots."""
        return {s.links for s in self._items}

    @classmethod
    def grid(cls, base: Scenario, **axes: Sequence[Any]) -> ScenarioSet:
        """The cartesian product of axes applied to ``base`` (axis names: module notes).

        Parameters
        ----------
        base : Scenario
            Values of every field not on an axis; its name prefixes the names.
        **axes : sequence
            Values per axis, e.g. ``path=["circle", "ellipse"], seed=range(4),
            resolution=[16384, 4096], m1=[0.6, 0.72]``.

        Returns
        -------
        ScenarioSet
            Named ``"{base.name}[axis=value,...]"``, the last axis varying fastest.

        Examples
        --------
        >>> s = ScenarioSet.grid(Scenario("g", "circle"), path=["circle", "ellipse"],
        ...                      seed=[0, 1])
        >>> len(s), s[1].name
        (4, 'g[path=circle,seed=1]')
        """
        if not isinstance(base, Scenario):
            raise ValueError(f"base must be a Scenario, got {base!r}")
        keys = list(axes)
        values = []
        for k in keys:
            v = axes[k]
            if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, (Sequence, range)):
                raise ValueError(f"grid axis {k!r} must be a list of values, got {v!r}")
            if len(v) == 0:
                raise ValueError(f"grid axis {k!r} is empty")
            values.append(list(v))
        out = []
        for combo in itertools.product(*values):
            s = base
            for k, v in zip(keys, combo, strict=True):
                s = s.with_(k, v)
            label = ",".join(f"{k}={_label(v)}" for k, v in zip(keys, combo, strict=True))
            out.append(replace(s, name=f"{base.name}[{label}]" if keys else base.name))
        return cls(out)

    @classmethod
    def sample(cls, base: Scenario, ranges: Mapping[str, Any], n: int, seed: int) -> ScenarioSet:
        """``n`` scenarios drawn at random from ``ranges`` around ``base`` (module notes).

        Parameters
        ----------
        base : Scenario
            Values of every field without a range.
        ranges : mapping
            Range per axis: ``(lo, hi)``, a list of choices, ``("rel", tol)``, or the
            mapping forms ``{"uniform": [lo, hi]}``, ``{"choice": [...]}``,
            ``{"rel": tol}``.
        n : int
            Number of scenarios (>= 1).
        seed : int
            Seed of the draw (``numpy.random.default_rng``): the same seed, the same set.

        Returns
        -------
        ScenarioSet
            Named ``"{base.name}#{i}"``.

        Examples
        --------
        >>> s = ScenarioSet.sample(Scenario("r", "circle"),
        ...                        {"seed": (0, 99), "m1": ("rel", 0.1)}, n=3, seed=1)
        >>> s == ScenarioSet.sample(Scenario("r", "circle"),
        ...                         {"seed": (0, 99), "m1": ("rel", 0.1)}, n=3, seed=1)
        True
        """
        if not isinstance(base, Scenario):
            raise ValueError(f"base must be a Scenario, got {base!r}")
        n = _int("n", n, minimum=1)
        seed = _int("seed", seed, minimum=0)
        if not isinstance(ranges, Mapping):
            raise ValueError(f"ranges must be a mapping of axis to range, got {ranges!r}")
        parsed = {k: _parse_range(k, ranges[k]) for k in sorted(ranges)}
        for k in parsed:  # unknown axes fail before drawing
            if k not in _FIELDS[1:] and k not in (
                "resolution",
                *human_parameter_names(),
                *ROBOT_PARAMS,
            ):
                if not (
                    parsed[k][0] == "choice" and all(isinstance(v, Mapping) for v in parsed[k][1])
                ):
                    base.with_(k, None)  # raises the "unknown axis" error
        rng = np.random.default_rng(seed)
        numeric = (*human_parameter_names(), *ROBOT_PARAMS, "resolution", "t_f")
        out = []
        for i in range(n):
            drawn: dict[str, tuple[str, Any]] = {}
            for k, (kind, data) in parsed.items():  # draws in key order (reproducible)
                if kind == "choice":
                    drawn[k] = ("set", data[int(rng.integers(len(data)))])
                elif kind == "uniform":
                    lo, hi = data
                    v = (
                        int(rng.integers(lo, hi + 1))
                        if k in _INT_KEYS
                        else float(rng.uniform(lo, hi))
                    )
                    drawn[k] = ("set", v)
                elif kind == "generate":
                    fam = data["families"][int(rng.integers(len(data["families"])))]
                    lo, hi = data["seed"]
                    opts = {o: data[o] for o in ("margin", "scale") if o in data}
                    spec = make_spec(fam, int(rng.integers(lo, hi + 1)), links=base.links, **opts)
                    drawn[k] = ("set", spec)
                else:
                    drawn[k] = ("rel", 1.0 + float(rng.uniform(-data, data)))
            s = base
            # fields and mapping axes first, so a relative range scales the drawn human's
            # (or robot's) own value
            for k in sorted(drawn, key=lambda k: k in numeric):
                how, v = drawn[k]
                s = s.with_(k, float(s.value_of(k)) * v if how == "rel" else v)
            out.append(replace(s, name=f"{base.name}#{i}"))
        return cls(out)

    def split(
        self,
        held_out_fraction: float,
        seed: int,
        by: str | Sequence[str] = "seed",
    ) -> tuple[ScenarioSet, ScenarioSet]:
        """Split into training and held-out sets that share no value of the ``by`` axes.

        For each axis of ``by`` (:data:`SPLIT_AXES`: ``"seed"``, the noise seed, ``None``
        one group; ``"path"``; ``"human"``, the model's name), the scenarios are grouped
        by its value and whole groups, in an order shuffled with ``seed``, are held out
        until they hold at least ``held_out_fraction`` of the scenarios, leaving at least
        one group for training. With one axis every scenario lands in one of the sets.
        With several, a scenario is held out if *each* of its values is held out and
        trains if each trains; one that mixes (a held-out path with a training human)
        is in neither, so that the held-out runs are new in every named respect.

        Parameters
        ----------
        held_out_fraction : float
            In (0, 1), per axis.
        seed : int
            Seed of the shuffle.
        by : str or sequence of str
            The axes held out by, default ``"seed"``.

        Returns
        -------
        (ScenarioSet, ScenarioSet)
            Training and held-out, each in this set's order.

        Raises
        ------
        ValueError
            Fraction out of range, an unknown axis, fewer than two distinct values of an
            axis, or (several axes) no scenario left in one of the sets.

        Examples
        --------
        >>> base = Scenario("g", "circle", human="noisy-leader")
        >>> full = ScenarioSet.grid(base, path=["circle", "ellipse", "generated:arc:1"],
        ...                         human=["noisy-leader", "noisy-pusher"], seed=[0, 1])
        >>> train, held = full.split(0.3, seed=0, by=["path", "human"])
        >>> {s.path for s in train} & {s.path for s in held}, len(train) + len(held) < 12
        (set(), True)
        """
        f = _real("held_out_fraction", held_out_fraction)
        if not 0 < f < 1:
            raise ValueError(f"held_out_fraction must lie in (0, 1), got {held_out_fraction!r}")
        seed = _int("seed", seed, minimum=0)
        axes = [by] if isinstance(by, str) else list(by)
        if not axes or len(set(axes)) != len(axes):
            raise ValueError(
                f"split 'by' must name distinct axes of {list(SPLIT_AXES)}, got {by!r}"
            )
        for a in axes:
            if a not in SPLIT_AXES:
                raise ValueError(
                    f"split 'by' axis {a!r} is unknown; choose among {list(SPLIT_AXES)}"
                )
        rng = np.random.default_rng(seed)
        target = math.ceil(f * len(self._items))
        held_per_axis = []
        for a in axes:
            groups: dict[Any, list[int]] = {}
            for i, s in enumerate(self._items):
                groups.setdefault(getattr(s, a), []).append(i)
            if len(groups) < 2:
                what = "noise seeds" if a == "seed" else f"{a}s"
                raise ValueError(
                    f"split needs scenarios with at least 2 distinct {what}, got "
                    f"{sorted(groups, key=str)}"
                )
            keys = sorted(groups, key=lambda k: (k is None, str(k) if a != "seed" else k or 0))
            order = rng.permutation(len(keys))
            held: set[int] = set()
            for j in order[:-1]:  # the last group always trains
                if len(held) >= target:
                    break
                held.update(groups[keys[int(j)]])
            held_per_axis.append(held)
        idx = range(len(self._items))
        test_i = {i for i in idx if all(i in h for h in held_per_axis)}
        train_i = {i for i in idx if all(i not in h for h in held_per_axis)}
        if not test_i or not train_i:
            raise ValueError(
                f"split by {axes}: no scenario is new in every axis for the "
                f"{'held-out' if not test_i else 'training'} set; vary the axes jointly "
                f"(a grid) or hold out by fewer axes"
            )
        train = ScenarioSet(s for i, s in enumerate(self._items) if i in train_i)
        test = ScenarioSet(s for i, s in enumerate(self._items) if i in test_i)
        for a in axes:
            assert not ({getattr(s, a) for s in train} & {getattr(s, a) for s in test}), a
        return train, test

    def to_list(self) -> list[dict[str, Any]]:
        """The scenarios as plain dicts (:meth:`Scenario.to_dict`).

        Returns
        -------
        list of dict
        """
        return [s.to_dict() for s in self._items]

    @classmethod
    def from_list(cls, data: Sequence[Mapping[str, Any]]) -> ScenarioSet:
        """Build from :meth:`to_list`'s form (validated).

        Parameters
        ----------
        data : sequence of mapping

        Returns
        -------
        ScenarioSet
        """
        if isinstance(data, (str, bytes, Mapping)) or not isinstance(data, Sequence):
            raise ValueError(f"a scenario set must be a list of scenarios, got {data!r}")
        return cls(Scenario.from_dict(d) for d in data)


def _run_key(s: Scenario) -> tuple:
    """What makes a held-out scenario new (module notes: held-out sets).

    The path, the human model with its parameters, and the noise seed of a noisy human:
    sensing, reference mode, duration and robot tolerances do not make a path and an
    operator the tuner trained on unseen.
    """
    noisy = s.make_human().noise_std > 0
    return (
        s.path,
        s.human,
        repr(sorted(s.human_params.items())),
        (s.seed or 0) if noisy else None,
    )


def coinciding(train: Iterable[Scenario], held_out: Iterable[Scenario]) -> list[tuple]:
    """Pairs of a held-out and a training scenario that are not held out from each other.

    The same path and human (model and parameters) with the same noise seed (``None``
    counts as 0), where a noise-free human's (``noise_std = 0``) seed does not count:
    whatever their sensing, reference mode, duration or robot parameters, such a pair
    tests a path and an operator the tuner trained on.

    Parameters
    ----------
    train, held_out : iterable of Scenario

    Returns
    -------
    list of (Scenario, Scenario)
        ``(held_out_scenario, training_scenario)``, in the held-out set's order.
    """
    seen: dict[tuple, Scenario] = {}
    for s in train:
        seen.setdefault(_run_key(s), s)
    return [(h, seen[k]) for h in held_out if (k := _run_key(h)) in seen]


def check_held_out(
    train: Iterable[Scenario],
    held_out: Iterable[Scenario],
    names: tuple[str, str] = ("training", "held-out"),
) -> None:
    """Refuse a held-out scenario that coincides with a training one (:func:`coinciding`).

    Parameters
    ----------
    train, held_out : iterable of Scenario
        The set used first (for a search or a choice) and the set held out from it.
    names : (str, str)
        What the two sets are called in the message.

    Raises
    ------
    ValueError
        Naming the first held-out scenario, the one it repeats, and why.
    """
    pairs = coinciding(train, held_out)
    if not pairs:
        return
    first, second = names
    h, t = pairs[0]
    more = f" ({len(pairs) - 1} more)" if len(pairs) > 1 else ""
    if h.make_human().noise_std > 0:
        why = (
            f"{first} and {second} scenarios share noise seed(s) [{h.seed or 0}] on the "
            f"same path and human: {second} {h.name!r} coincides with {first} {t.name!r}"
        )
    else:
        why = (
            f"{second} scenario {h.name!r} coincides with {first} scenario {t.name!r}: "
            f"human {h.human!r} is noise-free, so its seeds ({h.seed}, {t.seed}) do not "
            f"make the runs differ"
        )
    raise ValueError(
        f"{why} (path {h.path!r}, human {h.human!r}){more}; hold out other paths, "
        f"humans or noise seeds (ScenarioSet.split(..., by=...))"
    )
