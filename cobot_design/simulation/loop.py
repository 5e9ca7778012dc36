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
import threading
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK
from ..codegen._sx_numpy import NumpyEvaluator
from ..control.base import Controller
from ..model.numeric import NumericModel
from ..paths.curves import Curve
from ..paths.reference import JointPath
from ._compile import CompiledLoop, compile_loop
from ._loop_driver import SimulatorRun, run_loop
from ._loop_layout import Layout, ReferenceMode, carried_blocks, step_layouts
from ._loop_stages import StepStages, uniform_grid
from .human import Human, HumanModel
from .motor import Motor
from .sensors import Sensors

__all__ = ["Simulator", "SimulatorRun", "Layout", "ReferenceMode", "Backend", "cache_generation"]

Backend = Literal["auto", "compiled", "vm"]


#: Logged samples per block of :meth:`Simulator.evaluate_rows` (its temporaries).
_KE_BLOCK = 8192


def _structure_key(curve: Curve) -> tuple:
    """What a curve fixes in the step: its table's shape, or its closed-form graph."""
    if curve.table is not None:
        return ("spline-table", curve.table.capacity, curve.table.closed)
    return ("closed-form", _curve_key(curve))


def _curve_key(curve: Curve) -> str:
    return curve.key


@dataclass
class Simulator(StepStages):
    """A compiled sampled-data loop for one structure.

    Build through :func:`get_simulator` (cached); run through
    :func:`cobot_design.simulate`. The structure is everything that changes the graph:
    number of links, controller, curve (a closed-form curve's expression, or a spline
    table's capacity and closedness), motor servo, sensor structure (quantised or ideal
    angles, ideal or difference velocities, filter order), reference mode (and for
    ``"path"`` the size of the joint path's tables), RK4 substeps and chunk length.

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
        return carried_blocks(self.reference)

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
        lay = step_layouts(
            self.model,
            self.controller,
            self.curve,
            self.motor,
            self.sensors,
            self.reference,
            self.joint_path,
            self.human_law,
        )
        self.z, self.c, self.seq, self.y = lay.z, lay.c, lay.seq, lay.y
        self.xp, self.xc, self.yp, self.yc = lay.xp, lay.xc, lay.yp, lay.yc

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
        return run_loop(
            self,
            z0,
            c,
            seq,
            n,
            max_joint_speed=max_joint_speed,
            progress=progress,
            out=out,
            log_every=log_every,
            targets=targets,
            columns=columns,
            flags=flags,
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
        jp_key = (joint_path.s_grid.size, uniform_grid(joint_path))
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
        sensors.counts_per_rev is None,  # ideal angles: no quantiser in the step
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
