"""The settings of a run, in one frozen, validated object, and the named presets.

A run of :func:`~cobot_design.simulate` is a path, a controller, gains, a robot, an
initial state and its *settings*: everything else that fixes what the simulator
integrates and records. They are grouped in small frozen dataclasses,

- :class:`TimingSettings`: sample period ``T_s``, duration ``t_f``, RK4 ``substeps``;
- :class:`SensingSettings`: encoders and the velocity estimate (:class:`.Sensors`);
- :class:`MotorSettings`: the sun-gear servo and its limits (:class:`.Motor`);
- ``human``: the operator model, a :class:`.Human` (itself frozen and validated);
- :class:`ReferenceSettings`: reference indexing, elbow branch, boundary handling,
  choice of the initial pose;
- :class:`LimitSettings`: divergence speed and the end tolerance ``end_tol``
  (:mod:`.vocabulary`);
- :class:`LoggingSettings`: log decimation and the progress bar;

held by one :class:`RunSettings`, with the loop ``backend``. Each is checked when it is
made (a ``ValueError`` naming the field and the value), derived with
:meth:`RunSettings.with_` (the flat keyword names of :func:`~cobot_design.simulate`) or
:func:`dataclasses.replace`, written to TOML (:meth:`RunSettings.to_toml`,
:func:`save_settings`) and read back (:func:`load_settings`), equal after the round trip.

The named presets (:data:`PRESETS`, :func:`preset`) are defined here and only here; their
sensing is a named :class:`SensingSettings` of :data:`SENSING_PRESETS`, the one registry
of sensing presets (:func:`register_sensing` adds to it; tuning scenarios and the
experiments read it):

``"prototype"`` (:data:`DEFAULT_PRESET`: the default of every run)
    As ``"ideal"`` with 16384 counts/rev encoders and velocities by backward
    difference through a first-order 30 Hz low-pass filter (an assumption of this
    toolbox: the paper describes optical encoders on the links and velocities
    "computed via numerical processing", nothing more). :func:`~cobot_design.simulate`,
    the command line, the tuner's scenarios and the reproduction all start from it, so a
    run sees the sensing its default gains were tuned for. (A settings *file* lists its
    values against ``RunSettings()``, :meth:`RunSettings.from_dict`.)
``"ideal"``
    Exact angles and velocities, controller at 1 kHz, the default first-order 10 ms
    motor servo limited to 100 rad/s and 1e4 rad/s^2: ``RunSettings()`` (the dataclass
    defaults; ask for it by name, ``settings="ideal"``).

Every simulated result records the settings it ran with (``metadata["run_settings"]``,
:func:`settings_of` reads them back, also from a result saved before they were
recorded).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._io import atomic_write_text, parse_toml, read_text_file
from ._setting_groups import (
    LimitSettings,
    LoggingSettings,
    MotorSettings,
    ReferenceSettings,
    SensingSettings,
    TimingSettings,
    one_of,
)
from .human import HUMANS, Human, HumanModel, get_human, human_from_description
from .vocabulary import read_renamed

__all__ = [
    "TimingSettings",
    "SensingSettings",
    "MotorSettings",
    "ReferenceSettings",
    "LimitSettings",
    "LoggingSettings",
    "RunSettings",
    "PRESETS",
    "PRESET_NAMES",
    "DEFAULT_PRESET",
    "preset",
    "SENSING_PRESETS",
    "register_sensing",
    "get_sensing",
    "load_settings",
    "save_settings",
    "settings_of",
    "FLAT_NAMES",
]

#: Largest settings file read, bytes.
MAX_SETTINGS_BYTES = 1 << 16


#: Flat keyword names of :func:`~cobot_design.simulate` and where they live in a
#: :class:`RunSettings` (``(group, field)``; ``group`` ``None`` for a top-level field).
FLAT_NAMES: dict[str, tuple[str | None, str]] = {
    "T_s": ("timing", "T_s"),
    "t_f": ("timing", "t_f"),
    "substeps": ("timing", "substeps"),
    "sensors": ("sensing", ""),
    "motor": ("motor", ""),
    "human": ("human", ""),
    "reference": ("reference", "mode"),
    "elbow": ("reference", "elbow"),
    "through_boundary": ("reference", "through_boundary"),
    "start": ("reference", "start"),
    "redundancy": ("reference", "redundancy"),
    "max_joint_speed": ("limits", "max_joint_speed"),
    "end_tol": ("limits", "end_tol"),
    "log_every": ("logging", "log_every"),
    "progress": ("logging", "progress"),
    "backend": (None, "backend"),
}

_GROUPS: dict[str, type] = {
    "timing": TimingSettings,
    "sensing": SensingSettings,
    "motor": MotorSettings,
    "human": HumanModel,
    "reference": ReferenceSettings,
    "limits": LimitSettings,
    "logging": LoggingSettings,
}


@dataclass(frozen=True)
class RunSettings:
    """Every setting of a run but the path, controller, gains, robot and initial state.

    Parameters
    ----------
    timing : TimingSettings
    sensing : SensingSettings
    motor : MotorSettings
    human : Human
        The operator model (default the ``"leader"`` preset).
    reference : ReferenceSettings
    limits : LimitSettings
    logging : LoggingSettings
    backend : {"auto", "compiled", "vm"}
        Compiled C (default when a compiler exists) or CasADi's virtual machine.

    Examples
    --------
    >>> s = preset("prototype").with_(t_f=2.0)
    >>> s.sensing.counts_per_rev, s.timing.t_f
    (16384, 2.0)
    >>> RunSettings.from_toml(s.to_toml()) == s
    True
    """

    timing: TimingSettings = field(default_factory=TimingSettings)
    sensing: SensingSettings = field(default_factory=SensingSettings)
    motor: MotorSettings = field(default_factory=MotorSettings)
    human: HumanModel = field(default_factory=Human)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    limits: LimitSettings = field(default_factory=LimitSettings)
    logging: LoggingSettings = field(default_factory=LoggingSettings)
    backend: Literal["auto", "compiled", "vm"] = "auto"

    def __post_init__(self) -> None:
        for name, cls in _GROUPS.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {value!r}")
        one_of("backend", self.backend, ("auto", "compiled", "vm"))

    def with_(self, **changes: Any) -> RunSettings:
        """A copy with some settings changed, by the keyword names of ``simulate``.

        Parameters
        ----------
        **changes
            Any of :data:`FLAT_NAMES` (``T_s``, ``t_f``, ``sensors``, ``motor``,
            ``human``, ``reference``, ...); ``None`` leaves a setting as it is.
            ``sensors``, ``motor`` and ``human`` take the model objects
            (:class:`.Sensors`, :class:`.Motor`, :class:`.Human` or a human preset name)
            or their settings; the groups themselves (``timing=...``) are accepted too.

        Returns
        -------
        RunSettings

        Raises
        ------
        ValueError
            An unknown name (listing the known ones) or an invalid value.
        """
        groups: dict[str, Any] = {}
        top: dict[str, Any] = {}
        # whole groups first, then single fields on top of them (whatever the order)
        ordered = sorted(
            changes.items(),
            key=lambda kv: (
                kv[0] not in _GROUPS
                or not (isinstance(kv[1], _GROUPS[kv[0]]) or kv[0] not in FLAT_NAMES)
            ),
        )
        for name, value in ordered:
            if value is None:
                continue
            if name in _GROUPS and (isinstance(value, _GROUPS[name]) or name not in FLAT_NAMES):
                groups[name] = _as_group(name, value) if name in _OBJECTS else value
                continue
            if name not in FLAT_NAMES:
                raise ValueError(
                    f"unknown run setting {name!r}; known: {sorted({*FLAT_NAMES, *_GROUPS})}"
                )
            group, key = FLAT_NAMES[name]
            if group is None:
                top[key] = value
            elif key == "":
                groups[group] = _as_group(group, value)
            else:
                base = groups.get(group, getattr(self, group))
                groups[group] = dataclasses.replace(base, **{key: value})
        return dataclasses.replace(self, **groups, **top)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (tables of numbers, strings, booleans, lists).

        ``None`` entries are left out (TOML has no null; absent means the default).

        Returns
        -------
        dict
            ``{"backend": ..., "timing": {...}, "sensing": {...}, ...}``, readable by
            :meth:`from_dict`, JSON- and TOML-serialisable.
        """
        out: dict[str, Any] = {"backend": self.backend}
        for name in _GROUPS:
            group = getattr(self, name)
            table = {}
            for f in fields(group):
                v = getattr(group, f.name)
                if v is None:
                    continue
                table[f.name] = list(v) if isinstance(v, tuple) else v
            out[name] = table
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "settings") -> RunSettings:
        """Settings from plain data (:meth:`to_dict`, a parsed TOML file).

        Parameters
        ----------
        data : mapping
            Optional ``preset`` (a name of :data:`PRESETS`, the base; default
            ``"ideal"``, the dataclass defaults, against which :meth:`to_dict` leaves
            ``None`` entries out, so a written file reads back equal; a hand-written
            file starts from the encoders with ``preset = "prototype"``), ``backend``
            and tables ``timing``, ``sensing``, ``motor``,
            ``human``, ``reference``, ``limits``, ``logging`` of the fields of each
            group; missing fields keep the base's values. A ``human`` table whose
            ``name`` is a preset of :data:`~cobot_design.simulation.HUMANS` starts from
            that preset.
        source : str
            Where the data came from, for the messages (a file name).

        Returns
        -------
        RunSettings

        Raises
        ------
        ValueError
            ``"{source}: ..."`` naming the unknown key, the key of the wrong type or the
            invalid value (``[timing] T_s must be positive and finite, got 0``).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: settings must be a table, got {data!r}")
        known = {"preset", "backend", *_GROUPS}
        for key in data:
            if key not in known:
                raise ValueError(f"{source}: unknown key {key!r}; known keys: {sorted(known)}")
        name = data.get("preset", "ideal")
        if name not in PRESETS:
            raise ValueError(f"{source}: preset must be one of {list(PRESETS)}, got {name!r}")
        base = PRESETS[name]
        changes: dict[str, Any] = {}
        for group, kind in _GROUPS.items():
            if group not in data:
                continue
            table = data[group]
            if not isinstance(table, Mapping):
                raise ValueError(f"{source}: [{group}] must be a table, got {table!r}")
            table = read_renamed(table, f"{source} [{group}]")
            if group == "human":  # the fields of the named model's law
                hname = table.get("name", base.human.name)
                start = HUMANS[hname] if hname in HUMANS else base.human
                kind = type(start)
                missing = [f.name for f in fields(kind) if f.name not in table]
                if hname not in HUMANS and missing:  # else a typo runs the default human
                    raise ValueError(
                        f"{source}: [human] name {hname!r} is no registered model "
                        f"({sorted(HUMANS)}), so the table must give every field of its "
                        f"law (as --save-settings writes them); missing: {missing}"
                    )
            allowed = [f.name for f in fields(kind)]
            for key in table:
                if key not in allowed:
                    raise ValueError(
                        f"{source}: unknown key {key!r} in [{group}] (value "
                        f"{table[key]!r}); known keys: {allowed}"
                    )
            values: dict[str, Any] = {
                k: tuple(v) if isinstance(v, list) else v for k, v in table.items()
            }
            try:
                if group == "human":
                    changes[group] = dataclasses.replace(start, **values)
                else:
                    changes[group] = dataclasses.replace(getattr(base, group), **values)
            except (ValueError, TypeError) as exc:
                raise ValueError(f"{source}: [{group}] {exc}") from None
        try:
            return dataclasses.replace(base, **changes, backend=data.get("backend", base.backend))
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None

    def to_toml(self) -> str:
        """The settings as TOML text (:func:`load_settings` reads it back equal).

        Returns
        -------
        str
        """
        d = self.to_dict()
        lines = [
            "# cobot_design run settings (SI units; see cobot_design/simulation/settings.py)",
            f"backend = {_toml_value(d.pop('backend'))}",
        ]
        for group, table in d.items():
            lines.append(f"\n[{group}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, text: str, source: str = "settings text") -> RunSettings:
        """Settings from TOML text (:meth:`from_dict` for the keys).

        Parameters
        ----------
        text : str
        source : str
            For the messages.

        Returns
        -------
        RunSettings

        Raises
        ------
        ValueError
            Malformed TOML, unknown key, wrong type or invalid value, naming it.
        """
        data = parse_toml(text, source)  # malformed, too deep, too long an integer
        return cls.from_dict(data, source)

    def simulate_kwargs(self) -> dict[str, Any]:
        """The settings as the flat keyword arguments of ``simulate`` (objects built).

        Returns
        -------
        dict
            ``T_s``, ``t_f``, ``substeps``, ``sensors`` (:class:`.Sensors`), ``motor``
            (:class:`.Motor`), ``human`` (:class:`.Human`), ``reference``, ``elbow``,
            ``through_boundary``, ``start``, ``max_joint_speed``, ``end_tol``,
            ``log_every``, ``progress``, ``backend``.
        """
        out: dict[str, Any] = {}
        for name, (group, key) in FLAT_NAMES.items():
            if group is None:
                out[name] = getattr(self, key)
            elif key == "":
                g = getattr(self, group)
                out[name] = (
                    g.sensors() if group == "sensing" else (g.motor() if group == "motor" else g)
                )
            else:
                out[name] = getattr(getattr(self, group), key)
        return out


_OBJECTS = ("sensing", "motor", "human")


def _as_group(group: str, value: Any) -> Any:
    """A ``sensors``/``motor``/``human`` override as its settings group."""
    if group == "sensing":
        return value if isinstance(value, SensingSettings) else SensingSettings.from_sensors(value)
    if group == "motor":
        return value if isinstance(value, MotorSettings) else MotorSettings.from_motor(value)
    return get_human(value)


def _toml_value(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{escaped}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    v = float(value)
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


#: The sensing presets by name, the one registry of them (module notes;
#: :func:`register_sensing` adds to it).
SENSING_PRESETS: dict[str, SensingSettings] = {
    "prototype": SensingSettings(counts_per_rev=16384, velocity="difference", cutoff_hz=30.0),
    "ideal": SensingSettings(),
}


def register_sensing(
    name: str, sensing: SensingSettings, *, overwrite: bool = False
) -> SensingSettings:
    """Add a named sensing preset to :data:`SENSING_PRESETS`.

    Tuning scenarios (``sensing = "name"``) and the experiments' sensing presets read
    the registry.

    Parameters
    ----------
    name : str
        Its name.
    sensing : SensingSettings
        Encoder resolution and velocity estimate.
    overwrite : bool
        Replace a preset already registered under ``name``.

    Returns
    -------
    SensingSettings
        ``sensing``.

    Raises
    ------
    ValueError
        Not a :class:`SensingSettings`, the name not a non-empty string, or the name
        taken (and not ``overwrite``).
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"sensing preset name must be a non-empty string, got {name!r}")
    if not isinstance(sensing, SensingSettings):
        raise ValueError(f"sensing preset {name!r} must be a SensingSettings, got {sensing!r}")
    if name in SENSING_PRESETS and not overwrite:
        raise ValueError(f"sensing preset {name!r} is already registered")
    SENSING_PRESETS[name] = sensing
    return sensing


def get_sensing(name: str, where: str = "sensing") -> SensingSettings:
    """The sensing preset ``name`` of :data:`SENSING_PRESETS`.

    Parameters
    ----------
    name : str
        A registered name.
    where : str
        The field named in the message.

    Returns
    -------
    SensingSettings

    Raises
    ------
    ValueError
        Unknown name, listing the registered ones.
    """
    try:
        return SENSING_PRESETS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"{where} must be one of {sorted(SENSING_PRESETS)}, got {name!r}"
        ) from None


#: The named presets, defined here only (module notes).
PRESETS: dict[str, RunSettings] = {
    "prototype": RunSettings(sensing=SENSING_PRESETS["prototype"]),
    "ideal": RunSettings(sensing=SENSING_PRESETS["ideal"]),
}
PRESET_NAMES = tuple(PRESETS)
#: The preset every run starts from unless told otherwise (module notes).
DEFAULT_PRESET = "prototype"


def preset(name: str, **changes: Any) -> RunSettings:
    """A named preset of :data:`PRESETS`, optionally changed (:meth:`RunSettings.with_`).

    Parameters
    ----------
    name : {"prototype", "ideal"}
    **changes
        Flat keyword names of ``simulate`` (``t_f=2.0``, ``sensors=...``).

    Returns
    -------
    RunSettings

    Raises
    ------
    ValueError
        Unknown preset (listing them) or an invalid change.
    """
    if name not in PRESETS:
        raise ValueError(f"settings preset must be one of {list(PRESETS)}, got {name!r}")
    return PRESETS[name].with_(**changes) if changes else PRESETS[name]


def load_settings(path: str | os.PathLike[str]) -> RunSettings:
    """Read run settings from a TOML file (:meth:`RunSettings.from_dict` for the keys).

    Parameters
    ----------
    path : path-like
        A regular UTF-8 file of at most 64 KiB.

    Returns
    -------
    RunSettings

    Raises
    ------
    ValueError
        Missing or unreadable file, malformed TOML, unknown key, wrong type, invalid
        value: the message starts with the file name and names the key.
    """
    text = read_text_file(path, "settings file", MAX_SETTINGS_BYTES)
    return RunSettings.from_toml(text, str(path))


def save_settings(settings: RunSettings, path: str | os.PathLike[str]) -> Path:
    """Write run settings to a TOML file, atomically.

    Parameters
    ----------
    settings : RunSettings
    path : path-like

    Returns
    -------
    pathlib.Path
        The written file.
    """
    if not isinstance(settings, RunSettings):
        raise ValueError(f"settings must be a RunSettings, got {settings!r}")
    return atomic_write_text(path, settings.to_toml())


def settings_of(result: Any) -> RunSettings:
    """The settings a simulation result ran with.

    Parameters
    ----------
    result : SimulationResult
        A result of :func:`~cobot_design.simulate` (or loaded). Results saved before
        settings were recorded (no ``metadata["run_settings"]``) are reconstructed from
        the metadata they do hold (timing, sensors, motor, human, reference, limits,
        ``log_every``): their ``elbow`` is the branch the run resolved, their
        ``backend`` the one that ran, ``progress`` false; the run they describe is the
        same.

    Returns
    -------
    RunSettings

    Raises
    ------
    ValueError
        The metadata holds neither (not a simulation result).
    """
    md = getattr(result, "metadata", None)
    if not isinstance(md, Mapping):
        raise ValueError(f"result must be a SimulationResult, got {result!r}")
    if "run_settings" in md:
        return RunSettings.from_dict(md["run_settings"], "result metadata run_settings")
    try:
        sens = md["sensors"]
        filt = sens.get("filter")
        if filt is not None and not isinstance(filt, (int, float)):
            raise ValueError(f"the saved sensors have a filter given as text ({filt!r})")
        mot = md["motor"]
        num, den = list(mot["num"]), list(mot["den"])
        first_order = len(num) == 1 and len(den) == 2 and num[0] == den[1] and den[0] == 1.0
        motor = (
            MotorSettings(1.0 / den[1], mot["speed_limit"], mot["accel_limit"])
            if first_order
            else MotorSettings(
                0.01, mot["speed_limit"], mot["accel_limit"], tuple(num), tuple(den)
            )
        )
        return RunSettings(
            timing=TimingSettings(md["T_s"], md["t_f"], md["substeps"]),
            sensing=SensingSettings(sens["counts_per_rev"], sens["velocity"], filt),
            motor=motor,
            human=human_from_description(md["human"]),
            reference=ReferenceSettings(
                md["reference"], md["elbow"], md["through_boundary"], md["start"]
            ),
            limits=LimitSettings(md["max_joint_speed"], md["end_tol"]),
            logging=LoggingSettings(md.get("log_every", 1)),
            backend=md.get("backend", "auto"),
        )
    except (KeyError, TypeError) as exc:
        raise ValueError(f"result metadata holds no run settings (missing {exc})") from None
