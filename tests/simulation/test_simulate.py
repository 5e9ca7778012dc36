"""The public entry points: settings, bad input, batches, saving."""

import json

import casadi as ca
import numpy as np
import pytest

import cobot_design as cd
from cobot_design.paths.curves import parametric_curve
from cobot_design.simulation import SimulationResult, get_human, simulate, simulate_batch


def test_defaults_run_the_circle_with_the_paper_pose():
    from cobot_design.control import RECOMMENDED_CONTROLLER

    r = cd.simulate(t_f=1.0)
    assert r.metadata["path"] == "circle" and r.metadata["controller"] == RECOMMENDED_CONTROLLER
    assert r.metadata["human"]["name"] == "leader" and r.metadata["start_used"] == "paper"
    assert np.array_equal(r.q[0], [-1.2675, -4.5396])  # Table 2
    assert r.t.shape == (1001,) and r.t[-1] == pytest.approx(1.0)
    assert r.metadata["backend"] == "compiled"


def test_ellipse_start_is_handled_deliberately():
    auto = simulate("ellipse", t_f=0.1)
    assert auto.metadata["start_used"] == "path"
    assert auto.metadata["start_mismatch_m"] < 1e-12
    assert auto.q[0] == pytest.approx([-0.41235536, -5.0503], abs=1e-4)
    paper = simulate("ellipse", start="paper", t_f=0.1)
    assert np.array_equal(paper.q[0], [-0.5896, -5.0503])  # Table 3
    assert paper.metadata["start_mismatch_m"] == pytest.approx(0.08, abs=1e-4)
    given = simulate("ellipse", q0=[-0.45, -5.0], t_f=0.1)
    assert given.metadata["start_used"] == "given"


def test_result_fields_are_read_only_and_consistent():
    r = simulate("circle", "proportional-ratio", t_f=2.0)
    with pytest.raises(ValueError):
        r.q[0, 0] = 1.0
    m = cd.numeric_model()
    assert np.allclose(r.X[100], m.forward_kinematics(r.q[100]), atol=1e-15)
    assert r.det_J[100] == pytest.approx(m.jacobian_det(r.q[100]), abs=1e-15)
    assert r.metrics["min_abs_det_J"] == pytest.approx(np.min(np.abs(r.det_J)))
    assert r.metrics["rms_path_error_mm"] == pytest.approx(1e3 * np.sqrt(np.mean(r.path_error**2)))
    assert set(r.metrics) >= {
        "rms_path_error_mm",
        "max_path_error_mm",
        "peak_motor_speed_rad_s",
        "end_reached",
        "min_abs_det_J",
        "status",
        "human_energy_J",
        "motor_energy_J",
    }


def test_path_error_is_the_distance_to_the_path():
    r = simulate("circle", "hold-ratio", "leader", t_f=5.0)
    # the circle of Eq. 11: centre (0.38, -0.20), radius 0.08
    d = np.abs(np.linalg.norm(r.X - [0.38, -0.20], axis=1) - 0.08)
    assert np.allclose(r.path_error, d, atol=1e-9)


def test_completion_with_a_good_controller_and_not_with_hold_ratio():
    good = simulate("circle", "proportional-ratio", "leader")
    assert good.metrics["end_reached"] and good.metrics["progress"] > 0.99
    held = simulate("circle", "hold-ratio", "leader")
    assert not held.metrics["end_reached"]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(q0=[np.nan, 0.0]), r"q0 must be finite, got \[nan, 0.0\]"),
        (dict(dq0=[0.0]), "dq0 must have 2 entries"),
        (  # was a run "diverged at t = 0.0000 s" of 0 samples, its summary "RMS nan mm"
            dict(dq0=[100.0, 100.0]),
            r"^dq0 = \[100.0, 100.0\] rad/s has a joint speed 100 rad/s above "
            r"max_joint_speed = 50 rad/s: the run would diverge at t = 0$",
        ),
        (dict(T_s=0.0), "T_s must be positive and finite, got 0.0"),
        (dict(T_s=-1e-3), "T_s must be positive"),
        (dict(human="robot"), "unknown human model 'robot'"),
        (dict(controller="magic"), "unknown controller 'magic'"),
        (dict(path="nowhere"), "path must be one of"),
        (dict(substeps=0), "substeps must be a positive integer"),
        (dict(reference="space"), "reference must be 'time' or 'path'"),
        (dict(controller="hold-ratio", gains=[1.0, 2.0]), "must have 0 entries"),
        (dict(t_f=float("inf")), "t_f must be positive and finite"),
    ],
)
def test_bad_input_is_a_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        simulate(**{"t_f": 0.1, **kwargs})


def test_a_per_run_initial_speed_above_the_limit_is_refused():
    from cobot_design.simulation import prepare

    prep = prepare("circle", "hold-ratio", t_f=0.1, max_joint_speed=70.0)
    with pytest.raises(ValueError, match=r"^dq0 = \[0.0, -71.0\] rad/s .* max_joint_speed = 70"):
        prep.initial_vectors(dq0=[0.0, -71.0])
    assert prep.initial_vectors(dq0=[0.0, -70.0])[0].size  # at the limit: accepted
    r = simulate("circle", "hold-ratio", dq0=[60.0, 0.0], max_joint_speed=70.0, t_f=0.1)
    assert r.t.size == 101 and np.array_equal(r.dq[0], [60.0, 0.0])


def test_path_outside_the_workspace_is_rejected():
    far = parametric_curve(
        lambda s: ca.vertcat(0.5 + 0.1 * ca.cos(s), 0.1 * ca.sin(s)),
        0.0,
        2 * np.pi,
        t_f=5.0,
        closed=True,
        name="far",
    )
    with pytest.raises(
        ValueError,
        match=r"'far' leaves the reachable workspace: first "
        r"unreachable point at s = 0, farthest at s = 0: X = \(0\.6, 0\) m, "
        r"\|X\| = 0.6 m, 50 mm outside",
    ):
        simulate(far)


def test_waypoint_file_path(tmp_path):
    f = tmp_path / "loop.csv"
    f.write_text("0.30,-0.20\n0.40,-0.25\n0.45,-0.10\n0.35,-0.05\n0.30,-0.20\n")
    r = simulate(f, "proportional-ratio", "pusher", t_f=3.0)
    assert r.metadata["path"] == "loop" and r.metadata["start_used"] == "path"
    assert r.path_error[0] < 1e-12 and r.status == "ok"


def test_path_indexed_reference_follows_a_slow_human():
    kw = dict(controller="proportional-ratio", human="slow-leader", t_f=30.0)
    timed = simulate("circle", reference="time", **kw)
    indexed = simulate("circle", reference="path", **kw)
    # the reference point of the path-indexed run is the nearest path point
    assert np.allclose(np.linalg.norm(indexed.X_d - [0.38, -0.20], axis=1), 0.08, atol=1e-12)
    assert indexed.metrics["rms_path_error_mm"] < timed.metrics["rms_path_error_mm"]


def test_batch_equals_single_runs():
    gains = [[1.0], [2.0], [4.0]]
    humans = ["leader", "pusher", cd.simulation.get_human("noisy-leader", seed=4)]
    batch = simulate_batch("circle", "proportional-ratio", humans, gains=gains, t_f=2.0)
    for g, h, b in zip(gains, humans, batch, strict=True):
        single = simulate("circle", "proportional-ratio", h, gains=g, t_f=2.0)
        assert np.array_equal(single.X, b.X) and b.metadata["gains"] == g
    with pytest.raises(ValueError, match="batch sizes disagree"):
        simulate_batch("circle", "proportional-ratio", humans, gains=gains[:2], t_f=0.1)


def test_save_and_load_round_trip(tmp_path):
    r = simulate(
        "ellipse", "proportional-ratio", "leader", t_f=1.0, sensors=cd.simulation.Sensors.encoder()
    )
    npz, js = r.save(tmp_path / "run")
    assert npz.name == "run.npz" and js.name == "run.json"
    meta = json.loads(js.read_text())
    assert meta["status"] == r.status and meta["metrics"]["status"] == r.status
    assert meta["metrics"]["rms_path_error_mm"] == r.metrics["rms_path_error_mm"]
    back = SimulationResult.load(tmp_path / "run.npz")
    assert back.status == r.status and back.metrics == r.metrics
    assert back.metadata["sensors"] == r.metadata["sensors"]
    for name in ("t", "q", "w_s", "speed_saturated", "energy"):
        assert np.array_equal(getattr(back, name), getattr(r, name))
    assert not list(tmp_path.glob(".*tmp"))  # atomic writes leave no temporaries
    with pytest.raises(ValueError, match="does not exist"):
        SimulationResult.load(tmp_path / "missing")


def test_structure_is_compiled_once_and_reused():
    a = simulate("circle", "proportional-ratio", t_f=0.5)
    b = simulate(
        "circle", "proportional-ratio", t_f=0.5, gains=[3.0], params=cd.CobotParams(m2=0.5)
    )
    assert a.metadata["build_time_s"] == b.metadata["build_time_s"]  # same Simulator


def test_without_a_compiler_the_vm_runs_with_a_warning(monkeypatch):
    import cobot_design.simulation._compile as comp
    from cobot_design.simulation import clear_cache

    monkeypatch.setattr(comp, "find_compiler", lambda: None)
    clear_cache()
    try:
        with pytest.warns(RuntimeWarning, match="no working C compiler"):
            r = simulate("circle", "hold-ratio", t_f=0.2)
        assert r.metadata["backend"] == "vm" and r.status == "ok"
        clear_cache()
        with pytest.raises(RuntimeError, match="no working C compiler"):
            simulate("circle", "hold-ratio", t_f=0.2, backend="compiled")
    finally:
        clear_cache()


def test_compiled_library_is_cached_on_disk(tmp_path, monkeypatch):
    from cobot_design.simulation import clear_cache

    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path))
    clear_cache()
    try:
        simulate("circle", "hold-ratio", t_f=0.1)
        libs = list(tmp_path.glob("*.so"))
        assert len(libs) == 1
        stamp = libs[0].stat().st_mtime_ns
        clear_cache()
        simulate("circle", "hold-ratio", t_f=0.1)
        assert list(tmp_path.glob("*.so")) == libs and libs[0].stat().st_mtime_ns == stamp
    finally:
        clear_cache()


def test_batch_with_one_worker_runs_in_the_calling_thread(monkeypatch):
    import sys

    S = sys.modules["cobot_design.simulation.run"]

    def no_threads(*a, **k):
        raise AssertionError("a thread pool was started")

    monkeypatch.setattr(S, "map_in_threads", no_threads)
    runs = simulate_batch("circle", "hold-ratio", ["leader", "none"], workers=1, t_f=0.2)
    assert [r.metadata["human"]["name"] for r in runs] == ["leader", "none"]
    with pytest.raises(AssertionError, match="thread pool"):
        simulate_batch("circle", "hold-ratio", ["leader", "none"], workers=2, t_f=0.2)


def test_decimated_logs_keep_full_resolution_metrics():
    full = simulate("circle", "proportional-ratio", "noisy-leader", t_f=3.0)
    dec = simulate("circle", "proportional-ratio", "noisy-leader", t_f=3.0, log_every=10)
    assert dec.metrics == full.metrics and dec.metadata["log_every"] == 10
    assert np.array_equal(dec.t, full.t[::10]) and np.array_equal(dec.X, full.X[::10])
    batch = simulate_batch(
        "circle", "proportional-ratio", ["noisy-leader"] * 3, t_f=3.0, log_every=10
    )
    for b in batch:  # the reused per-thread buffer does not leak between runs
        assert b.metrics == full.metrics and np.array_equal(b.X, dec.X)
    with pytest.raises(ValueError, match="log_every must be a positive integer"):
        simulate(t_f=0.1, log_every=0)


@pytest.mark.parametrize("backend", ["compiled", "vm"])
def test_prepared_run_vectors_and_step_reproduce_simulate(backend):
    # the public accessor the linear analysis uses: same vectors, same state, same logs
    # (compiled and VM evaluate the same operations; 1e-12 leaves room for libm)
    from cobot_design.simulation import PreparedRun, Sensors, prepare

    kw = {"t_f": 0.3, "sensors": Sensors.encoder(4096, 30.0), "backend": backend}
    prep = prepare("circle", "velocity-ratio", **kw)
    assert isinstance(prep, PreparedRun)
    r = simulate("circle", "velocity-ratio", "noisy-leader", **kw)
    z0, c, seq = prep.initial_vectors(human="noisy-leader")
    assert seq is not prep.seq_ref and np.array_equal(seq[:, :1], prep.seq_ref[:, :1])
    assert prep.initial_vectors()[2] is prep.seq_ref  # no noise: the shared inputs
    k = 150
    z = prep.advance(z0, c, seq[:k])
    np.testing.assert_allclose(z[prep.sim.z["q"]], r.q[k], rtol=0, atol=1e-12)
    _, y = prep.step_function()(z, c, seq[k])
    y = np.asarray(y).ravel()
    np.testing.assert_allclose(y[prep.sim.y["dq_meas"]], r.dq_meas[k], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(prep.advance(z, c, seq[:0]), z)


def test_joint_reference_is_shared_by_robots_with_the_same_link_lengths():
    # tuning over robots with uncertain masses/friction must not rebuild the (kinematic)
    # joint reference and its 30 s reference table for every robot
    from cobot_design.params import CobotParams
    from cobot_design.simulation import prepare

    a = prepare("circle", "velocity-ratio", params=CobotParams(m1=0.61, b2=2e-3), t_f=0.5)
    b = prepare("circle", "velocity-ratio", params=CobotParams(m1=0.71, I2=6e-3), t_f=0.5)
    c = prepare("circle", "velocity-ratio", params=CobotParams(L1=0.33), t_f=0.5)
    assert b.jp is a.jp and b.seq_ref is a.seq_ref
    assert c.jp is not a.jp and not np.array_equal(c.seq_ref, a.seq_ref)
    # the runs still use each robot's own dynamics
    rb = simulate("circle", "velocity-ratio", params=CobotParams(m1=0.71, I2=6e-3), t_f=0.5)
    assert rb.metadata["params"]["values"]["m1"] == 0.71
    assert not np.array_equal(
        rb.q, simulate("circle", "velocity-ratio", params=CobotParams(m1=0.61, b2=2e-3), t_f=0.5).q
    )


def test_compiling_never_changes_the_working_directory(tmp_path, monkeypatch):
    # os.chdir is process-wide: a thread compiling one structure must not move the
    # working directory under threads compiling others (tuning builds them in threads)
    import os

    from cobot_design.simulation._compile import compile_loop

    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path))

    def no_chdir(path):
        raise AssertionError(f"os.chdir({path!r}) called while compiling")

    monkeypatch.setattr(os, "chdir", no_chdir)
    z, c, u = ca.SX.sym("z", 2), ca.SX.sym("c"), ca.SX.sym("u")
    step = ca.Function("tiny_step", [z, c, u], [c * z + u, z])
    loop = compile_loop(step, slice(0, 2))
    assert loop is not None and list(tmp_path.glob("tiny_step_*.so"))
    z_f, y = loop(np.array([1.0, 2.0]), np.array([0.5]), np.zeros((3, 1)))
    np.testing.assert_allclose(z_f.ravel(), [0.125, 0.25])


@pytest.mark.parametrize("path", [np.array([[0.3, 0.1], [0.4, 0.1]]), [[0.3, 0.1]], 3, None])
def test_path_of_the_wrong_type_is_a_value_error_naming_it(path):
    # an array of waypoints (or any non-path) failed in pathlib with a bare TypeError
    with pytest.raises(ValueError, match=r"path must be one of \['circle', 'ellipse'\]"):
        simulate(path, "hold-ratio", t_f=0.01)


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "2"])
def test_simulate_batch_refuses_a_bad_worker_count(bad):
    """workers=0 was silently run with one thread."""
    from cobot_design.simulation import simulate_batch

    with pytest.raises(ValueError, match=r"workers must be a positive integer, got"):
        simulate_batch("circle", "velocity-ratio", n_runs=2, t_f=0.1, workers=bad)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, float("nan"), "3"])
def test_simulate_batch_refuses_a_bad_run_count(bad):
    """n_runs=-1 returned [], 2.5 ran 2 runs."""
    from cobot_design.simulation import simulate_batch

    with pytest.raises(ValueError, match=r"n_runs must be a positive integer, got"):
        simulate_batch("circle", "velocity-ratio", n_runs=bad, t_f=0.1)


@pytest.mark.parametrize(
    "kwargs, match",
    [  # were "resolve_settings() got multiple values for keyword argument 'human'" and
        # "prepare() got an unexpected keyword argument 'gain'"
        (dict(human=["leader", "pusher"]), r"^simulate_batch takes humans=, not human=$"),
        (dict(gain=[None]), r"^simulate_batch takes gains=, not gain=$"),
        (dict(zzz=1), r"^simulate_batch got an unexpected keyword argument 'zzz'; it takes"),
    ],
)
def test_simulate_batch_names_a_wrong_keyword(kwargs, match):
    with pytest.raises(TypeError, match=match):
        simulate_batch("circle", t_f=1.0, **kwargs)


def test_rollout_function_names_a_wrong_keyword():
    from cobot_design.simulation import rollout_function

    with pytest.raises(TypeError, match=r"^rollout_function takes T_s=, not Ts=$"):
        rollout_function("circle", Ts=1e-3)


def test_simulate_batch_refuses_a_huge_batch_before_building_it():
    """n_runs=10**9 raised MemoryError building per-run lists before the budget check."""
    import tracemalloc

    from cobot_design.simulation import simulate_batch

    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="COBOT_DESIGN_MAX_MEMORY|memory"):
            simulate_batch("circle", "velocity-ratio", n_runs=10**9, t_f=0.1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 200e6  # bytes: no list of 10**9 entries was made


def test_the_default_controller_does_the_task_and_a_failed_task_is_said_in_the_status():
    # the default was hold-ratio: 11 % of the circle, reported "ok"
    r = cd.simulate()
    assert r.task_completed()
    assert r.summary().splitlines()[0].endswith(": ok")
    held = cd.simulate(controller="hold-ratio", t_f=5.0)
    assert not held.task_completed()
    assert held.summary().splitlines()[0].endswith(": ok, task NOT completed")


def test_the_default_settings_are_the_prototype_the_default_gains_were_tuned_with():
    # issue 23: simulate defaulted to ideal sensing while tune and reproduce used encoders
    from cobot_design.simulation.settings import DEFAULT_PRESET, PRESETS, settings_of

    assert DEFAULT_PRESET == "prototype"
    r = cd.simulate(t_f=0.3, backend="vm")
    assert settings_of(r).sensing == PRESETS["prototype"].sensing
    assert r.metadata["sensors"]["counts_per_rev"] == 16384
    assert r.metrics == cd.simulate(t_f=0.3, backend="vm", settings="prototype").metrics
    ideal = cd.simulate(t_f=0.3, backend="vm", settings="ideal")
    assert settings_of(ideal).sensing.counts_per_rev is None
    assert ideal.metrics["rms_path_error_mm"] != r.metrics["rms_path_error_mm"]


def test_a_generated_path_runs_as_long_as_the_tuners_scenarios():
    # the duration was the path's nominal time, with no slack for a pusher
    from cobot_design.paths.generate import DURATION_SLACK, generated_path, traversal_duration
    from cobot_design.simulation.human import HUMANS

    spec = "generated:segment:7"
    want = traversal_duration(spec, HUMANS["pusher"])
    assert want > DURATION_SLACK * 0.99 * generated_path(spec).nominal_time
    r = cd.simulate(spec, human="pusher")
    assert r.metadata["t_f"] == pytest.approx(want) and r.t[-1] == pytest.approx(want, abs=1e-3)
    assert r.task_completed()
    assert cd.simulate(spec, human="pusher", t_f=1.0).t[-1] == pytest.approx(1.0)  # given wins
    slow = [HUMANS["leader"], HUMANS["slow-leader"]]
    runs = simulate_batch(spec, humans=slow, log_every=100)
    longest = max(traversal_duration(spec, h) for h in slow)
    assert all(x.metadata["t_f"] == pytest.approx(longest) for x in runs)


def test_simulate_reuses_its_preparation_and_keeps_every_check(monkeypatch):
    """simulate() prepares a structure once per set of inputs; errors and limits stay."""
    import importlib

    from cobot_design.control.registry import CONTROLLERS, get_controller, register_controller
    from cobot_design.simulation import clear_cache
    from cobot_design.simulation.budget import MAX_MEMORY_ENV

    run_mod = importlib.import_module("cobot_design.simulation.run")
    calls = []
    real = run_mod.prepare

    def counted(*args, **kwargs):
        calls.append(kwargs["settings"].timing.t_f)
        return real(*args, **kwargs)

    monkeypatch.setattr(run_mod, "prepare", counted)
    a = simulate("circle", "hold-ratio", "leader", t_f=0.25)
    b = simulate("circle", "hold-ratio", "leader", t_f=0.25)
    assert calls == [0.25]  # prepared once
    assert a.metrics == b.metrics and a.metadata["gains"] == b.metadata["gains"]
    simulate("circle", "hold-ratio", "leader", t_f=0.3)
    assert calls == [0.25, 0.3]  # another structure
    with pytest.raises(ValueError, match="t_f"):
        simulate("circle", "hold-ratio", "leader", t_f=-1.0)
    with pytest.raises(ValueError, match="t_f"):  # bad input is never cached
        simulate("circle", "hold-ratio", "leader", t_f=-1.0)
    monkeypatch.setenv(MAX_MEMORY_ENV, "1KiB")  # the limit is checked on every call
    with pytest.raises(ValueError, match="limit of 1 KiB"):
        simulate("circle", "hold-ratio", "leader", t_f=0.25)
    monkeypatch.delenv(MAX_MEMORY_ENV)
    clear_cache()  # forgets the prepared runs with the simulators
    simulate("circle", "hold-ratio", "leader", t_f=0.25)
    assert calls == [0.25, 0.3, 0.25]
    # a name registered again is another controller
    register_controller("test-cached-name", lambda: get_controller("hold-ratio"))
    try:
        simulate("circle", "test-cached-name", "leader", t_f=0.25)
        register_controller(
            "test-cached-name", lambda: get_controller("hold-ratio"), overwrite=True
        )
        simulate("circle", "test-cached-name", "leader", t_f=0.25)
    finally:
        CONTROLLERS.pop("test-cached-name", None)
    assert calls == [0.25, 0.3, 0.25, 0.25, 0.25]


def test_repeated_runs_record_their_own_metadata_not_a_shared_one():
    # the run settings' and the human's descriptions are kept per preparation: each
    # result gets its own copy, and a change of human or logging is recorded
    simulate("circle", "hold-ratio", "leader", t_f=0.5)  # the first run makes them
    a = simulate("circle", "hold-ratio", "leader", t_f=0.5)
    a.metadata["run_settings"]["timing"]["t_f"] = 99.0
    a.metadata["run_settings"]["human"]["bias"].append(7.0)
    a.metadata["human"]["pace"] = 99.0
    b = simulate("circle", "hold-ratio", "leader", t_f=0.5)
    assert b.metadata["run_settings"]["timing"]["t_f"] == 0.5
    assert b.metadata["run_settings"]["human"]["bias"] == [0.0, 0.0]
    assert b.metadata["human"]["pace"] == 1.0
    c = simulate("circle", "hold-ratio", "leader", t_f=0.5, log_every=5)
    d = simulate("circle", "hold-ratio", get_human("leader", pace=1.2), t_f=0.5)
    assert c.metadata["run_settings"]["logging"]["log_every"] == 5
    assert d.metadata["run_settings"]["human"]["pace"] == 1.2 == d.metadata["human"]["pace"]


def test_a_repeated_call_sees_a_re_registered_human_and_changed_values(monkeypatch):
    # simulate() reuses the last call's resolved settings only for the same values
    # and the same registry entries
    from cobot_design.simulation import HUMANS, Human, register_human

    monkeypatch.setitem(HUMANS, "test-op", Human(name="test-op"))
    a = simulate("circle", "hold-ratio", "test-op", t_f=0.5)
    register_human(Human(name="test-op", pace=1.3), overwrite=True)
    b = simulate("circle", "hold-ratio", "test-op", t_f=0.5)
    assert a.metadata["human"]["pace"] == 1.0 and b.metadata["human"]["pace"] == 1.3
    c = simulate("circle", "hold-ratio", "test-op", t_f=0.5, log_every=1)
    d = simulate("circle", "hold-ratio", "test-op", t_f=0.5, log_every=2)
    assert (c.t.size, d.t.size) == (501, 251)
    assert d.metadata["run_settings"]["human"]["pace"] == 1.3


def test_a_missing_waypoint_file_is_named_as_missing(tmp_path):
    # the refusal listed what a path may be but not that the file given does not exist
    from cobot_design.simulation.run import resolve_path

    with pytest.raises(ValueError, match=r"got 'nosuch\.csv' \(no such file\)$"):
        resolve_path("nosuch.csv")
    with pytest.raises(ValueError, match=r"\(not a regular file\)$"):
        resolve_path(tmp_path)


def test_a_large_decimated_log_is_the_results_own_array_not_a_reused_buffer(monkeypatch):
    """Above ``REUSE_MAX_BYTES`` the loop logs into the result's own array (no buffer of
    another shape replaced, no copy into fresh pages): the same bits, and a later run
    does not write into an earlier result."""
    from cobot_design.simulation import run as run_module

    small = simulate("circle", t_f=2.0, log_every=10)  # through the reused buffer
    monkeypatch.setattr(run_module, "REUSE_MAX_BYTES", 0)
    first = simulate("circle", t_f=2.0, log_every=10)
    q = first.q.copy()
    second = simulate("circle", t_f=2.0, log_every=10, human="noisy-leader")
    assert np.array_equal(first.q, q) and not np.array_equal(second.q, q)
    assert not np.shares_memory(first.q, second.q)
    for name in ("q", "dq", "w_s", "q_d", "path_error", "energy"):
        assert np.array_equal(getattr(first, name), getattr(small, name)), name
    assert first.metrics == small.metrics
