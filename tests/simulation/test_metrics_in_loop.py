"""Figures of merit accumulated inside the compiled loop, logs decimated as it runs.

The compiled driver accumulates the sums, extrema and counts of ``compute_metrics`` up
to the sample that completes the task and logs every ``log_every``-th sample only; the
metrics must equal ``compute_metrics`` on the full log to round-off, whatever the
decimation, and the kept samples must be exactly the full log's.
"""

from __future__ import annotations

import numpy as np
import pytest

from cobot_design.simulation import Sensors, simulate
from cobot_design.simulation._run_cache import curve_ends as _ends
from cobot_design.simulation.result import compute_metrics
from cobot_design.simulation.run import prepare

CASES = [
    ("circle", "velocity-ratio", "leader", "time"),
    ("circle", "velocity-ratio", "pusher", "path"),  # path-indexed, completes early
    ("ellipse", "cartesian", "pusher", "time"),  # through det J = 0
    ("circle", "classical", "leader", "time"),  # saturates the motor
]
SENSING = {"sensors": Sensors.encoder(4096, 30.0)}


def _full_log_metrics(r, path: str, t_f: float) -> dict:
    curve = prepare(path, "hold-ratio", t_f=t_f).curve
    _, end, speed_end = _ends(curve)
    tol = r.metadata["end_tol"]
    arrays = {
        name: getattr(r, name)
        for name in (
            "t",
            "path_error",
            "w_s",
            "progress",
            "X",
            "energy",
            "w_s_cmd",
            "gear_residual",
            "det_J",
            "speed_saturated",
            "accel_limited",
        )
    }
    return compute_metrics(
        arrays,
        end_point=end,
        s_end=curve.s1,
        tol_s=tol / max(speed_end, 1e-12),
        tol_m=tol,
        s_start=curve.s0,
        s_span=curve.s1 - curve.s0,
    )


def _assert_metrics_close(a: dict, b: dict) -> None:
    assert set(b) <= set(a)
    for k, v in b.items():
        if isinstance(v, float):
            np.testing.assert_allclose(a[k], v, rtol=1e-12, atol=1e-300, err_msg=k)
        else:
            assert a[k] == v, k


@pytest.mark.parametrize(("path", "ctrl", "human", "ref"), CASES)
def test_loop_metrics_equal_full_log_metrics(path, ctrl, human, ref):
    t_f = 8.0
    full = simulate(path, ctrl, human, t_f=t_f, reference=ref, **SENSING)
    assert full.metadata["backend"] == "compiled"
    _assert_metrics_close(full.metrics, _full_log_metrics(full, path, t_f))
    thin = simulate(path, ctrl, human, t_f=t_f, reference=ref, log_every=37, **SENSING)
    assert thin.metrics == full.metrics
    assert (thin.status, thin.message) == (full.status, full.message)
    for name in ("t", "q", "w_s", "X", "X_d", "q_d", "path_error", "energy"):
        np.testing.assert_array_equal(getattr(thin, name), getattr(full, name)[::37])


def test_virtual_machine_agrees_with_the_compiled_accumulator():
    kw = dict(t_f=1.5, reference="time", **SENSING)
    c = simulate("ellipse", "velocity-ratio", "pusher", **kw)
    v = simulate("ellipse", "velocity-ratio", "pusher", backend="vm", **kw)
    _assert_metrics_close(c.metrics, v.metrics)
    vt = simulate("ellipse", "velocity-ratio", "pusher", backend="vm", log_every=10, **kw)
    assert vt.metrics == v.metrics and vt.t.size == c.t[::10].size


@pytest.mark.parametrize("every", [1, 7, 1000])
def test_divergence_is_reported_the_same_at_any_decimation(every):
    r = simulate(
        "circle", "velocity-ratio", "leader", t_f=2.0, max_joint_speed=0.02, log_every=every
    )
    ref = simulate("circle", "velocity-ratio", "leader", t_f=2.0, max_joint_speed=0.02)
    assert r.status == ref.status == "diverged"
    assert (r.message, r.t_diverged) == (ref.message, ref.t_diverged)
    assert "joint speed above" in r.message
    assert r.metrics == ref.metrics
    np.testing.assert_array_equal(r.q, ref.q[::every])


def test_decimated_log_is_allocated_decimated():
    prep = prepare("circle", "velocity-ratio", t_f=30.0)
    z0, c, seq = prep.initial_vectors()
    run = prep.sim.run(z0, c, seq, prep.n_samples, max_joint_speed=50.0, log_every=1000)
    assert run.logs.shape == (31, prep.sim.y.size)  # 30001 samples, every 1000th
    assert run.accumulator is not None and run.n_valid == prep.n_samples
