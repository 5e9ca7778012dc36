"""The controller interface: a control law written once as a CasADi expression.

A controller maps what the robot's board knows at sample k (measured joint angles and
estimated velocities, the motor command it is holding, the reference) to a new sun-gear
(motor) speed command ``w_s_cmd``, held until the next sample. Written as a CasADi
expression, one definition serves the compiled simulation, gradient-based tuning through
the rollout and C export.

Robot parameters. A law reads the robot through :meth:`Controller.model_function` and
:meth:`Controller.gear_ratio`, which evaluate the model's CasADi Functions at
:attr:`ControllerIO.p`: the symbolic parameter vector when the simulator builds the law
(so one compiled loop serves every robot of the same number of links, and gear radii can
be tuned), or the model's own numbers when ``p`` is ``None`` (C export of a controller for
one robot). A law that reads ``model.gear_matrix()`` or ``model.function(...)`` directly
bakes the numbers of the model it was built with into the graph; such a controller must
leave :attr:`Controller.runtime_params` ``False`` (the default), and the simulator then
keys its compiled loops by the robot's parameters as well.

Units: rad, rad/s, m, m/s, s.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._validate import real, real_array, unknown_keys
from ..model.numeric import NumericModel

__all__ = ["ControllerIO", "Controller", "CONTROLLER_INPUTS"]

#: Names (and order) of the inputs of :meth:`Controller.function`.
CONTROLLER_INPUTS = ("q", "dq", "w_s", "q_d", "dq_d", "X_d", "dX_d", "t", "gains", "memory")


@dataclass(frozen=True)
class ControllerIO:
    """Symbolic signals available to a control law at one sample (CasADi SX).

    Attributes
    ----------
    q, dq : casadi.SX, (N,)
        Measured joint angles, rad, and estimated joint velocities, rad/s.
    w_s : casadi.SX, (N - 1,)
        The motor command held since the previous sample, rad/s.
    q_d, dq_d : casadi.SX, (N,)
        Desired joint angles and velocities (inverse kinematics of the reference).
    X_d, dX_d : casadi.SX, (2,)
        Desired end-effector position, m, and velocity, m/s.
    t : casadi.SX, scalar
        Time, s.
    p : casadi.SX or None
        The model's parameter vector (``NumericModel.param_names`` order, SI units) as a
        symbol, or ``None`` to use the model's numbers (see the module notes).
    tangent : casadi.SX or None
        The path's forward joint tangent ``dq_d/ds`` at the reference point, rad per unit
        of the path parameter, given by a path-indexed reference (whose ``dq_d`` is zero
        when the measured motion is backward, derivations/velocity_ratio_startup.md,
        Eq. S13); ``None`` otherwise. Not an input of :meth:`Controller.function`.
    """

    q: ca.SX
    dq: ca.SX
    w_s: ca.SX
    q_d: ca.SX
    dq_d: ca.SX
    X_d: ca.SX
    dX_d: ca.SX
    t: ca.SX
    p: ca.SX | None = None
    tangent: ca.SX | None = None

    @classmethod
    def symbols(cls, n_links: int) -> ControllerIO:
        """Fresh symbols for an N-link robot.

        Parameters
        ----------
        n_links : int
            Number of links N.

        Returns
        -------
        ControllerIO
            Named ``casadi.SX`` symbols of the sizes listed above.
        """
        g = n_links - 1
        return cls(
            q=ca.SX.sym("q", n_links),
            dq=ca.SX.sym("dq", n_links),
            w_s=ca.SX.sym("w_s", g),
            q_d=ca.SX.sym("q_d", n_links),
            dq_d=ca.SX.sym("dq_d", n_links),
            X_d=ca.SX.sym("X_d", 2),
            dX_d=ca.SX.sym("dX_d", 2),
            t=ca.SX.sym("t"),
        )


class Controller(ABC):
    """Base class of every controller.

    Subclasses set :attr:`name`, :attr:`gain_names`, default :attr:`gains` and
    :attr:`n_memory`, and implement :meth:`law`. Everything else (the CasADi Function,
    numeric evaluation) comes from here.

    Attributes
    ----------
    name : str
        Identifier used by the CLI and in results.
    gain_names : tuple of str
        Names of the tunable gains, in the order of the ``gains`` vector.
    gains : numpy.ndarray
        Gain values used when none are given.
    n_memory : int
        Size of the controller's own discrete state (filters, previous samples), zero
        for a static law; initialised to zeros.
    runtime_params : bool
        ``True`` if :meth:`law` reads the robot only through :meth:`model_function` and
        :meth:`gear_ratio` (so the robot's parameters are runtime inputs of a compiled
        loop); ``False`` (the safe default for a new controller) makes the simulator
        compile one loop per robot.
    """

    name: str = "controller"
    gain_names: tuple[str, ...] = ()
    gains: np.ndarray = np.zeros(0)
    n_memory: int = 0
    runtime_params: bool = False

    @staticmethod
    def model_function(model: NumericModel, io: ControllerIO, name: str) -> Any:
        """A model Function of the signals only, evaluated at the parameters of ``io``.

        Parameters
        ----------
        model : NumericModel
            The robot.
        io : ControllerIO
            Signals at this sample; ``io.p`` selects symbolic or numeric parameters.
        name : str
            A key of ``model.functions`` whose last input is ``p`` (e.g.
            ``"jacobian"``, ``"forward_kinematics"``).

        Returns
        -------
        callable
            ``f(*signals)``: ``model.functions[name](*signals, io.p)``, or the Function
            with the model's numbers bound when ``io.p`` is ``None``.
        """
        if io.p is None:
            return model.function(name)
        fn = model.functions[name]
        p = io.p
        return lambda *args: fn(*args, p)

    @staticmethod
    def gear_ratio(model: NumericModel, io: ControllerIO) -> ca.SX | ca.DM:
        """``alpha = S^-1 A`` (Eq. (5) of [1]_, one row per gear) at the parameters of ``io``.

        The gear constraint of Eq. (1) is ``A dq = S w_s`` (``derivations/paper_cobot.md``);
        ``alpha dq`` is the motor speed the gear has at joint velocities ``dq`` (Eq. (4)).

        Parameters
        ----------
        model : NumericModel
            The robot.
        io : ControllerIO
            Signals at this sample; ``io.p`` selects symbolic or numeric parameters.

        Returns
        -------
        casadi.SX or casadi.DM, (N - 1, N)
            Symbolic in ``io.p``, or numeric when ``io.p`` is ``None``.

        References
        ----------
        .. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
        """
        g, n = model.n_gears, model.n_links
        if io.p is None:
            A, S = model.gear_matrix()
            return ca.DM(np.linalg.solve(S, A))
        A_p, S_p = model.functions["gear_matrix"](io.p)
        return ca.solve(ca.reshape(S_p, g, g), ca.reshape(A_p, g, n))

    @abstractmethod
    def law(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """Return ``(w_s_cmd, memory_next)`` as CasADi expressions.

        Parameters
        ----------
        model : NumericModel
            The robot; use ``model.function(...)`` to call model Functions symbolically.
        io : ControllerIO
            Signals at this sample.
        gains : casadi.SX, (len(gain_names),)
            Gain symbols.
        memory : casadi.SX, (n_memory,)
            Controller state at this sample.

        Returns
        -------
        w_s_cmd : casadi.SX, (N - 1,)
            Motor speed command, rad/s, held until the next sample.
        memory_next : casadi.SX, (n_memory,)
            Controller state at the next sample.
        """

    def law_outputs(
        self, model: NumericModel, io: ControllerIO, gains: ca.SX, memory: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        """:meth:`law`'s outputs as column vectors, their sizes checked.

        Parameters
        ----------
        model, io, gains, memory
            As :meth:`law`.

        Returns
        -------
        w_s_cmd : casadi.SX, (N - 1, 1)
            Motor speed command, rad/s.
        memory_next : casadi.SX, (n_memory, 1)
            Controller state at the next sample.

        Raises
        ------
        ValueError
            A command of other than N - 1 entries or a memory of other than
            ``n_memory`` (refused naming the controller, not as an assertion from
            inside CasADi when the loop is built).
        """
        u, mem_next = self.law(model, io, gains, memory)
        u, mem_next = ca.SX(u), ca.SX(mem_next)
        for what, value, size, name in (
            ("command w_s_cmd", u, model.n_gears, "N - 1"),
            ("memory_next", mem_next, self.n_memory, "n_memory"),
        ):
            if value.numel() != size:
                raise ValueError(
                    f"controller {self.name!r}: law returns a {what} of "
                    f"{value.shape[0]}x{value.shape[1]}, expected {name} = {size} entries"
                )
        return ca.reshape(u, model.n_gears, 1), ca.reshape(mem_next, self.n_memory, 1)

    def function(self, model: NumericModel) -> ca.Function:
        """The law as a ``casadi.Function`` with inputs :data:`CONTROLLER_INPUTS`.

        Parameters
        ----------
        model : NumericModel
            The robot the law is built for.

        Returns
        -------
        casadi.Function
            Outputs ``w_s_cmd`` (N - 1) and ``memory_next`` (n_memory).
        """
        io = ControllerIO.symbols(model.n_links)
        gains = ca.SX.sym("gains", len(self.gain_names))
        memory = ca.SX.sym("memory", self.n_memory)
        u, mem_next = self.law_outputs(model, io, gains, memory)
        return ca.Function(
            f"controller_{self.name.replace('-', '_')}",
            [io.q, io.dq, io.w_s, io.q_d, io.dq_d, io.X_d, io.dX_d, io.t, gains, memory],
            [u, mem_next],
            list(CONTROLLER_INPUTS),
            ["w_s_cmd", "memory_next"],
        )

    def gain_vector(
        self, gains: dict[str, float] | Sequence[float] | np.ndarray | None = None
    ) -> np.ndarray:
        """Validate gains (a mapping by name, or a vector) into a finite vector.

        Parameters
        ----------
        gains : dict of str to float or array_like, optional
            Gains by name (the others keep their defaults), or every gain in the order of
            :attr:`gain_names` (a flat sequence); the defaults :attr:`gains` if None.

        Returns
        -------
        numpy.ndarray
            Shape ``(len(gain_names),)``.

        Raises
        ------
        ValueError
            Unknown gain name, wrong length or shape (an array of more than one
            dimension) or a non-finite value, naming it.
        """
        if gains is None:
            vec = np.asarray(self.gains, dtype=float).copy()
        elif isinstance(gains, dict):
            unknown = unknown_keys(gains, self.gain_names)
            if unknown:
                raise ValueError(
                    f"unknown gain {unknown[0]!r} for controller {self.name!r}; "
                    f"gains are {list(self.gain_names)}"
                )
            vec = np.asarray(self.gains, dtype=float).copy()
            for k, v in gains.items():  # checked first: numpy would turn "1" into 1.0
                vec[self.gain_names.index(k)] = real(f"gain {k} of {self.name!r}", v)
        else:
            vec = real_array(f"gains of {self.name!r}", gains, finite=False)
            if vec.ndim > 1:  # a (2, 2) array was flattened into 4 gains, silently
                raise ValueError(
                    f"gains of {self.name!r} must be one-dimensional (a vector in the order "
                    f"{list(self.gain_names)} or a mapping), got an array of shape {vec.shape}"
                )
            vec = vec.ravel()
            if vec.size != len(self.gain_names):
                raise ValueError(
                    f"gains for {self.name!r} must have {len(self.gain_names)} entries "
                    f"{list(self.gain_names)}, got {vec.size}"
                )
        for k, v in zip(self.gain_names, vec, strict=True):
            real(f"gain {k} of {self.name!r}", v)
        return vec
