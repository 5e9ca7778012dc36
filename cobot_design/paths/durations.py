r"""Durations of generated-path tasks: the human's steady speed and the start-up allowance.

A generated path (:mod:`cobot_design.paths.generate`) is traversed by a human model in
the time :func:`traversal_duration` predicts: the length over the speed at which the
human's drive settles (:func:`human_speed`; for a pusher, where its push balances its
damping, ``v = (f + D pace v_nom) / (D + D_h)``, the force law of
:mod:`cobot_design.simulation.human` along the path), plus the start-up time of the arm
from rest, :func:`start_allowance` ``= 2 tau ln(1 / kappa)`` with ``kappa`` the stall
index of the path's start pose (:func:`start_stall_index`;
``derivations/velocity_ratio_startup.md``, section 6, Eq. (S12)), times a slack of
:data:`DURATION_SLACK`. Units: SI (m, s, N), angles in radians.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from ..params import ChainParams, CobotParams
from .generate import NOMINAL_SPEED, GeneratedPath, generated_path, parse_spec
from .ik import inverse_kinematics

__all__ = [
    "DURATION_SLACK",
    "START_TIME_CONSTANT",
    "STALL_INDEX_FLOOR",
    "HumanSpeedModel",
    "human_speed",
    "start_stall_index",
    "start_allowance",
    "traversal_duration",
]

#: Slack of :func:`traversal_duration` over the predicted traversal time (as the
#: tuner's path-indexed scenarios, :data:`cobot_design.tuning.scenarios.PATH_INDEXED_SLACK`).
DURATION_SLACK = 1.25
#: Time constant, s, of the path speed's growth from the start creep
#: (derivations/velocity_ratio_startup.md, section 6, Eq. S12), measured on the
#: development seeds of ``benchmarks/bench_generalisation.py``.
START_TIME_CONSTANT = 1.0
#: Smallest stall index used by :func:`start_allowance` (a path start whose tangent is
#: exactly across the admitted motion would give an infinite allowance; section 6).
STALL_INDEX_FLOOR = 0.01


class HumanSpeedModel(Protocol):
    """What :func:`human_speed` reads of a human model.

    A :class:`~cobot_design.simulation.human.Human` has these fields (N/m, N s/m, N).
    """

    @property
    def stiffness(self) -> float:
        """Pull toward the human's target, N/m."""
        ...

    @property
    def damping(self) -> float:
        """Damping of the pull, N s/m."""
        ...

    @property
    def hand_damping(self) -> float:
        """Damping of the hand on the end effector, N s/m."""
        ...

    @property
    def push_force(self) -> float:
        """Push along the path's tangent, N."""
        ...

    @property
    def pace(self) -> float:
        """The human's pace relative to the path's nominal traversal."""
        ...


def human_speed(human: HumanSpeedModel, nominal_speed: float = NOMINAL_SPEED) -> float:
    """Predicted steady speed of a human along a path, m/s (module notes).

    Parameters
    ----------
    human : Human
        Any object with ``stiffness`` (N/m), ``damping``, ``hand_damping`` (N s/m),
        ``push_force`` (N) and ``pace``.
    nominal_speed : float
        Speed of the path's default traversal, m/s.

    Returns
    -------
    float
        ``pace * nominal_speed`` for a human with stiffness (it leads to a moving
        point); ``(f + D pace v_nom) / (D + D_h)`` without stiffness; ``inf`` for a
        push against no damping (limited by the robot's friction only); ``0`` when the
        human does not move the robot forward.
    """
    v_aim = float(human.pace) * float(nominal_speed)
    if human.stiffness > 0:
        return v_aim
    damp = float(human.damping) + float(human.hand_damping)
    drive = float(human.push_force) + float(human.damping) * v_aim
    if damp <= 0:
        return math.inf if drive > 0 else 0.0
    return max(drive / damp, 0.0)


def start_stall_index(
    path: GeneratedPath | str, robot: CobotParams | ChainParams | None = None
) -> float:
    r"""Stall index :math:`\kappa` of a path's start, dimensionless in [0, 1].

    The cosine of the angle between the path's tangent at its first waypoint and the
    end-effector direction :math:`J n` that the gear admits with the motor at rest
    (:math:`\alpha n = 0`): derivations/velocity_ratio_startup.md, Eq. (S4). It is the
    fraction of a push along the path that moves the arm before the motor turns. Numpy
    only (no CasADi graph is built).

    Parameters
    ----------
    path : GeneratedPath or str
        A generated path or its spec.
    robot : CobotParams or ChainParams, optional
        The robot; default the spec's (Table 1 for ``links = 2``).

    Returns
    -------
    float
        :math:`\kappa` at the start pose of the elbow branch ``+1``
        (:func:`~cobot_design.paths.ik.inverse_kinematics`); ``nan`` for N > 2 links
        (no closed-form start pose) and for a path that is not a spec when no robot is
        given.

    Examples
    --------
    >>> round(start_stall_index("generated:segment:0"), 3)  # nearly along the path
    0.954
    >>> round(start_stall_index("generated:segment:9"), 3)  # nearly across it
    0.02
    """
    gp = generated_path(path) if isinstance(path, str) else path
    if robot is None:
        try:
            robot = parse_spec(gp.name).robot()
        except ValueError:
            return math.nan
    chain = robot.to_chain()
    if chain.n_links != 2:
        return math.nan
    L = np.array([link.length for link in chain.links], dtype=float)
    q0, ok = inverse_kinematics(gp.points[0], robot)
    if not bool(ok):
        return math.nan
    phi = np.cumsum(q0)  # J of X = sum L_i (cos phi_i, sin phi_i), phi_i = q_1 + .. + q_i
    c = np.cumsum((L * np.cos(phi))[::-1])[::-1]
    sn = np.cumsum((L * np.sin(phi))[::-1])[::-1]
    J = np.stack([-sn, c])
    gear = chain.gears[0]  # (r_r + r_s) dq_1 - r_r dq_2 = r_s w_s (Eq. 1): null direction n
    n = np.array([gear.ring_radius, gear.ring_radius + gear.sun_radius])
    Jn = J @ n
    T = gp.points[1] - gp.points[0]
    return float(abs(Jn @ T) / (np.linalg.norm(Jn) * np.linalg.norm(T)))


def start_allowance(
    path: GeneratedPath | str,
    robot: CobotParams | ChainParams | None = None,
    *,
    tau: float = START_TIME_CONSTANT,
) -> float:
    r"""Time the start-up takes beyond the steady traversal, s (Eq. S12 of the derivation).

    At rest the motor-stopped gear lets the push move the path point at
    :math:`\kappa^2` times the human's steady speed (Eq. S4: the creep is along
    :math:`J n`, :math:`\kappa` of the push drives it and :math:`\kappa` of it lies
    along the path); the law then raises the path speed at a rate proportional to the
    speed, with time constant ``tau``. Reaching the steady speed takes

    .. math:: t_{start} = \tau \ln\frac{1}{\kappa^2} = 2\tau\ln\frac{1}{\kappa},

    with :math:`\kappa` bounded below by :data:`STALL_INDEX_FLOOR`
    (derivations/velocity_ratio_startup.md, section 6; ``tau`` measured there).

    Parameters
    ----------
    path : GeneratedPath or str
        A generated path or its spec.
    robot : CobotParams or ChainParams, optional
        The robot; default the spec's.
    tau : float
        Time constant of the path speed's growth, s (> 0).

    Returns
    -------
    float
        ``2 tau ln(1 / max(kappa, floor))``, s; the largest value (``kappa`` at the
        floor) where :func:`start_stall_index` has no answer (N > 2 links).
    """
    if not (isinstance(tau, (int, float)) and math.isfinite(tau) and tau > 0):
        raise ValueError(f"tau must be a finite number > 0 (s), got {tau!r}")
    kappa = start_stall_index(path, robot)
    if not math.isfinite(kappa):
        kappa = STALL_INDEX_FLOOR
    return 2.0 * float(tau) * math.log(1.0 / max(kappa, STALL_INDEX_FLOOR))


def traversal_duration(
    path: GeneratedPath | str,
    human: HumanSpeedModel,
    *,
    slack: float = DURATION_SLACK,
    start: bool = True,
    robot: CobotParams | ChainParams | None = None,
) -> float:
    """A run duration in which ``human`` can cover ``path``, s (module notes).

    Parameters
    ----------
    path : GeneratedPath or str
        A generated path or its spec.
    human : Human
        The human model (see :func:`human_speed`).
    slack : float
        Factor over the predicted traversal time (>= 1).
    start : bool
        Add the start-up allowance of :func:`start_allowance` (the time the arm takes to
        reach the human's speed from rest); ``False`` gives the steady traversal only.
    robot : CobotParams or ChainParams, optional
        The robot, for the start-up allowance; default the spec's.

    Returns
    -------
    float
        ``slack * (length / human_speed + t_start)``; ``slack * nominal_time`` when the
        human is faster than the path's nominal speed without a bound (a push against no
        damping), and also when it does not move the robot forward at all (then no
        duration lets it finish; the run measures that).

    Examples
    --------
    >>> from cobot_design.simulation.human import HUMANS
    >>> p = generated_path("generated:segment:9")
    >>> steady = traversal_duration(p, HUMANS["pusher"], start=False)
    >>> round(traversal_duration(p, HUMANS["pusher"]) - steady, 2)  # 1.25 * 2 ln(1 / 0.02)
    9.76
    """
    if not (isinstance(slack, (int, float)) and slack >= 1):
        raise ValueError(f"slack must be a number >= 1, got {slack!r}")
    gp = generated_path(path) if isinstance(path, str) else path
    v = human_speed(human, NOMINAL_SPEED)
    if v == 0 or math.isinf(v):
        return slack * gp.nominal_time
    t_start = start_allowance(gp, robot) if start else 0.0
    return slack * (gp.length / v + t_start)
