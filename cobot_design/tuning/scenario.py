"""One scenario: everything a simulated run takes except the gains.

See the module notes of :mod:`~cobot_design.tuning.scenarios`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from .._validate import unknown_keys
from ..params import ChainParams, CobotParams, example_chain
from ..paths.durations import traversal_duration
from ..paths.generate import generated_path, is_generated, parse_spec
from ..paths.ik_chain import chain_workspace
from ..paths.registry import PATHS, path_duration, path_names
from ..simulation.human import HUMANS, Human, HumanModel, get_human, human_parameter_names
from ..simulation.sensors import Sensors
from ..simulation.settings import PRESETS, SENSING_PRESETS, RunSettings, SensingSettings
from ._scenario_values import (
    FIELDS,
    PATH_INDEXED_SLACK,
    ROBOT_PARAMS,
    FrozenMap,
    as_int,
    as_real,
    as_sensing,
)

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """Everything one simulated run takes except the controller gains (module notes).

    Parameters
    ----------
    name : str
        Label (non-empty), used in reports.
    path : str
        A registered path (:data:`~cobot_design.paths.PATHS`: the paper's ``"circle"``,
        ``"ellipse"`` and any added with :func:`~cobot_design.paths.register_path`), a
        generated-path spec ``"generated:<family>:<seed>[:key=value...]"``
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
        elif self.path not in PATHS and not Path(self.path).is_file():
            raise ValueError(
                f"{where}: path must be one of {list(path_names())}, a generated-"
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
        hp = {k: as_real(f"{where}: human_params.{k}", v) for k, v in self.human_params.items()}
        set_(self, "human_params", FrozenMap(hp))
        if self.seed is not None:
            set_(self, "seed", as_int(f"{where}: seed", self.seed, minimum=0))
        set_(self, "sensing", as_sensing(f"{where}: sensing", self.sensing))
        if self.reference not in ("time", "path"):
            raise ValueError(
                f"{where}: reference must be 'time' or 'path', got {self.reference!r}"
            )
        if self.t_f is not None:
            t_f = as_real(f"{where}: t_f", self.t_f)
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
        pp = {k: as_real(f"{where}: params.{k}", v) for k, v in self.params.items()}
        set_(self, "params", FrozenMap(pp))
        set_(self, "links", as_int(f"{where}: links", self.links, minimum=2))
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
            self._check_drawn_for(robot, where)

    def _check_drawn_for(self, robot: Any, where: str) -> None:
        """Refuse a generated path drawn for a workspace not inside ``robot``'s."""
        spec = parse_spec(self.path)
        (a_in, a_out), (b_in, b_out) = chain_workspace(spec.robot()), chain_workspace(robot)
        if a_in < b_in - 1e-12 or a_out > b_out + 1e-12:
            fix = (
                f"give the spec links={self.links}"
                if spec.links != self.links
                else "generated paths are drawn for that robot only: give this robot "
                "paths of its own (waypoint files or curves)"
            )
            drawn_for = "Table 1's" if spec.links == 2 else "example_chain's"
            raise ValueError(
                f"{where}: path {self.path!r} is drawn in the workspace {a_in:.4g} .. "
                f"{a_out:.4g} m of {drawn_for} {spec.links}-link robot, not inside this "
                f"robot's {b_in:.4g} .. {b_out:.4g} m ({fix})"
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
        if self.path in PATHS:  # the paper's known without building a CasADi graph
            base = path_duration(self.path)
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
        unknown = unknown_keys(data, FIELDS)
        if unknown:
            raise ValueError(
                f"unknown scenario key(s) {unknown} in {dict(data)!r}; allowed: {list(FIELDS)}"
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
        if key in FIELDS:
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
            f"{list(FIELDS[1:])}, 'resolution', a human parameter "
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
        if key in FIELDS:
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
