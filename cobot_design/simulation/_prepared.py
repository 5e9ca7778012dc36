"""A validated run structure (:class:`PreparedRun`): the compiled loop and what runs share."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._threads import CASADI_LOCK
from ..control.base import Controller
from ..model.numeric import NumericModel
from ..paths.curves import Curve
from ..paths.reference import JointPath
from ._run_cache import REFS, cached
from ._run_inputs import run_inputs
from ._run_logs import make_result, stored_of
from .human import HumanModel, get_human
from .loop import Simulator, SimulatorRun
from .motor import Motor
from .result import SimulationResult
from .sensors import Sensors
from .settings import RunSettings


@dataclass
class PreparedRun:
    """A validated run structure: the compiled loop and what its runs share.

    Returned by :func:`prepare`. :func:`simulate` and :func:`simulate_batch` run it;
    analyses of the loop (:mod:`cobot_design.analysis.linear`) use its step Function and
    the numeric vectors of a run (:meth:`initial_vectors`), so they see exactly what the
    simulator integrates. Runs of one structure differ only by gains, human and initial
    state.

    Attributes
    ----------
    sim : Simulator
        The sampled-data loop. Its layouts ``sim.z``, ``sim.c``, ``sim.seq``, ``sim.y``
        name the entries of the state, the constants, the per-sample inputs and the
        logged signals.
    model : NumericModel
    controller : Controller
    curve : Curve
    jp : JointPath
        The joint reference of the path. It depends on the link lengths only, so robots
        that differ in masses, inertias, friction or gear radii share one (its
        ``params`` are then those of the first such robot prepared).
    sensors : Sensors
    motor : Motor
    T_s : float
        Sample period, s.
    n_samples : int
        Samples of a run, ``round(t_f / T_s) + 1``.
    seq_rows : callable
        ``seq_rows(lo, hi, step=1)``: the per-sample inputs shared by the runs (time;
        the reference when time-indexed; zero force noise) of samples
        ``range(lo, hi, step)``, computed on demand (:attr:`seq_ref` is their table).
    q0, dq0 : numpy.ndarray
        Default initial joint angles, rad, and velocities, rad/s.
    start_used : str
        How ``q0`` was chosen (``"given"``, ``"paper"``, ``"path"``).
    settings : dict
        Run settings recorded in every result's metadata (resolved: the duration, the
        elbow branch, the boundary crossings).
    gear : tuple of numpy.ndarray
        ``(A, S)`` of the gear constraint ``A dq = S w_s``.
    ref_key : tuple
        What :attr:`seq_ref` depends on (its key in the in-memory cache).
    run_settings : RunSettings
        The settings object of the run (:mod:`.settings`), with the overrides applied;
        its ``human`` and ``logging`` are the defaults of the runs.
    """

    sim: Simulator
    model: NumericModel
    controller: Controller
    curve: Curve
    jp: JointPath
    sensors: Sensors
    motor: Motor
    T_s: float
    n_samples: int
    seq_rows: Callable[..., np.ndarray]
    q0: np.ndarray
    dq0: np.ndarray
    start_used: str
    settings: dict[str, Any]
    gear: tuple[np.ndarray, np.ndarray]
    ref_key: tuple
    run_settings: RunSettings = field(default_factory=RunSettings)
    # what the runs of this structure share: the stored columns, the time axes
    _shared: dict[Any, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def shared(self, key: Any, make: Callable[[], Any]) -> Any:
        """What the runs of this structure share under ``key``, made on first use.

        The stored columns of the log, the default start state, the time axes: computed
        once per structure (threads that ask at once may each make it; one is kept).

        Parameters
        ----------
        key : hashable
            What is shared (``"stored"``, ``"start"``, ``("t", rows, every)``, ...).
        make : callable
            ``make()`` computes it when it is not there yet.

        Returns
        -------
        object
            The value ``make`` returned for ``key`` (now or at an earlier call).
        """
        got = self._shared.get(key)
        if got is None:
            got = self._shared[key] = make()
        return got

    @property
    def log_width(self) -> int:
        """Values a result stores per logged sample (of the ``sim.y.size`` the loop logs).

        A result stores each signal once: those that follow from others (the
        end-effector position, ``det J``, the gear residual, the applied command, the
        kinetic energy) are made on first read, ideal sensing shares the true angles and
        velocities, and the motor-limit flags are bytes.
        """
        return int(stored_of(self)[0].size)

    @property
    def seq_ref(self) -> np.ndarray:
        """The per-sample inputs shared by the runs, tabulated (on first use, cached).

        ``(n_rows, sim.seq.size)``: :attr:`seq_rows` of at least ``n_samples`` rows
        (padded to whole chunks). Shared between runs and threads: do not modify. Runs
        longer than :data:`STREAM_SAMPLES` samples never tabulate it: they compute their
        inputs block by block.
        """
        n_pad = -(-self.n_samples // self.sim.chunk) * self.sim.chunk
        # the threads of a batch build it once (CasADi's lock: the curve's evaluator is
        # built holding it on first use anyway, so no second lock to order)
        with CASADI_LOCK:
            return cached(REFS, self.ref_key, lambda: self.seq_rows(0, n_pad), size=8)

    def initial_vectors(
        self,
        gains: dict[str, float] | Sequence[float] | np.ndarray | None = None,
        human: str | HumanModel | None = None,
        q0: Any = None,
        dq0: Any = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The numeric vectors of one run, exactly as :func:`simulate` packs them.

        Parameters
        ----------
        gains : dict, sequence or numpy.ndarray, optional
            Controller gains (the controller's defaults otherwise).
        human : str or Human, optional
            Human model (its noise seed fills the ``noise`` columns of ``seq``); default
            that of :attr:`run_settings` (the ``"leader"``).
        q0, dq0 : array_like, optional
            Initial joint angles, rad, and velocities, rad/s (default :attr:`q0`,
            :attr:`dq0`).

        Returns
        -------
        z0 : numpy.ndarray, (sim.z.size,)
            Initial state: the motor at the speed the gear fixes
            (``w_s0 = S^-1 A dq0``, Eq. (4) of [1]_) and at its servo's steady state,
            the velocity filter at steady state, the progress at the nearest path point.
        c : numpy.ndarray, (sim.c.size,)
            Constants of the run (model parameters, gains, human, sensing, limits).
        seq : numpy.ndarray, (n_rows, sim.seq.size)
            Per-sample inputs: :attr:`seq_ref` itself (shared: do not modify) unless the
            human's force noise is on, then a copy holding it. ``n_rows`` is
            :attr:`n_samples` rounded up to whole chunks of ``sim.chunk`` rows (the
            virtual machine runs whole chunks): a run reads the first ``n_samples``
            rows; pass ``seq[:n_samples]`` to :meth:`advance`, which runs every row it
            is given.

        References
        ----------
        .. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
        """
        return run_inputs(self, gains, human, q0, dq0)[:3]

    def result(
        self,
        run: SimulatorRun,
        gains: dict[str, float] | Sequence[float] | np.ndarray | None = None,
        human: str | HumanModel | None = None,
    ) -> SimulationResult:
        """The result of a run of this structure driven outside :meth:`Simulator.run`.

        For loops run sample by sample elsewhere (software in the loop,
        :mod:`cobot_design.deploy.sil`) from :meth:`initial_vectors` of the same
        ``gains`` and ``human``: the same arrays, figures of merit and metadata as
        :func:`simulate` gives.

        Parameters
        ----------
        run : SimulatorRun
            Its logs in the layout ``sim.y``, one column per sample.
        gains, human
            As for :meth:`initial_vectors`.

        Returns
        -------
        SimulationResult
        """
        model = get_human(self.run_settings.human if human is None else human)
        _, _, _, g_vec, model, q_init, dq_init, s_h0, X0 = run_inputs(
            self, gains, model, None, None
        )
        # as the virtual machine's logs (Simulator.run): the stored columns, row by row,
        # and the two motor-limit flags as bits
        full = np.asarray(run.logs, dtype=float).T
        stored = dataclasses.replace(
            run,
            logs=np.ascontiguousarray(full[:, stored_of(self)[0]]),
            every=1,
            accumulator=None,
            flags=self.sim.limit_flags(full),
        )
        return make_result(self, stored, model, g_vec, q_init, dq_init, s_h0, X0)

    def step_function(self) -> Any:
        """One sample of the loop, ``casadi.Function`` ``(z, c, seq) -> (z_next, y)``.

        ``seq`` is one row of the per-sample inputs; ``y`` is the logged signals
        (:attr:`sim`'s ``y`` layout). SX, so Jacobians and ``mapaccum`` apply.

        Returns
        -------
        casadi.Function
            ``z`` (``(sim.z.size, 1)``), ``c`` (``(sim.c.size, 1)``), ``seq``
            (``(sim.seq.size, 1)``) to ``z_next`` and ``y`` (``(sim.y.size, 1)``).
        """
        return self.sim.step

    def advance(self, z: np.ndarray, c: np.ndarray, seq: np.ndarray) -> np.ndarray:
        """The state after the rows of ``seq`` from state ``z`` (no divergence check).

        Runs the compiled loop when there is one, else the step in CasADi's virtual
        machine: the same state the simulator holds after those samples.

        Parameters
        ----------
        z, c : numpy.ndarray
            State and constants (see :meth:`initial_vectors`).
        seq : numpy.ndarray, (k, sim.seq.size)
            Per-sample inputs of the ``k`` samples to run (``k = 0`` returns ``z``).

        Returns
        -------
        numpy.ndarray, (sim.z.size,)
        """
        z = np.asarray(z, dtype=float).ravel()
        seq = np.ascontiguousarray(seq, dtype=float)
        k = seq.shape[0]
        if k == 0:
            return z.copy()
        if self.sim.compiled is not None:
            z_f, _ = self.sim.compiled(z, c, seq)
        else:
            import casadi as ca

            acc = self.sim.step.mapaccum("advance", k)
            zs, _ = acc(z, ca.repmat(ca.DM(np.asarray(c, dtype=float)), 1, k), seq.T)
            z_f = zs[:, -1]
        return np.asarray(z_f, dtype=float).ravel()
