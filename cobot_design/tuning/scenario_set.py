"""Sets of scenarios: grids, random samples and held-out splits.

See the module notes of :mod:`~cobot_design.tuning.scenarios` (axes and range spellings).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .._validate import unknown_keys
from ..paths.generate import (
    FAMILIES,
    make_spec,
)
from ..simulation.human import HUMANS, human_parameter_names
from ._scenario_values import (
    FIELDS,
    GENERATE_KEYS,
    INT_KEYS,
    ROBOT_PARAMS,
    SPLIT_AXES,
    as_int,
    as_real,
)
from .scenario import Scenario

__all__ = ["ScenarioSet"]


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
    unknown = unknown_keys(data, GENERATE_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: unknown key {unknown[0]!r} (value {data[unknown[0]]!r}); "
            f"allowed: {list(GENERATE_KEYS)}"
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
    lo, hi = (as_int(f"{where}.seed", v, minimum=0) for v in seeds)
    if lo > hi:
        raise ValueError(f"{where}.seed must have lo <= hi, got {list(seeds)!r}")
    out: dict[str, Any] = {"families": list(fams), "seed": (lo, hi)}
    for k in ("margin", "scale"):
        if k in data:
            out[k] = as_real(f"{where}.{k}", data[k])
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
        lo, hi = (as_real(f"range of {key!r}", v) for v in data)
        if not lo <= hi:
            raise ValueError(f"range of {key!r} must have lo <= hi, got {list(data)!r}")
        if key in INT_KEYS:
            lo, hi = as_int(f"range of {key!r}", lo), as_int(f"range of {key!r}", hi)
        return kind, (lo, hi)
    if kind == "choice":
        if not isinstance(data, (list, tuple)) or not data:
            raise ValueError(f"choices of {key!r} must be a non-empty list, got {data!r}")
        return kind, list(data)
    tol = as_real(f"relative tolerance of {key!r}", data)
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
        n = as_int("n", n, minimum=1)
        seed = as_int("seed", seed, minimum=0)
        if not isinstance(ranges, Mapping):
            raise ValueError(f"ranges must be a mapping of axis to range, got {ranges!r}")
        parsed = {k: _parse_range(k, ranges[k]) for k in sorted(ranges)}
        for k in parsed:  # unknown axes fail before drawing
            if k not in FIELDS[1:] and k not in (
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
                        if k in INT_KEYS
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
        f = as_real("held_out_fraction", held_out_fraction)
        if not 0 < f < 1:
            raise ValueError(f"held_out_fraction must lie in (0, 1), got {held_out_fraction!r}")
        seed = as_int("seed", seed, minimum=0)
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
