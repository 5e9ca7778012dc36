r"""The board's velocity estimator: the sensing model of the simulation as a Function.

On the robot the controller sees what the simulation's sensing model
(:mod:`cobot_design.simulation.sensors`) gives it: encoder angles and velocities from
backward differences passed through a low-pass filter discretised at the sample period
``T_s``. :func:`velocity_estimator_function` is that computation for measured angles
(already quantised by the encoders), built from the same
:meth:`~cobot_design.simulation.Sensors.measure`, so that simulation and board estimate
velocities identically. At sample ``k``, per joint ``i``:

.. math::

    v_{k,i} = (q_{k,i} - q_{k-1,i}) / T_s, \qquad
    x_{k,i} = A_d x_{k-1,i} + B_d v_{k,i}, \qquad
    \hat{\dot q}_{k,i} = C_d x_{k,i},

with :math:`(A_d, B_d, C_d)` the zero-order-hold discretisation of the filter
(:meth:`~cobot_design.simulation.Sensors.discrete_filter`); for a first-order filter at
``f_c`` Hz, :math:`\hat{\dot q}_k = a \hat{\dot q}_{k-1} + (1 - a) v_k` with
:math:`a = e^{-2\pi f_c T_s}` (up to the state scaling of the realisation).

The estimator's state is one vector, ``state = [q_prev (N); x_f (N n_f)]``: the previous
angles, then the filter states joint after joint. :func:`velocity_estimator_init` gives
the state for a first reading ``q_0`` and an initial velocity (0 at rest), as the
simulation initialises it.

The paper's prototype computes velocities "via numerical processing of the encoder
measurements" (Sect. 3.1 of [1]_) without saying how; this filter is the toolbox's
assumption (docs/design-notes.md 4.6).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._validate import positive
from ..simulation.sensors import Sensors

__all__ = [
    "estimator_state_size",
    "velocity_estimator_function",
    "velocity_estimator_init",
]


def _check(sensors: Sensors, T_s: float, n_links: int) -> None:
    if not isinstance(sensors, Sensors):
        raise ValueError(f"sensors must be a Sensors object, got {sensors!r}")
    if sensors.velocity != "difference":
        raise ValueError(
            "sensors with velocity='ideal' have no velocity estimator: on a board the "
            "velocities come from the encoders (use Sensors.encoder(...))"
        )
    positive("T_s", T_s)
    if not isinstance(n_links, int) or n_links < 1:
        raise ValueError(f"n_links must be a positive integer, got {n_links!r}")


def estimator_state_size(sensors: Sensors, n_links: int = 2) -> int:
    """Length of the estimator state ``[q_prev; x_f]``: ``N (1 + n_f)``.

    Parameters
    ----------
    sensors : Sensors
        The sensing model (``velocity="difference"``).
    n_links : int
        Number of joints N.

    Returns
    -------
    int
    """
    return n_links * (1 + sensors.n_filter_states)


def velocity_estimator_function(
    sensors: Sensors,
    T_s: float,
    n_links: int = 2,
    *,
    name: str = "velocity_estimator",
) -> ca.Function:
    """Backward difference + discretised low-pass filter as a ``casadi.Function``.

    Parameters
    ----------
    sensors : Sensors
        The sensing model, ``velocity="difference"`` (e.g. ``Sensors.encoder(16384,
        30.0)``); its encoder resolution is not used here (the angles passed in are
        already quantised by the encoders).
    T_s : float
        Sample period, s (the filter is discretised at ``T_s``, compiled in).
    n_links : int
        Number of joints N.
    name : str
        Name of the Function.

    Returns
    -------
    casadi.Function
        ``(q_meas[N], state[N (1 + n_f)]) -> (dq_hat[N], state_next[N (1 + n_f)])``:
        measured angles (rad) and the state of the previous sample in; velocity
        estimate (rad/s) and the state for the next sample out (module notes).

    Raises
    ------
    ValueError
        For ideal-velocity sensors, a non-positive ``T_s`` or a bad ``n_links``.

    Examples
    --------
    >>> f = velocity_estimator_function(Sensors.encoder(16384, 30.0), 1e-3)
    >>> f.name_in(), f.name_out()
    (['q_meas', 'state'], ['dq_hat', 'state_next'])
    """
    _check(sensors, T_s, n_links)
    nf = sensors.n_filter_states
    Ad, Bd, Cd = sensors.discrete_filter(float(T_s))
    q = ca.SX.sym("q_meas", n_links)
    state = ca.SX.sym("state", n_links * (1 + nf))
    q_prev, xf = state[:n_links], state[n_links:]
    # resolution 0: the angles are already quantised (Sensors.quantise passes them)
    _, dq_hat, xf_next = sensors.measure(
        q,
        ca.SX.zeros(n_links),
        q_prev,
        xf,
        float(T_s),
        0.0,
        ca.DM(Ad),
        ca.DM(Bd),
        ca.DM(Cd),
    )
    return ca.Function(
        name,
        [q, state],
        [ca.SX(dq_hat), ca.vertcat(q, ca.SX(xf_next))],
        ["q_meas", "state"],
        ["dq_hat", "state_next"],
    )


def velocity_estimator_init(
    sensors: Sensors,
    T_s: float,
    n_links: int = 2,
    *,
    name: str = "velocity_estimator_init",
) -> ca.Function:
    r"""Initial estimator state for a first reading and a known velocity.

    Parameters
    ----------
    sensors, T_s, n_links, name
        As for :func:`velocity_estimator_function`.

    Returns
    -------
    casadi.Function
        ``(q_meas[N], dq0[N]) -> state[N (1 + n_f)]``: ``q_prev = q_meas`` and each
        joint's filter state in steady state at ``dq0`` (rad/s; 0 at rest), i.e.
        :math:`x_f = (I - A_d)^{-1} B_d \dot q_0`, so the first estimate is ``dq0`` if
        the joint then moves at that speed (the simulation's initialisation).
    """
    _check(sensors, T_s, n_links)
    nf = sensors.n_filter_states
    q = ca.SX.sym("q_meas", n_links)
    dq0 = ca.SX.sym("dq0", n_links)
    if nf:
        Ad, Bd, _ = sensors.discrete_filter(float(T_s))
        gain = ca.DM(np.linalg.solve(np.eye(nf) - Ad, Bd))  # nf x 1
        xf = ca.vertcat(*[gain * dq0[i] for i in range(n_links)])
    else:
        xf = ca.SX(0, 1)
    return ca.Function(name, [q, dq0], [ca.vertcat(q, xf)], ["q_meas", "dq0"], ["state"])
