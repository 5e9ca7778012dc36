r"""Joint sensing: encoders that quantise, velocities by filtered backward differences.

As on the paper's prototype (Sect. 3.1 of [1]_: optical encoders on the links,
velocities "computed via numerical processing of the encoder measurements"), at each
sample ``k`` (period ``T_s``, s):

.. math::

    \hat q_k = \Delta \,\mathrm{round}(q_k / \Delta), \qquad
    \Delta = 2\pi / \mathrm{counts\_per\_rev}

(ideal angles when ``counts_per_rev`` is ``None``), the raw velocity is the backward
difference ``v_k = (\hat q_k - \hat q_{k-1}) / T_s`` and the estimate is ``v_k``
passed through a low-pass filter discretised at ``T_s``:

.. math::

    x_k = A_d x_{k-1} + B_d v_k, \qquad \hat{\dot q}_k = C_d x_k

with ``(A_d, B_d, C_d)`` the zero-order-hold discretisation of the continuous filter,
updated *before* its output is read, so that the estimate uses the newest difference.
For the default first-order filter at ``f_c`` (Hz) this is the familiar
``y_k = a y_{k-1} + (1 - a) v_k`` with ``a = exp(-2 pi f_c T_s)``.
``velocity="ideal"`` passes the true joint velocities instead.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import casadi as ca
import numpy as np

from .._validate import positive, positive_int
from ._lti import is_lti, python_control, stable_strictly_proper
from ._zoh_cache import first_order_zoh

#: Lowest first-order filter cut-off, Hz: below it ``1 - exp(-w T_s)`` rounds to 0 at
#: any sample period in use and the filter's rest state cannot be solved for.
MIN_FILTER_HZ = 1e-6

#: Finest encoder, counts per revolution: beyond it the quantum ``2 pi / counts_per_rev``
#: (7e-16 rad) is below the float spacing of an angle of a few radians (9e-16 at 2 pi),
#: and the rounding of the module docstring returns the angle unchanged.
MAX_COUNTS_PER_REV = 2**53

if TYPE_CHECKING:
    import control

__all__ = ["Sensors", "MIN_FILTER_HZ", "MAX_COUNTS_PER_REV"]


@dataclass(frozen=True)
class Sensors:
    """Encoder and velocity-estimation model.

    Parameters
    ----------
    counts_per_rev : int, optional
        Encoder resolution, counts per revolution; ``None`` for ideal angles.
    velocity : {"ideal", "difference"}
        True joint velocities, or backward differences of the measured angles.
    filter : float or control.LTI or None
        Low-pass filter of the difference: a cut-off frequency in Hz (first order), a
        continuous-time, SISO, strictly proper, stable LTI object with unit static gain,
        or ``None`` (raw difference); only with ``velocity="difference"``.

    Examples
    --------
    >>> round(Sensors.encoder(16384, 30.0).resolution, 9)  # rad
    0.000383495
    """

    counts_per_rev: int | None = None
    velocity: Literal["ideal", "difference"] = "ideal"
    filter: Any = None
    _zoh: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _system: list = field(default_factory=list, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.counts_per_rev is not None:
            cpr = positive_int("counts_per_rev", self.counts_per_rev)
            if cpr > MAX_COUNTS_PER_REV:  # 1e300: a quantum of 6e-300 rad, rounding nothing
                shown = repr(cpr) if cpr < 10**20 else f"{cpr:.6g}"
                raise ValueError(
                    f"counts_per_rev must be at most 2**53 (a finer quantum 2 pi / "
                    f"counts_per_rev is below the float spacing of an angle), got {shown}"
                )
            object.__setattr__(self, "counts_per_rev", cpr)
        if self.velocity not in ("ideal", "difference"):
            raise ValueError(f"velocity must be 'ideal' or 'difference', got {self.velocity!r}")
        f = self.filter
        if f is not None and self.velocity == "ideal":  # it would be silently unused
            shown = f"a {type(f).__name__}" if is_lti(f) else repr(f)  # an LTI's is lines
            raise ValueError(
                f"filter = {shown} has no effect with velocity='ideal' (it filters the "
                f"backward difference): give velocity='difference' or filter=None"
            )
        if f is not None and not is_lti(f):
            f = positive("filter cut-off frequency (Hz)", f)
            if f < MIN_FILTER_HZ:  # 1e-300: "Singular matrix" from the filter's rest state
                raise ValueError(
                    f"filter cut-off frequency (Hz) must be at least {MIN_FILTER_HZ:g} (a "
                    f"time constant of {1 / (2 * math.pi * MIN_FILTER_HZ):.3g} s), got {f!r}"
                )
            object.__setattr__(self, "filter", f)
        elif is_lti(f):
            # the estimate reads C_d x_k of the state updated by the newest difference
            # (module docstring): no feed-through D, and a state that settles
            why = " (D = 0: the estimate is the output C x of its state)"
            ss = stable_strictly_proper("velocity filter", f, why)
            gain = python_control().dcgain(ss)
            if abs(float(np.real(gain)) - 1.0) > 1e-9:
                raise ValueError(f"velocity filter must have unit static gain, got {gain}")

    @classmethod
    def ideal(cls) -> Sensors:
        """Exact angles and velocities.

        Returns
        -------
        Sensors
            ``Sensors()``: no quantisation, ``velocity="ideal"``.
        """
        return cls()

    @classmethod
    def encoder(cls, counts_per_rev: int = 16384, cutoff_hz: float | None = 30.0) -> Sensors:
        """Quantised angles, velocities by backward difference through a first-order filter.

        Parameters
        ----------
        counts_per_rev : int
            Encoder resolution, counts per revolution (>= 1).
        cutoff_hz : float or None
            Cut-off frequency of the first-order velocity filter, Hz; ``None`` for the
            raw difference.

        Returns
        -------
        Sensors
            With ``velocity="difference"``.
        """
        return cls(counts_per_rev=counts_per_rev, velocity="difference", filter=cutoff_hz)

    @property
    def resolution(self) -> float:
        """Angle quantum ``2 pi / counts_per_rev``, rad (0 for ideal angles)."""
        return 0.0 if self.counts_per_rev is None else 2 * np.pi / self.counts_per_rev

    def filter_system(self) -> control.StateSpace | None:
        """The continuous velocity filter.

        Returns
        -------
        control.StateSpace or None
            SISO, unit static gain, from raw to filtered velocity (rad/s); ``None`` for
            ideal velocities or the raw difference.
        """
        if not self._system:  # built on first use (a filter imports python-control)
            self._system.append(self._filter_system())
        return self._system[0]

    def _filter_system(self) -> control.StateSpace | None:
        if self.velocity == "ideal" or self.filter is None:
            return None
        ct = python_control()  # a filter is a python-control object
        if is_lti(self.filter):  # checked by __post_init__
            return ct.ss(self.filter)
        w = 2 * np.pi * self.filter
        return ct.ss(ct.tf([w], [1.0, w]))

    def _first_order_rad_s(self) -> float | None:
        """The cut-off of a first-order filter given in Hz, rad/s; ``None`` otherwise."""
        if self.velocity == "ideal" or self.filter is None or is_lti(self.filter):
            return None
        return float(2 * np.pi * self.filter)

    @property
    def n_filter_states(self) -> int:
        """Filter order per joint."""
        if self._first_order_rad_s() is not None:  # no python-control for the default
            return 1
        sys = self.filter_system()
        return 0 if sys is None else sys.nstates

    def discrete_filter(self, T_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Zero-order-hold discretisation ``(A_d, B_d, C_d)`` of the filter at ``T_s``.

        Computed once per ``T_s`` (a matrix exponential costs milliseconds, more than a
        short run) and returned as fresh copies.

        Parameters
        ----------
        T_s : float
            Sample period, s (> 0).

        Returns
        -------
        A_d : numpy.ndarray, shape (n_f, n_f)
        B_d : numpy.ndarray, shape (n_f, 1)
        C_d : numpy.ndarray, shape (1, n_f)
            ``n_f`` is :attr:`n_filter_states` (0 without a filter: empty matrices).
        """
        key = float(T_s)
        w = self._first_order_rad_s()
        if w is not None and key not in self._zoh:
            # the first-order filter (the prototype's) without python-control: the
            # realisation ss(tf([w], [1, w])) gives (A = -w, B = 1, C = w), discretised as
            # scipy.signal.cont2discrete's zoh does, expm of [[A, B], [0, 0]] T_s: the
            # same bits (tests/simulation/test_sensors.py compares them), kept in the
            # cache folder so that a warm process does not import scipy (_zoh_cache)
            ad, bd = first_order_zoh(w, key)
            self._zoh[key] = (np.array([[ad]]), np.array([[bd]]), np.array([[w]]))
        if key in self._zoh:
            return tuple(m.copy() for m in self._zoh[key])
        sys = self.filter_system()
        if sys is None:
            return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
        if key not in self._zoh:  # a strictly proper filter (__post_init__)
            with np.errstate(over="ignore", invalid="ignore"):  # checked just below
                d = python_control().c2d(sys, key, method="zoh")
            if not all(np.all(np.isfinite(np.asarray(m, dtype=float))) for m in (d.A, d.B)):
                raise ValueError(
                    f"velocity filter {self.filter} discretised at T_s = {key:g} s is not "
                    "finite (the matrix exponential overflowed: a filter this fast has "
                    "settled within the sample; use a lower bandwidth or a shorter T_s)"
                )
            self._zoh[key] = (
                np.atleast_2d(np.asarray(d.A, dtype=float)),
                np.asarray(d.B, dtype=float).reshape(-1, 1),
                np.asarray(d.C, dtype=float).reshape(1, -1),
            )
        return tuple(m.copy() for m in self._zoh[key])

    def filter_steady_state(self, T_s: float, v: float) -> np.ndarray:
        """Filter state of one joint at rest at a constant velocity.

        Parameters
        ----------
        T_s : float
            Sample period, s (> 0).
        v : float
            Velocity, rad/s.

        Returns
        -------
        numpy.ndarray, shape (n_f,)
            The fixed point of the discrete filter driven by ``v`` (its output is ``v``,
            unit static gain); empty without a filter.
        """
        Ad, Bd, Cd = self.discrete_filter(T_s)
        if Ad.size == 0:
            return np.zeros(0)
        return np.linalg.solve(np.eye(Ad.shape[0]) - Ad, Bd[:, 0] * v)

    # -- symbolic ------------------------------------------------------------------
    @staticmethod
    def quantise(q: ca.SX, resolution: ca.SX | float) -> ca.SX:
        """Quantised angle (mid-tread rounding).

        Parameters
        ----------
        q : casadi.SX
            Angles, rad, any shape.
        resolution : casadi.SX or float
            Angle quantum, rad (scalar); ``<= 0`` passes ``q`` unchanged.

        Returns
        -------
        casadi.SX
            ``resolution * floor(q / resolution + 1/2)``, rad, shape of ``q``.
        """
        r = ca.if_else(resolution > 0, resolution, 1.0)
        return ca.if_else(resolution > 0, r * ca.floor(q / r + 0.5), q)

    def measure(
        self,
        q: ca.SX,
        dq: ca.SX,
        q_prev: ca.SX,
        xf: ca.SX,
        T_s: ca.SX | float,
        resolution: ca.SX | float,
        Ad: ca.SX | ca.DM,
        Bd: ca.SX | ca.DM,
        Cd: ca.SX | ca.DM,
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """One sample of sensing (module docstring).

        Parameters
        ----------
        q, dq : casadi.SX, (N,)
            True angles, rad, and velocities, rad/s.
        q_prev : casadi.SX, (N,)
            Previous measured angles, rad.
        xf : casadi.SX, (N n_f,)
            Filter states, joint after joint.
        T_s, resolution : casadi.SX or float
            Sample period, s; angle quantum, rad.
        Ad, Bd, Cd : casadi.SX or casadi.DM
            Discrete filter matrices (n_f x n_f, n_f x 1, 1 x n_f).

        Returns
        -------
        q_meas, dq_meas, xf_next : casadi.SX
        """
        q_meas = self.quantise(q, resolution)
        dq_meas, xf_next = self.estimate(q_meas, dq, q_prev, xf, T_s, Ad, Bd, Cd)
        return q_meas, dq_meas, xf_next

    def estimate(
        self,
        q_meas: ca.SX,
        dq: ca.SX,
        q_prev: ca.SX,
        xf: ca.SX,
        T_s: ca.SX | float,
        Ad: ca.SX | ca.DM,
        Bd: ca.SX | ca.DM,
        Cd: ca.SX | ca.DM,
    ) -> tuple[ca.SX, ca.SX]:
        """The velocity estimate from measured angles: the controller's half of sensing.

        :meth:`measure` is :meth:`quantise` (the encoder, on the plant's side) followed
        by this (the board's estimator): the backward difference and the filter of the
        module docstring.

        Parameters
        ----------
        q_meas, q_prev : casadi.SX, (N,)
            Measured angles now and at the previous sample, rad.
        dq : casadi.SX, (N,)
            True velocities, rad/s: read only by ``velocity="ideal"``.
        xf : casadi.SX, (N n_f,)
            Filter states, joint after joint.
        T_s : casadi.SX or float
            Sample period, s.
        Ad, Bd, Cd : casadi.SX or casadi.DM
            Discrete filter matrices (n_f x n_f, n_f x 1, 1 x n_f).

        Returns
        -------
        dq_meas, xf_next : casadi.SX
        """
        if self.velocity == "ideal":
            return dq, xf
        v = (q_meas - q_prev) / T_s
        nf = self.n_filter_states
        if nf == 0:
            return v, xf
        xs, ys = [], []
        for j in range(q_meas.numel()):
            x_j = Ad @ xf[j * nf : (j + 1) * nf] + Bd * v[j]
            xs.append(x_j)
            ys.append((Cd @ x_j)[0])
        return ca.vertcat(*ys), ca.vertcat(*xs)

    def describe(self) -> dict[str, Any]:
        """Plain description for result metadata.

        Returns
        -------
        dict of str to Any
            ``counts_per_rev``, ``velocity`` and ``filter`` (cut-off in Hz, ``None``, or
            the LTI object as text).
        """
        f = self.filter
        return {
            "counts_per_rev": self.counts_per_rev,
            "velocity": self.velocity,
            "filter": f if f is None or isinstance(f, float) else str(f),
        }
