r"""The smooth surrogate of a run's cost and constraint, for gradient-based tuning.

:class:`~cobot_design.tuning.requirements.Requirements` scores a run from its metrics:
maxima, a completion indicator, caps. Those are not differentiable, so the gradient
method minimises a smooth surrogate computed from the same logged signals, built from
the final augmented state ``za_N`` of :mod:`~cobot_design.tuning._sensitivity` (sums
over the ``N`` logged samples). Derivation and bounds: derivations/smooth_run_cost.md.

Components (:data:`COMPONENTS`), all functions of ``za_N``:

``rms_mm``
    ``sqrt(sum e_k^2 / N)``, the RMS path error, mm (exact: the same as the metric).
``max_mm``
    ``tau_e ln sum_k exp(e_k / tau_e)``: a log-sum-exp upper bound of the maximum path
    error, ``max e <= max_mm <= max e + tau_e ln N`` (Eq. (1) of the derivation).
``progress``
    ``(s_h(N-1) - s0) / (s1 - s0)``: the progress at the last sample (the metric takes the
    largest progress; they agree when the progress does not fall back at the end).
``effort``
    ``sqrt(sum |w_s|^2 / (N g))``, the RMS motor speed, rad/s (exact).
``peak_ratio``
    ``tau_r ln sum_k,j (exp(r_kj / tau_r) + exp(-r_kj / tau_r))`` with
    ``r = w_s / w_max``: an upper bound of ``max |w_s| / w_max``, within
    ``tau_r ln (2 g N)``.
``motor_energy``
    The motor's energy ``E_m`` at the end, J (exact; not in the cost, for analyses).

The surrogate run cost mirrors :meth:`Requirements.run_cost` term by term
(:meth:`SmoothCost.run_cost`):

.. math::

    \tilde c = w_\mathrm{rms} e_\mathrm{rms} + w_\mathrm{max} \tilde e_\mathrm{max}
      + w_\mathrm{uncovered}\, h_\delta(1 - p)
      + w_\mathrm{incomplete}\, \tilde I
      + w_\mathrm{effort}\, \omega_\mathrm{rms} / \omega_\mathrm{limit}

with the Huber-smoothed hinge ``h_delta`` (Eq. (3): 0 for a covered path, C^1) in place
of ``max(0, .)``, and the indicator "task not completed" replaced by
``I~ = 1 - (1 - ramp(shortfall / delta_p)) (1 - ramp((max_mm - bound) / delta_e +
1/2))`` with the C^1 smoothstep ``ramp`` (Eq. (4)): 0 when the path is covered and the smooth
max error is ``delta_e / 2`` below the task's bound, 1 when either fails clearly.
The other half of the task's rule, passing within ``end_tol`` of the path's
end, is not in the surrogate: a run that overshoots the end off the path (a pusher on
the circle) pays ``w_incomplete`` in the true cost only. The caps (``error_cap_mm``,
effort at 1) are left out (they act only on runs far from any optimum). The surrogate
constraint is ``peak_ratio * w_max / limit - max_motor_fraction``, an upper bound of
the true one (satisfying it implies the true constraint).

Not smooth in the rollout itself: the speed limit (``fmin/fmax``), the acceleration
limit, the encoder rounding (``floor``: its derivative is zero, which opens the loop in
the derivative; :mod:`~cobot_design.tuning.gradient` differentiates it as a
straight-through quantiser), and the Newton step limits of the path tracking. The
rollout is piecewise smooth; the AD derivative is exact on each piece, and a finite
difference across a kink or a quantisation jump differs from it
(derivations/smooth_run_cost.md, section 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validate import positive
from ._sensitivity import N_ACC
from .requirements import Requirements

__all__ = ["COMPONENTS", "SmoothCost", "components", "hinge", "ramp"]

COMPONENTS = ("rms_mm", "max_mm", "progress", "effort", "peak_ratio", "motor_energy")


def hinge(x: Any, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Huber-smoothed ``max(0, x)`` and its derivative (derivation Eq. (3)).

    Parameters
    ----------
    x : array_like
    delta : float
        Width of the quadratic part, > 0.

    Returns
    -------
    value, derivative : numpy.ndarray
        ``0`` for ``x <= 0``, ``x^2 / (2 delta)`` on ``(0, delta)``, ``x - delta/2`` beyond.
    """
    x = np.asarray(x, dtype=float)
    v = np.where(x <= 0, 0.0, np.where(x < delta, x * x / (2 * delta), x - delta / 2))
    d = np.where(x <= 0, 0.0, np.where(x < delta, x / delta, 1.0))
    return v, d


def ramp(x: Any) -> tuple[np.ndarray, np.ndarray]:
    """C^1 smoothstep from 0 (``x <= 0``) to 1 (``x >= 1``) and its derivative (Eq. (4)).

    Parameters
    ----------
    x : array_like

    Returns
    -------
    value, derivative : numpy.ndarray
        ``3 x^2 - 2 x^3`` on ``[0, 1]``.
    """
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x * x * (3 - 2 * x), 6 * x * (1 - x)


def components(
    za: np.ndarray,
    *,
    nz: int,
    s_h: int,
    e_motor: int,
    n: int,
    n_motors: int,
    s0: float,
    span: float,
    tau_e: float,
    tau_r: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The components (module notes) and their gradient with respect to ``za_N``.

    Parameters
    ----------
    za : numpy.ndarray, (nza,)
        Final augmented state.
    nz : int
        Size of the simulator state (the accumulators follow).
    s_h, e_motor : int
        Positions of the progress ``s_h`` and of the motor energy in ``za``.
    n : int
        Samples summed.
    n_motors : int
        Motors (gears) ``g``.
    s0, span : float
        Path parameter at the start and ``s1 - s0``.
    tau_e, tau_r : float
        Temperatures of the two log-sum-exps (mm, and a fraction of the limit).

    Returns
    -------
    values : numpy.ndarray, (6,)
    G : numpy.ndarray, (6, nza)
        ``d values / d za``.
    """
    a = za[nz : nz + N_ACC]
    G = np.zeros((len(COMPONENTS), za.size))
    rms = math.sqrt(max(a[0], 0.0) / n)
    G[0, nz + 0] = 1.0 / (2.0 * n * rms) if rms > 0 else 0.0
    mx = a[1] + tau_e * math.log(a[2])
    G[1, nz + 1], G[1, nz + 2] = 1.0, tau_e / a[2]
    prog = (za[s_h] - s0) / span
    G[2, s_h] = 1.0 / span
    eff = math.sqrt(max(a[3], 0.0) / (n * n_motors))
    G[3, nz + 3] = 1.0 / (2.0 * n * n_motors * eff) if eff > 0 else 0.0
    pk = a[4] + tau_r * math.log(a[5])
    G[4, nz + 4], G[4, nz + 5] = 1.0, tau_r / a[5]
    G[5, e_motor] = 1.0
    return np.array([rms, mx, prog, eff, pk, za[e_motor]]), G


@dataclass(frozen=True)
class SmoothCost:
    """Surrogate run cost and constraint (module notes) for given requirements.

    Parameters
    ----------
    requirements : Requirements
    tau_e_mm : float
        Temperature of the smooth maximum path error, mm (gap to the true maximum at most
        ``tau_e_mm ln N``: 0.52 mm for a 30 s run at 1 kHz with the default 0.05).
    tau_r : float
        Temperature of the smooth peak motor speed, a fraction of the motor limit (gap at
        most ``tau_r ln(2 N)``: 0.055 for 30 s with the default 0.005).
    delta_p : float
        Width of the smoothed hinge and of the completion ramp, a fraction of the path.
    delta_e_mm : float
        Width of the ramp of the completion's path-error bound, mm (centred on it).
    """

    requirements: Requirements
    tau_e_mm: float = 0.05
    tau_r: float = 0.005
    delta_p: float = 0.02
    delta_e_mm: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.requirements, Requirements):
            raise ValueError(f"requirements must be a Requirements, got {self.requirements!r}")
        for k in ("tau_e_mm", "tau_r", "delta_p", "delta_e_mm"):
            object.__setattr__(self, k, positive(k, getattr(self, k)))

    @property
    def temperatures(self) -> np.ndarray:
        """``(tau_e_mm, tau_r)``, the runtime input ``h`` of the sensitivities."""
        return np.array([self.tau_e_mm, self.tau_r])

    def run_cost(self, v: np.ndarray, w_max: float) -> tuple[float, np.ndarray]:
        """Surrogate cost of one run and its gradient with respect to the components.

        Parameters
        ----------
        v : numpy.ndarray, (6,)
            Components (:func:`components`).
        w_max : float
            The scenario's motor speed limit, rad/s (``peak_ratio`` is relative to it).

        Returns
        -------
        cost : float
        dcost : numpy.ndarray, (6,)
        """
        r = self.requirements
        d = np.zeros(len(COMPONENTS))
        rms, mx, prog, eff = v[0], v[1], v[2], v[3]
        short = 1.0 - prog
        h, dh = hinge(short, self.delta_p)
        rp, drp = ramp(short / self.delta_p)
        bound = r.task_max_path_error_mm
        re_, dre = ramp((mx - bound) / self.delta_e_mm + 0.5)
        inc = 1.0 - (1.0 - rp) * (1.0 - re_)
        c = (
            r.w_rms * rms
            + r.w_max * mx
            + r.w_uncovered * h
            + r.w_incomplete * inc
            + r.w_effort * eff / r.motor_limit
        )
        d[0] = r.w_rms
        d[1] = r.w_max + r.w_incomplete * (1.0 - rp) * dre / self.delta_e_mm
        d[2] = -(r.w_uncovered * dh + r.w_incomplete * (1.0 - re_) * drp / self.delta_p)
        d[3] = r.w_effort / r.motor_limit
        return float(c), d

    def constraint(self, v: np.ndarray, w_max: float) -> tuple[float, np.ndarray]:
        """Surrogate motor constraint ``smooth peak / limit - max_motor_fraction``.

        Parameters
        ----------
        v : numpy.ndarray, (6,)
        w_max : float
            The scenario's motor speed limit, rad/s.

        Returns
        -------
        g : float
            ``<= 0`` feasible; an upper bound of :meth:`Requirements.constraint`.
        dg : numpy.ndarray, (6,)
        """
        r = self.requirements
        k = w_max / r.motor_limit
        d = np.zeros(len(COMPONENTS))
        d[4] = k
        return float(k * v[4] - r.max_motor_fraction), d
