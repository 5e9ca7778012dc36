r"""The aggregates of the gradient method as smooth problems for SLSQP (epigraph form).

The decision vector is ``v = [u, extra]``: the design variables in the unit cube ``u``
(``n`` entries), then the epigraph variables of the aggregate
(:attr:`Requirements.aggregate`, module notes of :mod:`~cobot_design.tuning.gradient`):

- ``"mean"``: none; minimise ``mean_i c_i(u)``;
- ``"worst"``: ``t``; minimise ``t`` s.t. ``t - c_i(u) >= 0``;
- ``"cvar"`` (Rockafellar-Uryasev): ``eta, s_1..s_m``; minimise ``eta + (1/k) sum s_i``
  s.t. ``s_i - c_i(u) + eta >= 0``, ``s_i >= 0`` (a bound), ``k = ceil(alpha m)``.

Every aggregate adds the motor constraints ``-g_i(u) >= 0`` (one per training
scenario, first in the constraint vector). The costs ``c_i`` are divided by
:attr:`Epigraph.scale`, set by :meth:`Epigraph.start` to ``10 |grad mean c(u0)|_inf``
(SLSQP's first step is the gradient itself, identity Hessian).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

#: ``u -> (c, dc, g, dg)``: costs and constraints of the training scenarios and their
#: derivatives w.r.t. ``u`` (``(m,)``, ``(m, n)``, ``(m,)``, ``(m, n)``).
Surrogate = Callable[[np.ndarray], tuple]

Bounds = list[tuple[float | None, float | None]]


def cvar_k(cvar_alpha: float, n_scenarios: int) -> int:
    """``k = ceil(alpha m)``, at least 1: how many of the largest costs ``"cvar"`` averages.

    As :meth:`Requirements.aggregate_costs` (the ``1e-9`` absorbs the rounding of
    ``alpha m``).
    """
    return max(1, math.ceil(cvar_alpha * n_scenarios - 1e-9))


class Epigraph:
    """Objective, constraints, Jacobian, start and bounds of one aggregate for SLSQP.

    Parameters
    ----------
    aggregate : {"mean", "worst", "cvar"}
    cvar_alpha : float
        Fraction of the largest costs the ``"cvar"`` aggregate averages.
    n_variables : int
        Design variables ``n``.
    n_scenarios : int
        Training scenarios ``m``.
    surrogate : callable
        ``u -> (c, dc, g, dg)`` (unscaled; cached by the caller: each method here calls
        it at every ``v``).
    """

    def __init__(
        self,
        aggregate: str,
        cvar_alpha: float,
        n_variables: int,
        n_scenarios: int,
        surrogate: Surrogate,
    ) -> None:
        self.aggregate = aggregate
        self.nv = n_variables
        self.n_train = n_scenarios
        self.surrogate = surrogate
        self.k_cvar = cvar_k(cvar_alpha, n_scenarios)
        self.n_extra = {"mean": 0, "worst": 1, "cvar": 1 + n_scenarios}[aggregate]
        self.scale = 1.0

    def scaled(self, u: np.ndarray) -> tuple:
        """``(c / scale, dc / scale, g, dg)`` at ``u``."""
        c, dc, g, dg = self.surrogate(u)
        return c / self.scale, dc / self.scale, g, dg

    def start(self, u0: np.ndarray) -> tuple[np.ndarray, Bounds]:
        """Set :attr:`scale` at ``u0``; the starting ``v0`` and the bounds of ``v``.

        The epigraph variables start feasible and tight: ``t = max c_i``; ``eta`` the
        ``k``-th largest cost and ``s_i = max(c_i - eta, 0)``.
        """
        nv = self.nv
        _, dc0, _, _ = self.surrogate(u0)
        self.scale = max(10.0 * float(np.abs(dc0.mean(axis=0)).max()), 1e-12)
        c0, _, _, _ = self.scaled(u0)
        v0 = np.zeros(nv + self.n_extra)
        v0[:nv] = u0
        bounds: Bounds = [(0.0, 1.0)] * nv
        if self.aggregate == "worst":
            v0[nv] = c0.max()
            bounds.append((None, None))
        elif self.aggregate == "cvar":
            eta = np.sort(c0)[-self.k_cvar]
            v0[nv] = eta
            v0[nv + 1 :] = np.maximum(c0 - eta, 0.0)
            bounds += [(None, None)] + [(0.0, None)] * self.n_train
        return v0, bounds

    def objective(self, v: np.ndarray) -> tuple[float, np.ndarray]:
        """The objective at ``v`` and its gradient (``jac=True`` form)."""
        nv = self.nv
        u = v[:nv]
        grad = np.zeros(v.size)
        if self.aggregate == "mean":
            c, dc, _, _ = self.scaled(u)
            grad[:nv] = dc.mean(axis=0)
            return float(c.mean()), grad
        if self.aggregate == "worst":
            grad[nv] = 1.0
            return float(v[nv]), grad
        grad[nv] = 1.0
        grad[nv + 1 :] = 1.0 / self.k_cvar
        return float(v[nv] + v[nv + 1 :].sum() / self.k_cvar), grad

    def constraints(self, v: np.ndarray) -> np.ndarray:
        """The inequality constraints at ``v`` (each ``>= 0``): motor, then epigraph."""
        nv = self.nv
        c, _, g, _ = self.scaled(v[:nv])
        parts = [-g]
        if self.aggregate == "worst":
            parts.append(v[nv] - c)
        elif self.aggregate == "cvar":
            parts.append(v[nv + 1 :] - c + v[nv])
        return np.concatenate(parts)

    def jacobian(self, v: np.ndarray) -> np.ndarray:
        """The Jacobian of :meth:`constraints` at ``v``."""
        nv, n_train = self.nv, self.n_train
        _, dc, _, dg = self.scaled(v[:nv])
        J = np.zeros((n_train * (1 if self.aggregate == "mean" else 2), v.size))
        J[:n_train, :nv] = -dg
        if self.aggregate == "worst":
            J[n_train:, :nv] = -dc
            J[n_train:, nv] = 1.0
        elif self.aggregate == "cvar":
            J[n_train:, :nv] = -dc
            J[n_train:, nv] = 1.0
            J[n_train:, nv + 1 :] = np.eye(n_train)
        return J
