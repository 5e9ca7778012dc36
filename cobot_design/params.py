"""Validated robot parameters: the paper's 2-link cobot and planar N-link chains.

Units are SI throughout: lengths in m, masses in kg, inertias in kg m^2 (about each
link's centre of mass), viscous joint friction in N m s/rad, gear radii in m.

The paper's robot (Table 1 of [1]_) is :class:`CobotParams`; it is the N = 2 case of
:class:`ChainParams`, a planar serial chain whose neighbouring joints are coupled by a
differential (planetary) gear train with ring radius ``r_r`` and sun radius ``r_s``.

Sanity bounds (a value beyond them is a typo, not a robot; :data:`BOUNDS`): lengths
and centre-of-mass distances <= 100 m, masses <= 1e4 kg, inertias <= 1e7 kg m^2 (a
1e4 kg rod 100 m long has ``m L^2 / 12 = 8.3e6``), viscous friction <= 1e4 N m s/rad,
gear radii <= 10 m. A gear's sun must fit inside its ring, ``r_s < r_r``: in a planetary
differential the planets between them have radius ``(r_r - r_s) / 2 > 0``. Booleans
are not numbers here (``L1 = true`` is refused).

A chain's ``name`` becomes the file name of its derivation (``derive``) and appears in
generated C; it must match :data:`cobot_design._validate.IDENTIFIER_PATTERN` (a
letter, then letters, digits or underscores, 64 characters at most: no spaces, no path
separators, nothing that could close a C comment).

A parameter file must be a regular file of at most :data:`MAX_PARAMS_BYTES` bytes of
UTF-8 TOML; a FIFO, a device (``/dev/zero``) or a folder is refused before reading.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot",
   Table 1 (physical parameters) and Eq. (1) (gear constraint).
"""

from __future__ import annotations

import os
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path
from typing import Any

from ._io import atomic_write_text, parse_toml, read_text_file
from ._validate import at_most, identifier, nonnegative, positive, real, unknown_keys

__all__ = [
    "LinkParams",
    "GearParams",
    "ChainParams",
    "CobotParams",
    "DEFAULT_FRICTION",
    "BOUNDS",
    "MAX_PARAMS_BYTES",
    "load_params",
    "params_from_toml",
    "save_params",
    "example_chain",
]

#: Default viscous joint friction, N m s/rad. The paper gives no value for B (Eq. 1);
#: this small value is an assumption of this toolbox, exposed so users can change it.
DEFAULT_FRICTION = 1.0e-3

#: Largest accepted value of each kind of parameter, SI units (module notes): a value
#: beyond is a typo (``1e308``), refused naming the field.
BOUNDS = {
    "length": 100.0,  # m, link lengths and centre-of-mass distances
    "mass": 1.0e4,  # kg
    "inertia": 1.0e7,  # kg m^2, >= (1e4 kg) (100 m)^2 / 12
    "friction": 1.0e4,  # N m s/rad
    "radius": 10.0,  # m, gear radii
}
_UNITS = {"length": "m", "mass": "kg", "inertia": "kg m^2", "friction": "N m s/rad", "radius": "m"}

#: Largest parameter file read, bytes (a robot's TOML is a few kB).
MAX_PARAMS_BYTES = 1 << 20


def _bounded(kind: str, name: str, value: float) -> float:
    return at_most(name, value, BOUNDS[kind], _UNITS[kind], "cobot_design.params.BOUNDS")


def _check_gear(ring: str, sun: str, r_r: float, r_s: float) -> None:
    if not r_s < r_r:
        raise ValueError(
            f"{sun} = {r_s!r} m must be smaller than {ring} = {r_r!r} m: in a planetary "
            f"differential the sun sits inside the ring and the planets between them have "
            f"radius ({ring} - {sun}) / 2, which must be positive"
        )


@dataclass(frozen=True)
class LinkParams:
    """One rigid link of a planar serial chain.

    Parameters
    ----------
    length : float
        Joint-to-joint length L, m (> 0).
    com : float
        Distance d from the proximal joint to the centre of mass, m, in [0, length].
    mass : float
        Mass m, kg (> 0).
    inertia : float
        Moment of inertia I about the centre of mass, kg m^2 (>= 0).
    friction : float
        Viscous friction b of the proximal joint, N m s/rad (>= 0).
    """

    length: float
    com: float
    mass: float
    inertia: float
    friction: float = DEFAULT_FRICTION

    def __post_init__(self) -> None:
        self._validate("")

    def _validate(self, prefix: str) -> None:
        set_ = object.__setattr__
        length = positive(prefix + "length", self.length)
        set_(self, "length", _bounded("length", prefix + "length", length))
        set_(self, "com", real(prefix + "com", self.com))
        if not 0.0 <= self.com <= self.length:
            raise ValueError(
                f"{prefix}com must lie in [0, length={self.length!r}], got {self.com!r}"
            )
        set_(self, "mass", _bounded("mass", prefix + "mass", positive(prefix + "mass", self.mass)))
        for kind in ("inertia", "friction"):
            value = nonnegative(prefix + kind, getattr(self, kind))
            set_(self, kind, _bounded(kind, prefix + kind, value))


@dataclass(frozen=True)
class GearParams:
    """A differential gear train coupling joint k and joint k + 1 (Eq. 1 of the paper).

    Parameters
    ----------
    ring_radius : float
        Ring gear radius r_r, m (> 0).
    sun_radius : float
        Sun gear radius r_s, m (0 < r_s < r_r: the sun fits inside the ring); the sun is
        driven by the CVT motor at w_s.
    """

    ring_radius: float
    sun_radius: float

    def __post_init__(self) -> None:
        for name in ("ring_radius", "sun_radius"):
            value = _bounded("radius", name, positive(name, getattr(self, name)))
            object.__setattr__(self, name, value)
        _check_gear("ring_radius", "sun_radius", self.ring_radius, self.sun_radius)


@dataclass(frozen=True)
class ChainParams:
    """A planar serial chain of N links with a differential gear between neighbours.

    Joint angle ``q1`` is measured from the x axis, ``q_i`` (i > 1) relative to link
    i - 1. Gear k (k = 1..N-1) imposes ``(r_r + r_s) dq_k - r_r dq_{k+1} = r_s w_s,k``.

    Parameters
    ----------
    links : tuple of LinkParams
        The N >= 1 links, base first.
    gears : tuple of GearParams
        The N - 1 gear trains, gear k between joints k and k + 1.
    name : str
        Used in reports, generated C and as a file name: must match
        :data:`cobot_design._validate.IDENTIFIER_PATTERN` (module notes).
    """

    links: tuple[LinkParams, ...]
    gears: tuple[GearParams, ...]
    name: str = "chain"

    def __post_init__(self) -> None:
        links = tuple(self.links)
        gears = tuple(self.gears)
        if len(links) < 1:
            raise ValueError(f"links must hold at least one link, got {len(links)}")
        for i, link in enumerate(links):
            if not isinstance(link, LinkParams):
                raise ValueError(f"links[{i}] must be a LinkParams, got {link!r}")
        if len(gears) != len(links) - 1:
            raise ValueError(
                f"gears must hold N - 1 = {len(links) - 1} gear trains for N = {len(links)} "
                f"links, got {len(gears)}"
            )
        for i, gear in enumerate(gears):
            if not isinstance(gear, GearParams):
                raise ValueError(f"gears[{i}] must be a GearParams, got {gear!r}")
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "gears", gears)
        identifier("chain name", self.name)

    @property
    def n_links(self) -> int:
        """Number of links (and joints) N."""
        return len(self.links)

    def symbol_values(self) -> dict[str, float]:
        """Map parameter symbol names to values.

        Names are ``L{i}, d{i}, m{i}, I{i}, b{i}`` for link i (1-based) and
        ``r_r{k}, r_s{k}`` for gear k; with a single gear (N = 2) the gear names are
        ``r_r, r_s`` as in the paper and in :class:`CobotParams`.

        Returns
        -------
        dict of str to float
            Values by symbol name.
        """
        out: dict[str, float] = {}
        for i, link in enumerate(self.links, start=1):
            out[f"L{i}"] = link.length
            out[f"d{i}"] = link.com
            out[f"m{i}"] = link.mass
            out[f"I{i}"] = link.inertia
            out[f"b{i}"] = link.friction
        single = len(self.gears) == 1
        for k, gear in enumerate(self.gears, start=1):
            suffix = "" if single else str(k)
            out[f"r_r{suffix}"] = gear.ring_radius
            out[f"r_s{suffix}"] = gear.sun_radius
        return out

    def to_chain(self) -> ChainParams:
        """Return the chain description (itself).

        Returns
        -------
        ChainParams
            ``self``.
        """
        return self


@dataclass(frozen=True)
class CobotParams:
    """The paper's 2-link planar cobot with one differential gear (Table 1 of the paper).

    Defaults are Table 1. Inertias are taken about each link's centre of mass (the
    paper does not say). Friction ``b1, b2`` is not in the paper; see
    :data:`DEFAULT_FRICTION`.

    Parameters
    ----------
    L1, L2 : float
        Link lengths, m.
    d1, d2 : float
        Distances from the proximal joint to each centre of mass, m, in [0, L_i].
    m1, m2 : float
        Link masses, kg.
    I1, I2 : float
        Link inertias about the centre of mass, kg m^2.
    r_r, r_s : float
        Ring and sun gear radii of the differential gear train, m.
    b1, b2 : float
        Viscous joint friction, N m s/rad.

    Examples
    --------
    >>> p = CobotParams()
    >>> p.L1 + p.L2
    0.55
    >>> CobotParams(L1=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: L1 must be positive, got -1.0
    """

    L1: float = 0.3200
    L2: float = 0.2300
    d1: float = 0.1600
    d2: float = 0.1171
    m1: float = 0.6600
    m2: float = 0.4520
    I1: float = 0.0130
    I2: float = 0.0050
    r_r: float = 0.0305
    r_s: float = 0.0075
    b1: float = DEFAULT_FRICTION
    b2: float = DEFAULT_FRICTION

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        kinds = {"L": "length", "m": "mass", "r": "radius", "I": "inertia", "b": "friction"}
        for name in ("L1", "L2", "m1", "m2", "r_r", "r_s"):
            set_(self, name, _bounded(kinds[name[0]], name, positive(name, getattr(self, name))))
        for name in ("I1", "I2", "b1", "b2"):
            value = nonnegative(name, getattr(self, name))
            set_(self, name, _bounded(kinds[name[0]], name, value))
        _check_gear("r_r", "r_s", self.r_r, self.r_s)
        for d, length in (("d1", "L1"), ("d2", "L2")):
            value = real(d, getattr(self, d))
            set_(self, d, value)
            if not 0.0 <= value <= getattr(self, length):
                raise ValueError(
                    f"{d} must lie in [0, {length}={getattr(self, length)!r}], got {value!r}"
                )

    @property
    def n_links(self) -> int:
        """Number of links, 2."""
        return 2

    def to_chain(self) -> ChainParams:
        """Return the equivalent :class:`ChainParams` (N = 2).

        Returns
        -------
        ChainParams
            Two links and one gear, named ``"paper_cobot"``.
        """
        return ChainParams(
            links=(
                LinkParams(self.L1, self.d1, self.m1, self.I1, self.b1),
                LinkParams(self.L2, self.d2, self.m2, self.I2, self.b2),
            ),
            gears=(GearParams(self.r_r, self.r_s),),
            name="paper_cobot",
        )

    def symbol_values(self) -> dict[str, float]:
        """Map parameter symbol names (the field names) to values.

        Returns
        -------
        dict of str to float
            Values by symbol name, as :meth:`ChainParams.symbol_values` gives for N = 2.
        """
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


_LINK_FIELDS = {f.name for f in fields(LinkParams)}
_GEAR_FIELDS = {f.name for f in fields(GearParams)}
_COBOT_FIELDS = {f.name for f in fields(CobotParams)}


def _reject_unknown(where: str, given: dict[str, Any], allowed: set[str]) -> None:
    unknown = unknown_keys(given, allowed)
    if unknown:
        raise ValueError(
            f"unknown field {unknown[0]!r} in {where} (value {given[unknown[0]]!r}); "
            f"allowed fields: {sorted(allowed)}"
        )


def _construct(where: str, cls: type, given: dict[str, Any], allowed: set[str]) -> Any:
    """``cls(**given)``; an unknown field and a bad value are named in one line together.

    The unknown field was reported alone, so a file with both was fixed in two rounds.
    """
    unknown = unknown_keys(given, allowed)
    if not unknown:
        _require(where, given, cls)
        return cls(**given)
    known = {k: v for k, v in given.items() if k not in unknown}
    also = ""
    try:
        _require(where, known, cls)
        cls(**known)
    except ValueError as exc:
        also = f", and {exc}"
    raise ValueError(
        f"unknown field {unknown[0]!r} in {where} (value {given[unknown[0]]!r}){also}; "
        f"allowed fields: {sorted(allowed)}"
    )


def _table(where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a table, got {value!r}")
    return value


def _tables(where: str, value: Any) -> list[dict[str, Any]]:
    if not isinstance(value, list):
        raise ValueError(f"{where} must be an array of tables ([[{where[1:-1]}]]), got {value!r}")
    return [_table(f"{where} #{i + 1}", item) for i, item in enumerate(value)]


def _require(where: str, given: dict[str, Any], cls: type) -> None:
    required = [f.name for f in fields(cls) if f.default is MISSING]
    missing = [name for name in required if name not in given]
    if missing:
        raise ValueError(f"missing field {missing[0]!r} in {where}; required: {required}")


def params_from_dict(data: dict[str, Any]) -> CobotParams | ChainParams:
    """Build parameters from a plain mapping, as read from TOML.

    A mapping with a ``cobot`` table gives :class:`CobotParams`; one with ``links``
    (array of tables) and ``gears`` gives :class:`ChainParams`.

    Raises
    ------
    ValueError
        On unknown or missing fields, a value of the wrong kind (a number where a table
        is expected) or invalid values, naming the field and the value.
    """
    _table("parameter file", data)
    _reject_unknown("parameter file", data, {"cobot", "chain"})
    if "cobot" in data and "chain" in data:
        raise ValueError("parameter file must hold either [cobot] or [chain], not both")
    if "cobot" in data:
        table = _table("[cobot]", data["cobot"])
        return _construct("[cobot]", CobotParams, table, _COBOT_FIELDS)
    if "chain" in data:
        table = _table("[chain]", data["chain"])
        _reject_unknown("[chain]", table, {"name", "links", "gears"})
        links = []
        for i, link in enumerate(_tables("[chain.links]", table.get("links", []))):
            links.append(_construct(f"[[chain.links]] #{i + 1}", LinkParams, link, _LINK_FIELDS))
        gears = []
        for i, gear in enumerate(_tables("[chain.gears]", table.get("gears", []))):
            gears.append(_construct(f"[[chain.gears]] #{i + 1}", GearParams, gear, _GEAR_FIELDS))
        name = table.get("name", "chain")
        return ChainParams(tuple(links), tuple(gears), name=identifier("[chain] name", name))
    raise ValueError("parameter file must hold a [cobot] or a [chain] table, found neither")


def params_from_toml(text: str, source: str = "parameter text") -> CobotParams | ChainParams:
    """Parse TOML text into parameters (see :func:`params_from_dict`).

    Parameters
    ----------
    text : str
        TOML with a ``[cobot]`` or a ``[chain]`` table.
    source : str
        Where the text comes from (a file name), prefixed to every message.

    Returns
    -------
    CobotParams or ChainParams

    Raises
    ------
    ValueError
        Malformed or too deeply nested TOML, or any error of :func:`params_from_dict`,
        prefixed with ``source``.
    """
    data = parse_toml(text, source)  # malformed, too deep, too long an integer
    try:
        return params_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    except TypeError as exc:  # pragma: no cover - every TypeError path is checked above
        raise ValueError(f"{source}: {exc}") from None


def load_params(path: str | os.PathLike[str]) -> CobotParams | ChainParams:
    """Load robot parameters from a TOML file.

    Parameters
    ----------
    path : path-like
        A TOML file with either a ``[cobot]`` table (fields of :class:`CobotParams`) or
        a ``[chain]`` table with ``[[chain.links]]`` and ``[[chain.gears]]`` arrays: a
        regular UTF-8 file of at most :data:`MAX_PARAMS_BYTES` bytes.

    Returns
    -------
    CobotParams or ChainParams

    Raises
    ------
    ValueError
        Missing, not a regular file, too large, not UTF-8, malformed TOML, unknown or
        missing field, invalid value: the message starts with the file name and names
        the offending item.
    """
    text = read_text_file(path, "parameter file", MAX_PARAMS_BYTES)
    return params_from_toml(text, str(path))


def _fmt(value: Any) -> str:
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{escaped}"'
    return repr(float(value))


def params_to_toml(params: CobotParams | ChainParams) -> str:
    """Render parameters as TOML text readable by :func:`load_params`."""
    lines = ["# cobot_design robot parameters (SI units, inertias about the centre of mass)"]
    if isinstance(params, CobotParams):
        lines.append("[cobot]")
        lines += [f"{k} = {_fmt(v)}" for k, v in asdict(params).items()]
    elif isinstance(params, ChainParams):
        lines += ["[chain]", f"name = {_fmt(params.name)}"]
        for link in params.links:
            lines.append("\n[[chain.links]]")
            lines += [f"{k} = {_fmt(v)}" for k, v in asdict(link).items()]
        for gear in params.gears:
            lines.append("\n[[chain.gears]]")
            lines += [f"{k} = {_fmt(v)}" for k, v in asdict(gear).items()]
    else:
        raise ValueError(f"params must be CobotParams or ChainParams, got {params!r}")
    return "\n".join(lines) + "\n"


def save_params(params: CobotParams | ChainParams, path: str | os.PathLike[str]) -> Path:
    """Save parameters to a TOML file, atomically.

    Parameters
    ----------
    params : CobotParams or ChainParams
    path : path-like

    Returns
    -------
    pathlib.Path
        The written file.
    """
    return atomic_write_text(path, params_to_toml(params))


def example_chain(n_links: int) -> ChainParams:
    """A planar N-link cobot built like the paper's (Table 1 of the paper), for examples.

    Chosen so that a chain of any N is comparable with the paper's arm:

    - the same reach, ``sum L_i = L1 + L2 = 0.55 m``, so the paper's paths (Eqs. 11, 12)
      lie in its workspace and the ellipse's rightmost point (0.55, 0) m stretches it as it
      stretches the paper's arm;
    - link lengths shrinking by the paper's ratio ``rho = L2 / L1 = 0.23 / 0.32`` from the
      base outwards, ``L_i = L_1 rho^(i - 1)`` (for N = 2 exactly 0.32 m and 0.23 m);
    - 2.0 kg/m of link (Table 1: 0.66 kg / 0.32 m = 2.06, 0.452 kg / 0.23 m = 1.97), the
      centre of mass at mid-link (Table 1: 0.50 L1, 0.51 L2) and the inertia about it
      ``0.2 m L^2`` (Table 1: 0.19 and 0.21 m L^2; a slender rod has 1/12, the rest is the
      gear train);
    - the paper's gear (``r_r = 0.0305 m``, ``r_s = 0.0075 m``) between every pair of
      neighbouring joints and :data:`DEFAULT_FRICTION` in every joint.

    Parameters
    ----------
    n_links : int
        Number of links N (>= 2).

    Returns
    -------
    ChainParams
        Named ``"example_chain{N}"``.

    Raises
    ------
    ValueError
        ``n_links`` not an integer >= 2.
    """
    if isinstance(n_links, bool) or not isinstance(n_links, int) or n_links < 2:
        raise ValueError(f"n_links must be an integer >= 2, got {n_links!r}")
    rho = 0.23 / 0.32
    L1 = 0.55 * (1.0 - rho) / (1.0 - rho**n_links)
    links = []
    for i in range(n_links):
        L = L1 * rho**i
        m = 2.0 * L
        links.append(LinkParams(length=L, com=0.5 * L, mass=m, inertia=0.2 * m * L * L))
    gears = tuple(GearParams(0.0305, 0.0075) for _ in range(n_links - 1))
    return ChainParams(tuple(links), gears, name=f"example_chain{n_links}")
