"""The numeric inputs of one run: initial state, constants, per-sample inputs.

What :func:`~.run.simulate` packs for the loop (:meth:`.PreparedRun.initial_vectors`):
the constants vector, the initial state at the gear's motor speed (Eq. (4) of [1]_), and
the per-sample inputs shared by the runs of a structure (time, the time-indexed
reference, the human's force noise), tabulated or, for runs longer than
:data:`STREAM_SAMPLES` samples, streamed block by block.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import finite_array, real_array
from ..model.numeric import NumericModel
from ..paths.curves import Curve
from ..paths.reference import JointPath
from ._reference_rows import time_indexed_rows
from ._run_cache import kinematic_key, nearest_s
from .human import HumanModel, get_human
from .loop import Simulator
from .settings import ReferenceSettings

if TYPE_CHECKING:  # annotations only: PreparedRun holds this module's results
    from ._prepared import PreparedRun


def checked_vector(name: str, value: Any, n: int, unit: str) -> np.ndarray:
    """A real vector of ``n`` entries (any shape with ``n`` entries), finite."""
    arr = real_array(name, value, finite=False).ravel()
    if arr.size != n:
        raise ValueError(f"{name} must have {n} entries, got {arr.size}: {arr.tolist()!r}")
    return finite_array(name, arr, unit=unit)


def within_joint_speed(dq0: np.ndarray, max_joint_speed: float) -> np.ndarray:
    """``dq0`` (rad/s) if no joint is faster than ``max_joint_speed`` (rad/s).

    The loop counts a sample with a joint faster than the limit as diverged
    (:mod:`._loop_driver`): a faster start was a run "diverged at t = 0" of 0 samples.
    """
    fastest = float(np.max(np.abs(dq0), initial=0.0))
    if fastest > max_joint_speed:
        raise ValueError(
            f"dq0 = {dq0.tolist()!r} rad/s has a joint speed {fastest:g} rad/s above "
            f"max_joint_speed = {max_joint_speed:g} rad/s: the run would diverge at t = 0"
        )
    return dq0


#: Samples of the time-indexed reference computed at once by ``seq_rows``
#: (:func:`._reference_rows.time_indexed_rows`: its temporaries and the rows they fill
#: stay in the cache; 20 % less CPU than 65536 when it was all numpy).
REF_BLOCK = 8192


def reference_inputs(
    sim: Simulator,
    curve: Curve,
    model: NumericModel,
    jp: JointPath,
    ref: ReferenceSettings,
    T_s: float,
    n_samples: int,
) -> tuple[Callable[..., np.ndarray], tuple]:
    """``seq_rows`` and ``ref_key`` of :class:`PreparedRun`: the shared per-sample inputs."""
    names = ("q_d", "dq_d", "X_d", "dX_d") if ref.mode == "time" else ()
    columns = {k: sim.seq[k].start for k in names}

    def seq_rows(lo: int, hi: int, step: int = 1, out: np.ndarray | None = None) -> np.ndarray:
        # rows beyond n_samples pad the last chunk (their outputs are discarded); ``out``
        # (at least the rows asked for, C-ordered) is filled whole and its head returned
        t = np.arange(lo, hi, step) * T_s
        if out is None:
            seq = np.zeros((t.size, sim.seq.size))
        else:
            seq = out[: t.size]
            seq[:, sim.seq["noise"]] = 0.0
        seq[:, sim.seq["t"]] = t[:, None]
        if ref.mode == "time":  # in blocks that stay in cache (the columns are strided)
            for a in range(0, t.size, REF_BLOCK):
                time_indexed_rows(jp, t[a : a + REF_BLOCK], seq[a : a + REF_BLOCK], columns)
        return seq

    key = (
        curve.key,
        kinematic_key(model.params),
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


def run_inputs(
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
    (``keep_every``: see :func:`streamed_inputs`).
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
    q_init = prep.q0 if q0 is None else checked_vector("q0", q0, model.n_links, "rad")
    dq_init = (
        prep.dq0
        if dq0 is None
        else within_joint_speed(
            checked_vector("dq0", dq0, model.n_links, "rad/s"), prep.settings["max_joint_speed"]
        )
    )
    # the constants but the gains and the human's are those of prep: packed once
    c = prep.shared("constants", lambda: fixed_constants(prep)).copy()
    c[sim.c.slices["gains"]] = g_vec
    c[sim.c.slices["human"]] = human.vector()
    if q0 is None and dq0 is None:  # the default start: the same for every run of prep
        start = prep.shared("start", lambda: start_state(prep, q_init, dq_init, c))
    else:
        start = start_state(prep, q_init, dq_init, c)
    z0, s_h0, X0 = start
    if stream:
        seq: Any = streamed_inputs(prep, human, keep_every)
    else:
        seq = prep.seq_ref
        if human.noise_std > 0:
            seq = seq.copy()
            seq[:, sim.seq["noise"]] = human.noise(seq.shape[0])
    return z0.copy(), c, seq, g_vec, human, q_init, dq_init, s_h0, X0


def fixed_constants(prep: PreparedRun) -> np.ndarray:
    """The loop's constants of ``prep`` with zero gains and human parameters (read-only).

    The robot, timing, sensing, motor and path constants are the same for every run
    of ``prep``; :func:`run_inputs` fills in each run's gains and human.
    """
    sim = prep.sim
    Ad, Bd, Cd = prep.sensors.discrete_filter(prep.T_s)
    c = sim.c.pack(
        p=prep.model.p,
        T_s=prep.T_s,
        resolution=prep.sensors.resolution,
        Ad=Ad.ravel(order="F"),
        Bd=Bd,
        Cd=Cd,
        w_max=prep.motor.speed_limit,
        a_max=prep.motor.accel_limit,
        **sim.path_constants(prep.curve, prep.jp),
    )
    c.setflags(write=False)
    return c


def start_state(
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
    s_h0 = nearest_s(prep.curve, X0)
    s_r0 = (
        nearest_s(prep.curve, X0 if res == 0 else model.forward_kinematics(q_meas0))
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


def streamed(prep: PreparedRun) -> bool:
    """Whether the runs of ``prep`` stream their inputs (more than :data:`STREAM_SAMPLES`)."""
    return prep.n_samples > STREAM_SAMPLES


def streamed_inputs(
    prep: PreparedRun, human: HumanModel, keep_every: int = 0
) -> Callable[[int, int], np.ndarray]:
    """``rows(lo, hi)`` of consecutive blocks: :attr:`PreparedRun.seq_rows` with the noise.

    The human's noise is drawn block by block from its one seeded generator
    (:meth:`Human.noise_blocks`), so the rows equal those of the tabulated inputs. With
    ``keep_every = k > 0``, the rows of samples ``0, k, 2k, ...`` are kept as they pass
    (``rows.logged``, one row per logged sample): a time-indexed result's reference,
    which :func:`logged_inputs` would otherwise compute again after the run.
    """
    noise = human.noise_blocks() if human.noise_std > 0 else None
    col = prep.sim.seq["noise"]
    at = [0]
    buf: list[np.ndarray | None] = [None]
    logged = (
        np.empty((-(-prep.n_samples // keep_every), prep.sim.seq.size)) if keep_every else None
    )

    def rows(lo: int, hi: int) -> np.ndarray:
        if lo != at[0]:
            raise ValueError(f"streamed inputs are read in order: block at {lo}, not {at[0]}")
        at[0] = hi
        if buf[0] is None or buf[0].shape[0] < hi - lo:  # one block's pages, reused
            buf[0] = np.empty((hi - lo, prep.sim.seq.size))
        block = prep.seq_rows(lo, hi, out=buf[0])
        if noise is not None:
            block[:, col] = noise(hi - lo)
        if logged is not None:
            j0 = -(-lo // keep_every)  # the first logged sample at or after lo
            part = block[j0 * keep_every - lo :: keep_every][: max(logged.shape[0] - j0, 0)]
            logged[j0 : j0 + part.shape[0]] = part
        return block

    rows.logged = logged  # type: ignore[attr-defined]
    return rows


def logged_inputs(prep: PreparedRun, n: int, every: int) -> np.ndarray:
    """The shared inputs of the logged samples ``0, every, ...`` below ``n``.

    A view of :attr:`PreparedRun.seq_ref`, or for a streamed run (no table) the same
    rows computed at the logged samples only.
    """
    if not streamed(prep):
        return prep.seq_ref[:n:every]
    B = every * (1 << 16)  # blocks of 65536 logged samples
    blocks = [prep.seq_rows(lo, min(lo + B, n), every) for lo in range(0, n, B)]
    return np.concatenate(blocks) if blocks else prep.seq_rows(0, 0)
