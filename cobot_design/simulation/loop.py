r"""The sampled-data loop: controller, zero-order hold, motor and plant as one Function.

docs/design-notes.md section 4 explains why the simulation must be sampled: both paper controllers
are incremental, and with a continuous ideal motor they cancel themselves. At every
sample ``t_k = k T_s`` one step does, in this order:

1. **sense** (:mod:`~cobot_design.simulation.sensors`): quantised angles, filtered
   backward-difference velocities;
2. **track the path**: Newton steps on ``|X - P(s)|^2 / 2`` update the progress ``s_h``
   of the true end effector (for the pusher, the path error and the task completion)
   and, for a path-indexed reference, ``s_r`` of the measured one:
   ``s <- s - g'/g''`` with ``g' = -(X - P) . P'``,
   ``g'' = max(|P'|^2 - (X - P) . P'', |P'|^2 / 2)``, one iteration per sample from the
   previous sample's value (the point moves by ``T_s |dX|``, so Newton's quadratic
   convergence keeps it at the nearest point). The curve point ``(P, P', P'')`` at the new
   progress serves this sample's path error and the next sample's Newton step: it is
   carried in the state (:attr:`Simulator.carried`), so each progress costs one curve
   evaluation per sample, not two;
3. **reference**: time-indexed (the paper's: ``X_d(t)``, ``q_d(t)`` tabulated on the
   sample grid by :class:`~cobot_design.paths.reference.JointPath`) or path-indexed
   (``X_d = P(s_r)``, ``dX_d = P'(s_r) ds_r/dt`` with
   ``ds_r/dt = max(P' . (J \hat{\dot q}) / |P'|^2, 0)``, the forward part of the measured
   motion (derivations/velocity_ratio_startup.md, Eq. S13), and ``q_d(s_r)``, ``dq_d/ds``
   linearly interpolated from the joint path's dense tables);
4. **control**: the controller's CasADi law (:class:`~cobot_design.control.Controller`)
   gives ``w_s_cmd``, clipped to the motor's speed limit and held over the sample (no
   computation delay: the command computed from the sample at ``t_k`` acts from ``t_k``);
5. **integrate** the plant and the motor over ``[t_k, t_k + T_s]`` with ``substeps``
   fixed steps of classical RK4: state ``(q, dq, x_m, E)``, constrained dynamics of
   Eq. (1) of [1]_ (index-reduced, ``derivations/paper_cobot.md``) with the motor
   acceleration ``dw_s = C_m dx_m`` (:mod:`~cobot_design.simulation.motor`) and the human
   force ``F(t, X, dX)`` (:mod:`~cobot_design.simulation.human`) through ``J^T F``; the
   energies ``E = (E_human, E_motor, E_friction)`` are integrated alongside:
   ``dE_h = F . dX``, ``dE_m = lambda^T S w_s`` (power of the gear torque
   ``A^T lambda``, since ``lambda^T A dq = lambda^T S w_s``), ``dE_f = dq^T B dq``, so
   that ``T(t) - T(0) = E_h + E_m - E_f``.

The same stages split at the zero-order hold give the board's half of a sample
(:attr:`Simulator.controller_function`: steps 1b, 3, 4, from the encoders' angles) and
the world's (:attr:`Simulator.measure_function`, :attr:`Simulator.plant_function`: the
encoders, steps 2 and 5), whose composition is the step bit for bit: software in the
loop and co-simulation put another controller or plant in one half.

The gear residual ``A dq - S w_s`` is linear in the integrated state and its derivative
is zero at every RK4 stage, so it stays at round-off without projection.

A step is one SX ``casadi.Function``. Compiled runs generate C for it plus a small
sample-loop driver (:mod:`~cobot_design.simulation._compile`), compiled once per
structure: a run is one call (or one per chunk of ``chunk`` samples when a progress bar
is shown). The same step ``mapaccum``-ed over a chunk is the CasADi virtual machine's
fallback when no C compiler exists, and over a whole run it is
:meth:`Simulator.rollout_function`, differentiable with respect to the gains. (The
compiled ``mapaccum`` was measured at ~25 ms per 30 s run against ~18.5 ms for the
driver, which keeps the state local, checks divergence in C and writes each logged
signal contiguously.) Gains, initial state, human parameters, model parameters,
``T_s``, the encoder resolution, a waypoint spline's cells
(:mod:`~cobot_design.paths.spline_table`: the table's capacity, not the number of
waypoints, is structure) and a path-indexed reference's joint tables are inputs, so one
compiled loop serves every run of the same structure: every robot with the same number
of links, every waypoint file of a table capacity.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import hashlib
import sys
import threading
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any, Literal

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK, STOP_RUNS, RunCancelled
from ..codegen._sx_numpy import NumpyEvaluator
from ..control.base import Controller, ControllerIO
from ..model.numeric import NumericModel
from ..paths.curves import Curve
from ..paths.reference import JointPath
from ..paths.spline_table import SplineTable
from ._compile import ACC_FIELDS, CompiledLoop, compile_loop, new_accumulator
from .human import Human, HumanInputs, HumanModel
from .motor import Motor
from .sensors import Sensors

__all__ = ["Simulator", "SimulatorRun", "Layout", "ReferenceMode", "Backend", "cache_generation"]

ReferenceMode = Literal["time", "path"]
Backend = Literal["auto", "compiled", "vm"]

#: Coordinates of a point of the path (planar).
CURVE_DIM = 2


def _split_point(v: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(P, dP/ds, d2P/ds2)`` from a carried curve point's state block."""
    return v[0:CURVE_DIM], v[CURVE_DIM : 2 * CURVE_DIM], v[2 * CURVE_DIM : 3 * CURVE_DIM]


def _carried_blocks(reference: ReferenceMode) -> dict[str, str]:
    """The carried curve points' state blocks by progress (:attr:`Simulator.carried`)."""
    return {"P_h": "s_h", "P_r": "s_r"} if reference == "path" else {"P_h": "s_h"}


#: Logged samples per block of :meth:`Simulator.evaluate_rows` (its temporaries).
_KE_BLOCK = 8192

#: Samples per block of a run driven block by block (callable inputs, no progress bar):
#: 65536 rows of inputs (1.5 MB for a path-indexed reference) at a time.
_STREAM_BLOCK = 1 << 16
# Longer runs go in blocks of _STREAM_BLOCK samples (tens of ms each): between blocks the
# main thread takes Ctrl-C and worker threads check STOP_RUNS (cobot_design._threads).
_ONE_CALL_SAMPLES = 1 << 18


class Layout:
    """Named slices of a flat vector (the step's state, constants and logs)."""

    def __init__(self) -> None:
        self.slices: dict[str, slice] = {}
        self.size = 0

    def add(self, name: str, n: int) -> None:
        """Append a block ``name`` of length ``n``.

        Parameters
        ----------
        name : str
            Block name (a later :meth:`add` of the same name replaces the slice).
        n : int
            Number of entries.
        """
        self.slices[name] = slice(self.size, self.size + n)
        self.size += n

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def split(self, v: ca.SX) -> dict[str, ca.SX]:
        """Split a symbol into named blocks.

        Parameters
        ----------
        v : casadi.SX
            Column symbol of length :attr:`size`.

        Returns
        -------
        dict of str to casadi.SX
            ``v[slice]`` per block, in the order added.
        """
        return {k: v[s] for k, s in self.slices.items()}

    def pack(self, **blocks: Any) -> np.ndarray:
        """Assemble a numeric vector from named blocks.

        Parameters
        ----------
        **blocks : array_like
            Values per block name, flattened into the block's slice (their sizes must
            match).

        Returns
        -------
        numpy.ndarray, shape (size,)
            The vector; missing blocks are zero.
        """
        out = np.zeros(self.size)
        for k, v in blocks.items():
            out[self.slices[k]] = np.asarray(v, dtype=float).ravel()
        return out


#: Blocks of the step's state that belong to the simulated world (robot, motor, human's
#: progress, energies) and to the controller on the board (held command, estimator,
#: law memory, reference progress): :meth:`Simulator.split_state`.
PLANT_BLOCKS = ("q", "dq", "xm", "s_h", "E", "P_h")
CONTROLLER_BLOCKS = ("u", "q_prev", "xf", "mem", "s_r", "P_r")
_PLANT_SIGNALS = tuple("q dq w_s X F lam residual det_J path_error s_h sat_accel E".split())
_CONTROLLER_SIGNALS = tuple("q_meas dq_meas w_s_cmd u sat_speed X_d dX_d q_d dq_d s_r".split())


def _stack(layout: Layout, blocks: dict[str, ca.SX]) -> ca.SX:
    """The vector of ``layout`` from its blocks by name, in the layout's order."""
    return ca.vertcat(*[blocks[name] for name in layout.slices])


def _sub_layout(full: Layout, names: tuple[str, ...]) -> Layout:
    """The blocks ``names`` of ``full`` that it has, in ``full``'s order."""
    out = Layout()
    for name, sl in full.slices.items():
        if name in names:
            out.add(name, sl.stop - sl.start)
    return out


def _uniform(jp: JointPath) -> bool:
    """Whether the joint path's table grid is equidistant (cell computed, not searched)."""
    ds = np.diff(np.asarray(jp.s_grid, dtype=float))
    return bool(ds.size > 0 and np.allclose(ds, ds.mean(), rtol=1e-9, atol=0.0))


def _structure_key(curve: Curve) -> tuple:
    """What a curve fixes in the step: its table's shape, or its closed-form graph."""
    if curve.table is not None:
        return ("spline-table", curve.table.capacity, curve.table.closed)
    return ("closed-form", _curve_key(curve))


def _curve_key(curve: Curve) -> str:
    return curve.key


@dataclass
class SimulatorRun:
    """Raw outputs of one :meth:`Simulator.run`: the logs and why it stopped.

    :func:`cobot_design.simulate` turns it into a :class:`SimulationResult`.

    Attributes
    ----------
    logs : numpy.ndarray, shape (n, len(columns))
        One row per logged sample, one column per logged signal (the entries
        ``columns`` of :attr:`Simulator.y`, all by default); rows from ``n_valid`` (over
        ``every``) on are not meaningful.
    n_valid : int
        Number of samples before the first divergent one (``n`` if none).
    diverged : str or None
        Why the run stopped early (``"non-finite state"`` or
        ``"joint speed above ... rad/s"``), ``None`` if it did not.
    wall_time : float
        Time the run took, s.
    backend : {"compiled", "vm"}
        Where it ran.
    every : int
        Row ``j`` of ``logs`` is sample ``j * every``.
    accumulator : numpy.ndarray or None
        The compiled loop's figures of merit over every valid sample (fields
        :data:`~cobot_design.simulation._compile.ACC_FIELDS`); ``None`` from the
        virtual machine, whose ``logs`` then hold every sample.
    flags : numpy.ndarray of uint8 or None
        With ``flags=True``: per logged sample, bit 0 the speed limit and bit 1 the
        acceleration limit (``sat_speed``, ``sat_accel`` of :attr:`Simulator.y`).
    """

    logs: np.ndarray
    n_valid: int
    diverged: str | None
    wall_time: float
    backend: str
    every: int = 1
    accumulator: np.ndarray | None = None
    flags: np.ndarray | None = None


@dataclass
class Simulator:
    """A compiled sampled-data loop for one structure.

    Build through :func:`get_simulator` (cached); run through
    :func:`cobot_design.simulate`. The structure is everything that changes the graph:
    number of links, controller, curve (a closed-form curve's expression, or a spline
    table's capacity and closedness), motor servo, sensor structure (ideal or
    difference velocities, filter order), reference mode (and for ``"path"`` the size of
    the joint path's tables), RK4 substeps and chunk length.

    Parameters
    ----------
    model : NumericModel
        The cobot (number of links and parameters).
    controller : Controller
        The control law compiled into the step.
    curve : Curve
        The path the human follows and the path tracking projects onto.
    motor : Motor
        Sun-gear servo model.
    sensors : Sensors
        Sensor structure (velocity estimate, filter order).
    reference : {"time", "path"}
        Time-indexed reference, or path-indexed (tracked along ``joint_path``).
    joint_path : JointPath or None
        Joint references along ``curve``; required for ``reference="path"``.
    substeps : int
        RK4 substeps per sample.
    chunk : int
        Samples per chunk (the VM's ``mapaccum`` length and the progress-bar step).
    backend : {"auto", "compiled", "vm"}
        Compile the loop in C (``"compiled"`` fails without a compiler, ``"auto"``
        warns and falls back), or run it in CasADi's virtual machine.
    human_law : type of HumanModel
        The human force law compiled into the step (its parameters are constants);
        default the impedance law of every built-in model.

    Attributes
    ----------
    z, c, seq, y : Layout
        Layouts of the step's state, constants, per-sample inputs and logs.
    xp, xc : Layout
        The plant's and the controller's parts of ``z`` (:meth:`split_state`).
    yp, yc : Layout
        The signals of :attr:`plant_function` and :attr:`controller_function`.
    step : casadi.Function
        One sample ``(z, c, seq_k) -> (z_next, y_k)``.
    compiled : CompiledLoop or None
        The C loop, if built.
    build_time : float
        Time to build the step (and compile it), s.
    """

    model: NumericModel
    controller: Controller
    curve: Curve
    motor: Motor
    sensors: Sensors
    reference: ReferenceMode = "time"
    joint_path: JointPath | None = None
    substeps: int = 1
    chunk: int = 1000
    backend: Backend = "auto"
    human_law: type[HumanModel] = Human
    z: Layout = field(init=False, repr=False)
    c: Layout = field(init=False, repr=False)
    seq: Layout = field(init=False, repr=False)
    y: Layout = field(init=False, repr=False)
    xp: Layout = field(init=False, repr=False)
    xc: Layout = field(init=False, repr=False)
    yp: Layout = field(init=False, repr=False)
    yc: Layout = field(init=False, repr=False)
    step: ca.Function = field(init=False, repr=False)
    _split_fns: dict[str, ca.Function] = field(init=False, repr=False, default_factory=dict)
    _chunk_fn: ca.Function | None = field(init=False, repr=False, default=None)
    _path_data: ca.SX | None = field(init=False, repr=False, default=None)
    _scalars: tuple = field(init=False, repr=False, default=())
    _point_fn: ca.Function | None = field(init=False, repr=False, default=None)
    _row_fns: dict[str, Callable[..., list[np.ndarray]]] = field(
        init=False, repr=False, default_factory=dict
    )
    compiled: CompiledLoop | None = field(init=False, repr=False, default=None)
    build_time: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        t0 = time.perf_counter()
        if self.reference == "path" and self.joint_path is None:
            raise ValueError("a path-indexed reference needs the joint path")
        self._layouts()
        self.step = self._build_step()
        self._point_fn = self._build_curve_point()
        if self.backend in ("auto", "compiled"):
            self.compiled = compile_loop(self.step, self.y.slices)
            if self.compiled is None:
                msg = (
                    "no working C compiler found: the simulation runs in CasADi's virtual "
                    "machine, about 10-20 times slower"
                )
                if self.backend == "compiled":
                    raise RuntimeError(msg)
                warnings.warn(msg, RuntimeWarning, stacklevel=3)
        self.build_time = time.perf_counter() - t0

    @property
    def chunk_function(self) -> ca.Function:
        """The step ``mapaccum``-ed over :attr:`chunk` samples (the VM's loop).

        Built on first use: compiled runs without a progress bar never need it, and
        building it costs ~40 ms per structure.
        """
        if self._chunk_fn is None:
            with CASADI_LOCK:
                if self._chunk_fn is None:
                    self._chunk_fn = self._build_chunk(self.chunk)
        return self._chunk_fn

    @property
    def carried(self) -> dict[str, str]:
        """State blocks that carry the curve point at a progress, by that progress.

        ``{"P_h": "s_h"}``, plus ``"P_r": "s_r"`` for a path-indexed reference. Each
        block holds ``(P, dP/ds, d2P/ds2)`` at its progress, m: computed at the end of
        one sample, read by the next sample's Newton step (so one curve evaluation per
        progress and sample instead of two). A function of the progress, not a
        dynamic state of its own: :meth:`fill_carried` sets it, and the linear
        analysis leaves it out.
        """
        return _carried_blocks(self.reference)

    @property
    def curve_point(self) -> ca.Function:
        """``(s, c) -> [P; dP/ds; d2P/ds2](s)``: the step's own curve evaluation, m.

        ``c`` is the run's constants (a spline table's cells are read from them).
        """
        assert self._point_fn is not None
        return self._point_fn

    def fill_carried(self, z: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``z`` with its carried curve points (:attr:`carried`) set from its progresses.

        Parameters
        ----------
        z : numpy.ndarray, (z.size,)
            A state whose progresses ``s_h`` (and ``s_r``) are set.
        c : numpy.ndarray, (c.size,)
            The run's constants (a spline table's cells are read from them).

        Returns
        -------
        numpy.ndarray, (z.size,)
            A copy of ``z`` whose carried blocks are the curve point at each progress,
            evaluated by the same expressions as the step's.
        """
        z = np.array(z, dtype=float).ravel()
        for block, progress in self.carried.items():
            s = z[self.z[progress]][0]
            z[self.z[block]] = np.asarray(self.curve_point(s, c)).ravel()
        return z

    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Kinetic energy ``T(q, dq)``, J, at logged samples (one per row of ``q``).

        Not computed in the loop: only the logged samples need it, so it is evaluated
        when asked (a result's ``kinetic_energy`` on first read) from the logged angles
        and velocities by the model's own
        expression (``T`` of ``derivations/paper_cobot.md``, "Kinetic energy and
        Lagrangian"; :meth:`evaluate_rows`).

        Parameters
        ----------
        q, dq : numpy.ndarray, (n, N)
            Joint angles, rad, and velocities, rad/s.
        p : numpy.ndarray
            The model's parameter vector (the step's constants ``c["p"]``).

        Returns
        -------
        numpy.ndarray, (n,)
        """
        return self.evaluate_rows("kinetic_energy", (q, dq), p)[:, 0]

    def evaluate_rows(self, name: str, rows: tuple[np.ndarray, ...], p: np.ndarray) -> np.ndarray:
        """The model's Function ``name`` at logged samples: ``f(*row_k, p)`` per row ``k``.

        What the loop computes from its state but need not log (the end-effector
        position, ``det J``, the kinetic energy) is evaluated from the logged samples
        by the model's own expression, its instructions replayed in numpy
        (:mod:`cobot_design.codegen._sx_numpy`; CasADi's ``map`` for a Function that
        calls others), in blocks of bounded temporaries.

        Parameters
        ----------
        name : str
            A key of ``self.model.functions`` whose inputs are ``(*rows, p)``.
        rows : tuple of numpy.ndarray, each (n, k_i)
            The per-sample inputs, one sample per row.
        p : numpy.ndarray
            The model's parameter vector.

        Returns
        -------
        numpy.ndarray, (n, m)
            The Function's (first, dense ``m x 1``) output at each sample.
        """
        n = rows[0].shape[0]
        f = self.model.functions[name]
        m = f.nnz_out(0)
        out = np.empty((n, m))
        if n == 0:
            return out
        fn = self._row_fns.get(name)
        if fn is None:
            try:
                fn = NumpyEvaluator(f)
            except NotImplementedError:  # e.g. a call inside: CasADi's map instead
                fn = lambda *a: [np.asarray(f.map(a[0].shape[1])(*a))]  # noqa: E731
            self._row_fns[name] = fn
        for a in range(0, n, _KE_BLOCK):  # bounded temporaries
            b = min(a + _KE_BLOCK, n)
            args = [np.ascontiguousarray(r[a:b].T) for r in rows]
            val = np.asarray(fn(*args, p)[0]).reshape(m, -1)
            out[a:b] = np.broadcast_to(val, (m, b - a)).T
        return out

    def _build_curve_point(self) -> ca.Function:
        """``(s, c) -> (P, dP/ds, d2P/ds2)(s)``, the step's own curve evaluation."""
        s, cs = ca.SX.sym("s"), ca.SX.sym("c", self.c.size)
        point = ca.vertcat(*self._curve_eval(s, self.c.split(cs).get("path")))
        return ca.Function("cobot_curve_point", [s, cs], [point], ["s", "c"], ["point"])

    # -- layouts -------------------------------------------------------------------
    def path_constants(self, curve: Curve, joint_path: JointPath) -> dict[str, np.ndarray]:
        """The constants blocks that describe the run's path to this loop.

        Parameters
        ----------
        curve : Curve
            The run's path; for a spline-table loop, a spline of the same capacity and
            closedness as the one the loop was built for.
        joint_path : JointPath
            Its joint reference (its tables are read by a path-indexed loop).

        Returns
        -------
        dict of str to numpy.ndarray
            For ``c.pack``: ``path`` (the spline table's data) and ``curve``
            (``s0, s1, t_f``) for a spline-table loop; ``jp_grid``, ``jp_table``,
            ``jp_lap`` for a path-indexed loop; nothing for what is compiled in.

        Raises
        ------
        ValueError
            The curve or joint path does not fit the loop's structure.
        """
        out: dict[str, np.ndarray] = {}
        if "path" in self.c.slices:
            t, mine = curve.table, self.curve.table
            if t is None or mine is None or (t.capacity, t.closed) != (mine.capacity, mine.closed):
                raise ValueError(f"curve {curve.name!r} does not fit this loop's spline table")
            out["path"] = t.data
            out["curve"] = np.array([curve.s0, curve.s1, curve.t_f])
        if "jp_grid" in self.c.slices:
            jp = joint_path
            if jp.s_grid.size != self.c["jp_grid"].stop - self.c["jp_grid"].start:
                raise ValueError("the joint path's table does not fit this loop")
            out["jp_grid"] = jp.s_grid
            out["jp_table"] = np.hstack([jp.q_grid, jp.dq_grid]).ravel()
            out["jp_lap"] = jp.q_grid[-1] - jp.q_grid[0]
        return out

    def _layouts(self) -> None:
        n, g = self.model.n_links, self.model.n_gears
        nm, nf = self.motor.n_states, self.sensors.n_filter_states
        z = Layout()
        for name, k in (
            ("q", n),
            ("dq", n),
            ("xm", g * nm),
            ("u", g),
            ("q_prev", n),
            ("xf", n * nf),
            ("mem", self.controller.n_memory),
            ("s_r", 1),
            ("s_h", 1),
            ("E", 3),
        ):
            z.add(name, k)
        # the curve point (P, dP/ds, d2P/ds2) at the progress: computed at the end of
        # one sample and read by the next sample's Newton step (module notes, step 2)
        for name in _carried_blocks(self.reference):
            z.add(name, 3 * CURVE_DIM)
        c = Layout()
        for name, k in (
            ("p", self.model.p.size),
            ("gains", len(self.controller.gain_names)),
            ("human", self.human_law.n_params()),
            ("T_s", 1),
            ("resolution", 1),
            ("Ad", nf * nf),
            ("Bd", nf),
            ("Cd", nf),
            ("w_max", 1),
            ("a_max", 1),
        ):
            c.add(name, k)
        table = self.curve.table
        if table is not None:  # a spline's cells and (s0, s1, t_f): runtime inputs
            c.add("path", SplineTable.data_size(table.capacity))
            c.add("curve", 3)
        if self.reference == "path":  # the joint path's tables: runtime inputs
            assert self.joint_path is not None
            d = self.joint_path.s_grid.size
            c.add("jp_grid", d)
            c.add("jp_table", d * 2 * n)
            c.add("jp_lap", n)
        s = Layout()
        s.add("t", 1)
        s.add("noise", 2)
        if self.reference == "time":
            for name, k in (("q_d", n), ("dq_d", n), ("X_d", 2), ("dX_d", 2)):
                s.add(name, k)
        y = Layout()
        for name, k in (
            ("q", n),
            ("dq", n),
            ("q_meas", n),
            ("dq_meas", n),
            ("w_s", g),
            ("w_s_cmd", g),
            ("u", g),
            ("X", 2),
            ("F", 2),
            ("lam", g),
            ("residual", g),
            ("det_J", 1),
            ("path_error", 1),
            ("s_h", 1),
            ("sat_speed", 1),
            ("sat_accel", 1),
            ("E", 3),
        ):
            y.add(name, k)
        if self.reference == "path":  # a time-indexed reference is an input: not logged
            for name, k in (("X_d", 2), ("dX_d", 2), ("q_d", n), ("dq_d", n), ("s_r", 1)):
                y.add(name, k)
        self.z, self.c, self.seq, self.y = z, c, s, y
        self.xp, self.xc = _sub_layout(z, PLANT_BLOCKS), _sub_layout(z, CONTROLLER_BLOCKS)
        self.yp, self.yc = _sub_layout(y, _PLANT_SIGNALS), Layout()
        sizes = {"w_s_cmd": g, "u": g, "sat_speed": 1, "X_d": 2, "dX_d": 2, "s_r": 1}
        for name in _CONTROLLER_SIGNALS:  # a time-indexed reference's rows too
            self.yc.add(name, sizes.get(name, n))

    # -- the step --------------------------------------------------------------------
    def _curve_eval(self, s: ca.SX, data: ca.SX | None = None) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(P, dP/ds, d2P/ds2)(s)``; a spline table reads its cells from ``data``.

        ``data`` defaults to the step's own symbols of the table (set by ``_build_step``).
        """
        table = self.curve.table
        if table is not None:
            data = self._path_data if data is None else data
            if data is None:
                raise RuntimeError("the path table's symbols are made by _build_step first")
            return SplineTable.evaluate(s, data, table.capacity, table.closed)
        f = self.curve.functions
        return f["P"](s), f["dP"](s), f["ddP"](s)

    def _curve_scalars(self, c: dict[str, ca.SX]) -> tuple[Any, Any, Any]:
        """``(s0, s1, t_f)``: numbers compiled in, or runtime inputs for a spline table."""
        if self.curve.table is not None:
            v = c["curve"]
            return v[0], v[1], v[2]
        return self.curve.s0, self.curve.s1, self.curve.t_f

    def _newton(
        self, s: ca.SX, X: ca.SX, at_s: tuple[ca.SX, ca.SX, ca.SX], iterations: int = 1
    ) -> ca.SX:
        """``iterations`` Newton steps from ``s``, the curve point at ``s`` given (carried)."""
        s0, s1, _ = self._scalars
        span = s1 - s0
        for i in range(iterations):
            P, dP, ddP = at_s if i == 0 else self._curve_eval(s)
            d = X - P
            g1 = -ca.dot(d, dP)
            n2 = ca.dot(dP, dP)
            g2 = ca.fmax(n2 - ca.dot(d, ddP), 0.5 * n2)
            step = ca.fmin(ca.fmax(g1 / ca.fmax(g2, 1e-300), -0.05 * span), 0.05 * span)
            s = s - step
            if not self.curve.closed:
                s = ca.fmin(ca.fmax(s, s0), s1)
        return s

    def _path_reference(self, s: ca.SX, c: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
        """``q_d(s)`` and ``dq_d/ds`` by linear interpolation of the joint path's tables.

        The tables are runtime inputs (constants ``jp_grid``, ``jp_table``, ``jp_lap``),
        so one loop serves every path of the same table size.
        """
        jp = self.joint_path
        assert jp is not None
        s0, s1, _ = self._scalars
        if self.curve.closed:
            period = s1 - s0
            loops = ca.floor((s - s0) / period)
            u = s - loops * period
        else:
            loops = 0.0
            u = ca.fmin(ca.fmax(s, s0), s1)
        n = jp.q_grid.shape[1]
        # one table for q_d and dq_d (one lookup); on an equidistant grid (joint_path's)
        # the cell is computed, not searched (a bisection of 4000 points cost ~0.1 us)
        mode = "exact" if _uniform(jp) else "binary"
        table = ca.interpolant(
            "q_dq_d_table", "linear", [jp.s_grid.size], 2 * n, {"lookup_mode": [mode]}
        )
        qdq = table(u, c["jp_grid"], c["jp_table"])
        return qdq[:n] + loops * c["jp_lap"], qdq[n:]

    # The step is built in the stages of the module docstring, each a method that reads
    # and extends ``v``, the symbols of the sample built so far (one namespace, so each
    # stage names what it uses). Stage order is graph order: the SX graph, and so the
    # generated C, are those of the single function this replaced.
    def _build_step(self) -> ca.Function:
        zs, cs, ss = (
            ca.SX.sym("z", self.z.size),
            ca.SX.sym("c", self.c.size),
            ca.SX.sym("seq", self.seq.size),
        )
        v = self._symbols(zs, cs, ss)
        for stage in (
            self._sense,
            self._estimate,
            self._reference,
            self._control,
            self._hold,
            self._integrate,
        ):
            stage(v)
        z_next, y = self._log(v)
        outs = [ca.densify(z_next), ca.densify(y)]  # the C loop indexes every entry
        if hasattr(ca, "cse"):
            outs = ca.cse(outs)
        return ca.Function("cobot_step", [zs, cs, ss], outs, ["z", "c", "seq"], ["z_next", "y"])

    def _symbols(self, zs: ca.SX, cs: ca.SX, ss: ca.SX) -> SimpleNamespace:
        """The step's inputs by name and the robot's matrices and Functions."""
        m = self.model
        n, g = m.n_links, m.n_gears
        fns = m.functions
        z, c, sq = self.z.split(zs), self.c.split(cs), self.seq.split(ss)
        p = c["p"]
        self._path_data = c.get("path")
        self._scalars = self._curve_scalars(c)
        A, S = fns["gear_matrix"](p)
        return SimpleNamespace(
            n=n,
            g=g,
            fns=fns,
            z=z,
            c=c,
            sq=sq,
            p=p,
            T_s=c["T_s"],
            t=sq["t"],
            A=ca.reshape(A, g, n),
            S=ca.reshape(S, g, g),
            B=fns["friction_matrix"](p),
            fk=fns["forward_kinematics"],
            jac=fns["jacobian"],
            dyn=fns["constrained_dynamics"],
            q=z["q"],
            dq=z["dq"],
        )

    def _sense(self, v: SimpleNamespace) -> None:
        """1. Quantised angles (the encoders) and filtered velocities (:mod:`.sensors`)."""
        v.q_meas = self.sensors.quantise(v.q, v.c["resolution"])
        self._estimate_velocity(v)

    def _estimate_velocity(self, v: SimpleNamespace) -> None:
        """1b. The velocity estimate from ``v.q_meas``: the controller's half of sensing."""
        nf, c = self.sensors.n_filter_states, v.c
        Ad = ca.reshape(c["Ad"], nf, nf)
        Bd = ca.reshape(c["Bd"], nf, 1)
        Cd = ca.reshape(c["Cd"], 1, nf)
        v.dq_meas, v.xf_next = self.sensors.estimate(
            v.q_meas, v.dq, v.z["q_prev"], v.z["xf"], v.T_s, Ad, Bd, Cd
        )

    def _estimate(self, v: SimpleNamespace) -> None:
        """2. Progress ``s_h`` of the true end effector (Newton), path error, tangent."""
        v.X = v.fk(v.q, v.p)
        v.s_h = self._newton(v.z["s_h"], v.X, _split_point(v.z["P_h"]))
        P_h, dP_h, ddP_h = self._curve_eval(v.s_h)
        v.P_h_next = ca.vertcat(P_h, dP_h, ddP_h)
        v.path_error = ca.norm_2(v.X - P_h)
        v.tangent = dP_h / ca.fmax(ca.norm_2(dP_h), 1e-300)

    def _reference(self, v: SimpleNamespace) -> None:
        """3. Time-indexed reference (inputs) or path-indexed along ``s_r`` (Newton)."""
        if self.reference == "time":
            sq = v.sq
            v.q_d, v.dq_d, v.X_d, v.dX_d = sq["q_d"], sq["dq_d"], sq["X_d"], sq["dX_d"]
            v.s_r = v.z["s_r"]
            return
        X_m = v.fk(v.q_meas, v.p)
        v.s_r = self._newton(v.z["s_r"], X_m, _split_point(v.z["P_r"]))
        P_r, dP_r, ddP_r = self._curve_eval(v.s_r)
        v.P_r_next = ca.vertcat(P_r, dP_r, ddP_r)
        V_m = v.jac(v.q_meas, v.p) @ v.dq_meas
        # the forward part of the measured motion: a task runs from the path's start to
        # its end (derivations/velocity_ratio_startup.md, Eq. S13)
        sdot = ca.fmax(ca.dot(dP_r, V_m) / ca.fmax(ca.dot(dP_r, dP_r), 1e-300), 0.0)
        q_tab, dq_tab = self._path_reference(v.s_r, v.c)
        v.X_d, v.dX_d, v.q_d, v.dq_d = P_r, dP_r * sdot, q_tab, dq_tab * sdot

    def _control(self, v: SimpleNamespace) -> None:
        """4. The controller's law: the command ``w_s_cmd`` and its next memory."""
        io = ControllerIO(
            q=v.q_meas,
            dq=v.dq_meas,
            w_s=v.z["u"],
            q_d=v.q_d,
            dq_d=v.dq_d,
            X_d=v.X_d,
            dX_d=v.dX_d,
            t=v.t,
            p=v.p,
        )
        v.w_cmd, v.mem_next = self.controller.law_outputs(self.model, io, v.c["gains"], v.z["mem"])

    def _hold(self, v: SimpleNamespace) -> None:
        """The command clipped to the motor's speed limit, held over the sample."""
        w_max = v.c["w_max"]
        v.u = ca.fmin(ca.fmax(v.w_cmd, -w_max), w_max)
        v.sat_speed = ca.mmax(ca.fabs(v.w_cmd)) > w_max

    def _aimed_point(self, v: SimpleNamespace) -> tuple[ca.SX, ca.SX, ca.SX]:
        """The human's aimed point ``X_h``, its velocity and acceleration at ``t_k``.

        ``X_h(t_k + tau) = P(sigma(t_k + tau))`` is expanded to second order in ``tau``
        within the sample (error <= tau^3/6 max|d^3 X_h/dt^3|, about 1e-13 m for the
        paper's paths at T_s = 1 ms), which saves the curve's trigonometry at every RK4
        stage.
        """
        c_s0, c_s1, c_t_f = self._scalars
        rate = (c_s1 - c_s0) / c_t_f
        sig_rate = self.human_law.unpack(v.c["human"])["pace"] * rate
        sig = c_s0 + sig_rate * v.t
        moving = 1.0
        if not self.curve.closed:
            moving = ca.if_else(sig < c_s1, 1.0, 0.0)
            sig = ca.fmin(sig, c_s1)
        P_k, dP_k, ddP_k = self._curve_eval(sig)
        return P_k, dP_k * (sig_rate * moving), ddP_k * (sig_rate * moving) ** 2

    def _integrate(self, v: SimpleNamespace) -> None:
        """5. Plant, motor and energies over the sample: ``substeps`` RK4 steps."""
        n, g, nm, p = v.n, v.g, self.motor.n_states, v.p
        law, hp = self.human_law, self.human_law.unpack(v.c["human"])
        a_max, noise = v.c["a_max"], v.sq["noise"]
        Xh0, Vh0, Ah0 = self._aimed_point(v)

        def human_force(tau: ca.SX | float, Xe: ca.SX, Ve: ca.SX) -> ca.SX:
            X_h = Xh0 + tau * Vh0 + 0.5 * tau**2 * Ah0
            dX_h = Vh0 + tau * Ah0
            return law.force(hp, HumanInputs(X_h, dX_h, Xe, Ve, v.tangent, noise))

        def rhs(x: ca.SX, tau: ca.SX | float) -> tuple[ca.SX, dict[str, ca.SX]]:
            qq, dqq = x[0:n], x[n : 2 * n]
            xm = x[2 * n : 2 * n + g * nm]
            w_k, dw_k, dxm, lim = [], [], [], []
            for k in range(g):
                xk = xm[k * nm : (k + 1) * nm]
                dxk, dwk, lk = self.motor.derivative(xk, v.u[k], a_max)
                w_k.append(self.motor.speed(xk))
                dw_k.append(dwk)
                dxm.append(dxk)
                lim.append(lk)
            w_s, dws = ca.vertcat(*w_k), ca.vertcat(*dw_k)
            Xe = v.fk(qq, p)
            Ve = v.jac(qq, p) @ dqq
            F = human_force(tau, Xe, Ve)
            ddq, lam = v.dyn(qq, dqq, w_s, dws, F, p)
            dE = ca.vertcat(ca.dot(F, Ve), ca.dot(lam, v.S @ w_s), ca.dot(dqq, v.B @ dqq))
            extra = {"F": F, "lam": lam, "w_s": w_s, "lim": ca.vertcat(*lim), "X": Xe}
            return ca.vertcat(dqq, ddq, *dxm, dE), extra

        x = ca.vertcat(v.q, v.dq, v.z["xm"], v.z["E"])
        h = v.T_s / self.substeps
        tau: ca.SX | float = 0.0
        first: dict[str, ca.SX] = {}
        for _ in range(self.substeps):
            k1, ex = rhs(x, tau)
            if not first:
                first = ex
            k2, _ = rhs(x + h / 2 * k1, tau + h / 2)
            k3, _ = rhs(x + h / 2 * k2, tau + h / 2)
            k4, _ = rhs(x + h * k3, tau + h)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            tau = tau + h
        v.x_next, v.first = x, first

    def _next_blocks(self, v: SimpleNamespace) -> dict[str, ca.SX]:
        """The next state's blocks (layout ``z``) that the stages run so far have made."""
        n, g, nm = v.n, v.g, self.motor.n_states
        out: dict[str, ca.SX] = {}
        if hasattr(v, "x_next"):  # the plant's half
            x = v.x_next
            out["q"], out["dq"] = x[0:n], x[n : 2 * n]
            out["xm"], out["E"] = x[2 * n : 2 * n + g * nm], x[2 * n + g * nm :]
            out["s_h"], out["P_h"] = v.s_h, v.P_h_next
        if hasattr(v, "mem_next"):  # the controller's half
            out["u"], out["q_prev"], out["xf"] = v.u, v.q_meas, v.xf_next
            out["mem"], out["s_r"] = v.mem_next, v.s_r
            if "P_r" in self.carried:
                out["P_r"] = v.P_r_next
        return out

    def _values(self, v: SimpleNamespace) -> dict[str, ca.SX]:
        """The logged signals (layout ``y``) that the stages run so far have made."""
        fns = v.fns
        out: dict[str, ca.SX] = {}
        if hasattr(v, "x_next"):  # the plant's half
            w_s0 = v.first["w_s"]
            if "jacobian_det" in fns:
                det_J = fns["jacobian_det"](v.q, v.p)
            else:
                det_J = ca.sqrt(fns["manipulability_sq"](v.q, v.p))
            out.update(
                q=v.q,
                dq=v.dq,
                w_s=w_s0,
                X=v.X,
                F=v.first["F"],
                lam=v.first["lam"],
                residual=v.A @ v.dq - v.S @ w_s0,
                det_J=det_J,
                path_error=v.path_error,
                s_h=v.s_h,
                sat_accel=ca.mmax(v.first["lim"]),
                E=v.z["E"],
            )
        if hasattr(v, "mem_next"):  # the controller's half
            out.update(
                q_meas=v.q_meas,
                dq_meas=v.dq_meas,
                w_s_cmd=v.w_cmd,
                u=v.u,
                sat_speed=v.sat_speed,
                X_d=v.X_d,
                dX_d=v.dX_d,
                q_d=v.q_d,
                dq_d=v.dq_d,
                s_r=v.s_r,
            )
        return out

    def _log(self, v: SimpleNamespace) -> tuple[ca.SX, ca.SX]:
        """The next state and the logged signals of the sample (layouts ``z``, ``y``)."""
        z_next = _stack(self.z, self._next_blocks(v))
        y = _stack(self.y, self._values(v))
        assert z_next.numel() == self.z.size and y.numel() == self.y.size
        return z_next, y

    # -- the step split at the zero-order hold: the board and the world --------------
    def split_state(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plant's and the controller's parts of a state of the step.

        Parameters
        ----------
        z : numpy.ndarray, (z.size,)
            A state of :attr:`step`.

        Returns
        -------
        xp : numpy.ndarray, (xp.size,)
            Robot, motor, the human's progress and its curve point, energies.
        xc : numpy.ndarray, (xc.size,)
            Held command, previous measured angles, filter states, the law's memory,
            the reference's progress (and its curve point, path-indexed).
        """
        z = np.asarray(z, dtype=float).ravel()
        parts = []
        for layout in (self.xp, self.xc):
            parts.append(np.concatenate([z[self.z[name]] for name in layout.slices]))
        return parts[0], parts[1]

    def join_state(self, xp: np.ndarray, xc: np.ndarray) -> np.ndarray:
        """The state of :attr:`step` from its plant and controller parts (:meth:`split_state`).

        Parameters
        ----------
        xp, xc : numpy.ndarray
            The plant's and the controller's states.

        Returns
        -------
        numpy.ndarray, (z.size,)
        """
        z = np.empty(self.z.size)
        for layout, x in ((self.xp, xp), (self.xc, xc)):
            x = np.asarray(x, dtype=float).ravel()
            for name, sl in layout.slices.items():
                z[self.z[name]] = x[sl]
        return z

    @property
    def controller_function(self) -> ca.Function:
        """The board's half of a sample: estimator, reference, law, speed limit.

        ``cobot_controller(q_meas, dq, xc, c, seq) -> (u, xc_next, yc)``: from the
        measured angles ``q_meas`` (rad) at ``t_k``, the held command ``u`` (rad/s) over
        ``[t_k, t_k + T_s]`` and the controller's next state (layout :attr:`xc`); ``yc``
        holds the signals of layout :attr:`yc`. ``dq`` (true velocities, rad/s) is read
        only by ideal velocity sensing; ``seq`` is the sample's row of per-sample inputs
        (``t`` and, time-indexed, the reference rows). The same stages as :attr:`step`
        (module notes, steps 1-4): with :attr:`plant_function` and
        :attr:`measure_function` it makes the same sample.
        """
        return self._split_function("controller")

    @property
    def plant_function(self) -> ca.Function:
        """The world's half of a sample: path tracking, human, RK4 of plant and motor.

        ``cobot_plant(xp, u, c, seq) -> (xp_next, yp)``: the plant's state (layout
        :attr:`xp`) at ``t_{k+1}`` under the held command ``u`` (rad/s) and the signals
        of layout :attr:`yp` at ``t_k``; ``seq`` is the sample's row (``t``, the force
        noise). Module notes, steps 2 and 5.
        """
        return self._split_function("plant")

    @property
    def measure_function(self) -> ca.Function:
        """The encoders: ``cobot_measure(xp, c) -> (q_meas, q, dq, X)``.

        The quantised angles (rad, :meth:`.Sensors.quantise`), the true angles and
        velocities (rad, rad/s) and the end effector ``X`` (m) of a plant state.
        """
        return self._split_function("measure")

    def _split_function(self, name: str) -> ca.Function:
        if name not in self._split_fns:
            with CASADI_LOCK:
                if name not in self._split_fns:
                    build = {
                        "controller": self._build_controller,
                        "plant": self._build_plant,
                        "measure": self._build_measure,
                    }[name]
                    self._split_fns[name] = build()
        return self._split_fns[name]

    def _full_state(self, given: dict[str, ca.SX]) -> ca.SX:
        """A state symbol of layout ``z`` from the blocks ``given`` (zeros elsewhere)."""
        blocks = self.z.slices.items()
        return ca.vertcat(*[given.get(k, ca.SX.zeros(sl.stop - sl.start)) for k, sl in blocks])

    def _build_controller(self) -> ca.Function:
        n = self.model.n_links
        qm, dq = ca.SX.sym("q_meas", n), ca.SX.sym("dq", n)
        xc = ca.SX.sym("xc", self.xc.size)
        cs, ss = ca.SX.sym("c", self.c.size), ca.SX.sym("seq", self.seq.size)
        v = self._symbols(self._full_state({**self.xc.split(xc), "dq": dq}), cs, ss)
        v.q_meas = qm
        for stage in (self._estimate_velocity, self._reference, self._control, self._hold):
            stage(v)
        outs = [
            ca.densify(v.u),
            ca.densify(_stack(self.xc, self._next_blocks(v))),
            ca.densify(_stack(self.yc, self._values(v))),
        ]
        return ca.Function(
            "cobot_controller",
            [qm, dq, xc, cs, ss],
            outs,
            ["q_meas", "dq", "xc", "c", "seq"],
            ["u", "xc_next", "yc"],
        )

    def _build_plant(self) -> ca.Function:
        xp, u = ca.SX.sym("xp", self.xp.size), ca.SX.sym("u", self.model.n_gears)
        cs, ss = ca.SX.sym("c", self.c.size), ca.SX.sym("seq", self.seq.size)
        v = self._symbols(self._full_state(self.xp.split(xp)), cs, ss)
        v.u = u
        for stage in (self._estimate, self._integrate):
            stage(v)
        outs = [
            ca.densify(_stack(self.xp, self._next_blocks(v))),
            ca.densify(_stack(self.yp, self._values(v))),
        ]
        return ca.Function(
            "cobot_plant", [xp, u, cs, ss], outs, ["xp", "u", "c", "seq"], ["xp_next", "yp"]
        )

    def _build_measure(self) -> ca.Function:
        xp, cs = ca.SX.sym("xp", self.xp.size), ca.SX.sym("c", self.c.size)
        blocks, c = self.xp.split(xp), self.c.split(cs)
        q, dq = blocks["q"], blocks["dq"]
        q_meas = self.sensors.quantise(q, c["resolution"])
        X = self.model.functions["forward_kinematics"](q, c["p"])
        return ca.Function(
            "cobot_measure",
            [xp, cs],
            [ca.densify(q_meas), q, dq, X],
            ["xp", "c"],
            ["q_meas", "q", "dq", "X"],
        )

    def _build_chunk(self, n_steps: int) -> ca.Function:
        acc = self.step.mapaccum("cobot_acc", n_steps)
        z0 = ca.MX.sym("z0", self.z.size)
        cc = ca.MX.sym("c", self.c.size)
        sq = ca.MX.sym("seq", self.seq.size, n_steps)
        zs, ys = acc(z0, ca.repmat(cc, 1, n_steps), sq)
        tag = hashlib.sha256(self.step.serialize().encode()).hexdigest()[:10]
        return ca.Function(
            f"cobot_chunk_{tag}_{n_steps}",
            [z0, cc, sq],
            [zs[:, -1], ys],
            ["z0", "c", "seq"],
            ["z_final", "y"],
        )

    # -- running ---------------------------------------------------------------------
    def rollout_function(self, n_steps: int) -> ca.Function:
        """The whole rollout as a CasADi Function ``(z0, c, seq) -> (z_final, y)``.

        Differentiable (by CasADi's algorithmic differentiation) with respect to every
        input, in particular the gains inside ``c``; evaluated in CasADi's virtual
        machine.

        Parameters
        ----------
        n_steps : int
            Number of samples.

        Returns
        -------
        casadi.Function
            ``z0`` (``(n_z, 1)``), ``c`` (``(n_c, 1)``), ``seq`` (``(n_seq, n_steps)``) to
            ``z_final`` (``(n_z, 1)``) and ``y`` (``(n_y, n_steps)``).
        """
        return self._build_chunk(n_steps)

    def run(
        self,
        z0: np.ndarray,
        c: np.ndarray,
        seq: np.ndarray | Callable[[int, int], np.ndarray],
        n: int | None = None,
        *,
        max_joint_speed: float,
        progress: bool = False,
        out: np.ndarray | None = None,
        log_every: int = 1,
        targets: np.ndarray | None = None,
        columns: np.ndarray | None = None,
        flags: bool = False,
    ) -> SimulatorRun:
        """Run ``seq.shape[0]`` samples from ``z0``; stop early on divergence.

        Parameters
        ----------
        z0, c : numpy.ndarray
            Initial state and constants (see :attr:`z`, :attr:`c`).
        seq : numpy.ndarray, (n_rows, n_seq), or callable
            Per-sample inputs (see :attr:`seq`); rows beyond ``n`` pad the last chunk.
            Or ``seq(lo, hi)``, returning the rows of samples ``lo .. hi - 1`` (``hi``
            may pass ``n``: padding), called with consecutive blocks in order: the run
            is then driven block by block and no table of the whole run is held.
        n : int, optional
            Number of samples to run (default: all rows of ``seq``; required when
            ``seq`` is callable).
        max_joint_speed : float
            Divergence bound on ``|dq|``, rad/s.
        progress : bool
            Print a progress bar on stderr (once the run has taken 0.3 s).
        out : numpy.ndarray, optional
            A C-contiguous buffer of the log's shape (:meth:`log_shape`) to log into
            (reused by batches); a fresh one by default.
        log_every : int
            Keep every ``log_every``-th sample in the log. The compiled loop decimates
            as it runs (the log holds ``ceil(rows / log_every)`` columns) and
            accumulates the figures of merit over every sample
            (:attr:`SimulatorRun.accumulator`); the virtual machine logs every sample.
        targets : numpy.ndarray, optional
            ``(end_x, end_y, tol_m**2, s_end - tol_s)``: the end-reached test at
            which the accumulated figures of merit stop (see
            :func:`~cobot_design.simulation.result.compute_metrics`).
        columns : numpy.ndarray of int64, optional
            The entries of :attr:`y` to log, in order (default: all): a caller that
            keeps fewer signals writes and holds only those.
        flags : bool
            Also return the two motor-limit flags of each logged sample as one byte
            (:attr:`SimulatorRun.flags`).

        Returns
        -------
        SimulatorRun
            Logs of the first ``n`` samples (decimated by :attr:`SimulatorRun.every`),
            the accumulated figures of merit and the divergence report.
        """
        t0 = time.perf_counter()
        rows = seq if callable(seq) else None
        if rows is not None and n is None:
            raise ValueError("n (the number of samples) is required with callable inputs")
        if not isinstance(seq, np.ndarray):
            n = int(n)  # type: ignore[arg-type]
        else:
            n = seq.shape[0] if n is None else int(n)
        K = self.chunk
        n_chunks = -(-n // K)
        if isinstance(seq, np.ndarray):
            if seq.shape[0] < n_chunks * K:
                seq = np.vstack([seq, np.repeat(seq[-1:], n_chunks * K - seq.shape[0], axis=0)])
            seq = np.ascontiguousarray(seq, dtype=float)
        every = int(log_every) if self.compiled is not None else 1
        width = self.y.size if columns is None else len(columns)
        # the compiled loop writes the n samples it runs; the VM whole chunks
        shape = self.log_shape(n if self.compiled is not None else n_chunks * K, every, width)
        if out is not None and out.shape == shape and out.flags.c_contiguous:
            logs = out
        else:
            logs = np.empty(shape)
        if columns is not None:
            columns = np.ascontiguousarray(columns, dtype=np.int64)
        # the VM logs every signal of every chunk, then keeps the columns asked for
        vm_logs = logs if self.compiled is not None or columns is None else None
        if vm_logs is None:
            vm_logs = np.empty(self.log_shape(n_chunks * K, 1))
        flag_bytes = np.empty(shape[0], dtype=np.uint8) if flags else None
        z = np.asarray(z0, dtype=float)
        c = np.ascontiguousarray(c, dtype=float)
        sl_dq = self.y["dq"]
        acc = new_accumulator() if self.compiled is not None else None
        opts: dict[str, Any] = {
            "every": every,
            "targets": targets,
            "acc": acc,
            "columns": columns,
            "flags": flag_bytes,
        }
        n_valid = n
        shown = False
        one_call = n <= _ONE_CALL_SAMPLES  # longer runs: blocks, interruptible between them
        if self.compiled is not None and not progress and isinstance(seq, np.ndarray) and one_call:
            z, n_valid = self.compiled.run(z, c, seq, logs, n, max_joint_speed, **opts)
        else:
            # blocks: chunks for a progress bar or the VM, else _STREAM_BLOCK samples
            B = K if progress or self.compiled is None else K * -(-_STREAM_BLOCK // K)
            for i in range(-(-n // B)):
                if STOP_RUNS.is_set():  # an interrupted engine stops its workers (_threads)
                    raise RunCancelled(f"run stopped at sample {i * B} of {n}: interrupted")
                lo, hi = i * B, min((i + 1) * B, n)
                if rows is not None:
                    end = hi if self.compiled is not None else lo + K  # the VM runs whole chunks
                    block, first = np.ascontiguousarray(rows(lo, end), dtype=float), lo
                else:
                    assert isinstance(seq, np.ndarray)
                    block, first = seq, 0
                if self.compiled is not None:
                    z, done = self.compiled.run(
                        z,
                        c,
                        block,
                        logs,
                        hi - lo,
                        max_joint_speed,
                        start=lo,
                        seq_start=first,
                        **opts,
                    )
                    bad_at = lo + done if done < hi - lo else None
                else:
                    z_f, y = self.chunk_function(z, c, block[lo - first : lo - first + K].T)
                    z = np.array(z_f).ravel()
                    vm_logs[lo : lo + K] = np.array(y).T
                    y = vm_logs[lo:hi]
                    ok = np.isfinite(y).all(axis=1)
                    ok &= (
                        np.abs(np.nan_to_num(y[:, sl_dq], nan=0.0)).max(axis=1) <= max_joint_speed
                    )
                    bad_at = lo + int(np.argmin(ok)) if not ok.all() else None
                if bad_at is not None:
                    n_valid = bad_at
                    break
                if progress and time.perf_counter() - t0 > 0.3:  # only for long runs
                    shown = True
                    bar = "#" * int(30 * hi / n)
                    print(
                        f"\r  simulating [{bar:<30}] {100 * hi / n:5.1f}%",
                        end="",
                        file=sys.stderr,
                        flush=True,
                    )
        if shown:
            print(file=sys.stderr)
        diverged = None
        if n_valid < n:
            if acc is not None:
                nonfinite = acc[ACC_FIELDS.index("bad")] == 1
            else:
                nonfinite = not np.isfinite(vm_logs[n_valid]).all()
            diverged = (
                "non-finite state" if nonfinite else f"joint speed above {max_joint_speed:g} rad/s"
            )
        backend = "compiled" if self.compiled is not None else "vm"
        kept = -(-n // every)
        if self.compiled is None:  # the VM logged every signal: keep the columns, flags
            if flag_bytes is not None:
                flag_bytes[:kept] = self.limit_flags(vm_logs[:kept])
            if vm_logs is not logs:
                logs[:kept] = vm_logs[:kept, columns]
        return SimulatorRun(
            logs[:kept],
            n_valid,
            diverged,
            time.perf_counter() - t0,
            backend,
            every,
            acc,
            None if flag_bytes is None else flag_bytes[:kept],
        )

    def limit_flags(self, rows: np.ndarray) -> np.ndarray:
        """The motor-limit flags of full-log rows as bits, as the compiled driver writes them.

        Parameters
        ----------
        rows : numpy.ndarray, (n, y.size)
            Logged samples in the layout :attr:`y`, one row each.

        Returns
        -------
        numpy.ndarray of uint8, (n,)
            Bit 0 the speed limit (``sat_speed``), bit 1 the acceleration limit
            (``sat_accel``).
        """
        sat = rows[:, self.y["sat_speed"].start] > 0.5
        acc = rows[:, self.y["sat_accel"].start] > 0.5
        return (sat | (acc << 1)).astype(np.uint8)

    def log_shape(
        self, rows: int, log_every: int = 1, width: int | None = None
    ) -> tuple[int, int]:
        """Shape of the log of a run of ``rows`` samples kept every ``log_every``-th.

        Parameters
        ----------
        rows : int
            Samples run (the virtual machine's: whole chunks).
        log_every : int
            Decimation (the compiled loop's; the virtual machine keeps every sample).
        width : int, optional
            Signals logged (default: all of :attr:`y`).

        Returns
        -------
        tuple of int
            ``(ceil(rows / log_every), width)``: one row per logged sample.
        """
        every = int(log_every) if self.compiled is not None else 1
        return (-(-int(rows) // every), self.y.size if width is None else int(width))


_CACHE: OrderedDict[tuple, Simulator] = OrderedDict()
_CACHE_SIZE = 16
_CACHE_LOCK = threading.Lock()


def get_simulator(
    model: NumericModel,
    controller: Controller,
    curve: Curve,
    motor: Motor,
    sensors: Sensors,
    *,
    reference: ReferenceMode,
    joint_path: JointPath | None,
    substeps: int,
    chunk: int,
    backend: Backend,
    human_law: type[HumanModel] = Human,
) -> Simulator:
    """Return a cached :class:`Simulator` for this structure (built on first use).

    The 16 most recently used simulators are kept in memory. The key holds everything
    the compiled step bakes in; the robot's parameters are runtime inputs (the step's
    constants), so robots with the same number of links share a loop, unless the
    controller bakes them into its law (:attr:`Controller.runtime_params` ``False``),
    when the parameters join the key.

    Parameters
    ----------
    model : NumericModel
        The cobot (number of links and parameters).
    controller : Controller
        The control law compiled into the step.
    curve : Curve
        The path the human follows and the path tracking projects onto.
    motor : Motor
        Sun-gear servo model.
    sensors : Sensors
        Sensor structure (velocity estimate, filter order).
    reference : {"time", "path"}
        Time-indexed reference, or path-indexed (tracked along ``joint_path``).
    joint_path : JointPath or None
        Joint references along ``curve``; required for ``reference="path"``.
    substeps : int
        RK4 substeps per sample.
    chunk : int
        Samples per chunk (the VM's ``mapaccum`` length and the progress-bar step).
    backend : {"auto", "compiled", "vm"}
        Compile the loop in C (``"compiled"`` fails without a compiler, ``"auto"``
        warns and falls back), or run it in CasADi's virtual machine.
    human_law : type of HumanModel
        The human force law compiled into the step (its parameters are constants);
        default the impedance law of every built-in model.

    Returns
    -------
    Simulator
        The cached simulator, or a new one.
    """
    ctrl_key = repr(
        (
            type(controller).__module__,
            type(controller).__qualname__,
            controller.name,
            sorted((k, repr(v)) for k, v in vars(controller).items()),
        )
    )
    jp_key = None  # a path-indexed loop reads the joint path's tables at run time
    if reference == "path" and joint_path is not None:
        jp_key = (joint_path.s_grid.size, _uniform(joint_path))
    # The step reads the robot's parameters from its constants ``c["p"]`` (a runtime
    # input), and so do controllers with ``runtime_params``; a controller that bakes the
    # model's numbers into its law gets one loop per robot.
    params_key = None if controller.runtime_params else repr(model.params)
    key = (
        model.n_links,
        model.p.size,
        params_key,
        hashlib.sha256(ctrl_key.encode()).hexdigest(),
        _structure_key(curve),
        motor.A.tobytes(),
        motor.B.tobytes(),
        motor.C.tobytes(),
        sensors.velocity,
        sensors.n_filter_states,
        reference,
        jp_key,
        int(substeps),
        int(chunk),
        backend,
        human_law,  # the class itself: two laws of one name never share a loop
    )
    with _CACHE_LOCK:
        sim = _CACHE.get(key)
        if sim is not None:
            _CACHE.move_to_end(key)
            return sim
    # CasADi graph construction is not thread-safe: one build at a time, and threads
    # asking for one structure build it once
    with CASADI_LOCK:
        with _CACHE_LOCK:
            sim = _CACHE.get(key)
        if sim is None:
            sim = Simulator(
                model,
                controller,
                curve,
                motor,
                sensors,
                reference=reference,
                joint_path=joint_path,
                substeps=int(substeps),
                chunk=int(chunk),
                backend=backend,
                human_law=human_law,
            )
            with _CACHE_LOCK:
                _CACHE[key] = sim
                if len(_CACHE) > _CACHE_SIZE:
                    _CACHE.popitem(last=False)
    return sim


_GENERATION = [0]


def clear_cache() -> None:
    """Forget the in-memory simulators (the on-disk compiled libraries stay)."""
    with _CACHE_LOCK:
        _CACHE.clear()
        _GENERATION[0] += 1


def cache_generation() -> int:
    """How many times :func:`clear_cache` has run in this process.

    What callers cache beside the simulators (the prepared runs of
    :func:`~cobot_design.simulate`) is stale once it changes.

    Returns
    -------
    int
    """
    return _GENERATION[0]
