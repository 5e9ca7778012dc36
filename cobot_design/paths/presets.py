"""The paper's two reference paths and initial conditions, as presets.

Each preset holds its parametric curve as a CasADi Function of time ``t`` (s) giving the
desired end-effector position ``X_d(t)`` (m), from which velocity and acceleration are
obtained by automatic differentiation: one definition serves numpy evaluation,
simulation graphs and C export.

- Circle, Eq. (11) of [1]_: ``t_n = 2 pi t / t_f - pi``, ``t_f = 30 s``,
  ``x = 0.38 + 0.08 cos(t_n)``, ``y = -0.20 - 0.08 sin(t_n)``; initial pose Table 2.
- Ellipse, Eq. (12) of [1]_: ``t_n = pi t / t_f - pi / 2``, ``t_f = 20 s``,
  ``x = 0.45 + 0.10 cos(t_n)``, ``y = -0.04 sin(t_n)``; initial pose Table 3.

The ellipse's printed initial pose (Table 3) maps by forward kinematics to
(0.45, -0.04) m, while Eq. (12) gives (0.45, +0.04) m at t = 0 (docs/design-notes.md, section 4,
item 5): :attr:`PaperExperiment.start_mismatch` reports the gap, and the simulation layer
decides how to handle it. The ellipse's rightmost point (0.55, 0) m equals L1 + L2: the arm
is fully stretched there (q2 = 0, det J = 0).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK
from .._validate import real_array
from ._derivatives import derivative_functions

__all__ = [
    "PaperExperiment",
    "circle",
    "ellipse",
    "PAPER_EXPERIMENTS",
    "PAPER_DURATIONS",
    "get_experiment",
]

#: Duration of each preset, s (Eqs. 11 and 12): known without building its CasADi graphs.
PAPER_DURATIONS = {"circle": 30.0, "ellipse": 20.0}


@dataclass(frozen=True)
class PaperExperiment:
    """One of the paper's experiments: a time-parametrised path and an initial state.

    Attributes
    ----------
    name : str
        ``"circle"`` or ``"ellipse"``.
    t_f : float
        Duration, s.
    q0 : numpy.ndarray
        Initial joint angles (Table 2 or 3), rad.
    dq0 : numpy.ndarray
        Initial joint velocities, rad/s (zero in the paper).
    equation : str
        The paper's equation number of the path.
    functions : dict of str to casadi.Function
        ``P(t) -> X``, ``dP(t) -> dX``, ``ddP(t) -> ddX`` of the desired end-effector
        path (the keys of every :class:`~cobot_design.paths.curves.Curve`).
    closed : bool
        Whether the path is a loop, ``X_d(t + t_f) = X_d(t)`` (the circle), or open
        (the half ellipse).
    """

    name: str
    t_f: float
    q0: np.ndarray
    dq0: np.ndarray
    equation: str
    functions: dict[str, ca.Function] = field(repr=False)
    closed: bool = False

    def X_d(self, t: float | np.ndarray) -> np.ndarray:
        """Desired position(s), m.

        Parameters
        ----------
        t : float or array_like
            Time(s), s, in [0, t_f].

        Returns
        -------
        numpy.ndarray
            Position(s), m: shape (2,) for a scalar ``t``, (len(t), 2) otherwise.
        """
        return self._eval("P", t)

    def dX_d(self, t: float | np.ndarray) -> np.ndarray:
        """Desired velocity(ies), m/s.

        Parameters
        ----------
        t : float or array_like
            Time(s), s, in [0, t_f].

        Returns
        -------
        numpy.ndarray
            Velocity(ies), m/s: shape (2,) for a scalar ``t``, (len(t), 2) otherwise.
        """
        return self._eval("dP", t)

    def ddX_d(self, t: float | np.ndarray) -> np.ndarray:
        """Desired acceleration(s), m/s^2.

        Parameters
        ----------
        t : float or array_like
            Time(s), s, in [0, t_f].

        Returns
        -------
        numpy.ndarray
            Acceleration(s), m/s^2: shape (2,) for a scalar ``t``, (len(t), 2) otherwise.
        """
        return self._eval("ddP", t)

    def _eval(self, key: str, t: float | np.ndarray) -> np.ndarray:
        arr = real_array("t", t, unit="s")
        f = self.functions[key]
        if arr.ndim == 0:
            return np.array(f(float(arr))).ravel()
        with CASADI_LOCK:  # map builds a Function, and dropping it frees graph nodes
            return np.array(f.map(arr.size)(arr.reshape(1, -1))).T

    def start_mismatch(self, forward_kinematics: Callable[[np.ndarray], np.ndarray]) -> float:
        """Distance, m, between FK of the initial pose and the path's start ``X_d(0)``.

        Parameters
        ----------
        forward_kinematics : callable
            ``q -> X`` (for example ``numeric_model().forward_kinematics``).

        Returns
        -------
        float
            The distance, m (about 0.08 m for the ellipse: docs/design-notes.md 4.5).
        """
        return float(np.linalg.norm(forward_kinematics(self.q0) - self.X_d(0.0)))


#: The presets' Functions, built once per process and kept (:func:`_functions`).
_FUNCTIONS: dict[str, dict[str, ca.Function]] = {}


def _functions(name: str, build: Callable[[ca.SX], ca.SX]) -> dict[str, ca.Function]:
    """``P``, ``dP``, ``ddP`` of the preset ``name`` (``build(t) -> X``), built once.

    Built holding :data:`~cobot_design._threads.CASADI_LOCK` and never freed: with
    each call building its own, four threads calling :func:`get_experiment` crashed in
    2 of 30 runs on a loaded machine (0 of 40 since), one thread building under the
    lock while another, outside it, dropped the experiment it had just made (freeing
    its Functions and their expression graphs).
    """
    with CASADI_LOCK:
        if name not in _FUNCTIONS:
            t = ca.SX.sym("t")
            _FUNCTIONS[name] = derivative_functions(name, build(t), t)
        return dict(_FUNCTIONS[name])


def circle() -> PaperExperiment:
    """The paper's circle, Eq. (11), with Table 2's initial conditions.

    Returns
    -------
    PaperExperiment
        The 30 s circle of radius 0.08 m about (0.38, -0.20) m.
    """
    t_f = PAPER_DURATIONS["circle"]

    def build(t: ca.SX) -> ca.SX:
        tn = 2 * np.pi * t / t_f - np.pi
        return ca.vertcat(0.38 + 0.08 * ca.cos(tn), -0.20 - 0.08 * ca.sin(tn))

    return PaperExperiment(
        name="circle",
        t_f=t_f,
        q0=np.array([-1.2675, -4.5396]),
        dq0=np.zeros(2),
        equation="Eq. (11), Table 2",
        functions=_functions("circle", build),
        closed=True,
    )


def ellipse() -> PaperExperiment:
    """The paper's ellipse, Eq. (12), with Table 3's initial conditions.

    Returns
    -------
    PaperExperiment
        The 20 s half ellipse with semi-axes 0.10 m and 0.04 m about (0.45, 0) m.
    """
    t_f = PAPER_DURATIONS["ellipse"]

    def build(t: ca.SX) -> ca.SX:
        tn = np.pi * t / t_f - np.pi / 2
        return ca.vertcat(0.45 + 0.10 * ca.cos(tn), -0.04 * ca.sin(tn))

    return PaperExperiment(
        name="ellipse",
        t_f=t_f,
        q0=np.array([-0.5896, -5.0503]),
        dq0=np.zeros(2),
        equation="Eq. (12), Table 3",
        functions=_functions("ellipse", build),
        closed=False,
    )


PAPER_EXPERIMENTS = {"circle": circle, "ellipse": ellipse}


def get_experiment(name: str) -> PaperExperiment:
    """Return the paper's experiment ``"circle"`` or ``"ellipse"``.

    Parameters
    ----------
    name : {"circle", "ellipse"}
        Eq. (11) with Table 2, or Eq. (12) with Table 3.

    Returns
    -------
    PaperExperiment
        A new instance.

    Raises
    ------
    ValueError
        For another name.
    """
    try:
        return PAPER_EXPERIMENTS[name]()
    except KeyError:
        raise ValueError(
            f"unknown experiment {name!r}; choose one of {sorted(PAPER_EXPERIMENTS)}"
        ) from None
