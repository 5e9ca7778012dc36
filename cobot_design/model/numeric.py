"""The numeric model: CasADi Functions bound to a parameter set, called with numpy.

This layer never touches SymPy: the Functions come from
:mod:`cobot_design.codegen.model_functions`, generated from the symbolic derivation.
Units are SI, angles in rad.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from .._validate import real_array
from ..codegen.model_functions import bind_parameters, model_functions_for
from ..params import ChainParams, CobotParams

__all__ = ["NumericModel", "numeric_model"]


class NumericModel:
    """Numeric model of a differential-gear cobot for one parameter set.

    Methods take and return numpy arrays; underneath each is a ``casadi.Function``.
    :attr:`functions` holds the Functions with the parameter vector ``p`` as their last
    input (for sensitivities and tuning over parameters); :meth:`function` returns one
    with the parameters fixed, ready to embed in a larger CasADi graph or export to C.

    Parameters
    ----------
    params : CobotParams or ChainParams, optional
        Robot parameters; Table 1 of the paper by default.

    Examples
    --------
    >>> m = numeric_model()
    >>> m.forward_kinematics([-1.2675, -4.5396]).round(4)
    array([ 0.3, -0.2])
    """

    def __init__(self, params: CobotParams | ChainParams | None = None) -> None:
        if params is None:
            params = CobotParams()
        if not isinstance(params, (CobotParams, ChainParams)):
            raise ValueError(f"params must be CobotParams or ChainParams, got {params!r}")
        self.params = params
        self.n_links = params.n_links
        self.n_gears = self.n_links - 1
        self._fns = model_functions_for(self.n_links)
        values = params.symbol_values()
        self.param_names = list(self._fns.param_names)
        self.p = np.array([values[name] for name in self.param_names], dtype=float)
        self._bound: dict[str, ca.Function] = {}

    @property
    def functions(self) -> dict[str, ca.Function]:
        """The model's Functions with the parameter vector ``p`` as last input."""
        return dict(self._fns.functions)

    def function(self, name: str) -> ca.Function:
        """Return Function ``name`` with this model's parameters fixed (no ``p`` input).

        Parameters
        ----------
        name : str
            One of the keys of :attr:`functions`.

        Returns
        -------
        casadi.Function
        """
        if name not in self._fns.functions:
            raise ValueError(
                f"unknown model function {name!r}; available: {sorted(self._fns.functions)}"
            )
        if name not in self._bound:
            self._bound[name] = bind_parameters(self._fns[name], self.p)
        return self._bound[name]

    # -- numpy API ---------------------------------------------------------------------
    def _q(self, q: Any, name: str = "q") -> np.ndarray:
        return real_array(name, q, (self.n_links,))

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Mass matrix M(q), kg m^2, N x N (Eq. 1).

        Parameters
        ----------
        q : array_like, shape (N,)
            Joint angles, rad.

        Returns
        -------
        numpy.ndarray
            M, symmetric positive definite, shape (N, N).
        """
        return np.array(self._fns["mass_matrix"](self._q(q), self.p))

    def coriolis_matrix(self, q: Any, dq: Any) -> np.ndarray:
        """Coriolis matrix C(q, dq) from Christoffel symbols, N x N (Eq. 1).

        Parameters
        ----------
        q : array_like, shape (N,)
            Joint angles, rad.
        dq : array_like, shape (N,)
            Joint velocities, rad/s.

        Returns
        -------
        numpy.ndarray
            C, shape (N, N), with dM/dt - 2 C skew-symmetric.
        """
        return np.array(self._fns["coriolis_matrix"](self._q(q), self._q(dq, "dq"), self.p))

    def friction_matrix(self) -> np.ndarray:
        """Viscous friction matrix B, N m s/rad, N x N.

        Returns
        -------
        numpy.ndarray
            Diagonal B, shape (N, N).
        """
        return np.array(self._fns["friction_matrix"](self.p))

    def forward_kinematics(self, q: Any) -> np.ndarray:
        """End-effector position X(q), m, shape (2,).

        Parameters
        ----------
        q : array_like, shape (N,)
            Joint angles, rad.

        Returns
        -------
        numpy.ndarray
            X, m, shape (2,).
        """
        return np.array(self._fns["forward_kinematics"](self._q(q), self.p)).ravel()

    def jacobian(self, q: Any) -> np.ndarray:
        """End-effector Jacobian J(q) = dX/dq, 2 x N (Eq. 3).

        Parameters
        ----------
        q : array_like, shape (N,)
            Joint angles, rad.

        Returns
        -------
        numpy.ndarray
            J, m/rad, shape (2, N).
        """
        return np.array(self._fns["jacobian"](self._q(q), self.p))

    def jacobian_det(self, q: Any) -> float:
        """Return det J(q) = L1 L2 sin(q2), m^2 (N = 2 only).

        Parameters
        ----------
        q : array_like, shape (N,)
            Joint angles, rad.

        Returns
        -------
        float
            det J, m^2.
        """
        if "jacobian_det" not in self._fns.functions:
            raise ValueError(
                f"jacobian_det needs a square Jacobian (N = 2), this robot has N = "
                f"{self.n_links}; use manipulability_sq"
            )
        return float(self._fns["jacobian_det"](self._q(q), self.p))

    def manipulability_sq(self, q: Any) -> float:
        """Squared Yoshikawa manipulability det(J J^T), m^4.

        Parameters
        ----------
        q : array_like, shape (N,)
            Joint angles, rad.

        Returns
        -------
        float
            det(J J^T), m^4.
        """
        return float(self._fns["manipulability_sq"](self._q(q), self.p))

    def gear_matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """Gear constraint ``A dq = S w_s`` of Eq. 1: returns (A, S).

        Returns
        -------
        A : numpy.ndarray
            Shape (N - 1, N); for N = 2, ``[[r_r + r_s, -r_r]]``.
        S : numpy.ndarray
            Shape (N - 1, N - 1), diagonal of the sun radii ``r_s``.
        """
        A, S = self._fns["gear_matrix"](self.p)
        return np.array(A).reshape(self.n_gears, self.n_links), np.array(S).reshape(
            self.n_gears, self.n_gears
        )

    def kinetic_energy(self, q: Any, dq: Any) -> float:
        """Kinetic energy T(q, dq), J.

        Parameters
        ----------
        q : array_like, shape (N,)
            Joint angles, rad.
        dq : array_like, shape (N,)
            Joint velocities, rad/s.

        Returns
        -------
        float
            T = dq^T M(q) dq / 2, J.
        """
        return float(self._fns["kinetic_energy"](self._q(q), self._q(dq, "dq"), self.p))

    def constrained_dynamics(
        self, q: Any, dq: Any, w_s: Any, dw_s: Any, F: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """Solve the constrained equations of motion (Eq. 1, index-reduced).

        Parameters
        ----------
        q, dq : array_like, shape (N,)
            Joint angles (rad) and velocities (rad/s).
        w_s, dw_s : array_like, shape (N - 1,)
            Sun-gear (motor) speed, rad/s, and acceleration, rad/s^2.
        F : array_like, shape (2,)
            Human force on the end effector, N.

        Returns
        -------
        ddq : numpy.ndarray, shape (N,)
            Joint accelerations, rad/s^2.
        lam : numpy.ndarray, shape (N - 1,)
            Gear constraint multipliers; the gear torque on the joints is ``A^T lam``.

        Notes
        -----
        ``w_s`` does not enter the index-reduced form ``A ddq = S dw_s``; it is an input
        so that callers can evaluate the gear residual ``A dq - S w_s`` consistently.
        """
        g = self.n_gears
        ddq, lam = self._fns["constrained_dynamics"](
            self._q(q),
            self._q(dq, "dq"),
            real_array("w_s", w_s, (g,)),
            real_array("dw_s", dw_s, (g,)),
            real_array("F", F, (2,)),
            self.p,
        )
        return np.array(ddq).ravel(), np.array(lam).ravel()


def numeric_model(params: CobotParams | ChainParams | None = None) -> NumericModel:
    """Build the numeric model for a parameter set (Table 1 by default).

    Parameters
    ----------
    params : CobotParams or ChainParams, optional

    Returns
    -------
    NumericModel
    """
    return NumericModel(params)
