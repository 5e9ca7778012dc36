r"""Human operator models (docs/design-notes.md section 5): leader, pusher, none, and variants.

Every model is one parametrised force law on the end effector (N), evaluated
continuously inside the integrator (Eq. (1) of [1]_: the force enters as ``J^T F``):

.. math::

    F = K (X_h(t) - X) + D (\dot X_h(t) - \dot X) - D_h \dot X
        + f \, \hat T(s_h) + b + n_k

- ``X_h(t) = P(s_0 + \mathrm{pace} \cdot \mathrm{rate} \cdot t)``: the point of the path
  the human aims at, moving at ``pace`` times the reference's speed (held at the end of
  an open path);
- ``K, D``: impedance toward that point (the "leader", default 300 N/m, 30 N s/m);
- ``D_h``: the hand's own damping on the absolute velocity;
- ``f \hat T(s_h)``: a push of magnitude ``f`` along the unit tangent at the path point
  nearest to the end effector (the "pusher"; ``s_h`` is tracked by Newton steps at each
  sample and held in between);
- ``b``: a constant bias force; ``n_k``: white force noise of standard deviation
  ``noise_std`` per axis, drawn per sample from ``numpy.random.default_rng(seed)`` and
  held over the sample.

Because the human kind is only a parameter vector, batches can mix human models. Inside
each sample the loop expands ``X_h`` to second order in time around the sample
(:mod:`~cobot_design.simulation.loop`; error about 1e-13 m at 1 kHz on the paper's paths).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from .._validate import nonnegative, positive, real, real_array

__all__ = ["Human", "HUMANS", "get_human", "N_HUMAN_PARAMS"]

#: Length of :meth:`Human.vector`.
N_HUMAN_PARAMS = 8


@dataclass(frozen=True)
class Human:
    """A human operator model (module docstring for the force law).

    Parameters
    ----------
    name : str
        Label.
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
    noise_std : float
        Standard deviation of the per-sample force noise, N (>= 0).
    pace : float
        Speed of the aimed point relative to the reference (> 0; 1 = the paper's clock).
    seed : int
        Seed of the noise sequence.
    """

    name: str = "leader"
    stiffness: float = 300.0
    damping: float = 30.0
    hand_damping: float = 0.0
    push_force: float = 0.0
    bias: tuple[float, float] = (0.0, 0.0)
    noise_std: float = 0.0
    pace: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for k in ("stiffness", "damping", "hand_damping", "noise_std"):
            set_(self, k, nonnegative(f"human {k}", getattr(self, k)))
        set_(self, "push_force", real("human push_force", self.push_force))
        set_(self, "pace", positive("human pace", self.pace))
        bias = real_array("human bias", self.bias, (2,), unit="N")
        set_(self, "bias", (float(bias[0]), float(bias[1])))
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
        numpy.ndarray, shape (N_HUMAN_PARAMS,)
            ``[K (N/m), D (N s/m), D_h (N s/m), f (N), b_x (N), b_y (N), pace (-),
            noise_std (N)]``.
        """
        return np.array(
            [
                self.stiffness,
                self.damping,
                self.hand_damping,
                self.push_force,
                *self.bias,
                self.pace,
                self.noise_std,
            ]
        )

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

    def with_(self, **changes: Any) -> Human:
        """A copy with some fields changed (validated).

        Parameters
        ----------
        **changes
            Field values, e.g. ``pace=1.25`` or ``seed=3``.

        Returns
        -------
        Human
            The modified copy.
        """
        return replace(self, **changes)

    def describe(self) -> dict[str, Any]:
        """Plain description for result metadata.

        Returns
        -------
        dict of str to Any
            Every field by name (``bias`` as a tuple, N), JSON-serialisable.
        """
        return asdict(self)


#: Named presets: the leader of docs/design-notes.md section 5, a pusher whose 0.5 N push
#: against a 30 N s/m hand damping settles near the circle's 16.8 mm/s, no force, and
#: the robustness variants.
HUMANS: dict[str, Human] = {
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


def get_human(name: str | Human, **overrides: Any) -> Human:
    """Return a preset human by name (see :data:`HUMANS`), optionally modified.

    Parameters
    ----------
    name : str or Human
        A key of :data:`HUMANS`, or a model (returned as is unless overridden).
    **overrides
        Fields to change, e.g. ``seed=3`` or ``push_force=1.0``.

    Returns
    -------
    Human
        The preset, or a validated copy with the overrides.

    Raises
    ------
    ValueError
        Unknown name (listing the choices) or invalid field.
    """
    if isinstance(name, Human):
        human = name
    else:
        try:
            human = HUMANS[name]
        except (KeyError, TypeError):
            raise ValueError(
                f"unknown human model {name!r}; choose one of {sorted(HUMANS)}"
            ) from None
    return replace(human, **overrides) if overrides else human
