"""Preparing a run: its settings resolved, the path, robot, controller, pose and loop.

:func:`prepare` validates what a run or a batch shares and builds (or looks up) the
loop, checking the memory budget before anything large is built; the initial pose
follows the ``start`` rule of :mod:`.run`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from .._threads import builds_graphs
from ..control.base import Controller
from ..control.defaults import RECOMMENDED_CONTROLLER
from ..control.registry import get_controller
from ..model.numeric import NumericModel
from ..params import ChainParams, CobotParams
from ..paths.curves import Curve
from ..paths.durations import DURATION_SLACK, traversal_duration
from ..paths.generate import is_generated
from ..paths.ik import inverse_kinematics, unwrap_to
from ..paths.ik_chain import REDUNDANCY, Redundancy, chain_joint_path
from ..paths.reference import Boundary, JointPath, joint_path
from . import budget
from ._loop_layout import step_layouts
from ._prepared import PreparedRun
from ._run_cache import PATHS, cached, curve_ends, kinematic_key, numeric_model_of, resolve_path
from ._run_inputs import checked_vector, reference_inputs, within_joint_speed
from ._run_logs import stored_columns
from .human import Human, get_human
from .loop import Backend, ReferenceMode, Simulator, get_simulator
from .motor import Motor
from .sensors import Sensors
from .settings import DEFAULT_PRESET, PRESETS, ReferenceSettings, RunSettings, preset

Start = Literal["auto", "paper", "path"]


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
    run = task_duration(path, run, [run.human])  # simulate has set it for its human
    chunk = check_chunk(chunk)
    T_s, ref = run.timing.T_s, run.reference
    curve = resolve_path(path, run.timing.t_f)
    check_longer_than_end_tol(curve, run.limits.end_tol)
    t_f = curve.t_f if run.timing.t_f is None else run.timing.t_f
    n_samples = int(round(t_f / T_s)) + 1
    budget.check_samples(n_samples, t_f, T_s)  # before anything is built or allocated
    model, redundancy, law, motor, sensors = robot_and_law(params, controller, run, motor, sensors)
    jp, q_init, dq_init, start_used = reference_and_start(curve, model, ref, redundancy, q0, dq0)
    within_joint_speed(dq_init, run.limits.max_joint_speed)  # before the loop is built

    if n_samples < 2:
        raise ValueError(f"t_f = {t_f!r} s is shorter than one sample T_s = {T_s!r} s")
    if run.backend == "vm":
        # the VM runs whole chunks of one mapaccum: no longer than the run (a 0.3 s
        # path-indexed run built a 1000-step mapaccum in 22 s, 0.9 s for its 301 steps)
        chunk = min(chunk, n_samples)
    sim = checked_loop(model, law, curve, motor, sensors, jp, run, n_samples, t_f, chunk)
    seq_rows, ref_key = reference_inputs(sim, curve, model, jp, ref, T_s, n_samples)
    recorded = recorded_settings(run, jp, t_f, redundancy)
    return PreparedRun(
        sim,
        model,
        law,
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


def check_longer_than_end_tol(curve: Curve, end_tol: float) -> None:
    """Refuse an open path not longer than ``end_tol`` (m): its end is reached at its start.

    The length is that of the polyline through :meth:`~cobot_design.paths.curves.Curve.dense`
    (cached; a lower bound of the arc length). Such a run reported "task completed" at
    t = 0 with nothing moving (a 4 mm spline, ``end_tol`` 5 mm).
    """
    if curve.closed:
        return
    _, pts = curve.dense()
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    if length <= end_tol:
        raise ValueError(
            f"path {curve.name!r} is {1e3 * length:.6g} mm long, not longer than "
            f"end_tol = {1e3 * end_tol:g} mm: its end would be reached at its start"
        )


def robot_and_law(
    params: CobotParams | ChainParams | None,
    controller: str | Controller,
    run: RunSettings,
    motor: Motor | None,
    sensors: Sensors | None,
) -> tuple[NumericModel, Redundancy | None, Controller, Motor, Sensors]:
    """The numeric robot, its redundancy resolution, the controller, motor and sensors.

    Model objects given as arguments run as they are (their settings are recorded); the
    motor must follow the RK4 step (issue 9).
    """
    model = numeric_model_of(params)
    redundancy = redundancy_of(model.n_links, run.reference.redundancy)
    law = get_controller(controller, n_links=model.n_links)
    motor = run.motor.motor() if motor is None else motor
    sensors = run.sensing.sensors() if sensors is None else sensors
    motor.check_step(run.timing.T_s, run.timing.substeps)
    return model, redundancy, law, motor, sensors


def reference_and_start(
    curve: Curve,
    model: NumericModel,
    ref: ReferenceSettings,
    redundancy: Redundancy | None,
    q0: Any,
    dq0: Any,
) -> tuple[JointPath, np.ndarray, np.ndarray, str]:
    """The joint reference, ``q0``, ``dq0`` and how ``q0`` was chosen, validated."""
    q_hint = None if q0 is None else checked_vector("q0", q0, model.n_links, "rad")
    jp = joint_reference(curve, model, ref, redundancy, q_hint)
    q_init, start_used = initial_pose(curve, model, jp, q_hint, ref.start)
    dq_init = (
        np.zeros(model.n_links)
        if dq0 is None
        else checked_vector("dq0", dq0, model.n_links, "rad/s")
    )
    return jp, q_init, dq_init, start_used


def checked_loop(
    model: NumericModel,
    controller: Controller,
    curve: Curve,
    motor: Motor,
    sensors: Sensors,
    jp: JointPath,
    run: RunSettings,
    n_samples: int,
    t_f: float,
    chunk: int,
) -> Simulator:
    """The loop of a run (built or cached), once its memory is within the limit.

    The memory of the run (:mod:`.budget`) is checked before its loop is built and its
    inputs are made; the loop's human law is the settings' human's (simulate sets it).
    """
    ref = run.reference
    n_y, n_seq, n_logged = log_sizes(model, controller, curve, motor, sensors, ref.mode, jp)
    budget.check_run(
        n_samples,
        n_y,
        n_seq,
        t_f=t_f,
        T_s=run.timing.T_s,
        time_indexed=ref.mode == "time",
        chunk=chunk,
        decimating=run.backend != "vm",
        n_logged=n_logged,
    )
    return get_simulator(
        model,
        controller,
        curve,
        motor,
        sensors,
        reference=ref.mode,
        joint_path=jp,
        substeps=run.timing.substeps,
        chunk=chunk,
        backend=run.backend,
        human_law=type(run.human),
    )


def recorded_settings(
    run: RunSettings, jp: JointPath, t_f: float, redundancy: Redundancy | None
) -> dict[str, Any]:
    """The settings a result's metadata records (:attr:`PreparedRun.settings`), resolved."""
    ref = run.reference
    return {
        "T_s": run.timing.T_s,
        "t_f": t_f,
        "substeps": run.timing.substeps,
        "reference": ref.mode,
        "elbow": jp.elbow,
        "through_boundary": ref.through_boundary,
        "boundary_s": jp.boundary_s.tolist(),
        "max_joint_speed": run.limits.max_joint_speed,
        "end_tol": run.limits.end_tol,
        "start": ref.start,
        **({} if redundancy is None else {"redundancy": redundancy}),
    }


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


def task_duration(path: Any, run: RunSettings, humans: Sequence[Any]) -> RunSettings:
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


def check_chunk(chunk: Any) -> int:
    chunk = int(chunk)
    if chunk < 1:
        raise ValueError(f"chunk must be a positive integer, got {chunk!r}")
    return chunk


def redundancy_of(n_links: int, redundancy: Redundancy | None) -> Redundancy | None:
    """The redundancy resolution of a chain: ``None`` for N = 2, ``"nominal"`` by default."""
    if n_links == 2 and redundancy is not None:
        raise ValueError(
            f"redundancy applies to chains of N > 2 links (one of {list(REDUNDANCY)}); "
            f"leave it None for this robot of N = 2, got redundancy={redundancy!r}"
        )
    # the choice itself is checked by ReferenceSettings
    return "nominal" if n_links > 2 and redundancy is None else redundancy


def joint_reference(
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
    # the reference table of :func:`reference_inputs`)
    key = (
        curve.key,
        kinematic_key(model.params),
        ref.elbow,
        ref.through_boundary,
        None if q_hint is None else tuple(q_hint),
        redundancy,
    )
    if model.n_links == 2:
        return cached(
            PATHS,
            key,
            lambda: joint_path(
                curve,
                model.params,
                elbow=ref.elbow,
                through_boundary=ref.through_boundary,
                q_start=q_hint,
            ),
        )
    return cached(
        PATHS,
        key,
        lambda: chain_joint_path(
            curve,
            model.params,
            redundancy=redundancy or "nominal",
            elbow=ref.elbow,
            q_start=q_hint,
        ),
    )


def initial_pose(
    curve: Curve, model: NumericModel, jp: JointPath, q_hint: np.ndarray | None, start: str
) -> tuple[np.ndarray, str]:
    """``q0`` and how it was chosen (module docstring: ``"given"``, ``"paper"``, ``"path"``)."""
    if q_hint is not None:
        return q_hint, "given"
    n_links = model.n_links
    X_start = curve_ends(curve)[0]
    pose = curve.q0 if curve.q0 is not None and np.size(curve.q0) == n_links else None
    # the branch of a pose is the sign of sin q2 (joint_path's rule); a stretched pose
    # (sin q2 = 0) lies on both
    on_branch = pose is not None and float(np.sin(pose[1])) * jp.elbow >= 0.0
    paper_ok = (
        pose is not None
        and on_branch
        and np.linalg.norm(model.forward_kinematics(pose) - X_start) <= 1e-3
    )
    if start == "paper" or (start == "auto" and paper_ok):
        if pose is None:
            raise ValueError(
                f"start='paper' needs a path with a suggested pose of "
                f"{n_links} joints; {curve.name!r} has none"
            )
        if not on_branch:
            raise ValueError(
                f"start='paper' contradicts elbow={jp.elbow}: the suggested pose of "
                f"{curve.name!r} lies on the elbow {-jp.elbow:+d} branch; "
                f"use start='auto' or 'path', or leave elbow unset"
            )
        return np.asarray(pose, dtype=float), "paper"
    if n_links > 2:  # the redundancy-resolved reference's own start pose
        return jp.q(curve.s0), "path"
    q_ik, _ = inverse_kinematics(X_start, model.params, jp.elbow)
    return unwrap_to(q_ik, jp.q_grid[0]), "path"


def log_sizes(model, controller, curve, motor, sensors, reference, jp) -> tuple[int, int, int]:
    """Stored values, per-sample inputs and logged values of one sample, before any build.

    From the layouts of the structure's fields alone (:func:`~._loop_layout.step_layouts`),
    so the memory of a run is known before its loop is built or compiled.
    """
    # the human law sizes the constants only, not the logs or inputs
    lay = step_layouts(model, controller, curve, motor, sensors, reference, jp, Human)
    stored = stored_columns(lay.y, sensors)[0].size
    return stored, lay.seq.size, lay.y.size
