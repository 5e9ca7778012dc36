"""A run's result from its logs: stored columns, arrays, figures of merit, metadata.

The loop logs ``sim.y``; a result stores each signal once (:func:`stored_columns`) and
makes the derived ones on first read; its figures of merit come from the compiled loop's
accumulator or from the full log (:mod:`.result`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ._compile import ACC_FIELDS
from ._run_cache import curve_ends
from ._run_inputs import logged_inputs
from .human import HumanModel
from .loop import SimulatorRun
from .result import (
    SimulationResult,
    compute_metrics,
    metrics_from_accumulator,
    run_status,
)
from .sensors import Sensors

if TYPE_CHECKING:  # annotations only: PreparedRun holds this module's results
    from ._prepared import PreparedRun

#: Logged signals a result does not store: they follow from stored ones
#: (:data:`~.result._DERIVED_FIELDS`, made on first read) or are kept as flag bytes.
NOT_STORED = frozenset({"X", "det_J", "residual", "u", "sat_speed", "sat_accel"})


def stored_of(prep: PreparedRun) -> tuple[np.ndarray, dict[str, slice], dict[str, str]]:
    """:func:`stored_columns` of ``prep``'s loop and sensors, once per ``prep``."""
    return prep.shared("stored", lambda: stored_columns(prep.sim.y, prep.sensors))


def stored_columns(
    y: Any, sensors: Sensors
) -> tuple[np.ndarray, dict[str, slice], dict[str, str]]:
    """The columns of ``y`` a result stores, their slices in the stored log, aliases.

    Full logs are most of a batch's memory, so a result stores each signal once: not
    those that follow from others (:data:`NOT_STORED`), and not the measured angles
    or velocities where they are the true ones (``q_meas`` is ``q`` without
    quantisation, ``dq_meas`` is ``dq`` with ``velocity="ideal"``: the same SX
    expressions in :meth:`Sensors.measure`, so the same numbers); ``aliases`` maps
    each of those to the signal it equals. An encoder's angles are not stored either:
    they are ``q`` quantised (:func:`quantised`, made on first read).
    """
    aliases = {}
    if sensors.resolution == 0:
        aliases["q_meas"] = "q"
    if sensors.velocity == "ideal":
        aliases["dq_meas"] = "dq"
    derived = {"q_meas"} if sensors.resolution > 0 else set()
    names = [k for k in y.slices if k not in NOT_STORED and k not in aliases and k not in derived]
    cols = np.concatenate([np.arange(y[k].start, y[k].stop) for k in names]).astype(np.int64)
    layout, at = {}, 0
    for k in names:
        w = y[k].stop - y[k].start
        layout[k], at = slice(at, at + w), at + w
    return cols, layout, aliases


def shared_array(prep: PreparedRun, key: tuple, make: Callable[[], np.ndarray]) -> np.ndarray:
    """A read-only array the results of ``prep`` share (time axis, constant progress)."""

    def read_only() -> np.ndarray:
        arr = make()
        arr.setflags(write=False)
        return arr

    return prep.shared(key, read_only)


def end_targets(prep: PreparedRun) -> np.ndarray:
    """The end-reached test of the figures of merit (``end_tol``), for the compiled loop."""
    _, end, speed_end = curve_ends(prep.curve)
    tol = prep.settings["end_tol"]
    return np.array([end[0], end[1], tol * tol, prep.curve.s1 - tol / max(speed_end, 1e-12)])


def make_result(
    prep, run, human, g_vec, q_init, dq_init, s_h0, X0, log_every=1, ref_rows=None, reused=True
) -> SimulationResult:
    """The result of one run: its logged arrays, figures of merit, status and metadata.

    ``reused``: whether a decimated log is a reused buffer (copied then) or the run's own.
    """
    vm = run.accumulator is None  # the VM logged every sample: metrics from the full log
    copy = reused and run.every > 1 and not vm
    arrays = logged_arrays(prep, run, copy=copy, ref_rows=ref_rows)
    if vm:
        arrays = {k: v() if callable(v) else v for k, v in arrays.items()}
    metrics, first_sat = run_metrics(prep, run, arrays)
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
    metadata = result_metadata(prep, run, human, g_vec, q_init, dq_init, s_h0, X0, log_every)
    return SimulationResult._owned(
        arrays,
        status=status,
        message=message,
        t_diverged=t_div,
        metrics=metrics,
        metadata=metadata,
    )


def logged_arrays(
    prep: PreparedRun, run: SimulatorRun, copy: bool = False, ref_rows: np.ndarray | None = None
) -> dict[str, Any]:
    """The result's arrays (:data:`ARRAY_FIELDS`): views of the run's stored log.

    The log holds the columns of :func:`stored_of`, one row per logged sample; each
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
    _, layout, aliases = stored_of(prep)
    col = {k: L[:, sl] for k, sl in layout.items()}
    for alias, name in aliases.items():
        col[alias] = col[name]
    t = shared_array(prep, ("t", kept, every), lambda: np.arange(0, n, every) * prep.T_s)
    if "q_d" not in col:  # time-indexed: the reference is the (shared, read-only) input
        ref = logged_inputs(prep, n, every) if ref_rows is None else ref_rows[:kept]
        sq = sim.seq
        col.update({k: ref[:, sq[k]] for k in ("X_d", "dX_d", "q_d", "dq_d")})
        s_r = shared_array(prep, ("s_r", kept), lambda: np.full(kept, prep.curve.s0))
    else:
        s_r = col["s_r"][:, 0]
    assert run.flags is not None  # the loop's limit flags, one byte per logged sample
    flags = run.flags[:kept]
    q, dq, w_s, w_cmd = col["q"], col["dq"], col["w_s"], col["w_s_cmd"]
    p, (A, S) = prep.model.p, prep.gear
    w_max = prep.motor.speed_limit
    fns = prep.model.functions
    res = prep.sensors.resolution

    def det_J() -> np.ndarray:  # as the loop's log (Simulator._log)
        if "jacobian_det" in fns:
            return sim.evaluate_rows("jacobian_det", (q,), p)[:, 0]
        return np.sqrt(sim.evaluate_rows("manipulability_sq", (q,), p)[:, 0])

    arrays = {
        "t": t,
        "q": q,
        "dq": dq,
        "q_meas": col["q_meas"] if "q_meas" in col else (lambda: quantised(q, res)),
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
        "gear_residual": lambda: gear_residual(A, S, dq, w_s),
        "det_J": det_J,
        "path_error": col["path_error"][:, 0],
        "progress": col["s_h"][:, 0],
        "s_ref": s_r,
        # the loop's flag bytes (bit 0 speed, bit 1 acceleration), made on first read
        "speed_saturated": lambda: (flags & 1).astype(bool),
        "accel_limited": lambda: (flags & 2).astype(bool),
        "energy": col["E"],
        "kinetic_energy": lambda: sim.kinetic_energy(q, dq, p),
    }
    return arrays  # every field of ARRAY_FIELDS (SimulationResult refuses a missing one)


def quantised(q: np.ndarray, resolution: float) -> np.ndarray:
    """The encoder's angles, rad: ``q`` rounded to ``resolution`` (rad, > 0), bit for bit.

    :meth:`Sensors.quantise <.sensors.Sensors.quantise>`, ``r floor(q / r + 1/2)``, in
    the loop's order of operations (a division, an addition, the floor, a product: each
    correctly rounded in IEEE arithmetic, so the loop's logged values exactly).
    """
    return resolution * np.floor(q / resolution + 0.5)


def gear_residual(A: np.ndarray, S: np.ndarray, dq: np.ndarray, w_s: np.ndarray) -> np.ndarray:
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


def run_metrics(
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
    _, end, speed_end = curve_ends(curve)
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


def result_metadata(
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
    """What the run was: path, controller and gains, robot, models, start, settings.

    What is the same for every run of ``prep`` (:func:`fixed_metadata`) is described
    once and copied into each result (:func:`plain_copy`), as is the start's distance
    from the path for the default start (the one ``X0`` of ``prep``'s runs).
    """
    fixed = plain_copy(prep.shared("metadata", lambda: fixed_metadata(prep)))
    memo = prep.shared("start_mismatch", lambda: [None])
    got = memo[0]
    if got is not None and got[0] is X0:
        mismatch = got[1]
    else:
        mismatch = float(np.linalg.norm(X0 - curve_ends(prep.curve)[0]))
        memo[0] = (X0, mismatch)  # holds X0, so its id is not reused while kept
    return {
        "path": fixed["path"],
        "controller": fixed["controller"],
        "gain_names": fixed["gain_names"],
        "gains": g_vec.tolist(),
        "human": human.describe(),
        "params": fixed["params"],
        "sensors": fixed["sensors"],
        "motor": fixed["motor"],
        "q0": np.asarray(q_init).tolist(),
        "dq0": np.asarray(dq_init).tolist(),
        "start_used": fixed["start_used"],
        "start_mismatch_m": mismatch,
        "progress_start": s_h0,
        "backend": run.backend,
        "log_every": log_every,
        "wall_time_s": run.wall_time,
        "build_time_s": fixed["build_time_s"],
        **fixed["settings"],
    }


def fixed_metadata(prep: PreparedRun) -> dict[str, Any]:
    """The entries of :func:`result_metadata` that every run of ``prep`` shares."""
    return {
        "path": prep.curve.name,
        "controller": prep.controller.name,
        "gain_names": list(prep.controller.gain_names),
        "params": {
            "type": type(prep.model.params).__name__,
            "values": prep.model.params.symbol_values(),
        },
        "sensors": prep.sensors.describe(),
        "motor": prep.motor.describe(),
        "start_used": prep.start_used,
        "build_time_s": prep.sim.build_time,
        "settings": dict(prep.settings),
    }


def run_settings_dict(
    prep: PreparedRun, human: HumanModel, log_every: int, progress: bool
) -> dict[str, Any]:
    """``metadata["run_settings"]``: ``prep``'s settings with this run's human and logging.

    The same for every run of ``prep`` with the same human and logging (a
    ``RunSettings.with_(...).to_dict()`` costs ~20 us, a tenth of the overhead around
    a 30 s run's loop), so the last one is kept per ``prep`` and each result gets a
    fresh copy of it. Kept only for a hashable human (a value: a frozen model whose
    fields are values); the key and its dictionary are swapped in as one tuple, so
    threads of a batch never see one's key with another's dictionary.
    """
    key: tuple[HumanModel, int, bool] | None = (human, log_every, progress)
    try:
        hash(key)
    except TypeError:  # a human that is not a value: describe it anew
        key = None
    memo = prep.shared("run_settings", lambda: [None])
    got = memo[0]
    if key is not None and got is not None and got[0] == key:
        return plain_copy(got[1])
    out = prep.run_settings.with_(human=human, log_every=log_every, progress=progress).to_dict()
    if key is not None:
        memo[0] = (key, plain_copy(out))
    return out


def plain_copy(data: Any) -> Any:
    """A copy of plain data (dicts and lists copied, other values shared as they are)."""
    if type(data) is dict:
        return {k: plain_copy(v) for k, v in data.items()}
    if type(data) is list:
        return [plain_copy(v) for v in data]
    return data
