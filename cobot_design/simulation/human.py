r"""Human operator models (docs/design-notes.md section 5): leader, pusher, none, and variants.

A human model is a force law on the end effector (N), evaluated continuously inside
the integrator (Eq. (1) of [1]_: the force enters as ``J^T F``): a
:class:`HumanModel` subclass declares the law's named, validated parameters and its one
:meth:`HumanModel.force` method; :data:`HUMANS` (filled by :func:`register_human`) is
the one registry of named models. Every built-in model is a :class:`Human`, the law

.. math::

    F = K (X_h(t) - X) + D (\dot X_h(t) - \dot X) - D_h \dot X
        + g \, f \, \hat T(s_h) + b + n_k

- ``X_h(t) = P(s_0 + \mathrm{pace} \cdot \mathrm{rate} \cdot t)``: the point of the path
  the human aims at, moving at ``pace`` times the reference's speed (held at the end of
  an open path);
- ``K, D``: impedance toward that point (the "leader", default 300 N/m, 30 N s/m);
- ``D_h``: the hand's own damping on the absolute velocity;
- ``f \hat T(s_h)``: a push of magnitude ``f`` along the unit tangent at the path point
  nearest to the end effector (the "pusher"; ``s_h`` is tracked by Newton steps at each
  sample and held in between). On an open path the push fades to zero over the last
  ``end_fade`` (m, default ``END_TOL_M``, the 5 mm of ``end_reached``) before the end it
  pushes toward and turns back past it: ``f`` is scaled by
  ``g = min(1, max(-1, d / end_fade))``, ``d`` the distance along the path still ahead,
  negative past the end (derivations/human_end_of_path.md, Eqs. (1)-(2)). Near the end
  the push is a spring on the end point, so a person who has brought the arm there
  holds it instead of pushing it past. A leader's aimed point stops at the end already,
  so every built-in model holds the end (a bias and noise remain: on
  ``generated:segment:12`` the biased leader rests 1.7 mm from the end, the noisy
  pusher within 0.6 mm of it);
- ``b``: a constant bias force; ``n_k``: white force noise of standard deviation
  ``noise_std`` per axis, drawn per sample from ``numpy.random.default_rng(seed)`` and
  held over the sample.

The parameters are runtime inputs of the compiled loop, so batches can mix the models of
one law; a new law (a new subclass) is a new loop structure. Inside
each sample the loop expands ``X_h`` to second order in time around the sample
(:mod:`~cobot_design.simulation.loop`; error about 1e-13 m at 1 kHz on the paper's paths).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import Field, asdict, dataclass, field, fields, replace
from typing import Any, ClassVar, Literal

import numpy as np

from .._validate import nonnegative, positive, real, real_array
from .vocabulary import END_TOL_M

__all__ = [
    "HumanModel",
    "HumanInputs",
    "Human",
    "HUMANS",
    "HUMAN_LAWS",
    "get_human",
    "register_human",
    "human_from_description",
    "human_parameter_names",
    "human_param",
    "N_HUMAN_PARAMS",
]

ParamKind = Literal["nonnegative", "real", "positive"]
_PARAM_KINDS = ("real", "nonnegative", "positive")
_CHECKS: dict[str, Callable[[str, Any], float]] = {
    "nonnegative": nonnegative,
    "real": real,
    "positive": positive,
}


def human_param(
    default: float | tuple[float, ...], kind: ParamKind = "real", unit: str = ""
) -> Any:
    """A named, validated parameter of a human force law (a dataclass field).

    Declared on a :class:`HumanModel` subclass, in the order the law's parameters enter
    the loop's constants: validated on construction (``kind``), packed by
    :meth:`HumanModel.vector`, handed to :meth:`HumanModel.force` by name (a CasADi
    symbol of the loop), and overridable by name in scenarios and settings files.

    Parameters
    ----------
    default : float or tuple of float
        Default value; a tuple makes a vector parameter of that length (e.g. a force).
    kind : {"real", "nonnegative", "positive"}
        Check applied to each entry.
    unit : str
        SI unit (for messages and documentation).

    Returns
    -------
    dataclasses.Field
        The field, with its kind, size and unit in its metadata.
    """
    if kind not in _PARAM_KINDS:
        raise ValueError(f"human_param kind must be one of {list(_PARAM_KINDS)}, got {kind!r}")
    size = len(default) if isinstance(default, tuple) else 1
    meta = {"human_param": kind, "size": size, "unit": unit}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class HumanInputs:
    """What a human force law sees inside the loop (CasADi ``SX`` 2-vectors, SI).

    Attributes
    ----------
    X_h, dX_h : casadi.SX
        The aimed point ``X_h(t)`` on the path (m) and its velocity (m/s): it moves at
        ``pace`` times the reference's speed (module notes).
    X, dX : casadi.SX
        End-effector position (m) and velocity (m/s).
    tangent : casadi.SX
        Unit tangent of the path at the point nearest the end effector.
    noise : casadi.SX
        This sample's force noise, N (zero unless ``noise_std > 0``).
    ahead, behind : casadi.SX or None
        Distance along an open path from the end effector to the path's end and from
        its start, m, negative beyond them (``|dP/ds| (s_1 - s_h) - (X - P) . T`` and
        ``|dP/ds| (s_h - s_0) + (X - P) . T`` at the nearest point,
        derivations/human_end_of_path.md, Eq. (2)); ``None`` on a closed path, which has
        no end. A law that drives the arm along the path should stop driving it at the
        end (:meth:`Human.force` turns its push into a hold).
    """

    X_h: Any
    dX_h: Any
    X: Any
    dX: Any
    tangent: Any
    noise: Any
    ahead: Any = None
    behind: Any = None


@dataclass(frozen=True)
class HumanModel(ABC):
    """A human force law on the end effector, with named, validated parameters.

    The pattern of ``sympy.physics.mechanics``' actuators: a subclass declares its
    parameters as fields (:func:`human_param`) and implements one method,
    :meth:`force`, the force expression in terms of them. The loop evaluates it at
    every RK4 stage (it enters the paper's Eq. (1) as ``J^T F``). Every model also has the
    aimed point's ``pace`` and the force noise (``noise_std``, ``seed``), which the
    loop supplies through :class:`HumanInputs`.

    The parameters are runtime inputs of the compiled loop (its constants), so models
    of one law share a loop and a batch can mix them; the law (the class) is part of
    the loop's structure. Register a named model with :func:`register_human`.

    Parameters
    ----------
    name : str
        Label (the preset name when registered).
    pace : float
        Speed of the aimed point relative to the reference (> 0; 1 = the paper's clock).
    noise_std : float
        Standard deviation of the per-sample force noise, N (>= 0).
    seed : int
        Seed of the noise sequence (non-negative integer).
    """

    #: Name of the force law (the key of :data:`HUMAN_LAWS`); set by each subclass.
    law: ClassVar[str] = ""

    name: str = "human"
    pace: float = human_param(1.0, "positive", "-")
    noise_std: float = human_param(0.0, "nonnegative", "N")
    seed: int = 0

    @classmethod
    def law_params(cls) -> tuple[Field, ...]:
        """The law's own parameters, in the order :meth:`vector` packs them first.

        Returns
        -------
        tuple of dataclasses.Field
            The :func:`human_param` fields other than ``pace`` and ``noise_std``.
        """
        return tuple(
            f for f in fields(cls) if "human_param" in f.metadata and f.name not in _COMMON
        )

    @classmethod
    def n_params(cls) -> int:
        """Length of :meth:`vector` (the law's parameters, then ``pace``, ``noise_std``).

        Returns
        -------
        int
        """
        return sum(f.metadata["size"] for f in cls.law_params()) + len(_COMMON)

    @classmethod
    def unpack(cls, vec: Any) -> dict[str, Any]:
        """Split a parameter vector (numbers or CasADi symbols) by name.

        Parameters
        ----------
        vec : casadi.SX or numpy.ndarray, length :meth:`n_params`
            As :meth:`vector` packs it.

        Returns
        -------
        dict of str to Any
            Each parameter (a scalar, or a slice for a vector parameter) by name,
            ``pace`` and ``noise_std`` included.
        """
        out: dict[str, Any] = {}
        i = 0
        for f in cls.law_params():
            k = f.metadata["size"]
            out[f.name] = vec[i] if k == 1 else vec[i : i + k]
            i += k
        for name in _COMMON:
            out[name] = vec[i]
            i += 1
        return out

    @classmethod
    @abstractmethod
    def force(cls, p: Mapping[str, Any], inputs: HumanInputs) -> Any:
        """The force on the end effector, N (a CasADi expression, 2 x 1).

        Parameters
        ----------
        p : mapping of str to casadi.SX
            The parameters by name (:meth:`unpack` of the loop's constants): symbols,
            so one compiled loop serves every model of the law.
        inputs : HumanInputs
            Aimed point and its velocity, end-effector position and velocity, path
            tangent, noise, and the distances to an open path's end and start (a law
            that drives the arm along the path should stop at the end, as
            :meth:`Human.force` does).

        Returns
        -------
        casadi.SX
            ``F`` (2 x 1), N.
        """

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.law:
            known = HUMAN_LAWS.get(cls.law)
            if known is not None and known.__qualname__ != cls.__qualname__:
                raise ValueError(
                    f"human law {cls.law!r} is already {known.__module__}.{known.__qualname__}"
                )
            HUMAN_LAWS[cls.law] = cls

    def __post_init__(self) -> None:
        if not type(self).law:
            raise ValueError(f"{type(self).__name__} sets no class attribute 'law'")
        set_ = object.__setattr__
        for f in fields(self):
            kind = f.metadata.get("human_param")
            if kind is None:
                continue
            value = getattr(self, f.name)
            if f.metadata["size"] == 1:
                set_(self, f.name, _CHECKS[kind](f"human {f.name}", value))
                continue
            arr = real_array(
                f"human {f.name}", value, (f.metadata["size"],), unit=f.metadata["unit"]
            )
            for x in arr:
                _CHECKS[kind](f"human {f.name}", x)
            set_(self, f.name, tuple(float(x) for x in arr))
        # numpy.random.default_rng takes non-negative integers only: refuse the rest here,
        # naming the field (a negative seed failed later, inside numpy, without a name)
        seed = self.seed
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, float, np.number)):
            raise ValueError(f"human seed must be a non-negative integer, got {seed!r}")
        whole = isinstance(seed, (int, np.integer)) or (
            bool(np.isfinite(seed)) and float(seed).is_integer()
        )
        if not (whole and seed >= 0):
            raise ValueError(f"human seed must be a non-negative integer, got {seed!r}")
        set_(self, "seed", int(seed))

    def vector(self) -> np.ndarray:
        """Parameters in graph order, as the simulation graph takes them.

        Returns
        -------
        numpy.ndarray, shape (n_params(),)
            The law's parameters (:meth:`law_params`, in declaration order, vectors
            flattened), then ``pace`` (-) and ``noise_std`` (N).
        """
        # the fields are frozen and validated to floats and tuples of them in
        # __post_init__, so the vector is made once per instance (a copy is returned)
        vec = self.__dict__.get("_vector")
        if vec is None:
            parts = [np.atleast_1d(getattr(self, f.name)) for f in self.law_params()]
            parts += [np.atleast_1d(getattr(self, name)) for name in _COMMON]
            vec = np.concatenate(parts).astype(float)
            vec.setflags(write=False)
            object.__setattr__(self, "_vector", vec)
        return vec.copy()

    def noise(self, n_steps: int) -> np.ndarray:
        """Per-sample force noise, held over each sample.

        Parameters
        ----------
        n_steps : int
            Number of samples.

        Returns
        -------
        numpy.ndarray, shape (n_steps, 2)
            Force noise, N, drawn from ``numpy.random.default_rng(seed)`` (zeros if
            ``noise_std = 0``); the same for the same seed.
        """
        return self.noise_blocks()(n_steps)

    def noise_blocks(self) -> Callable[[int], np.ndarray]:
        """The same noise sequence as :meth:`noise`, drawn block by block.

        A long run draws its noise as it goes instead of tabulating it whole; the
        blocks, concatenated, are :meth:`noise` of their total length (one generator
        seeded with :attr:`seed`, read in order).

        Returns
        -------
        callable
            ``next_block(m)``: the next ``m`` samples' noise, ``(m, 2)``, N.
        """
        rng = np.random.default_rng(self.seed)
        std = self.noise_std

        def next_block(m: int) -> np.ndarray:
            if std == 0:
                return np.zeros((m, 2))
            return std * rng.standard_normal((m, 2))

        return next_block

    def with_(self, **changes: Any) -> HumanModel:
        """A copy with some fields changed (validated).

        Parameters
        ----------
        **changes
            Field values, e.g. ``pace=1.25`` or ``seed=3``.

        Returns
        -------
        HumanModel
            The modified copy (same law).
        """
        return replace(self, **changes)

    def describe(self) -> dict[str, Any]:
        """Plain description for result metadata.

        Returns
        -------
        dict of str to Any
            ``law`` (the key of :data:`HUMAN_LAWS`) and every field by name (vector
            parameters as tuples), JSON-serialisable; :func:`human_from_description`
            reads it back.
        """
        # made once per instance (every result's metadata describes its human) when every
        # value is immutable, so a shallow copy is a fresh, independent description; a
        # subclass field holding a mutable value is described anew at every call
        got = self.__dict__.get("_description")
        if got is not None:
            return dict(got)
        out = {"law": self.law, **asdict(self)}
        if all(_immutable(v) for v in out.values()):
            object.__setattr__(self, "_description", dict(out))
        return out


_COMMON = ("pace", "noise_std")  # parameters every law has, packed last


def _immutable(value: Any) -> bool:
    """Whether a described value is a scalar or a (nested) tuple of scalars."""
    if isinstance(value, tuple):
        return all(_immutable(v) for v in value)
    return value is None or isinstance(value, (str, bool, int, float, np.number))


#: The force laws by name (filled as :class:`HumanModel` subclasses are defined).
HUMAN_LAWS: dict[str, type[HumanModel]] = {}


@dataclass(frozen=True)
class Human(HumanModel):
    """The impedance-and-push operator (module docstring for the force law).

    Every built-in preset (:data:`HUMANS`) is one of these.

    Parameters
    ----------
    name : str
        Label (default ``"leader"``).
    pace : float
        Speed of the aimed point relative to the reference (> 0; 1 = the paper's clock).
    noise_std : float
        Standard deviation of the per-sample force noise, N (>= 0).
    seed : int
        Seed of the noise sequence (non-negative integer).
    stiffness : float
        ``K``, N/m (>= 0).
    damping : float
        ``D``, N s/m (>= 0), on the velocity relative to the aimed point.
    hand_damping : float
        ``D_h``, N s/m (>= 0), on the absolute velocity.
    push_force : float
        ``f``, N, along the path tangent at the nearest point (negative pushes backwards).
    bias : tuple of float
        ``b``, N.
    end_fade : float
        Length before the end of an open path (the end the push points to) over which
        the push fades to zero, and past it over which it turns back to ``-f``, m
        (> 0; module notes).
    """

    law: ClassVar[str] = "impedance"

    name: str = "leader"
    stiffness: float = human_param(300.0, "nonnegative", "N/m")
    damping: float = human_param(30.0, "nonnegative", "N s/m")
    hand_damping: float = human_param(0.0, "nonnegative", "N s/m")
    push_force: float = human_param(0.0, "real", "N")
    bias: tuple[float, float] = human_param((0.0, 0.0), "real", "N")
    end_fade: float = human_param(END_TOL_M, "positive", "m")

    @classmethod
    def force(cls, p: Mapping[str, Any], inputs: HumanInputs) -> Any:
        """``F = K (X_h - X) + D (dX_h - dX) - D_h dX + g f T + b + n`` (module notes).

        Parameters
        ----------
        p : mapping of str to casadi.SX
            ``stiffness``, ``damping``, ``hand_damping``, ``push_force``, ``bias``.
        inputs : HumanInputs
            As :meth:`HumanModel.force`.

        Returns
        -------
        casadi.SX
            ``F`` (2 x 1), N.
        """
        K, D, Dh, f = p["stiffness"], p["damping"], p["hand_damping"], p["push_force"]
        X, dX = inputs.X, inputs.dX
        push = f * inputs.tangent
        if inputs.ahead is not None:  # an open path: hold the end pushed to
            import casadi as ca

            room = ca.if_else(f >= 0, inputs.ahead, inputs.behind)
            # derivations/human_end_of_path.md, Eq. (1)
            push = push * ca.fmin(1.0, ca.fmax(-1.0, room / p["end_fade"]))
        return (
            K * (inputs.X_h - X)
            + D * (inputs.dX_h - dX)
            - Dh * dX
            + push
            + p["bias"]
            + inputs.noise
        )


#: Length of :meth:`Human.vector` (the impedance law's parameter vector).
N_HUMAN_PARAMS = Human.n_params()


#: The human models by name, the one registry (:func:`register_human` adds to it): the
#: leader of docs/design-notes.md section 5, a pusher whose 0.5 N push
#: against a 30 N s/m hand damping settles near the circle's 16.8 mm/s, no force, and
#: the robustness variants.
HUMANS: dict[str, HumanModel] = {
    "leader": Human("leader"),
    "pusher": Human("pusher", stiffness=0.0, damping=0.0, hand_damping=30.0, push_force=0.5),
    "none": Human("none", stiffness=0.0, damping=0.0),
    "noisy-leader": Human("noisy-leader", noise_std=1.0),
    "biased-leader": Human("biased-leader", bias=(0.5, 0.0)),
    "slow-leader": Human("slow-leader", pace=0.8),
    "fast-leader": Human("fast-leader", pace=1.25),
    "noisy-pusher": Human(
        "noisy-pusher",
        stiffness=0.0,
        damping=0.0,
        hand_damping=30.0,
        push_force=0.5,
        noise_std=1.0,
    ),
}


def register_human(model: HumanModel, *, overwrite: bool = False) -> HumanModel:
    """Add a named human model to :data:`HUMANS` (the one registry of human models).

    The CLI's ``--human``, the scenarios' ``human`` field (and ``"all"``), settings
    files and :func:`get_human` read :data:`HUMANS`; a model of a new law (a
    :class:`HumanModel` subclass) brings its parameters to scenarios by name
    (:func:`human_parameter_names`).

    Parameters
    ----------
    model : HumanModel
        The model; its ``name`` is the key.
    overwrite : bool
        Replace a model already registered under that name.

    Returns
    -------
    HumanModel
        ``model``.

    Raises
    ------
    ValueError
        Not a :class:`HumanModel`, its name not a non-empty string, its force law not a
        2-vector of the law's inputs (checked on CasADi symbols, so that a wrong law is
        refused here and not deep inside the loop's build), or the name is taken (and
        not ``overwrite``).
    """
    if not isinstance(model, HumanModel):
        raise ValueError(f"register_human takes a HumanModel, got {model!r}")
    if not isinstance(model.name, str) or not model.name:
        raise ValueError(f"human model name must be a non-empty string, got {model.name!r}")
    _check_force_law(model)
    if model.name in HUMANS and not overwrite:
        raise ValueError(f"human model {model.name!r} is already registered")
    HUMANS[model.name] = model
    return model


def _check_force_law(model: HumanModel) -> None:
    """Refuse a force law that fails on, or does not return a 2-vector of, symbolic inputs."""
    import casadi as ca

    law = type(model)
    hp = law.unpack(ca.SX.sym("p", law.n_params()))
    closed = HumanInputs(*(ca.SX.sym(k, 2) for k in ("X_h", "dX_h", "X", "dX", "t", "w")))
    open_ = replace(closed, ahead=ca.SX.sym("ahead"), behind=ca.SX.sym("behind"))
    for inputs in (closed, open_):  # a closed path's inputs, then an open path's
        try:
            force = ca.SX(law.force(hp, inputs))
        except Exception as exc:  # the user's law: any error, named in one line
            text = " ".join(f"{type(exc).__name__}: {exc}".split())
            raise ValueError(
                f"human model {model.name!r}: its force law fails on symbolic inputs "
                f"({text[:200]})"
            ) from None
        if force.shape != (2, 1):
            raise ValueError(
                f"human model {model.name!r}: force must return a 2-vector (N), got shape "
                f"{force.shape[0]}x{force.shape[1]}"
            )


def human_parameter_names() -> tuple[str, ...]:
    """Scalar parameters of the registered models' laws, as scenarios may vary them.

    Returns
    -------
    tuple of str
        Every scalar :func:`human_param` of the laws of :data:`HUMANS` (vector ones
        such as ``bias`` are set whole, through ``human_params``), in the order the
        laws declare them, the law's own first, then ``noise_std`` and ``pace``.
    """
    names: list[str] = []
    for law in dict.fromkeys(type(h) for h in HUMANS.values()):
        for f in law.law_params():
            if f.metadata["size"] == 1 and f.name not in names:
                names.append(f.name)
    return (*names, "noise_std", "pace")


def get_human(name: str | HumanModel, **overrides: Any) -> HumanModel:
    """Return a registered human by name (see :data:`HUMANS`), optionally modified.

    Parameters
    ----------
    name : str or HumanModel
        A key of :data:`HUMANS`, or a model (returned as is unless overridden).
    **overrides
        Fields to change, e.g. ``seed=3`` or ``push_force=1.0``.

    Returns
    -------
    HumanModel
        The model, or a validated copy with the overrides.

    Raises
    ------
    ValueError
        Unknown name (listing the choices), unknown field (listing the model's) or
        invalid value.
    """
    if isinstance(name, HumanModel):
        human = name
    else:
        try:
            human = HUMANS[name]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown human model {name!r}; choose one of {sorted(HUMANS)}"
            ) from None
    known = [f.name for f in fields(human)]
    for key in overrides:
        if key not in known:
            raise ValueError(
                f"unknown parameter {key!r} of human model {human.name!r} "
                f"(law {human.law!r}); known: {known}"
            )
    return replace(human, **overrides) if overrides else human


def human_from_description(description: Mapping[str, Any]) -> HumanModel:
    """The model :meth:`HumanModel.describe` described (e.g. in result metadata).

    Parameters
    ----------
    description : mapping
        ``law`` (default ``"impedance"``, as metadata written before laws were named)
        and the fields; lists are read as tuples.

    Returns
    -------
    HumanModel

    Raises
    ------
    ValueError
        Unknown law (listing :data:`HUMAN_LAWS`), unknown field or invalid value.
    """
    d = {k: tuple(v) if isinstance(v, list) else v for k, v in description.items()}
    law = d.pop("law", Human.law)
    if law not in HUMAN_LAWS:
        raise ValueError(f"unknown human law {law!r}; known: {sorted(HUMAN_LAWS)}")
    cls: Any = HUMAN_LAWS[law]  # a concrete subclass, whose fields are checked below
    known = [f.name for f in fields(cls)]
    for key in d:
        if key not in known:
            raise ValueError(f"unknown field {key!r} of human law {law!r}; known: {known}")
    return cls(**d)
