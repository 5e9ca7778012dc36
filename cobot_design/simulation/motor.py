r"""The sun-gear motor: a velocity servo, a python-control LTI object or first order.

The drive receives a speed command ``u`` (rad/s), held by the controller's zero-order
hold, and its speed ``w_s`` (rad/s) follows a strictly proper, stable SISO servo
``G(s) = w_s(s) / u(s)`` (default: first order with a 10 ms time constant,
``G = 1 / (0.01 s + 1)``), realised in state space

.. math::

    \dot x_m = \sigma (A_m x_m + B_m u), \qquad \omega_s = C_m x_m,

and embedded in the plant's continuous state, so that the motor acceleration
``dw_s = C_m dx_m`` entering the index-reduced gear constraint ``A ddq = S dw_s``
(Eq. (1) of [1]_, ``derivations/paper_cobot.md``, "Constrained equations of motion") is
exactly the derivative of the integrated ``w_s``: the gear residual ``A dq - S w_s`` is
a linear invariant, which an explicit Runge-Kutta method preserves to round-off.

Limits (assumptions of this toolbox; the paper gives none):

- speed: the command is clipped to ``|u| <= speed_limit`` (the board's output clamp);
- acceleration: ``sigma = min(1, accel_limit / |C_m (A_m x_m + B_m u)|)`` slows the whole
  servo state down when the requested acceleration exceeds the limit (for a first-order
  servo this is exactly clipping ``dw_s``).

Both are reported by the simulation (``status = "saturated"``).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from .._validate import positive
from ._lti import is_lti, python_control, stable_strictly_proper

if TYPE_CHECKING:
    import control

__all__ = ["Motor", "first_order_servo"]


def first_order_servo(time_constant: float = 0.01) -> control.TransferFunction:
    """Return the first-order velocity servo ``1 / (T s + 1)``.

    Parameters
    ----------
    time_constant : float
        ``T``, s (> 0).

    Returns
    -------
    control.TransferFunction
        Continuous-time, unit static gain, from commanded to actual speed (rad/s).
    """
    T = positive("time_constant", time_constant)
    return python_control().tf([1.0], [T, 1.0])


def _first_order_realisation(T: float) -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` and the monic ``(num, den)`` of ``1 / (T s + 1)``, without python-control.

    The controllable canonical form python-control's ``ss(tf([1], [T, 1]))`` gives
    (``A = -1/T``, ``B = 1``, ``C = 1/T``; ``ss2tf``: ``num = [1/T]``, ``den = [1, 1/T]``),
    the same numbers (``tests/simulation/test_motor.py`` compares them).
    """
    a = 1.0 / T
    return (
        np.array([[-a]]),
        np.array([[1.0]]),
        np.array([[a]]),
        np.array([[0.0]]),
        np.array([a]),
        np.array([1.0, a]),
    )


@dataclass(frozen=True)
class Motor:
    """Velocity-servoed motor driving a sun gear.

    Parameters
    ----------
    servo : control.LTI or float, optional
        Continuous-time, SISO, strictly proper and stable transfer function or state
        space from command to speed; or the time constant ``T`` (s) of the first-order
        servo ``1 / (T s + 1)`` (the same model as :func:`first_order_servo`, realised
        without importing python-control); default 0.01 (10 ms).
    speed_limit : float
        Largest commanded speed, rad/s (default 100; ``inf`` for none).
    accel_limit : float
        Largest motor acceleration, rad/s^2 (default 1e4; ``inf`` for none).

    Attributes
    ----------
    A, B, C : numpy.ndarray
        State-space realisation of ``servo`` (``D = 0``).
    dc_gain : float
        Static gain ``-C A^-1 B``.
    """

    servo: Any = None
    speed_limit: float = 100.0
    accel_limit: float = 1.0e4
    A: np.ndarray = field(init=False, repr=False)
    B: np.ndarray = field(init=False, repr=False)
    C: np.ndarray = field(init=False, repr=False)
    dc_gain: float = field(init=False, repr=False)
    _description: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        servo = 0.01 if self.servo is None else self.servo
        if isinstance(servo, (int, float, np.number)) and not isinstance(servo, bool):
            servo = positive("servo time constant", servo)
            A, B, C, _, num, den = _first_order_realisation(servo)
        elif not is_lti(servo):
            raise ValueError(
                f"servo must be a python-control LTI object or a time constant (s), got {servo!r}"
            )
        else:  # continuous, SISO, strictly proper, stable: the realisation below
            ss = stable_strictly_proper("servo", servo, " (D = 0: the speed cannot jump)")
            A, B, C = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (ss.A, ss.B, ss.C))
            tf = python_control().ss2tf(ss)
            num, den = (np.asarray(c[0][0], dtype=float) for c in (tf.num, tf.den))
        if not np.all(np.isfinite(A)):  # a time constant of 1e-320 s: A = -inf
            raise ValueError(f"servo must have finite dynamics, got A = {A}")
        dc = float((-C @ np.linalg.solve(A, B)).item())
        if abs(dc) < 1e-12:
            raise ValueError("servo must have a non-zero static gain")
        for name in ("speed_limit", "accel_limit"):
            v = float(getattr(self, name))
            if not v > 0 or np.isnan(v):
                raise ValueError(f"{name} must be positive, got {v!r}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "servo", servo)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B.reshape(-1, 1))
        object.__setattr__(self, "C", C.reshape(1, -1))
        object.__setattr__(self, "dc_gain", dc)
        object.__setattr__(
            self,
            "_description",
            {
                "num": num.tolist(),
                "den": den.tolist(),
                "speed_limit": self.speed_limit,
                "accel_limit": self.accel_limit,
            },
        )

    @property
    def n_states(self) -> int:
        """Order of the servo."""
        return self.A.shape[0]

    @property
    def time_constant(self) -> float:
        """Time constant of the servo's fastest mode, ``1 / max |eig(A_m)|``, s.

        For the default first-order servo ``1 / (T s + 1)`` this is ``T`` (10 ms).
        """
        return float(1.0 / np.max(np.abs(np.linalg.eigvals(self.A))))

    def check_step(self, T_s: float, substeps: int) -> None:
        r"""Refuse an integration step that cannot represent the motor.

        The plant and the motor are integrated with ``substeps`` classical RK4 steps of
        ``h = T_s / substeps`` per sample (:mod:`cobot_design.simulation.loop`). The
        bound is ``h <= tau`` (:attr:`time_constant`): on the motor's mode
        ``dx = -x / tau`` one RK4 step multiplies ``x`` by
        ``R(-h/tau) = 1 - z + z^2/2 - z^3/6 + z^4/24`` at ``z = h / tau``; at ``z = 1`` that
        is 0.375 against the exact ``exp(-1) = 0.368`` (2 % per step, a mode that has
        decayed by 63 % within the step anyway), well inside RK4's stability limit
        ``z < 2.785`` (beyond it the integrated motor grows without bound: ``T_s = 10``
        with the 10 ms servo "diverged"). The bound keeps every documented study
        valid (the T_s sweep of ``stability`` goes up to ``T_s = tau = 10 ms``).

        Parameters
        ----------
        T_s : float
            Controller sample period, s.
        substeps : int
            RK4 steps per sample.

        Raises
        ------
        ValueError
            Naming ``T_s``, ``substeps``, the motor's time constant and the bound, with
            the smallest ``substeps`` that would do.
        """
        tau = self.time_constant
        h = T_s / substeps
        if h > tau * (1 + 1e-12):
            need = int(np.ceil(T_s / tau * (1 - 1e-12)))
            raise ValueError(
                f"T_s = {T_s!r} s with substeps = {substeps} integrates in steps of {h:.3g} s, "
                f"longer than the motor's time constant {tau:.3g} s: RK4 cannot represent the "
                f"motor (bound T_s / substeps <= time constant); use substeps >= {need} or "
                f"T_s <= {tau * substeps:.3g} s"
            )

    def steady_state(self, w_s: float) -> tuple[np.ndarray, float]:
        """Servo state and command holding a speed constant.

        Parameters
        ----------
        w_s : float
            Motor speed to hold, rad/s.

        Returns
        -------
        x : numpy.ndarray, (n_states,)
            Servo state at rest with ``C x = w_s``.
        u : float
            The command ``w_s / dc_gain``.
        """
        u = float(w_s) / self.dc_gain
        x = -np.linalg.solve(self.A, self.B[:, 0] * u)
        return x, u

    def derivative(self, x: ca.SX, u: ca.SX, accel_limit: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Servo state derivative with the acceleration limit (module docstring).

        Parameters
        ----------
        x : casadi.SX, (n_states,)
        u : casadi.SX, scalar
            Held (already speed-clipped) command, rad/s.
        accel_limit : casadi.SX, scalar
            rad/s^2.

        Returns
        -------
        dx : casadi.SX
        dw_s : casadi.SX
            Motor acceleration, rad/s^2.
        limited : casadi.SX
            1 where the acceleration limit is active, else 0.
        """
        v = ca.DM(self.A) @ x + ca.DM(self.B) * u
        dw = (ca.DM(self.C) @ v)[0]
        # min(1, a / |dw|), written so that its derivative is finite everywhere, also
        # for a = inf (the former fmin(1, a / fmax(|dw|, 1e-300)) had a NaN derivative
        # where |dw| is 0 or tiny, which made Jacobians of the step NaN)
        sigma = 1.0 / ca.fmax(1.0, ca.fabs(dw) / accel_limit)
        return sigma * v, sigma * dw, ca.fabs(dw) > accel_limit

    def speed(self, x: ca.SX) -> ca.SX:
        """Motor speed ``w_s = C_m x``.

        Parameters
        ----------
        x : casadi.SX, (n_states,)
            Servo state.

        Returns
        -------
        casadi.SX
            Scalar speed, rad/s.
        """
        return (ca.DM(self.C) @ x)[0]

    def describe(self) -> dict[str, Any]:
        """Plain description for result metadata.

        Returns
        -------
        dict of str to Any
            ``num`` and ``den`` (the servo's transfer-function coefficients, highest
            power of ``s`` first), ``speed_limit`` (rad/s), ``accel_limit`` (rad/s^2).
        """
        return dict(self._description)
