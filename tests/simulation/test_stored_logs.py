"""A result stores each logged signal once: what it derives or shares equals the loop's log.

A full log keeps only the signals that do not follow from others (the end-effector
position, ``det J``, the gear residual, the applied command and the kinetic energy are
made on first read; ideal sensing shares the true angles and velocities; the limit flags
are bytes). Every array must equal, bit for bit, the signal the loop computed.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from cobot_design.params import example_chain
from cobot_design.simulation import Motor, Sensors, prepare, simulate

# the result's array -> the loop's logged signal (Simulator.y)
LOGGED = {
    "q": "q",
    "dq": "dq",
    "q_meas": "q_meas",
    "dq_meas": "dq_meas",
    "w_s": "w_s",
    "w_s_cmd": "w_s_cmd",
    "w_s_applied": "u",
    "X": "X",
    "F": "F",
    "lam": "lam",
    "gear_residual": "residual",
    "det_J": "det_J",
    "path_error": "path_error",
    "progress": "s_h",
    "energy": "E",
}

CASES = {
    "ideal, time-indexed": {},
    "encoder, path-indexed": {"reference": "path", "sensors": Sensors.encoder(4096, 30.0)},
    "saturating motor": {"motor": Motor(speed_limit=1.0, accel_limit=50.0), "ctrl": "classical"},
    "3 links": {"params": example_chain(3), "path": "ellipse"},
}


@pytest.mark.parametrize("case", CASES)
def test_every_array_equals_the_loops_full_log(case):
    kw = dict(CASES[case])
    path, ctrl = kw.pop("path", "circle"), kw.pop("ctrl", "velocity-ratio")
    r = simulate(path, ctrl, "pusher", t_f=1.5, **kw)
    prep = prepare(path, ctrl, t_f=1.5, **kw)
    z0, c, seq = prep.initial_vectors(None, "pusher")
    run = prep.sim.run(z0, c, seq, prep.n_samples, max_joint_speed=50.0)  # every signal
    y = prep.sim.y
    assert run.logs.shape == (r.t.size, y.size)
    for name, signal in LOGGED.items():
        got = getattr(r, name)
        want = run.logs[:, y[signal]]
        np.testing.assert_array_equal(got.reshape(want.shape), want, err_msg=name)
    for name, signal in (("speed_saturated", "sat_speed"), ("accel_limited", "sat_accel")):
        np.testing.assert_array_equal(getattr(r, name), run.logs[:, y[signal].start] > 0.5)
    if case == "saturating motor":
        assert r.speed_saturated.any() and r.accel_limited.any()
    ke = np.array(
        [prep.model.kinetic_energy(q, dq) for q, dq in zip(r.q[::50], r.dq[::50], strict=True)]
    )
    np.testing.assert_allclose(r.kinetic_energy[::50], ke, rtol=1e-12, atol=1e-15)


def test_a_full_log_stores_fewer_values_than_the_loop_logs():
    r = simulate("circle", "velocity-ratio", "leader", t_f=2.0, settings="ideal")
    prep = prepare("circle", "velocity-ratio", t_f=2.0, settings="ideal")
    stored = r.q.base
    assert stored is not None and all(
        getattr(r, k).base is stored for k in ("dq", "w_s", "F", "lam", "energy")
    )
    assert r.q_meas.base is stored and np.shares_memory(r.q_meas, r.q)  # ideal sensing
    assert stored.shape == (r.t.size, 14)  # of the loop's 25 signals
    assert prep.sim.y.size == 25


def test_an_encoders_angles_are_made_from_q_on_first_read():
    # the prototype's encoder: q_meas is q quantised, not a stored column (16 of 18
    # before); its values are the loop's (test_every_array_equals_the_loops_full_log)
    r = simulate("circle", "velocity-ratio", "leader", t_f=1.0, settings="prototype")
    assert r.q.base.shape == (r.t.size, 16)
    assert "q_meas" in r.__dict__ and not isinstance(r.__dict__["q_meas"], np.ndarray)
    res = r.metadata["sensors"]["counts_per_rev"]
    step = 2 * np.pi / res
    assert not r.q_meas.flags.writeable and not np.shares_memory(r.q_meas, r.q)
    np.testing.assert_array_equal(r.q_meas, step * np.floor(r.q / step + 0.5))
    assert 0 < np.abs(r.q_meas - r.q).max() <= step / 2


def test_derived_arrays_are_read_only_and_survive_pickling():
    r = simulate("circle", "velocity-ratio", "leader", t_f=0.5)
    back = pickle.loads(pickle.dumps(r))
    for name in ("X", "det_J", "gear_residual", "w_s_applied", "kinetic_energy"):
        a = getattr(r, name)
        assert not a.flags.writeable, name
        np.testing.assert_array_equal(getattr(back, name), a, err_msg=name)
        assert getattr(r, name) is a  # made once
