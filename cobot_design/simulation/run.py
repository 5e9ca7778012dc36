r"""``simulate`` and ``simulate_batch``: the public entry points of the simulation layer.

A run is described by a path, a controller, a human, the robot and a few settings; the
structure is compiled once (:mod:`~cobot_design.simulation.loop`) and reused by every
later call with the same structure, so repeated runs (tuning, Monte Carlo) cost only the
compiled rollout. Physical failure is reported in ``SimulationResult.status``; bad input
raises ``ValueError`` naming the field and value.

Initial state. ``q0`` is explicit, or chosen by ``start``:

- ``"paper"``: the path's suggested pose (the paper's Tables 2 and 3 for the presets);
- ``"path"``: the inverse kinematics of the path's start ``P(s0)`` on the reference's
  elbow branch, unwrapped next to the paper's pose;
- ``"auto"`` (default): ``"paper"`` when that pose lies within 1 mm of the path's start
  (the circle: 0.02 mm), else ``"path"``. The ellipse's Table 3 pose maps to
  (0.45, -0.04) m while Eq. (12) starts at (0.45, +0.04) m (docs/design-notes.md 4.5), so
  ``"auto"`` starts the ellipse at the IK of (0.45, +0.04) m,
  ``q0 = (-0.4124, -5.0503)`` rad: same ``q2`` as Table 3, ``q1`` differs by 0.177 rad.

For a chain of N > 2 links (:class:`~cobot_design.params.ChainParams`) the joint
reference comes from :func:`~cobot_design.paths.ik_chain.chain_joint_path` with the
run's ``redundancy`` (``"nominal"`` or ``"manipulability"``), its branch chosen by
``elbow`` or ``q0``; ``"path"`` (and ``"auto"``, unless the path suggests a pose of N
joints) starts at that reference's pose at ``P(s0)``.

The initial velocity ``dq0`` (default zero) fixes the initial motor speed through the
gear, ``w_s0 = S^-1 A dq0`` (Eq. (4) of [1]_), with the servo at its steady state.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import dataclasses
import os
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Literal

import numpy as np

from .._threads import CASADI_LOCK, builds_graphs, map_in_threads
from .._validate import finite_array, positive_int, real_array
from ..control.base import Controller
from ..control.defaults import RECOMMENDED_CONTROLLER
from ..control.registry import CONTROLLERS, get_controller
from ..model.numeric import NumericModel, numeric_model
from ..params import ChainParams, CobotParams
from ..paths.curves import Curve, from_experiment, load_curve
from ..paths.generate import DURATION_SLACK, generated_curve, is_generated, traversal_duration
from ..paths.ik import inverse_kinematics, unwrap_to
from ..paths.ik_chain import Redundancy, chain_joint_path
from ..paths.presets import PAPER_EXPERIMENTS
from ..paths.reference import Boundary, JointPath, joint_path
from . import budget
from ._compile import ACC_FIELDS
from .human import Human, HumanModel, get_human
from .loop import (
    Backend,
    ReferenceMode,
    Simulator,
    SimulatorRun,
    cache_generation,
    get_simulator,
)
from .motor import Motor
from .result import (
    ARRAY_FIELDS,
    SimulationResult,
    compute_metrics,
    metrics_from_accumulator,
    run_status,
)
from .sensors import Sensors
from .settings import DEFAULT_PRESET, FLAT_NAMES, PRESETS, ReferenceSettings, RunSettings, preset

__all__ = [
    "simulate",
    "simulate_batch",
    "rollout_function",
    "resolve_path",
    "Start",
    "prepare",
    "PreparedRun",
    "resolve_settings",
]

Start = Literal["auto", "paper", "path"]

_MODELS: OrderedDict[tuple, NumericModel] = OrderedDict()  # most recently used last
_MODELS_SIZE = 64
_PATHS: OrderedDict[tuple, JointPath] = OrderedDict()
_REFS: OrderedDict[tuple, np.ndarray] = OrderedDict()
_PRESETS: OrderedDict[tuple, Any] = OrderedDict()
_NEAREST: OrderedDict[tuple, float] = OrderedDict()
_LOCK = threading.Lock()


def resolve_path(path: str | os.PathLike[str] | Curve, t_f: float | None = None) -> Curve:
    """A :class:`Curve` from a preset name (``"circle"``, ``"ellipse"``), a file, or a Curve.

    Parameters
    ----------
    path : str, path-like or Curve
        A key of :data:`~cobot_design.paths.PAPER_EXPERIMENTS`, a generated-path spec
        ``"generated:<family>:<seed>[:key=value...]"``
        (:func:`~cobot_design.paths.generate.generated_curve`), a waypoint file (see
        :func:`~cobot_design.paths.curves.load_curve`), or a curve (returned as is).
    t_f : float, optional
        Traversal duration for a waypoint file, s (default 20); ignored otherwise (a
        generated path's default traversal is its nominal time).

    Returns
    -------
    Curve
        Presets and generated paths are cached and shared.

    Raises
    ------
    ValueError
        Neither a preset, a well-formed generated-path spec (the error names it) nor an
        existing file.
    """
    if isinstance(path, Curve):
        return path
    if isinstance(path, str) and path in PAPER_EXPERIMENTS:
        return _cached(_PRESETS, (path,), lambda: from_experiment(path))
    if is_generated(path):
        return generated_curve(str(path))
    if not isinstance(path, (str, os.PathLike)):  # Path() raised a bare TypeError
        shown = " ".join(repr(path).split())
        raise ValueError(
            f"path must be one of {sorted(PAPER_EXPERIMENTS)}, a generated-path spec, a "
            f"waypoint file or a Curve (waypoints as an array: "
            f"cobot_design.paths.curves.waypoint_spline), "
            f"got {type(path).__name__} {shown[:60] + ('...' if len(shown) > 60 else '')}"
        )
    p = Path(path)
    if p.is_file():
        return load_curve(p, t_f=20.0 if t_f is None else t_f)
    raise ValueError(
        f"path must be one of {sorted(PAPER_EXPERIMENTS)}, a generated-path spec "
        f"('generated:<family>:<seed>'), a waypoint file or a Curve, got {str(path)!r}"
        f" ({'not a regular file' if p.exists() else 'no such file'})"
    )


def _nearest(curve: Curve, X: np.ndarray) -> float:
    return _cached(
        _NEAREST,
        (curve.key, *np.asarray(X, dtype=float).tolist()),
        lambda: curve.nearest(X),
        size=256,
    )


def _ends(curve: Curve) -> tuple[np.ndarray, np.ndarray, float]:
    """``P(s0)``, ``P(s1)`` and ``|dP/ds(s1)|``, cached on the curve."""
    return curve.ends()


def _model(params: CobotParams | ChainParams | None) -> NumericModel:
    params = CobotParams() if params is None else params
    key = (type(params), repr(params))
    with _LOCK:  # bounded: tuning over robot parameters makes a new robot per sample
        if key in _MODELS:
            _MODELS.move_to_end(key)
        else:
            _MODELS[key] = numeric_model(params)
            if len(_MODELS) > _MODELS_SIZE:
                _MODELS.popitem(last=False)
        return _MODELS[key]


def _kinematic_key(params: CobotParams | ChainParams) -> tuple:
    """What the joint reference of a path depends on: the link lengths (:mod:`..paths.ik`)."""
    return tuple(link.length for link in params.to_chain().links)


def _cached(store: OrderedDict, key: tuple, make, size: int = 32):
    with _LOCK:
        if key in store:
            store.move_to_end(key)
            return store[key]
    value = make()
    with _LOCK:
        store[key] = value
        if len(store) > size:
            store.popitem(last=False)
    return value


def _vector(name: str, value: Any, n: int, unit: str) -> np.ndarray:
    """A real vector of ``n`` entries (any shape with ``n`` entries), finite."""
    arr = real_array(name, value, finite=False).ravel()
    if arr.size != n:
        raise ValueError(f"{name} must have {n} entries, got {arr.size}: {arr.tolist()!r}")
    return finite_array(name, arr, unit=unit)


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

    @property
    def log_width(self) -> int:
        """Values a result stores per logged sample (of the ``sim.y.size`` the loop logs).

        A result stores each signal once: those that follow from others (the
        end-effector position, ``det J``, the gear residual, the applied command, the
        kinetic energy) are made on first read, ideal sensing shares the true angles and
        velocities, and the motor-limit flags are bytes.
        """
        return int(_stored(self)[0].size)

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
            return _cached(_REFS, self.ref_key, lambda: self.seq_rows(0, n_pad), size=8)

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
            human's force noise is on, then a copy holding it.

        References
        ----------
        .. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
        """
        return _inputs(self, gains, human, q0, dq0)[:3]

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
        _, _, _, g_vec, model, q_init, dq_init, s_h0, X0 = _inputs(self, gains, model, None, None)
        # as the virtual machine's logs (Simulator.run): the stored columns, row by row,
        # and the two motor-limit flags as bits
        full = np.asarray(run.logs, dtype=float).T
        stored = dataclasses.replace(
            run,
            logs=np.ascontiguousarray(full[:, _stored(self)[0]]),
            every=1,
            accumulator=None,
            flags=self.sim.limit_flags(full),
        )
        return _make_result(self, stored, model, g_vec, q_init, dq_init, s_h0, X0)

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


@builds_graphs
def prepare(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    *,
    settings: RunSettings | str | None = None,
    params: CobotParams | ChainParams | None = None,
    q0: Any = None,
    dq0: Any = None,
    start: Start | None = None,
    t_f: float | None = None,
    T_s: float | None = None,
    substeps: int | None = None,
    motor: Motor | None = None,
    sensors: Sensors | None = None,
    reference: ReferenceMode | None = None,
    elbow: int | None = None,
    through_boundary: Boundary | None = None,
    max_joint_speed: float | None = None,
    end_tol: float | None = None,
    backend: Backend | None = None,
    chunk: int = 1000,
    redundancy: Redundancy | None = None,
) -> PreparedRun:
    """Validate the settings shared by a run or a batch and build (or reuse) the loop.

    Parameters
    ----------
    path, controller, settings, params, q0, dq0
        As in :func:`simulate`; ``q0`` and ``dq0`` become the defaults of
        :meth:`PreparedRun.initial_vectors`.
    start, t_f, T_s, substeps, motor, sensors, reference, elbow, through_boundary,
    max_joint_speed, end_tol, backend, redundancy
        Overrides of ``settings``, as in :func:`simulate`.
    chunk : int
        Samples per call of the loop when a progress bar is shown (and per chunk of the
        virtual-machine fallback).

    Returns
    -------
    PreparedRun

    Raises
    ------
    ValueError
        As :func:`simulate`.

    Examples
    --------
    >>> from cobot_design.simulation import prepare
    >>> prep = prepare("circle", "hold-ratio", t_f=0.1)
    >>> z0, c, seq = prep.initial_vectors(human="leader")
    >>> z1 = prep.advance(z0, c, seq[:10])  # the state after 10 samples
    >>> z1.shape == z0.shape
    True
    """
    run = resolve_settings(
        settings,
        start=start,
        t_f=t_f,
        T_s=T_s,
        substeps=substeps,
        motor=motor,
        sensors=sensors,
        reference=reference,
        elbow=elbow,
        through_boundary=through_boundary,
        max_joint_speed=max_joint_speed,
        end_tol=end_tol,
        backend=backend,
        redundancy=redundancy,
    )
    run = _task_duration(path, run, [run.human])  # simulate has set it for its human
    chunk = _check_chunk(chunk)
    T_s, substeps, ref = run.timing.T_s, run.timing.substeps, run.reference
    curve = resolve_path(path, run.timing.t_f)
    t_f = curve.t_f if run.timing.t_f is None else run.timing.t_f
    n_samples = int(round(t_f / T_s)) + 1
    budget.check_samples(n_samples, t_f, T_s)  # before anything is built or allocated
    model = _model(params)
    redundancy = _redundancy(model.n_links, ref.redundancy)
    controller = get_controller(controller, n_links=model.n_links)
    # model objects given as arguments run as they are (their settings are recorded)
    motor = run.motor.motor() if motor is None else motor
    sensors = run.sensing.sensors() if sensors is None else sensors
    motor.check_step(T_s, substeps)  # issue 9: a step the RK4 motor cannot follow

    q_hint = None if q0 is None else _vector("q0", q0, model.n_links, "rad")
    jp = _joint_reference(curve, model, ref, redundancy, q_hint)
    q_init, start_used = _initial_pose(curve, model, jp, q_hint, ref.start)
    dq_init = (
        np.zeros(model.n_links) if dq0 is None else _vector("dq0", dq0, model.n_links, "rad/s")
    )

    if n_samples < 2:
        raise ValueError(f"t_f = {t_f!r} s is shorter than one sample T_s = {T_s!r} s")
    if run.backend == "vm":
        # the VM runs whole chunks of one mapaccum: no longer than the run (a 0.3 s
        # path-indexed run built a 1000-step mapaccum in 22 s, 0.9 s for its 301 steps)
        chunk = min(chunk, n_samples)
    # the memory of a run, before its loop is built and its inputs are made
    n_y, n_seq, n_logged = _log_sizes(model, controller, curve, motor, sensors, ref.mode, jp)
    budget.check_run(
        n_samples,
        n_y,
        n_seq,
        t_f=t_f,
        T_s=T_s,
        time_indexed=ref.mode == "time",
        chunk=chunk,
        decimating=run.backend != "vm",
        n_logged=n_logged,
    )
    sim = get_simulator(
        model,
        controller,
        curve,
        motor,
        sensors,
        reference=ref.mode,
        joint_path=jp,
        substeps=substeps,
        chunk=chunk,
        backend=run.backend,
        human_law=type(run.human),  # the settings' human's law (simulate sets it)
    )
    seq_rows, ref_key = _reference_inputs(sim, curve, model, jp, ref, T_s, n_samples)
    recorded = {
        "T_s": T_s,
        "t_f": t_f,
        "substeps": substeps,
        "reference": ref.mode,
        "elbow": jp.elbow,
        "through_boundary": ref.through_boundary,
        "boundary_s": jp.boundary_s.tolist(),
        "max_joint_speed": run.limits.max_joint_speed,
        "end_tol": run.limits.end_tol,
        "start": ref.start,
        **({} if redundancy is None else {"redundancy": redundancy}),
    }
    return PreparedRun(
        sim,
        model,
        controller,
        curve,
        jp,
        sensors,
        motor,
        T_s,
        n_samples,
        seq_rows,
        q_init,
        dq_init,
        start_used,
        recorded,
        model.gear_matrix(),
        ref_key,
        run,
    )


def resolve_settings(settings: RunSettings | str | None = None, **overrides: Any) -> RunSettings:
    """The settings of a run: ``settings`` (or a preset name) with keyword overrides.

    Parameters
    ----------
    settings : RunSettings or str, optional
        The base: a :class:`~cobot_design.simulation.settings.RunSettings`, a name of
        :data:`~cobot_design.simulation.settings.PRESETS`, or ``None``
        (:data:`~cobot_design.simulation.settings.DEFAULT_PRESET`, ``"prototype"``: every
        default of :func:`simulate`).
    **overrides
        The flat keyword arguments of :func:`simulate` (``T_s``, ``sensors``, ...);
        ``None`` keeps the base's value.

    Returns
    -------
    RunSettings
        Validated.

    Raises
    ------
    ValueError
        Unknown preset or setting, or an invalid value, naming it.
    """
    if settings is None:
        base = PRESETS[DEFAULT_PRESET]
    elif isinstance(settings, str):
        base = preset(settings)
    elif isinstance(settings, RunSettings):
        base = settings
    else:
        raise ValueError(f"settings must be a RunSettings or a preset name, got {settings!r}")
    return base.with_(**overrides)


def _task_duration(path: Any, run: RunSettings, humans: Sequence[Any]) -> RunSettings:
    """``run`` with the default duration of the tuner's scenarios when ``t_f`` is not given.

    A generated path: :func:`~cobot_design.paths.generate.traversal_duration` of the
    slowest human (1.25 times its predicted traversal time; the path's nominal time left
    a pusher short of the end), or 1.25 times the nominal time for a human law the
    prediction does not model (not an impedance :class:`Human`). A path-indexed run on
    another path: 1.25 times the path's nominal time (a human on its own pace needs
    slack). Otherwise, or with a
    ``t_f`` given, ``run`` as it is (the path's own time: 30 s circle, 20 s ellipse).
    """
    if run.timing.t_f is not None:
        return run
    if is_generated(path):
        if not humans:
            return run
        models = [get_human(h) for h in humans]
        impedance = [h for h in models if isinstance(h, Human)]
        if len(impedance) < len(models):  # a law without a speed model
            return run.with_(t_f=DURATION_SLACK * resolve_path(path).t_f)
        return run.with_(t_f=max(traversal_duration(str(path), h) for h in impedance))
    if run.reference.mode == "path":
        return run.with_(t_f=DURATION_SLACK * resolve_path(path).t_f)
    return run


def _check_chunk(chunk: Any) -> int:
    chunk = int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk must be a positive integer, got {chunk!r}")
    return chunk


def _redundancy(n_links: int, redundancy: Redundancy | None) -> Redundancy | None:
    """The redundancy resolution of a chain: ``None`` for N = 2, ``"nominal"`` by default."""
    if n_links == 2 and redundancy is not None:
        raise ValueError(
            f"redundancy applies to chains of N > 2 links, this robot has N = 2; "
            f"got redundancy={redundancy!r}"
        )
    # the choice itself is checked by ReferenceSettings
    return "nominal" if n_links > 2 and redundancy is None else redundancy


def _joint_reference(
    curve: Curve,
    model: NumericModel,
    ref: ReferenceSettings,
    redundancy: Redundancy | None,
    q_hint: np.ndarray | None,
) -> JointPath:
    """The joint reference of the path (cached: it depends on the link lengths only).

    N = 2: the closed-form IK of :mod:`cobot_design.paths.reference`; N > 2: the
    redundancy-resolved reference of :mod:`cobot_design.paths.ik_chain`.
    """
    # robots that differ only in masses, inertias, friction or gear radii share it (and
    # the reference table of :func:`_reference_inputs`)
    key = (
        curve.key,
        _kinematic_key(model.params),
        ref.elbow,
        ref.through_boundary,
        None if q_hint is None else tuple(q_hint),
        redundancy,
    )
    if model.n_links == 2:
        return _cached(
            _PATHS,
            key,
            lambda: joint_path(
                curve,
                model.params,
                elbow=ref.elbow,
                through_boundary=ref.through_boundary,
                q_start=q_hint,
            ),
        )
    return _cached(
        _PATHS,
        key,
        lambda: chain_joint_path(
            curve,
            model.params,
            redundancy=redundancy or "nominal",
            elbow=ref.elbow,
            q_start=q_hint,
        ),
    )


def _initial_pose(
    curve: Curve, model: NumericModel, jp: JointPath, q_hint: np.ndarray | None, start: str
) -> tuple[np.ndarray, str]:
    """``q0`` and how it was chosen (module docstring: ``"given"``, ``"paper"``, ``"path"``)."""
    if q_hint is not None:
        return q_hint, "given"
    n_links = model.n_links
    X_start = _ends(curve)[0]
    has_pose = curve.q0 is not None and np.size(curve.q0) == n_links
    paper_ok = has_pose and np.linalg.norm(model.forward_kinematics(curve.q0) - X_start) <= 1e-3
    if start == "paper" or (start == "auto" and paper_ok):
        if not has_pose:
            raise ValueError(
                f"start='paper' needs a path with a suggested pose of "
                f"{n_links} joints; {curve.name!r} has none"
            )
        return np.asarray(curve.q0, dtype=float), "paper"
    if n_links > 2:  # the redundancy-resolved reference's own start pose
        return jp.q(curve.s0), "path"
    q_ik, _ = inverse_kinematics(X_start, model.params, jp.elbow)
    return unwrap_to(q_ik, jp.q_grid[0]), "path"


#: Samples of the time-indexed reference computed at once by ``seq_rows`` (its numpy
#: temporaries and the rows they fill stay in the cache: 20 % less CPU than 65536).
_REF_BLOCK = 8192


def _reference_inputs(
    sim: Simulator,
    curve: Curve,
    model: NumericModel,
    jp: JointPath,
    ref: ReferenceSettings,
    T_s: float,
    n_samples: int,
) -> tuple[Callable[..., np.ndarray], tuple]:
    """``seq_rows`` and ``ref_key`` of :class:`PreparedRun`: the shared per-sample inputs."""

    def seq_rows(lo: int, hi: int, step: int = 1) -> np.ndarray:
        # rows beyond n_samples pad the last chunk (their outputs are discarded)
        t = np.arange(lo, hi, step) * T_s
        seq = np.zeros((t.size, sim.seq.size))
        seq[:, sim.seq["t"]] = t[:, None]
        if ref.mode == "time":  # in blocks that stay in cache (the columns are strided)
            for a in range(0, t.size, _REF_BLOCK):
                r = jp.time_indexed(t[a : a + _REF_BLOCK])
                rows = seq[a : a + _REF_BLOCK]
                for k in ("q_d", "dq_d", "X_d", "dX_d"):
                    rows[:, sim.seq[k]] = r[k]
        return seq

    key = (
        curve.key,
        _kinematic_key(model.params),
        ref.elbow,
        ref.through_boundary,
        ref.redundancy,
        tuple(jp.q_grid[0]),
        T_s,
        n_samples,
        ref.mode,
        sim.seq.size,
    )
    return seq_rows, key


def _log_sizes(model, controller, curve, motor, sensors, reference, jp) -> tuple[int, int, int]:
    """Stored values, per-sample inputs and logged values of one sample, before any build.

    :meth:`Simulator._layouts` computes the layouts from the structure's fields alone;
    it runs here on a stand-in holding those fields, so the memory of a run is known
    before its loop is built or compiled.
    """
    stand_in = SimpleNamespace(
        model=model,
        controller=controller,
        curve=curve,
        motor=motor,
        sensors=sensors,
        reference=reference,
        joint_path=jp,
        substeps=1,
        chunk=1,
        backend="vm",
        human_law=Human,  # the law sizes the constants only, not the logs or inputs
    )
    Simulator._layouts(stand_in)  # type: ignore[arg-type]  # duck-typed stand-in
    stored = _stored_columns(stand_in.y, sensors)[0].size
    return stored, stand_in.seq.size, stand_in.y.size


def _check_budget(prep: PreparedRun, n_runs: int, workers: int, log_every: int) -> None:
    """Refuse a run or batch of ``prep`` beyond the memory limit (:mod:`.budget`)."""
    budget.check_run(
        prep.n_samples,
        prep.log_width,
        prep.sim.seq.size,
        t_f=prep.settings["t_f"],
        T_s=prep.T_s,
        time_indexed=prep.settings["reference"] == "time",
        n_runs=n_runs,
        workers=workers,
        log_every=log_every,
        chunk=prep.sim.chunk,
        decimating=prep.sim.compiled is not None,
        n_logged=prep.sim.y.size,
    )


def _inputs(
    prep: PreparedRun,
    gains: Any,
    human: str | HumanModel | None,
    q0: Any,
    dq0: Any,
    stream: bool = False,
    keep_every: int = 0,
):
    """Numeric initial state, constants and per-sample inputs of one run.

    With ``stream``, the per-sample inputs are a function ``rows(lo, hi)`` of
    consecutive blocks (for :meth:`Simulator.run`) instead of a table: the same numbers
    (``keep_every``: see :func:`_streamed_inputs`).
    """
    sim, model = prep.sim, prep.model
    human = get_human(prep.run_settings.human if human is None else human)
    if type(human) is not sim.human_law:
        raise ValueError(
            f"human {human.name!r} follows the law {human.law!r}, but this loop was built "
            f"for {sim.human_law.law!r} (one loop runs one human law): run it in a loop "
            f"of its own (simulate(human=...) and simulate_batch(humans=...) build the loop "
            f"of their first human's law)"
        )
    g_vec = prep.controller.gain_vector(gains)
    q_init = prep.q0 if q0 is None else _vector("q0", q0, model.n_links, "rad")
    dq_init = prep.dq0 if dq0 is None else _vector("dq0", dq0, model.n_links, "rad/s")
    res = prep.sensors.resolution
    Ad, Bd, Cd = prep.sensors.discrete_filter(prep.T_s)
    c = sim.c.pack(
        p=model.p,
        gains=g_vec,
        human=human.vector(),
        T_s=prep.T_s,
        resolution=res,
        Ad=Ad.ravel(order="F"),
        Bd=Bd,
        Cd=Cd,
        w_max=prep.motor.speed_limit,
        a_max=prep.motor.accel_limit,
        **sim.path_constants(prep.curve, prep.jp),
    )
    if q0 is None and dq0 is None:  # the default start: the same for every run of prep
        start = prep._shared.get("start")
        if start is None:
            start = prep._shared["start"] = _start_state(prep, q_init, dq_init, c)
    else:
        start = _start_state(prep, q_init, dq_init, c)
    z0, s_h0, X0 = start
    if stream:
        seq: Any = _streamed_inputs(prep, human, keep_every)
    else:
        seq = prep.seq_ref
        if human.noise_std > 0:
            seq = seq.copy()
            seq[:, sim.seq["noise"]] = human.noise(seq.shape[0])
    return z0.copy(), c, seq, g_vec, human, q_init, dq_init, s_h0, X0


def _start_state(
    prep: PreparedRun, q_init: np.ndarray, dq_init: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray]:
    """The initial state ``z0`` of a run from ``q_init, dq_init``, its progress and ``X0``.

    Independent of the gains and the human (the carried curve point reads only the
    path's constants of ``c``), so the default start is computed once per ``prep``.
    """
    sim, model = prep.sim, prep.model
    A, S = prep.gear
    w0 = np.linalg.solve(S, A @ dq_init)  # Eq. (4): the gear fixes the initial motor speed
    xm = np.concatenate([prep.motor.steady_state(w)[0] for w in w0])
    res = prep.sensors.resolution
    q_meas0 = q_init if res == 0 else res * np.floor(q_init / res + 0.5)
    xf = (
        np.concatenate([prep.sensors.filter_steady_state(prep.T_s, v) for v in dq_init])
        if prep.sensors.n_filter_states
        else np.zeros(0)
    )
    X0 = model.forward_kinematics(q_init)
    s_h0 = _nearest(prep.curve, X0)
    s_r0 = (
        _nearest(prep.curve, X0 if res == 0 else model.forward_kinematics(q_meas0))
        if prep.settings["reference"] == "path"
        else prep.curve.s0
    )
    z0 = sim.z.pack(q=q_init, dq=dq_init, xm=xm, u=w0, q_prev=q_meas0, xf=xf, s_r=s_r0, s_h=s_h0)
    z0 = sim.fill_carried(z0, c)  # the curve point at s_h0 (and s_r0) for the first step
    z0.setflags(write=False)
    return z0, s_h0, X0


#: Runs of more samples than this (262 s at 1 kHz) compute their per-sample inputs
#: block by block as they run instead of tabulating them whole (a time-indexed table
#: takes 88 bytes per sample: 23 MB here, 317 MB for an hour).
STREAM_SAMPLES = 1 << 18


def _streamed_inputs(
    prep: PreparedRun, human: HumanModel, keep_every: int = 0
) -> Callable[[int, int], np.ndarray]:
    """``rows(lo, hi)`` of consecutive blocks: :attr:`PreparedRun.seq_rows` with the noise.

    The human's noise is drawn block by block from its one seeded generator
    (:meth:`Human.noise_blocks`), so the rows equal those of the tabulated inputs. With
    ``keep_every = k > 0``, the rows of samples ``0, k, 2k, ...`` are kept as they pass
    (``rows.logged``, one row per logged sample): a time-indexed result's reference,
    which :func:`_logged_inputs` would otherwise compute again after the run.
    """
    noise = human.noise_blocks() if human.noise_std > 0 else None
    col = prep.sim.seq["noise"]
    at = [0]
    logged = (
        np.empty((-(-prep.n_samples // keep_every), prep.sim.seq.size)) if keep_every else None
    )

    def rows(lo: int, hi: int) -> np.ndarray:
        if lo != at[0]:
            raise ValueError(f"streamed inputs are read in order: block at {lo}, not {at[0]}")
        at[0] = hi
        block = prep.seq_rows(lo, hi)
        if noise is not None:
            block[:, col] = noise(hi - lo)
        if logged is not None:
            j0 = -(-lo // keep_every)  # the first logged sample at or after lo
            part = block[j0 * keep_every - lo :: keep_every][: max(logged.shape[0] - j0, 0)]
            logged[j0 : j0 + part.shape[0]] = part
        return block

    rows.logged = logged  # type: ignore[attr-defined]
    return rows


_BUFFERS = threading.local()


def _buffer(sim: Simulator, rows: int, log_every: int, width: int) -> np.ndarray:
    """A per-thread log buffer, reused by runs that keep decimated logs only."""
    shape = sim.log_shape(rows, log_every, width)
    key = (id(sim), shape)
    if getattr(_BUFFERS, "key", None) != key:
        _BUFFERS.key, _BUFFERS.buf = key, np.empty(shape)
    return _BUFFERS.buf


#: Logged signals a result does not store: they follow from stored ones
#: (:data:`~.result._DERIVED_FIELDS`, made on first read) or are kept as flag bytes.
_NOT_STORED = frozenset({"X", "det_J", "residual", "u", "sat_speed", "sat_accel"})


def _stored(prep: PreparedRun) -> tuple[np.ndarray, dict[str, slice], dict[str, str]]:
    """:func:`_stored_columns` of ``prep``'s loop and sensors, once per ``prep``."""
    got = prep._shared.get("stored")
    if got is None:
        got = prep._shared["stored"] = _stored_columns(prep.sim.y, prep.sensors)
    return got


def _stored_columns(
    y: Any, sensors: Sensors
) -> tuple[np.ndarray, dict[str, slice], dict[str, str]]:
    """The columns of ``y`` a result stores, their slices in the stored log, aliases.

    Full logs are most of a batch's memory, so a result stores each signal once: not
    those that follow from others (:data:`_NOT_STORED`), and not the measured angles
    or velocities where they are the true ones (``q_meas`` is ``q`` without
    quantisation, ``dq_meas`` is ``dq`` with ``velocity="ideal"``: the same SX
    expressions in :meth:`Sensors.measure`, so the same numbers); ``aliases`` maps
    each of those to the signal it equals.
    """
    aliases = {}
    if sensors.resolution == 0:
        aliases["q_meas"] = "q"
    if sensors.velocity == "ideal":
        aliases["dq_meas"] = "dq"
    names = [k for k in y.slices if k not in _NOT_STORED and k not in aliases]
    cols = np.concatenate([np.arange(y[k].start, y[k].stop) for k in names]).astype(np.int64)
    layout, at = {}, 0
    for k in names:
        w = y[k].stop - y[k].start
        layout[k], at = slice(at, at + w), at + w
    return cols, layout, aliases


def _shared_array(prep: PreparedRun, key: tuple, make: Callable[[], np.ndarray]) -> np.ndarray:
    """A read-only array the results of ``prep`` share (time axis, constant progress)."""
    arr = prep._shared.get(key)
    if arr is None:
        arr = make()
        arr.setflags(write=False)
        prep._shared[key] = arr
    return arr


def _targets(prep: PreparedRun) -> np.ndarray:
    """The end-reached test of the figures of merit (``end_tol``), for the compiled loop."""
    _, end, speed_end = _ends(prep.curve)
    tol = prep.settings["end_tol"]
    return np.array([end[0], end[1], tol * tol, prep.curve.s1 - tol / max(speed_end, 1e-12)])


def _run_one(
    prep: PreparedRun,
    gains: Any,
    human: str | HumanModel | None,
    q0: Any,
    dq0: Any,
    progress: bool,
    log_every: int = 1,
) -> SimulationResult:
    human = get_human(prep.run_settings.human if human is None else human)
    stream = prep.n_samples > STREAM_SAMPLES
    # a streamed time-indexed run keeps its logged samples' reference as it passes
    keep = (
        (log_every if prep.sim.compiled is not None else 1)
        if "q_d" not in prep.sim.y.slices
        else 0
    )
    z0, c, seq, g_vec, human, q_init, dq_init, s_h0, X0 = _inputs(
        prep, gains, human, q0, dq0, stream, keep
    )
    cols = _stored(prep)[0]
    out = _buffer(prep.sim, prep.n_samples, log_every, cols.size) if log_every > 1 else None
    run = prep.sim.run(
        z0,
        c,
        seq,
        prep.n_samples,
        max_joint_speed=prep.settings["max_joint_speed"],
        progress=progress,
        out=out,
        log_every=log_every,
        targets=_targets(prep),
        columns=cols,
        flags=True,
    )
    result = _make_result(
        prep, run, human, g_vec, q_init, dq_init, s_h0, X0, log_every, getattr(seq, "logged", None)
    )
    # the settings object of this run (its human, its logging), for settings_of(result)
    result.metadata["run_settings"] = prep.run_settings.with_(
        human=human, log_every=log_every, progress=bool(progress)
    ).to_dict()
    return result


def rollout_function(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    human: str | HumanModel | None = None,
    *,
    q0: Any = None,
    dq0: Any = None,
    settings: RunSettings | str | None = None,
    **overrides: Any,
) -> tuple[Any, dict[str, slice]]:
    """The whole run as a differentiable CasADi Function of the controller gains.

    Parameters
    ----------
    path, controller, human, q0, dq0, settings, **overrides
        As in :func:`simulate` (everything but the gains is fixed; the rollout always
        runs in CasADi's virtual machine, ``backend`` and ``progress`` are ignored).

    Returns
    -------
    f : casadi.Function
        ``f(gains) -> (y, z_final)``; ``y`` is ``(n_y, n_samples)`` with one row per
        logged signal, at the rows given by ``rows``. Derivatives by CasADi's
        algorithmic differentiation (``casadi.jacobian``, ``gradient``, ``forward``,
        ``reverse``), evaluated in CasADi's virtual machine. The motor limits, the
        encoder rounding and ``fmin``/``fmax`` make the rollout piecewise smooth.
    rows : dict of str to slice
        Rows of ``y``: ``q, dq, q_meas, dq_meas, w_s, w_s_cmd, u, X, X_d, dX_d, q_d,
        dq_d, F, lam, residual, det_J, path_error, s_h, s_r, sat_speed, sat_accel, E``
        (the kinetic energy is not logged: ``Simulator.kinetic_energy`` evaluates it).
    """
    import casadi as ca

    overrides.pop("progress", None)
    overrides.pop("backend", None)
    prep = prepare(path, controller, settings=settings, backend="vm", **overrides)
    sim = prep.sim
    z0, c, seq, *_ = _inputs(prep, None, human, q0, dq0)
    n = prep.n_samples
    g = ca.MX.sym("gains", len(prep.controller.gain_names))
    sl = sim.c["gains"]
    c_sym = ca.vertcat(ca.DM(c[: sl.start]), g, ca.DM(c[sl.stop :]))
    z_f, y = sim.rollout_function(n)(ca.DM(z0), c_sym, ca.DM(seq[:n].T))
    f = ca.Function("rollout", [g], [y, z_f], ["gains"], ["y", "z_final"])
    return f, dict(sim.y.slices)


def _logged_inputs(prep: PreparedRun, n: int, every: int) -> np.ndarray:
    """The shared inputs of the logged samples ``0, every, ...`` below ``n``.

    A view of :attr:`PreparedRun.seq_ref`, or for a streamed run (no table) the same
    rows computed at the logged samples only.
    """
    if prep.n_samples <= STREAM_SAMPLES:
        return prep.seq_ref[:n:every]
    B = every * (1 << 16)  # blocks of 65536 logged samples
    blocks = [prep.seq_rows(lo, min(lo + B, n), every) for lo in range(0, n, B)]
    return np.concatenate(blocks) if blocks else prep.seq_rows(0, 0)


def _make_result(
    prep, run, human, g_vec, q_init, dq_init, s_h0, X0, log_every=1, ref_rows=None
) -> SimulationResult:
    """The result of one run: its logged arrays, figures of merit, status and metadata."""
    vm = run.accumulator is None  # the VM logged every sample: metrics from the full log
    arrays = _logged_arrays(prep, run, copy=run.every > 1 and not vm, ref_rows=ref_rows)
    if vm:
        arrays = {k: v() if callable(v) else v for k, v in arrays.items()}
    metrics, first_sat = _run_metrics(prep, run, arrays)
    status, t_div, message = run_status(
        run.diverged,
        metrics,
        n_samples=run.n_valid,
        T_s=prep.T_s,
        first_limited=first_sat,
        speed_limit=prep.motor.speed_limit,
        accel_limit=prep.motor.accel_limit,
    )
    metrics["status"] = status
    if log_every > run.every:  # the VM logged every sample: keep every log_every-th one
        arrays = {k: np.array(v[::log_every]) for k, v in arrays.items()}
    metadata = _result_metadata(prep, run, human, g_vec, q_init, dq_init, s_h0, X0, log_every)
    return SimulationResult._owned(
        arrays,
        status=status,
        message=message,
        t_diverged=t_div,
        metrics=metrics,
        metadata=metadata,
    )


def _logged_arrays(
    prep: PreparedRun, run: SimulatorRun, copy: bool = False, ref_rows: np.ndarray | None = None
) -> dict[str, Any]:
    """The result's arrays (:data:`ARRAY_FIELDS`): views of the run's stored log.

    The log holds the columns of :func:`_stored`, one row per logged sample; each
    signal is a view of it (``copy``: of a copy, for a reused buffer). The derived
    signals are functions of those views, made on first read
    (:class:`~.result.SimulationResult`); the time axis, and a time-indexed run's
    reference and constant reference progress, are shared by the runs of ``prep`` (a
    streamed run's reference rows are ``ref_rows``, kept as they were streamed).
    """
    sim = prep.sim
    n, every = run.n_valid, run.every  # the compiled loop decimated its log as it ran
    kept = -(-n // every)
    L = run.logs[:kept]
    if copy:
        L = L.copy()
    _, layout, aliases = _stored(prep)
    col = {k: L[:, sl] for k, sl in layout.items()}
    for alias, name in aliases.items():
        col[alias] = col[name]
    t = _shared_array(prep, ("t", kept, every), lambda: np.arange(0, n, every) * prep.T_s)
    if "q_d" not in col:  # time-indexed: the reference is the (shared, read-only) input
        ref = _logged_inputs(prep, n, every) if ref_rows is None else ref_rows[:kept]
        sq = sim.seq
        col.update({k: ref[:, sq[k]] for k in ("X_d", "dX_d", "q_d", "dq_d")})
        s_r = _shared_array(prep, ("s_r", kept), lambda: np.full(kept, prep.curve.s0))
    else:
        s_r = col["s_r"][:, 0]
    assert run.flags is not None  # the loop's limit flags, one byte per logged sample
    flags = run.flags[:kept]
    q, dq, w_s, w_cmd = col["q"], col["dq"], col["w_s"], col["w_s_cmd"]
    p, (A, S) = prep.model.p, prep.gear
    w_max = prep.motor.speed_limit
    fns = prep.model.functions

    def det_J() -> np.ndarray:  # as the loop's log (Simulator._log)
        if "jacobian_det" in fns:
            return sim.evaluate_rows("jacobian_det", (q,), p)[:, 0]
        return np.sqrt(sim.evaluate_rows("manipulability_sq", (q,), p)[:, 0])

    arrays = {
        "t": t,
        "q": q,
        "dq": dq,
        "q_meas": col["q_meas"],
        "dq_meas": col["dq_meas"],
        "w_s": w_s,
        "w_s_cmd": w_cmd,
        # the command clipped to the speed limit (Simulator._hold), bit for bit
        "w_s_applied": lambda: np.minimum(np.maximum(w_cmd, -w_max), w_max),
        "X": lambda: sim.evaluate_rows("forward_kinematics", (q,), p),
        "X_d": col["X_d"],
        "dX_d": col["dX_d"],
        "q_d": col["q_d"],
        "dq_d": col["dq_d"],
        "F": col["F"],
        "lam": col["lam"],
        "gear_residual": lambda: _gear_residual(A, S, dq, w_s),
        "det_J": det_J,
        "path_error": col["path_error"][:, 0],
        "progress": col["s_h"][:, 0],
        "s_ref": s_r,
        "speed_saturated": (flags & 1).astype(bool),
        "accel_limited": (flags & 2).astype(bool),
        "energy": col["E"],
        "kinetic_energy": lambda: sim.kinetic_energy(q, dq, p),
    }
    assert set(arrays) == set(ARRAY_FIELDS)
    return arrays


def _gear_residual(A: np.ndarray, S: np.ndarray, dq: np.ndarray, w_s: np.ndarray) -> np.ndarray:
    """``A dq - S w_s`` (Eq. 1), m/s, per row, summed in the loop's order, bit for bit.

    The residual is round-off itself, so its value depends on the order of the sums:
    as CasADi's ``mtimes`` in the loop (``Simulator._log``), term after term along the
    row, the two products subtracted last.
    """

    def row_dot(M: np.ndarray, x: np.ndarray, i: int) -> np.ndarray:
        acc = x[:, 0] * M[i, 0]
        for j in range(1, M.shape[1]):
            acc = acc + x[:, j] * M[i, j]
        return acc

    out = np.empty((dq.shape[0], A.shape[0]))
    for i in range(A.shape[0]):
        out[:, i] = row_dot(A, dq, i) - row_dot(S, w_s, i)
    return out


def _run_metrics(
    prep: PreparedRun, run: SimulatorRun, arrays: dict[str, np.ndarray]
) -> tuple[dict[str, Any], dict[str, float]]:
    """Figures of merit and the first time each motor limit was hit, s.

    From the compiled loop's accumulator (every sample, whatever was logged) when it has
    one, else from the full log (:func:`~.result.compute_metrics`).
    """
    curve = prep.curve
    if run.accumulator is not None:  # figures of merit accumulated over every sample
        acc = dict(zip(ACC_FIELDS, run.accumulator.tolist(), strict=True))
        metrics = metrics_from_accumulator(
            acc,
            T_s=prep.T_s,
            s_start=curve.s0,
            s_span=curve.s1 - curve.s0,
            n_gears=prep.model.n_gears,
        )
        first_sat = {
            "speed": acc["first_sat_s"] * prep.T_s,
            "accel": acc["first_sat_a"] * prep.T_s,
        }
        return metrics, first_sat
    _, end, speed_end = _ends(curve)
    tol = prep.settings["end_tol"]
    metrics = compute_metrics(
        arrays,
        end_point=end,
        s_end=curve.s1,
        tol_s=tol / max(speed_end, 1e-12),
        tol_m=tol,
        s_start=curve.s0,
        s_span=curve.s1 - curve.s0,
    )
    t = arrays["t"]
    first_sat = {
        kind: float(t[int(np.argmax(arrays[key]))])
        for kind, key in (("speed", "speed_saturated"), ("accel", "accel_limited"))
    }
    return metrics, first_sat


def _result_metadata(
    prep: PreparedRun,
    run: SimulatorRun,
    human: HumanModel,
    g_vec: np.ndarray,
    q_init: np.ndarray,
    dq_init: np.ndarray,
    s_h0: float,
    X0: np.ndarray,
    log_every: int,
) -> dict[str, Any]:
    """What the run was: path, controller and gains, robot, models, start, settings."""
    return {
        "path": prep.curve.name,
        "controller": prep.controller.name,
        "gain_names": list(prep.controller.gain_names),
        "gains": g_vec.tolist(),
        "human": human.describe(),
        "params": {
            "type": type(prep.model.params).__name__,
            "values": prep.model.params.symbol_values(),
        },
        "sensors": prep.sensors.describe(),
        "motor": prep.motor.describe(),
        "q0": np.asarray(q_init).tolist(),
        "dq0": np.asarray(dq_init).tolist(),
        "start_used": prep.start_used,
        "start_mismatch_m": float(np.linalg.norm(X0 - _ends(prep.curve)[0])),
        "progress_start": s_h0,
        "backend": run.backend,
        "log_every": log_every,
        "wall_time_s": run.wall_time,
        "build_time_s": prep.sim.build_time,
        **prep.settings,
    }


def simulate(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    human: str | HumanModel | None = None,
    *,
    settings: RunSettings | str | None = None,
    gains: dict[str, float] | Sequence[float] | None = None,
    params: CobotParams | ChainParams | None = None,
    q0: Any = None,
    dq0: Any = None,
    start: Start | None = None,
    t_f: float | None = None,
    T_s: float | None = None,
    substeps: int | None = None,
    motor: Motor | None = None,
    sensors: Sensors | None = None,
    reference: ReferenceMode | None = None,
    elbow: int | None = None,
    through_boundary: Boundary | None = None,
    max_joint_speed: float | None = None,
    end_tol: float | None = None,
    backend: Backend | None = None,
    progress: bool | None = None,
    log_every: int | None = None,
    redundancy: Redundancy | None = None,
) -> SimulationResult:
    """Simulate the sampled-data human-cobot system for one run.

    Every setting of the run comes from ``settings``
    (:class:`~cobot_design.simulation.settings.RunSettings`, where each is documented);
    the keyword arguments after ``q0, dq0`` override single settings (``None``: the
    settings' value). The defaults below are those of the ``"prototype"`` preset
    (:data:`~cobot_design.simulation.settings.DEFAULT_PRESET`: encoders, the sensing
    the default gains were tuned with); ``settings="ideal"`` runs with exact sensing.

    Parameters
    ----------
    path : {"circle", "ellipse"} or path-like or Curve
        The paper's presets (Eqs. 11, 12), a waypoint file (see
        :func:`~cobot_design.paths.curves.load_curve`) or any :class:`Curve`.
    controller : str or Controller
        A registered name (``"velocity-ratio"``, ``"cartesian"``, ``"hold-ratio"``, ...)
        or an instance; default: the recommended velocity-ratio law
        (:data:`~cobot_design.control.RECOMMENDED_CONTROLLER`) with its tuned gains.
    human : str or Human, optional
        A preset name (``"leader"``, ``"pusher"``, ``"none"``, variants) or a model
        (default: the settings', the ``"leader"``).
    settings : RunSettings or str, optional
        The run's settings, or a preset name (``"ideal"``, ``"prototype"``; see
        :data:`~cobot_design.simulation.settings.PRESETS`).
    gains : dict or sequence, optional
        Controller gains by name or as a vector; the controller's defaults otherwise.
    params : CobotParams or ChainParams, optional
        The robot (Table 1 by default); a chain of N > 2 links gets its joint reference
        from :mod:`cobot_design.paths.ik_chain` (see ``redundancy``).
    q0, dq0 : array_like, optional
        Initial joint angles (rad) and velocities (rad/s); see the module docstring.
    start : {"auto", "paper", "path"}, optional
        How ``q0`` is chosen when not given (module docstring; default ``"auto"``).
    t_f : float, optional
        Duration, s, by default that of the tuner's scenarios: the path's (30 s circle,
        20 s ellipse, 20 s a waypoint file), times 1.25 for a path-indexed reference; for
        a generated path the time the human needs to cover it with that slack
        (:func:`~cobot_design.paths.generate.traversal_duration`), so a pusher has time
        to finish.
    T_s : float, optional
        Controller sample period, s (1 ms).
    substeps : int, optional
        RK4 steps per sample (1).
    motor : Motor, optional
        Servo and limits (first order 10 ms, 100 rad/s, 1e4 rad/s^2).
    sensors : Sensors, optional
        The settings' (the ``"prototype"`` preset's ``Sensors.encoder(16384, 30)``);
        ``Sensors.ideal()`` (or ``settings="ideal"``) for exact angles and velocities.
    reference : {"time", "path"}, optional
        Time-indexed (the paper's, default) or path-indexed joint reference.
    elbow : {1, -1}, optional
        Elbow branch of the reference (default: that of the path's suggested pose,
        else +1); for N > 2 the bend of the start pose of the redundancy resolution.
    through_boundary : {"flip", "keep"}, optional
        Branch handling where the path touches the workspace boundary (``"flip"``; N = 2:
        for N > 2 the redundancy resolution decides, :mod:`cobot_design.paths.ik_chain`).
    max_joint_speed : float, optional
        Joint speed beyond which the run counts as diverged, rad/s (50).
    end_tol : float, optional
        Distance to the path's end counted as reaching it, m (5 mm).
    backend : {"auto", "compiled", "vm"}, optional
        Compiled C (default when a compiler exists) or CasADi's virtual machine.
    progress : bool, optional
        Show a progress bar on stderr (no).
    log_every : int, optional
        Keep every ``log_every``-th sample in the result's arrays (1: all). The figures
        of merit and the status always use every sample; decimation only saves memory
        (a 30 s run at 1 kHz stores about 3.4 MB with ideal sensing, 4.3 MB with an
        encoder; the derived arrays, such as ``X`` and ``kinetic_energy``, are made on
        first read).
    redundancy : {"nominal", "manipulability"}, optional
        For a chain of N > 2 links (``params`` a :class:`ChainParams`): how the joint
        reference resolves the redundancy (:mod:`cobot_design.paths.ik_chain`; default
        ``"nominal"``); refused for N = 2, whose reference is the closed form.

    Returns
    -------
    SimulationResult
        Its ``metadata["run_settings"]`` records the settings
        (:func:`~cobot_design.simulation.settings.settings_of` reads them back).

    Raises
    ------
    ValueError
        Bad input: non-finite initial state, ``T_s <= 0``, a path outside the workspace
        (naming the first unreachable point), unknown controller or human, bad gains.

    Examples
    --------
    >>> import cobot_design as cd
    >>> r = cd.simulate("circle", "hold-ratio", "leader", t_f=1.0)
    >>> r.status, float(r.t[-1])
    ('ok', 1.0)
    """
    run = resolve_settings(
        settings,
        start=start,
        t_f=t_f,
        T_s=T_s,
        substeps=substeps,
        motor=motor,
        sensors=sensors,
        reference=reference,
        elbow=elbow,
        through_boundary=through_boundary,
        max_joint_speed=max_joint_speed,
        end_tol=end_tol,
        backend=backend,
        progress=progress,
        redundancy=redundancy,
        log_every=log_every,
        human=human,  # its law is part of the loop's structure
    )
    run = _task_duration(path, run, [run.human if human is None else human])
    prep = _prepared(path, controller, run, params, q0, dq0, motor, sensors)
    log_every = run.logging.log_every
    if log_every > 1:
        _check_budget(prep, 1, 1, log_every)
    return _run_one(prep, gains, human, None, None, run.logging.progress, log_every)


_PREPARED: OrderedDict[tuple, PreparedRun] = OrderedDict()
_PREPARED_SIZE = 8


def _prepared(path, controller, run, params, q0, dq0, motor, sensors) -> PreparedRun:
    """:func:`prepare` for :func:`simulate`, reused when the same inputs come again.

    Preparing validates the settings, resolves the path, the robot, the controller and
    the initial pose and looks the loop up (about 0.2 ms): the same for every call with
    the same inputs. Only inputs that are values are keyed: a preset or generated path
    name, a registered controller's name (with its factories, so a re-registration is
    a new key), the settings, the robot and the sensors (frozen); a call with ``q0``,
    ``dq0``, a motor object, a waypoint file (its content may change) or a Curve or
    Controller object (mutable) prepares anew. Bad input never reaches the cache (it
    raises in :func:`prepare` first), and what depends on the process's state is checked
    at every call: the memory limit (an environment variable) and
    :func:`~.loop.clear_cache` (:func:`~.loop.cache_generation`, in the key).
    """
    key = None
    cacheable = (
        q0 is None
        and dq0 is None
        and motor is None
        and isinstance(controller, str)
        and isinstance(path, str)
        and (path in PAPER_EXPERIMENTS or is_generated(path))
    )
    if cacheable:
        factories = CONTROLLERS.get(controller)
        key = (path, controller, factories, run, params, sensors, cache_generation())
        try:
            hash(key)
        except TypeError:  # a setting that is not a value (e.g. an LTI filter object)
            key = None
    if key is not None:
        with _LOCK:
            prep = _PREPARED.get(key)
            if prep is not None:
                _PREPARED.move_to_end(key)
        if prep is not None:
            _check_budget(prep, 1, 1, 1)  # the limit may have changed since
            return prep
    prep = prepare(
        path, controller, settings=run, params=params, q0=q0, dq0=dq0, motor=motor, sensors=sensors
    )
    if key is not None:
        with _LOCK:
            _PREPARED[key] = prep
            if len(_PREPARED) > _PREPARED_SIZE:
                _PREPARED.popitem(last=False)
    return prep


def simulate_batch(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    humans: str | HumanModel | Sequence[str | HumanModel] | None = None,
    *,
    gains: Sequence[Any] | np.ndarray | None = None,
    q0s: Sequence[Any] | np.ndarray | None = None,
    n_runs: int | None = None,
    workers: int | None = None,
    log_every: int | None = None,
    settings: RunSettings | str | None = None,
    **overrides: Any,
) -> list[SimulationResult]:
    """Simulate many runs of one structure, in parallel threads.

    Runs differ by gains, human models (including noise seeds) and initial poses; every
    other setting (``settings`` and the ``overrides``, as in :func:`simulate`) is
    shared, so all runs use the same compiled loop.

    Parameters
    ----------
    path, controller
        As in :func:`simulate`.
    humans : str or Human or sequence, optional
        One model for all runs, or one per run (default: the settings' human).
    gains : sequence, optional
        One gain vector (or mapping) per run.
    q0s : sequence, optional
        One initial pose per run.
    n_runs : int, optional
        Number of runs when no per-run sequence fixes it.
    workers : int, optional
        Threads (default: the number of CPUs). The compiled loop releases the GIL.
    log_every : int, optional
        Keep every ``log_every``-th sample in each result (see :func:`simulate`); with
        ``log_every > 1`` each thread logs into one reused buffer, which saves the page
        faults of a fresh buffer per run.
    settings : RunSettings or str, optional
        As in :func:`simulate`.
    **overrides
        Shared keyword arguments of :func:`simulate` (``T_s``, ``sensors``, ...); a
        progress bar is never shown.

    Returns
    -------
    list of SimulationResult
    """
    overrides.pop("progress", None)
    if n_runs is not None:  # -1 returned [], 2.5 ran 2, 10**9 ran out of memory first
        n_runs = positive_int("n_runs", n_runs)
    # the first human's law is the loop's (a batch of several laws is refused per run)
    first = humans if isinstance(humans, (str, HumanModel)) else None
    if isinstance(humans, Sequence) and not isinstance(humans, str) and len(humans):
        first = humans[0]
    run = resolve_settings(
        settings,
        human=first,
        log_every=log_every,
        progress=False,
        **{k: v for k, v in overrides.items() if k in FLAT_NAMES},
    )
    log_every = run.logging.log_every
    run = _task_duration(
        path,
        run,
        [run.human]
        if humans is None
        else [humans]
        if isinstance(humans, (str, HumanModel))
        else list(humans),
    )
    prep = prepare(
        path,
        controller,
        settings=run,
        **{k: v for k, v in overrides.items() if k not in FLAT_NAMES or k in ("motor", "sensors")},
    )
    if humans is None:
        humans = prep.run_settings.human
    lengths = {
        name: len(v)
        for name, v in (("humans", humans), ("gains", gains), ("q0s", q0s))
        if v is not None and not isinstance(v, (str, HumanModel))
    }
    if n_runs is not None:
        lengths["n_runs"] = n_runs
    if len(set(lengths.values())) > 1:
        raise ValueError(f"batch sizes disagree: {lengths}")
    n = next(iter(lengths.values()), 1)
    workers = (os.cpu_count() or 1) if workers is None else positive_int("workers", workers)
    threaded = prep.sim.compiled is not None and workers > 1 and n > 1
    _check_budget(prep, n, workers if threaded else 1, log_every)  # before any list of n
    hs = [humans] * n if isinstance(humans, (str, HumanModel)) else list(humans)
    gs = [None] * n if gains is None else list(gains)
    qs = [None] * n if q0s is None else list(q0s)
    runs = list(zip(gs, hs, qs, strict=True))
    if not threaded:
        return [_run_one(prep, g, h, q, None, False, log_every) for g, h, q in runs]
    # interruptible: queued runs never start, running ones stop at their next block
    return map_in_threads(
        lambda r: _run_one(prep, r[0], r[1], r[2], None, False, log_every), runs, workers
    )
