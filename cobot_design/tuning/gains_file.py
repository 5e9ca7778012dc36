"""Gains files: a controller's tuned gains by name, as ``cobot-design tune`` writes them.

A gains file is a JSON object::

    {"controller": "velocity-ratio",
     "links": 2,                                                # gain layout, default 2
     "gains": {"K11": 1.2, "K12": 1.4, "K21": 0.003, "K22": 0.05},
     "experiments": {"circle": {...}, "ellipse": {...}},        # optional
     "params": {"r_r": 0.05, "m1": 5.0},                        # optional (co-design)
     "robot": {"kind": "cobot", "name": "paper_cobot", "links": 2,
               "params": {"L1": 0.32, ...}, "hash": "9f2c...",
               "varied": {"m2": [0.41, 0.50]}},                 # optional
     "provenance": {...},                                       # optional, recorded only
     "cost": 0.31, "method": "cma", ...}                        # anything else: recorded only

``gains`` holds some or all of the controller's gains (the others keep the controller's
defaults where the file is used), laid out for a robot of ``links`` links (the gains of
an N-link chain are ``K1j, K2j``, j = 1..N, see
:func:`~cobot_design.control.registry.get_controller`). The optional ``experiments``
table gives gains per experiment of the paper (``circle``, ``ellipse``); where an
experiment is asked for and listed there, its entry is used instead of ``gains``.

The robot the gains were tuned for:

- ``params``: robot parameters tuned together with the gains (design variables of
  kind ``"param"``), by symbol name, SI units. They are part of the design: a command
  that runs the file applies them, or refuses the file if it cannot.
- ``robot``: the whole robot (:func:`robot_record`): ``kind`` (``"cobot"`` for
  :class:`~cobot_design.params.CobotParams`, ``"chain"`` for
  :class:`~cobot_design.params.ChainParams`), ``name``, ``links``, every parameter by
  symbol name (:meth:`~cobot_design.params.ChainParams.symbol_values`), their
  :func:`robot_hash`, and ``varied``: the parameters the scenarios spread over a range
  (robust tuning), as ``[lowest, highest]``; the recorded value of such a parameter is
  the middle of its range (:func:`tuning_robot`).

A robot *matches* the file's (:func:`robot_differences` is empty) when it has as many
links and every parameter equals the recorded one to a relative 1e-9, or lies within
its ``varied`` range. Old files without ``robot`` (written before it was recorded)
still load: their robot is Table 1 with their ``params`` when they have ``params``,
else unknown (:attr:`GainsFile.robot` is ``None``: nothing to apply or compare).

``provenance`` records how the gains were obtained, for the reader: the package
version, the controller, the sensing of the scenarios, the training and held-out
scenario sets (sizes, names and every scenario as
:meth:`~cobot_design.tuning.scenarios.Scenario.to_dict` gives it) and the tuned
design's cost and ``task_completed_rate`` on each set, when known. Other keys (cost, method,
dates) are kept for the record and ignored when reading.

The commands ``simulate``, ``reproduce``, ``stability``, ``export-c`` and ``export-fmu
controller`` take such a file with ``--gains-file``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._io import atomic_write_text, read_json_file
from .._validate import identifier, real, unknown_keys
from ..params import ChainParams, CobotParams, GearParams, LinkParams

if TYPE_CHECKING:
    from .problem import TuningProblem

__all__ = [
    "GainsFile",
    "check_gains",
    "gains_file_data",
    "load_gains_file",
    "read_gains_file",
    "robot_differences",
    "robot_from_record",
    "robot_hash",
    "robot_record",
    "save_gains_file",
    "tuning_provenance",
    "tuning_robot",
]

#: Relative tolerance of :func:`robot_differences` (a parameter written and read back
#: through JSON is equal; this only absorbs arithmetic such as a range's middle).
MATCH_RTOL = 1e-9

Robot = CobotParams | ChainParams

#: Largest gains file read, bytes (a gains file with its provenance is tens of KB; FIFOs
#: and devices are refused).
MAX_GAINS_BYTES = 16 << 20


def check_gains(
    controller: str, gains: Mapping[str, Any], where: str = "gains", n_links: int = 2
) -> dict[str, float]:
    """Check gains by name against a registered controller.

    Parameters
    ----------
    controller : str
        A registered controller name (:data:`~cobot_design.control.registry.CONTROLLERS`).
    gains : mapping of str to float
        Gain values by name.
    where : str
        Name of the field, used in messages.
    n_links : int
        Number of links of the robot the gains are laid out for.

    Returns
    -------
    dict of str to float
        The gains as floats, in the order given.

    Raises
    ------
    ValueError
        Unknown controller, gain names the controller does not have (all of them are
        named), or a value that is not a finite real number.
    """
    from ..control.registry import get_controller

    if not isinstance(gains, Mapping):
        raise ValueError(f"{where} must be a table of gain values by name, got {gains!r}")
    names = get_controller(controller, n_links=n_links).gain_names
    unknown = unknown_keys(gains, names, order="given")
    if unknown:
        layout = "" if n_links == 2 else f" ({n_links} links)"
        raise ValueError(
            f"{where}: unknown gain name(s) {unknown} for controller {controller!r}"
            f"{layout}; its gains are {list(names)}"
        )
    return {k: real(f"{where}.{k}", v) for k, v in gains.items()}


# -- robots -------------------------------------------------------------------------------
def robot_hash(robot: Robot) -> str:
    """A stable hash of a robot's parameters: equal numbers, equal hash.

    SHA-256 of the parameters by symbol name (sorted, each as ``repr(float)``), first
    16 hex digits. The name of a chain is left out, and a
    :class:`~cobot_design.params.CobotParams` hashes as its
    :meth:`~cobot_design.params.CobotParams.to_chain`.

    Parameters
    ----------
    robot : CobotParams or ChainParams

    Returns
    -------
    str
        16 hex digits.
    """
    values = {k: repr(float(v)) for k, v in robot.symbol_values().items()}
    text = json.dumps(values, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def robot_record(robot: Robot, varied: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``robot`` entry of a gains file (module notes).

    Parameters
    ----------
    robot : CobotParams or ChainParams
        The robot (for a parameter in ``varied``: the middle of its range).
    varied : mapping of str to (float, float), optional
        Parameters spread over ``[lowest, highest]`` by the scenarios.

    Returns
    -------
    dict
        ``kind``, ``name``, ``links``, ``params``, ``hash`` and, if any, ``varied``.

    Raises
    ------
    ValueError
        Not a robot, or a ``varied`` name that is not one of its parameters.
    """
    if isinstance(robot, CobotParams):
        kind, name = "cobot", "paper_cobot"
    elif isinstance(robot, ChainParams):
        kind, name = "chain", robot.name
    else:
        raise ValueError(f"robot must be CobotParams or ChainParams, got {robot!r}")
    values = robot.symbol_values()
    out: dict[str, Any] = {
        "kind": kind,
        "name": name,
        "links": robot.n_links,
        "params": values,
        "hash": robot_hash(robot),
    }
    if varied:
        out["varied"] = _varied("robot.varied", varied, values)
    return out


def _varied(where: str, varied: Any, values: Mapping[str, float]) -> dict[str, list[float]]:
    if not isinstance(varied, Mapping):
        raise ValueError(f"{where} must be a table of [lowest, highest] by parameter")
    out = {}
    for k, span in varied.items():
        if k not in values:
            raise ValueError(f"{where}: {k!r} is not a parameter of the robot")
        if not isinstance(span, (list, tuple)) or len(span) != 2:
            raise ValueError(f"{where}.{k} must be [lowest, highest], got {span!r}")
        lo, hi = real(f"{where}.{k}[0]", span[0]), real(f"{where}.{k}[1]", span[1])
        if not lo <= hi:
            raise ValueError(f"{where}.{k} must be [lowest, highest], got {span!r}")
        out[k] = [lo, hi]
    return out


def _chain_from_symbols(values: Mapping[str, float], n: int, name: str) -> ChainParams:
    """Rebuild a chain from :meth:`ChainParams.symbol_values`' names."""
    links = tuple(
        LinkParams(
            values[f"L{i}"], values[f"d{i}"], values[f"m{i}"], values[f"I{i}"], values[f"b{i}"]
        )
        for i in range(1, n + 1)
    )
    sfx = [""] if n == 2 else [str(k) for k in range(1, n)]
    gears = tuple(GearParams(values[f"r_r{s}"], values[f"r_s{s}"]) for s in sfx)
    return ChainParams(links, gears, name=name)


def robot_from_record(record: Any, where: str = "robot") -> Robot:
    """The robot of a ``robot`` entry (:func:`robot_record`), validated.

    Parameters
    ----------
    record : mapping
        ``kind``, ``name``, ``links``, ``params`` (every parameter by symbol name).
    where : str
        Name of the entry, used in messages.

    Returns
    -------
    CobotParams or ChainParams

    Raises
    ------
    ValueError
        A missing or unknown field or parameter, or invalid values, naming them.
    """
    if not isinstance(record, Mapping):
        raise ValueError(f"{where} must be a table (kind, name, links, params), got {record!r}")
    unknown = unknown_keys(record, ("kind", "name", "links", "params", "hash", "varied"))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}")
    kind, n, params = record.get("kind"), record.get("links"), record.get("params")
    if kind not in ("cobot", "chain"):
        raise ValueError(f"{where}.kind must be 'cobot' or 'chain', got {kind!r}")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1 or (kind == "cobot" and n != 2):
        raise ValueError(f"{where}.links must be the number of links, got {n!r}")
    if not isinstance(params, Mapping):
        raise ValueError(f"{where}.params must be a table of parameters by name")
    try:
        if kind == "cobot":
            missing = [k for k in CobotParams().symbol_values() if k not in params]
            if missing:
                raise KeyError(missing[0])
            values = {k: real(f"{where}.params.{k}", v) for k, v in params.items()}
            robot: Robot = CobotParams(**values)
        else:
            name = identifier(f"{where}.name", record.get("name", "chain"))
            values = {k: real(f"{where}.params.{k}", v) for k, v in params.items()}
            robot = _chain_from_symbols(values, n, name)
            extra = unknown_keys(values, robot.symbol_values())
            if extra:
                raise ValueError(f"unknown parameter(s) {extra} of a {n}-link chain")
    except KeyError as exc:
        raise ValueError(f"{where}.params: missing parameter {exc.args[0]!r}") from None
    except TypeError as exc:  # CobotParams(nope=1)
        raise ValueError(f"{where}.params: {exc}") from None
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith(where) else f"{where}: {msg}") from None
    if "varied" in record:
        _varied(f"{where}.varied", record["varied"], robot.symbol_values())
    return robot


def robot_differences(record: Mapping[str, Any], robot: Robot) -> list[str]:
    """How ``robot`` differs from a gains file's ``robot`` entry (module notes).

    Parameters
    ----------
    record : mapping
        A ``robot`` entry (:func:`robot_record`).
    robot : CobotParams or ChainParams
        The robot the gains are about to be used on.

    Returns
    -------
    list of str
        One item per differing parameter (``"m1 = 0.66, tuned for 5"``), or the
        numbers of links; empty when the robot matches.
    """
    n = int(record["links"])
    if robot.n_links != n:
        return [f"{robot.n_links} links, tuned for {n}"]
    theirs, varied = record["params"], record.get("varied", {})
    out = []
    for k, v in robot.symbol_values().items():
        if k in varied:
            lo, hi = varied[k]
            tol = MATCH_RTOL * max(abs(lo), abs(hi))
            if not lo - tol <= v <= hi + tol:
                out.append(f"{k} = {v:g}, tuned for {lo:g} .. {hi:g}")
        elif k not in theirs or not math.isclose(v, theirs[k], rel_tol=MATCH_RTOL):
            out.append(f"{k} = {v:g}, tuned for {theirs.get(k, 'none')}")
    return out


def tuning_robot(problem: TuningProblem, params: Mapping[str, float]) -> dict[str, Any]:
    """The ``robot`` entry of a tuned design: the scenarios' robot with ``params``.

    A parameter every scenario (training and held-out) gives the same value takes it;
    one the scenarios spread over a range is recorded in ``varied`` and takes the middle
    of the range; the tuned robot parameters ``params`` replace the scenarios' values
    (as in the runs, :func:`~cobot_design.tuning.problem.run_scenario`).

    Parameters
    ----------
    problem : TuningProblem
    params : mapping of str to float
        The tuned robot parameters by symbol name (design variables of kind ``"param"``).

    Returns
    -------
    dict
        As :func:`robot_record`.

    Raises
    ------
    ValueError
        Parameters that do not make a robot (e.g. a sun gear larger than its ring).
    """
    robots = [s.robot() for s in (*problem.train, *problem.held_out)]
    values = [r.symbol_values() for r in robots]
    nominal: dict[str, float] = {}
    varied: dict[str, list[float]] = {}
    for k in values[0]:
        lo, hi = min(v[k] for v in values), max(v[k] for v in values)
        nominal[k] = lo if lo == hi else 0.5 * (lo + hi)
        if lo != hi and k not in params:
            varied[k] = [lo, hi]
    nominal.update({k: float(v) for k, v in params.items()})
    first = robots[0]
    robot: Robot
    if isinstance(first, CobotParams):
        robot = CobotParams(**nominal)
    else:
        robot = _chain_from_symbols(nominal, first.n_links, first.name)
    return robot_record(robot, varied)


def tuning_provenance(
    problem: TuningProblem, figures: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The ``provenance`` entry of a gains file written by a tuning run (module notes).

    Parameters
    ----------
    problem : TuningProblem
    figures : mapping, optional
        The tuned design's figures per set, ``{"train": {"cost": ..., "task_completed_rate":
        ...}, "validation": {...}, "test": {...}}``.

    Returns
    -------
    dict
        ``version``, ``controller``, ``links``, ``sensing`` (the distinct sensings of
        the scenarios), ``scenarios`` (per set: ``size``, ``names``, ``scenarios``) and
        ``figures`` when given.
    """
    from .._version import __version__

    sensing: list[Any] = []
    sets = {}
    named = (
        ("train", problem.train),
        ("validation", problem.validation),
        ("test", problem.held_out),
    )
    for label, scenarios in named:
        listed = scenarios.to_list()
        for d in listed:
            if d["sensing"] not in sensing:
                sensing.append(d["sensing"])
        sets[label] = {
            "size": len(listed),
            "names": [d["name"] for d in listed],
            "scenarios": listed,
        }
    out: dict[str, Any] = {
        "version": __version__,
        "controller": problem.controller,
        "links": next(iter(problem.train.links)),
        "sensing": sensing,
        "scenarios": sets,
    }
    if figures is not None:
        out["figures"] = dict(figures)
    return out


# -- reading ------------------------------------------------------------------------------
@dataclass(frozen=True)
class GainsFile:
    """A gains file as read (module notes).

    Attributes
    ----------
    path : pathlib.Path
    controller : str
        Registered controller name.
    gains : dict of str to float
        Gains by name (those of the experiment asked for, where the file has them).
    n_links : int
        Number of links of the gains' layout.
    params : dict of str to float
        Robot parameters tuned with the gains (co-design); empty if none.
    record : dict or None
        The ``robot`` entry, ``None`` in files written before it was recorded.
    """

    path: Path
    controller: str
    gains: dict[str, float]
    n_links: int = 2
    params: dict[str, float] = field(default_factory=dict)
    record: dict[str, Any] | None = None

    @property
    def robot(self) -> Robot | None:
        """The robot the gains were tuned for; ``None`` when unknown (module notes)."""
        if self.record is not None:
            return robot_from_record(self.record)
        if self.params:
            return CobotParams(**self.params)
        return None

    @property
    def robot_hash(self) -> str | None:
        """:func:`robot_hash` of :attr:`robot`, ``None`` when unknown."""
        robot = self.robot
        return None if robot is None else robot_hash(robot)

    def differences(self, robot: Robot) -> list[str]:
        """:func:`robot_differences` of ``robot`` from :attr:`robot` (empty if unknown).

        Parameters
        ----------
        robot : CobotParams or ChainParams

        Returns
        -------
        list of str
        """
        if self.record is not None:
            return robot_differences(self.record, robot)
        known = self.robot
        return [] if known is None else robot_differences(robot_record(known), robot)


def _params(where: str, value: Any) -> dict[str, float]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a table of robot parameters by name, got {value!r}")
    return {k: real(f"{where}.{k}", v) for k, v in value.items()}


def _links(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 2:
        raise ValueError(f"{where} must be a number of links >= 2, got {value!r}")
    return value


def read_gains_file(path: str | os.PathLike[str], experiment: str | None = None) -> GainsFile:
    """Read a gains file with its robot (module notes).

    Parameters
    ----------
    path : path-like
        The JSON file.
    experiment : str, optional
        Take the file's ``experiments[experiment]`` gains if it has them, else its
        ``gains``.

    Returns
    -------
    GainsFile

    Raises
    ------
    ValueError
        Missing or unreadable file, not JSON, no ``controller`` string, unknown
        controller or gain names, non-finite values, no gains for ``experiment``, or a
        ``links``, ``params`` or ``robot`` entry that does not describe a robot.
    """
    p = Path(path)
    data = read_json_file(p, "gains file", MAX_GAINS_BYTES)  # regular, small, shallow
    if not isinstance(data, dict):
        raise ValueError(f"gains file {str(p)!r} must hold a JSON object")
    controller = data.get("controller")
    if not isinstance(controller, str):
        raise ValueError(
            f"gains file {str(p)!r}: 'controller' must be a controller name, got {controller!r}"
        )
    try:
        n = _links("links", data.get("links", 2))
        params = _params("params", data.get("params", {}))
        record = data.get("robot")
        if record is not None:
            robot = robot_from_record(record)
            if robot.n_links != n:
                raise ValueError(f"robot.links = {robot.n_links} but links = {n}")
            record = robot_record(robot, record.get("varied"))  # the hash recomputed
        elif params:
            CobotParams(**params)  # an old file's robot: Table 1 with the tuned parameters
    except TypeError as exc:
        raise ValueError(f"gains file {str(p)!r}: params: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"gains file {str(p)!r}: {exc}") from None
    per_exp = data.get("experiments", {})
    if not isinstance(per_exp, dict):
        raise ValueError(f"gains file {str(p)!r}: 'experiments' must be a table by experiment")
    if experiment is not None and experiment in per_exp:
        gains = check_gains(
            controller, per_exp[experiment], f"{p.name}: experiments.{experiment}", n
        )
    elif "gains" not in data:
        missing = f" nor experiments.{experiment}" if experiment else ""
        raise ValueError(f"gains file {str(p)!r} has no 'gains'{missing}")
    else:
        gains = check_gains(controller, data["gains"], f"{p.name}: gains", n)
    return GainsFile(p, controller, gains, n, params, record)


def load_gains_file(
    path: str | os.PathLike[str], experiment: str | None = None
) -> tuple[str, dict[str, float]]:
    """Read a gains file's controller and gains (:func:`read_gains_file`).

    Parameters
    ----------
    path : path-like
        The JSON file.
    experiment : str, optional
        Return the file's ``experiments[experiment]`` gains if it has them, else its
        ``gains``.

    Returns
    -------
    controller : str
        The registered controller name the gains belong to.
    gains : dict of str to float
        Gain values by name (possibly a subset of the controller's gains).

    Raises
    ------
    ValueError
        As :func:`read_gains_file`.
    """
    gf = read_gains_file(path, experiment)
    return gf.controller, gf.gains


# -- writing ------------------------------------------------------------------------------
def gains_file_data(
    controller: str,
    gains: Mapping[str, float] | None,
    n_links: int = 2,
    **extra: Any,
) -> dict[str, Any]:
    """The JSON object of a gains file, checked as :func:`save_gains_file` checks it.

    A tuning run calls it with its start design before searching, so that nothing the
    search finds is lost to a gains file that cannot be written.

    Parameters
    ----------
    controller, gains, n_links, **extra
        As :func:`save_gains_file`.

    Returns
    -------
    dict
        JSON-ready (finite numbers only).

    Raises
    ------
    ValueError
        As :func:`save_gains_file`.
    """
    n = _links("n_links", n_links)
    data: dict[str, Any] = {"controller": controller, "links": n}
    if gains is not None:
        data["gains"] = check_gains(controller, gains, n_links=n)
    per_exp = dict(extra.pop("experiments", None) or {})
    if gains is None and not per_exp:
        raise ValueError("a gains file needs gains, or gains per experiment")
    if per_exp:
        data["experiments"] = {
            exp: check_gains(controller, g, f"experiments.{exp}", n) for exp, g in per_exp.items()
        }
    if "params" in extra:
        extra["params"] = _params("params", extra["params"])
    if extra.get("robot") is not None:
        robot = robot_from_record(extra["robot"])
        if robot.n_links != n:
            raise ValueError(f"robot.links = {robot.n_links} but n_links = {n}")
    data.update(extra)
    try:
        json.dumps(data, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"a gains file holds JSON numbers and text only: {exc}") from None
    return data


def save_gains_file(
    path: str | os.PathLike[str],
    controller: str,
    gains: Mapping[str, float] | None,
    n_links: int = 2,
    **extra: Any,
) -> Path:
    """Write a gains file atomically (module notes).

    Parameters
    ----------
    path : path-like
        Destination; its folder is created if needed.
    controller : str
        Registered controller name.
    gains : mapping of str to float, or None
        Gain values by name (checked against the controller laid out for ``n_links``);
        None writes no ``gains`` entry, then ``extra`` must hold ``experiments``.
    n_links : int
        Number of links of the robot the gains are laid out for (``links``).
    **extra
        Other JSON-ready entries (``cost``, ``method``, ``experiments``, ``params``,
        ``robot`` as :func:`robot_record` gives it, ``provenance``, ...).

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ValueError
        Unknown controller or gain names, non-finite values, no gains at all, a
        ``robot`` entry that does not describe a robot of ``n_links`` links.
    """
    data = gains_file_data(controller, gains, n_links, **extra)
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
