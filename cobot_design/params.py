"""Validated robot parameters: the paper's 2-link cobot and planar N-link chains.

Units are SI throughout: lengths in m, masses in kg, inertias in kg m^2 (about each
link's centre of mass), viscous joint friction in N m s/rad, gear radii in m.

The paper's robot (Table 1 of [1]_) is :class:`CobotParams`; it is the N = 2 case of
:class:`ChainParams`, a planar serial chain whose neighbouring joints are coupled by a
differential (planetary) gear train with ring radius ``r_r`` and sun radius ``r_s``.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot",
   Table 1 (physical parameters) and Eq. (1) (gear constraint).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from ._io import atomic_write_text
from ._validate import nonnegative, positive, real

__all__ = [
    "LinkParams",
    "GearParams",
    "ChainParams",
    "CobotParams",
    "DEFAULT_FRICTION",
    "load_params",
    "save_params",
]

#: Default viscous joint friction, N m s/rad. The paper gives no value for B (Eq. 1);
#: this small value is an assumption of this toolbox, exposed so users can change it.
DEFAULT_FRICTION = 1.0e-3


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
        set_(self, "length", positive(prefix + "length", self.length))
        set_(self, "com", real(prefix + "com", self.com))
        if not 0.0 <= self.com <= self.length:
            raise ValueError(
                f"{prefix}com must lie in [0, length={self.length!r}], got {self.com!r}"
            )
        set_(self, "mass", positive(prefix + "mass", self.mass))
        set_(self, "inertia", nonnegative(prefix + "inertia", self.inertia))
        set_(self, "friction", nonnegative(prefix + "friction", self.friction))


@dataclass(frozen=True)
class GearParams:
    """A differential gear train coupling joint k and joint k + 1 (Eq. 1 of [1]_).

    Parameters
    ----------
    ring_radius : float
        Ring gear radius r_r, m (> 0).
    sun_radius : float
        Sun gear radius r_s, m (> 0); the sun is driven by the CVT motor at w_s.
    """

    ring_radius: float
    sun_radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "ring_radius", positive("ring_radius", self.ring_radius))
        object.__setattr__(self, "sun_radius", positive("sun_radius", self.sun_radius))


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
        A label used in reports and file names.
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
    """The paper's 2-link planar cobot with one differential gear (Table 1 of [1]_).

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
        for name in ("L1", "L2", "m1", "m2", "r_r", "r_s"):
            set_(self, name, positive(name, getattr(self, name)))
        for name in ("I1", "I2", "b1", "b2"):
            set_(self, name, nonnegative(name, getattr(self, name)))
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
    unknown = sorted(set(given) - allowed)
    if unknown:
        raise ValueError(
            f"unknown field {unknown[0]!r} in {where} (value {given[unknown[0]]!r}); "
            f"allowed fields: {sorted(allowed)}"
        )


def params_from_dict(data: dict[str, Any]) -> CobotParams | ChainParams:
    """Build parameters from a plain mapping, as read from TOML.

    A mapping with a ``cobot`` table gives :class:`CobotParams`; one with ``links``
    (array of tables) and ``gears`` gives :class:`ChainParams`.

    Raises
    ------
    ValueError
        On unknown fields or invalid values, naming the field and the value.
    """
    _reject_unknown("parameter file", data, {"cobot", "chain"})
    if "cobot" in data and "chain" in data:
        raise ValueError("parameter file must hold either [cobot] or [chain], not both")
    if "cobot" in data:
        table = data["cobot"]
        _reject_unknown("[cobot]", table, _COBOT_FIELDS)
        return CobotParams(**table)
    if "chain" in data:
        table = data["chain"]
        _reject_unknown("[chain]", table, {"name", "links", "gears"})
        links = []
        for i, link in enumerate(table.get("links", [])):
            _reject_unknown(f"[[chain.links]] #{i + 1}", link, _LINK_FIELDS)
            links.append(LinkParams(**link))
        gears = []
        for i, gear in enumerate(table.get("gears", [])):
            _reject_unknown(f"[[chain.gears]] #{i + 1}", gear, _GEAR_FIELDS)
            gears.append(GearParams(**gear))
        return ChainParams(tuple(links), tuple(gears), name=str(table.get("name", "chain")))
    raise ValueError("parameter file must hold a [cobot] or a [chain] table, found neither")


def load_params(path: str | os.PathLike[str]) -> CobotParams | ChainParams:
    """Load robot parameters from a TOML file.

    Parameters
    ----------
    path : path-like
        A TOML file with either a ``[cobot]`` table (fields of :class:`CobotParams`) or
        a ``[chain]`` table with ``[[chain.links]]`` and ``[[chain.gears]]`` arrays.

    Returns
    -------
    CobotParams or ChainParams

    Raises
    ------
    ValueError
        Unknown field, invalid value or malformed TOML, naming the offending item.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    return params_from_dict(data)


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
