r"""``simulate`` and ``simulate_batch``: the public entry points of the simulation layer.

A run is described by a path, a controller, a human, the robot and a few settings; the
structure is compiled once (:mod:`~cobot_design.simulation.loop`) and reused by every
later call with the same structure, so repeated runs (tuning, Monte Carlo) cost only the
compiled rollout. Physical failure is reported in ``SimulationResult.status``; bad input
raises ``ValueError`` naming the field and value.

Initial state. ``q0`` is explicit, or chosen by ``start``:

- ``"paper"``: the path's suggested pose (the paper's Tables 2 and 3 for the presets);
  refused (ValueError) when an explicit ``elbow`` names the other branch (the branch
  of a pose is the sign of ``sin q2``);
- ``"path"``: the inverse kinematics of the path's start ``P(s0)`` on the reference's
  elbow branch, unwrapped next to the paper's pose;
- ``"auto"`` (default): ``"paper"`` when that pose lies within 1 mm of the path's start
  (the circle: 0.02 mm) and on the reference's elbow branch, else ``"path"`` (so the
  circle with ``elbow=-1`` starts on the path's IK on that branch). The ellipse's
  Table 3 pose maps to (0.45, -0.04) m while Eq. (12) starts at (0.45, +0.04) m
  (docs/design-notes.md 4.5), so ``"auto"`` starts the ellipse at the IK of (0.45, +0.04) m,
  ``q0 = (-0.4124, -5.0503)`` rad: same ``q2`` as Table 3, ``q1`` differs by 0.177 rad.

For a chain of N > 2 links (:class:`~cobot_design.params.ChainParams`) the joint
reference comes from :func:`~cobot_design.paths.ik_chain.chain_joint_path` with the
run's ``redundancy`` (``"nominal"`` or ``"manipulability"``), its branch chosen by
``elbow`` or ``q0``; ``"path"`` (and ``"auto"``, unless the path suggests a pose of N
joints) starts at that reference's pose at ``P(s0)``.

The initial velocity ``dq0`` (default zero) fixes the initial motor speed through the
gear, ``w_s0 = S^-1 A dq0`` (Eq. (4) of [1]_), with the servo at its steady state; a
joint faster than ``max_joint_speed`` is refused (the run would count as diverged at
``t = 0``).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import difflib
import inspect
import math
import os
import threading
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from .._threads import map_in_threads
from .._validate import positive_int
from ..control.base import Controller
from ..control.defaults import RECOMMENDED_CONTROLLER
from ..control.registry import CONTROLLERS
from ..params import ChainParams, CobotParams
from ..paths.curves import Curve
from ..paths.ik_chain import Redundancy
from ..paths.reference import Boundary
from ..paths.registry import PATHS as NAMED_PATHS
from ..paths.registry import is_path_name
from . import budget
from ._preparation import Start, prepare, resolve_settings, task_duration
from ._prepared import PreparedRun
from ._run_cache import LOCK, resolve_path
from ._run_inputs import run_inputs, streamed
from ._run_logs import end_targets, make_result, run_settings_dict, stored_of
from .human import HUMANS, HumanModel, get_human
from .loop import Backend, ReferenceMode, Simulator, cache_generation
from .motor import Motor
from .result import SimulationResult
from .sensors import Sensors
from .settings import DEFAULT_PRESET, FLAT_NAMES, PRESETS, RunSettings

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


def _check_budget(prep: PreparedRun, n_runs: int, workers: int, log_every: int) -> None:
    """Refuse a run or batch of ``prep`` beyond the memory limit (:mod:`.budget`).

    A single full-log run's estimate is the same at every call with ``prep``: it is
    kept, and only the limit (an environment variable) is read again, the full check
    (its message) run when the estimate exceeds it.
    """
    if (n_runs, workers, log_every) == (1, 1, 1):
        need = prep.shared("memory_one_run", lambda: _checked_budget(prep, 1, 1, 1))
        if need <= budget.max_memory():
            return
    _checked_budget(prep, n_runs, workers, log_every)


def _checked_budget(prep: PreparedRun, n_runs: int, workers: int, log_every: int) -> int:
    """:func:`.budget.check_run` of ``prep``: the estimate, bytes, if within the limit."""
    return budget.check_run(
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


#: Keyword arguments :func:`prepare` takes besides ``path``, ``controller`` and ``settings``:
#: the shared overrides :func:`simulate_batch` and :func:`rollout_function` pass on.
_PREPARE_KEYWORDS = frozenset(inspect.signature(prepare).parameters) - {
    "path",
    "controller",
    "settings",
}


def _check_keywords(
    function: str, given: Any, accepted: frozenset[str], own: Sequence[str]
) -> None:
    """Refuse a keyword argument of ``function`` it would pass on but nothing takes.

    ``accepted`` are the ``**overrides`` it passes on, ``own`` its named parameters (the
    spellings offered for a near miss: ``human=`` for ``simulate_batch``'s ``humans=``).

    Raises
    ------
    TypeError
        Naming the keyword and, for a near miss, the right spelling.
    """
    for name in given:
        if name in accepted:
            continue
        close = difflib.get_close_matches(name, [*own, *sorted(accepted)], n=1)
        if close:
            raise TypeError(f"{function} takes {close[0]}=, not {name}=")
        raise TypeError(
            f"{function} got an unexpected keyword argument {name!r}; "
            f"it takes {sorted({*own, *accepted})}"
        )


_BUFFERS = threading.local()


#: Largest reused log buffer, bytes. A larger decimated log (a long run's) is the
#: result's own array, written by the loop: reusing it would cost a copy into fresh
#: pages anyway, and a buffer of another run's shape (a 30 s run between two long
#: ones) was replaced, paying its pages again (3000 s runs, log every 10th sample:
#: 34 MB, 35-90 ns per sample of system time before, 0-14 now).
REUSE_MAX_BYTES = 4 << 20


def _buffer(sim: Simulator, rows: int, log_every: int, width: int) -> np.ndarray | None:
    """A per-thread log buffer, reused by runs that keep decimated logs only.

    ``None`` when it would exceed :data:`REUSE_MAX_BYTES` (the loop then logs into a
    fresh array, which the result keeps).
    """
    shape = sim.log_shape(rows, log_every, width)
    if 8 * math.prod(shape) > REUSE_MAX_BYTES:
        return None
    key = (id(sim), shape)
    if getattr(_BUFFERS, "key", None) != key:
        _BUFFERS.key, _BUFFERS.buf = key, np.empty(shape)
    return _BUFFERS.buf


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
    stream = streamed(prep)
    # a streamed time-indexed run keeps its logged samples' reference as it passes
    keep = (
        (log_every if prep.sim.compiled is not None else 1)
        if "q_d" not in prep.sim.y.slices
        else 0
    )
    z0, c, seq, g_vec, human, q_init, dq_init, s_h0, X0 = run_inputs(
        prep, gains, human, q0, dq0, stream, keep
    )
    cols = stored_of(prep)[0]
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
        targets=end_targets(prep),
        columns=cols,
        flags=True,
    )
    result = make_result(
        prep,
        run,
        human,
        g_vec,
        q_init,
        dq_init,
        s_h0,
        X0,
        log_every,
        getattr(seq, "logged", None),
        reused=out is not None,
    )
    # the settings object of this run (its human, its logging), for settings_of(result)
    model = cast(HumanModel, human)  # run_inputs resolved it
    result.metadata["run_settings"] = run_settings_dict(prep, model, log_every, bool(progress))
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
        logged signal, at the rows given by ``rows``, column ``k`` the log of sample
        ``k`` (:func:`simulate`'s, bit for bit); ``z_final`` is the state after the
        last sample's step, at ``t_f + T_s`` (where a continuation of the run would
        start), not the last logged state. Derivatives by CasADi's
        algorithmic differentiation (``casadi.jacobian``, ``gradient``, ``forward``,
        ``reverse``), evaluated in CasADi's virtual machine. The motor limits, the
        encoder rounding and ``fmin``/``fmax`` make the rollout piecewise smooth.
    rows : dict of str to slice
        Rows of ``y``, the loop's logged signals: ``q, dq, q_meas, dq_meas, w_s,
        w_s_cmd, u, X, F, lam, residual, det_J, path_error, s_h, sat_speed, sat_accel,
        E`` and, with ``reference="path"``, ``X_d, dX_d, q_d, dq_d, s_r`` (a
        time-indexed reference is an input of the run, not logged: the rows of its
        :meth:`~cobot_design.paths.reference.JointPath.time_indexed`). The kinetic
        energy is not logged: ``Simulator.kinetic_energy`` evaluates it.
    """
    import casadi as ca

    overrides.pop("progress", None)
    overrides.pop("backend", None)
    accepted = _PREPARE_KEYWORDS - {"q0", "dq0", "backend"}
    _check_keywords("rollout_function", overrides, accepted, _ROLLOUT_OWN)
    prep = prepare(path, controller, settings=settings, backend="vm", **overrides)
    sim = prep.sim
    z0, c, seq, *_ = run_inputs(prep, None, human, q0, dq0)
    n = prep.n_samples
    g = ca.MX.sym("gains", len(prep.controller.gain_names))
    sl = sim.c["gains"]
    c_sym = ca.vertcat(ca.DM(c[: sl.start]), g, ca.DM(c[sl.stop :]))
    z_f, y = sim.rollout_function(n)(ca.DM(z0), c_sym, ca.DM(seq[:n].T))
    f = ca.Function("rollout", [g], [y, z_f], ["gains"], ["y", "z_final"])
    return f, dict(sim.y.slices)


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
        Bad input: non-finite initial state, ``dq0`` above ``max_joint_speed``,
        ``T_s <= 0``, a path outside the workspace (naming the first unreachable point),
        unknown controller or human, bad gains.

    Examples
    --------
    >>> import cobot_design as cd
    >>> r = cd.simulate("circle", "hold-ratio", "leader", t_f=1.0)
    >>> r.status, float(r.t[-1])
    ('ok', 1.0)
    """
    overrides = {
        "start": start,
        "t_f": t_f,
        "T_s": T_s,
        "substeps": substeps,
        "motor": motor,
        "sensors": sensors,
        "reference": reference,
        "elbow": elbow,
        "through_boundary": through_boundary,
        "max_joint_speed": max_joint_speed,
        "end_tol": end_tol,
        "backend": backend,
        "progress": progress,
        "redundancy": redundancy,
        "log_every": log_every,
    }
    run = _resolved(path, human, settings, overrides)
    prep = _prepared(path, controller, run, params, q0, dq0, motor, sensors)
    log_every = run.logging.log_every
    if log_every > 1:
        _check_budget(prep, 1, 1, log_every)
    return _run_one(prep, gains, human, None, None, run.logging.progress, log_every)


_PREPARED: OrderedDict[tuple, PreparedRun] = OrderedDict()
_PREPARED_SIZE = 8

# the last call's (key, value) of _resolved and _prepared: a repeated call finds its
# settings and preparation by comparing a tuple (element identity first) instead of
# resolving them again and hashing the settings for _PREPARED; swapped as one tuple
_LAST_RESOLVED: list[Any] = [None]
_LAST_PREPARED: list[Any] = [None]


def _same(a: tuple, b: tuple) -> bool:
    """Whether two keys are equal (``False`` where comparing them fails)."""
    try:
        return bool(a == b)
    except (TypeError, ValueError):  # e.g. an array compared element-wise
        return False


def _resolved(path: Any, human: Any, settings: Any, overrides: dict[str, Any]) -> RunSettings:
    """:func:`resolve_settings` and :func:`task_duration` of a :func:`simulate` call.

    The last call's settings are reused when the same values come again (each with its
    type, so ``1`` is not ``1.0``), for a registered path's name, no sensors or motor
    object or name (their registries are not keyed), and the registry entries the
    names resolve to (the preset, the human, the path) unchanged; anything unhashable
    resolves anew. The result is a frozen value either way.
    """
    key = None
    if (
        isinstance(path, str)
        and is_path_name(path)
        and overrides["sensors"] is None
        and overrides["motor"] is None
    ):
        name = DEFAULT_PRESET if settings is None else settings
        key = (
            path,
            NAMED_PATHS.get(path),
            type(settings),
            settings,
            PRESETS.get(name) if isinstance(name, str) else None,
            type(human),
            human,
            HUMANS.get(human) if isinstance(human, str) else None,
            tuple((type(v), v) for v in overrides.values()),
        )
        try:
            hash(key)
        except TypeError:
            key = None
    got = _LAST_RESOLVED[0]
    if key is not None and got is not None and _same(got[0], key):
        return got[1]
    run = resolve_settings(settings, **overrides, human=human)  # its law: the loop's structure
    run = task_duration(path, run, [run.human if human is None else human])
    if key is not None:
        _LAST_RESOLVED[0] = (key, run)
    return run


def _prepared(path, controller, run, params, q0, dq0, motor, sensors) -> PreparedRun:
    """:func:`prepare` for :func:`simulate`, reused when the same inputs come again.

    Preparing validates the settings, resolves the path, the robot, the controller and
    the initial pose and looks the loop up (about 0.2 ms): the same for every call with
    the same inputs. Only inputs that are values are keyed: a registered path's name
    (with its factory, so a re-registration is a new key; one registered as a Curve
    object prepares anew) or a generated-path spec, a registered controller's name
    (with its factories, likewise), the settings, the robot and the sensors (frozen);
    a call with ``q0``, ``dq0``, a motor object, a waypoint file (its content may
    change) or a Curve or Controller object (mutable) prepares anew. Bad input never
    reaches the cache (it raises in :func:`prepare` first), and what depends on the
    process's state is checked at every call: the memory limit (an environment variable) and
    :func:`~.loop.clear_cache` (:func:`~.loop.cache_generation`, in the key).
    """
    key = None
    cacheable = (
        q0 is None
        and dq0 is None
        and motor is None
        and isinstance(controller, str)
        and isinstance(path, str)
        and is_path_name(path)
    )
    if cacheable:
        factories = CONTROLLERS.get(controller)
        entry = NAMED_PATHS.get(path)  # a re-registered path is a new key
        key = (path, entry, controller, factories, run, params, sensors, cache_generation())
        got = _LAST_PREPARED[0]
        if got is not None and _same(got[0], key):  # the last call's (a hashable key)
            _check_budget(got[1], 1, 1, 1)  # the limit may have changed since
            return got[1]
        try:
            hash(key)
        except TypeError:  # a setting that is not a value (e.g. an LTI filter object)
            key = None
    if key is not None:
        with LOCK:
            prep = _PREPARED.get(key)
            if prep is not None:
                _PREPARED.move_to_end(key)
        if prep is not None:
            _LAST_PREPARED[0] = (key, prep)
            _check_budget(prep, 1, 1, 1)  # the limit may have changed since
            return prep
    prep = prepare(
        path, controller, settings=run, params=params, q0=q0, dq0=dq0, motor=motor, sensors=sensors
    )
    if key is not None:
        _LAST_PREPARED[0] = (key, prep)
        with LOCK:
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
        progress bar is never shown. Any other is a ``TypeError`` naming it (and the
        right spelling of a near miss: ``humans=``, not ``human=``).

    Returns
    -------
    list of SimulationResult
    """
    overrides.pop("progress", None)
    _check_keywords("simulate_batch", overrides, _PREPARE_KEYWORDS, _BATCH_OWN)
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
    run = task_duration(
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


def _named(function: Any) -> tuple[str, ...]:
    """The named parameters of ``function`` (not its ``**``), the spellings offered."""
    params = inspect.signature(function).parameters.values()
    return tuple(p.name for p in params if p.kind is not inspect.Parameter.VAR_KEYWORD)


_ROLLOUT_OWN = _named(rollout_function)
_BATCH_OWN = _named(simulate_batch)
