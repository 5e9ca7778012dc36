"""The plant and controller FMUs, co-simulated in FMPy, against ``simulate``."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cobot_design import simulate
from cobot_design.deploy.fmu import export_controller_fmu, export_plant_fmu
from cobot_design.params import example_chain
from cobot_design.simulation._compile import find_compiler
from cobot_design.simulation.run import resolve_path, resolve_settings

from ._fmi_client import Slave, co_simulate

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")

#: The issue's target for the pair against the simulator, rad.
TOL = 1e-6

CASES = {
    # simulate's defaults: the paper's robot, the recommended controller, the leader,
    # ideal sensing (true velocities into the controller), the time-indexed reference
    "circle-defaults": dict(
        path="circle",
        controller="velocity-ratio-no-omega-startup",
        human="leader",
        settings="ideal",
        reference="time",
        links=2,
    ),
    # the paper's gains of the velocity-ratio law, time-indexed, with encoders
    "ellipse-leader-prototype-time": dict(
        path="ellipse",
        controller="velocity-ratio",
        human="leader",
        settings="prototype",
        reference="time",
        links=2,
    ),
    # encoders, filtered differences, a pushing human with seeded force noise
    "ellipse-noisy-pusher-prototype": dict(
        path="ellipse",
        controller="velocity-ratio",
        human="noisy-pusher",
        settings="prototype",
        links=2,
    ),
    # a 3-link chain (two gears) on a generated path
    "chain3-ellipse-leader-prototype": dict(
        path="ellipse", controller="cartesian", human="leader", settings="prototype", links=3
    ),
}


def _kw(case: dict, t_f: float = 3.0) -> dict:
    return dict(
        settings=case["settings"],
        reference=case.get("reference", "path"),
        t_f=t_f,
        params=example_chain(3) if case["links"] == 3 else None,
    )


@pytest.fixture(scope="module", params=list(CASES))
def pair(request, tmp_path_factory):
    case = CASES[request.param]
    out = tmp_path_factory.mktemp(request.param)
    plant = export_plant_fmu(out, case["path"], case["human"], **_kw(case))
    ctrl = export_controller_fmu(out, case["controller"], path=case["path"], **_kw(case))
    return case, plant, ctrl, out


def test_validator_finds_no_problem(pair):
    _, plant, ctrl, _ = pair
    assert validate_fmu(str(plant.path)) == []
    assert validate_fmu(str(ctrl.path)) == []


@pytest.mark.parametrize("order", ["gauss-seidel", "feedthrough"])
def test_pair_reproduces_simulate(pair, order):
    case, plant, ctrl, out = pair
    r = simulate(case["path"], case["controller"], case["human"], **_kw(case))
    assert r.status == "ok"
    n = r.t.size
    p, c = Slave(plant.path, out / f"p-{order}"), Slave(ctrl.path, out / f"c-{order}")
    y = co_simulate(p, c, n, order=order)
    N = r.q.shape[1]
    q = np.column_stack([y[f"q_{i + 1}"] for i in range(N)])
    q_meas = np.column_stack([y[f"q_meas_{i + 1}"] for i in range(N)])
    X = np.column_stack([y["X"], y["Y"]])
    assert np.ptp(r.q, axis=0).max() > 0.05  # the arm moved
    err = np.abs(q - r.q).max()
    assert err <= TOL, f"max |q_FMU - q_simulate| = {err:.3g} rad"
    assert np.abs(q_meas - r.q_meas).max() <= TOL
    assert np.abs(X - r.X).max() <= TOL


def test_tunable_gains_are_the_controllers(pair):
    case, plant, ctrl, out = pair
    if case["controller"] != "velocity-ratio":
        pytest.skip("one controller is enough")
    gains = {"K11": 3.0, "K22": 1.5}
    kw = _kw(case, t_f=1.0)
    r = simulate(case["path"], case["controller"], case["human"], gains=gains, **kw)
    r0 = simulate(case["path"], case["controller"], case["human"], **kw)
    y = co_simulate(Slave(plant.path, out / "pg"), Slave(ctrl.path, out / "cg"), r.t.size, gains)
    q = np.column_stack([y["q_1"], y["q_2"]])
    assert np.abs(r.q - r0.q).max() > 100 * TOL  # the gains matter
    assert np.abs(q - r.q).max() <= TOL


def test_plant_defaults_are_simulates(tmp_path):
    plant = export_plant_fmu(tmp_path)
    r = simulate(t_f=0.01)
    assert plant.identifier == "cobot_plant" and plant.path == tmp_path / "cobot_plant.fmu"
    assert plant.inputs == ("w_s_cmd",)
    assert plant.outputs == ("q_meas_1", "q_meas_2", "q_1", "q_2", "dq_1", "dq_2", "X", "Y")
    s = Slave(plant.path, tmp_path / "p")
    assert s.h == r.metadata["T_s"] == plant.T_s
    # simulate's default duration: the path's traversal time
    assert float(s.md.defaultExperiment.stopTime) == resolve_path("circle").t_f == plant.stop_time
    s.start()
    np.testing.assert_array_equal(s.get(["q_1", "q_2"]), r.q[0])
    np.testing.assert_array_equal(s.get(["X", "Y"]), r.X[0])
    s.close()


def test_noise_is_tabulated_for_the_run_only(tmp_path):
    plant = export_plant_fmu(tmp_path, "circle", "noisy-leader", t_f=0.005)
    s = Slave(plant.path, tmp_path / "p").start()
    s.fmu.doStep(0.0, 0.006)  # samples 0..5: the run's 6 samples
    with pytest.raises(FMICallException):
        s.fmu.doStep(0.006, 0.001)
    assert "force noise, tabulated for the run's t_f = 0.005 s" in s.log[-1][1]
    s.close()


@pytest.mark.parametrize("path", ["ellipse", "waypoints"])
def test_plant_replays_a_time_indexed_run_in_fmpys_simulate_fmu(path, tmp_path):
    import fmpy
    from fmpy import simulate_fmu

    if tuple(int(v) for v in fmpy.__version__.split(".")[:3]) < (0, 3, 32):
        # measured with fmpy 0.3.22 (the oldest-versions CI stage): its simulate_fmu
        # applies the input table otherwise than as held samples, 0.12-0.38 rad off after
        # 2 s; the pair stepped by hand (the tests above) matches there too
        pytest.skip(f"simulate_fmu's input handling of fmpy {fmpy.__version__} < 0.3.32")

    if path == "waypoints":  # a waypoint spline (its cells are constants of the plant)
        path = tmp_path / "wp.csv"
        path.write_text("0.45,0.04\n0.50,0.10\n0.42,0.16\n0.36,0.10\n0.40,0.05\n")
    kw = dict(settings="prototype", t_f=2.0)  # the paper's time-indexed reference
    r = simulate(path, "velocity-ratio", "leader", **kw)
    plant = export_plant_fmu(tmp_path / "fmu", path, "leader", **kw)
    signal = np.zeros(r.t.size, dtype=[("time", float), ("w_s_cmd", float)])
    signal["time"], signal["w_s_cmd"] = r.t, r.w_s_applied[:, 0]  # the simulator's command
    y = simulate_fmu(
        str(plant.path),
        input=signal,
        output=["q_1", "q_2", "q_meas_1", "q_meas_2"],
        stop_time=r.t[-1],
        output_interval=plant.T_s,
    )
    np.testing.assert_array_equal(y["time"], r.t)
    assert np.ptp(r.q, axis=0).max() > 0.05
    assert np.abs(np.column_stack([y["q_1"], y["q_2"]]) - r.q).max() <= TOL
    assert np.abs(np.column_stack([y["q_meas_1"], y["q_meas_2"]]) - r.q_meas).max() <= TOL


def test_fmi3_pair_reproduces_simulate(tmp_path):
    case = CASES["ellipse-noisy-pusher-prototype"]
    kw = _kw(case, t_f=2.0)
    plant = export_plant_fmu(tmp_path, case["path"], case["human"], fmi_version="3.0", **kw)
    ctrl = export_controller_fmu(
        tmp_path, case["controller"], path=case["path"], fmi_version="3.0", **kw
    )
    assert validate_fmu(str(plant.path)) == [] and validate_fmu(str(ctrl.path)) == []
    r = simulate(case["path"], case["controller"], case["human"], **kw)
    p, c = Slave(plant.path, tmp_path / "p"), Slave(ctrl.path, tmp_path / "c")
    assert p.md.fmiVersion == c.md.fmiVersion == "3.0"
    y = co_simulate(p, c, r.t.size)
    assert np.abs(np.column_stack([y["q_1"], y["q_2"]]) - r.q).max() <= TOL


def test_initial_pose_and_velocity_reach_both_fmus(tmp_path):
    kw = dict(
        settings="prototype", reference="path", t_f=1.0, q0=[-0.40, -5.02], dq0=[0.01, -0.02]
    )
    plant = export_plant_fmu(tmp_path, "circle", "leader", **kw)
    ctrl = export_controller_fmu(tmp_path, "velocity-ratio", path="circle", **kw)
    r = simulate("circle", "velocity-ratio", "leader", **kw)
    y = co_simulate(Slave(plant.path, tmp_path / "p"), Slave(ctrl.path, tmp_path / "c"), r.t.size)
    q = np.column_stack([y["q_1"], y["q_2"]])
    np.testing.assert_array_equal(q[0], [-0.40, -5.02])
    assert np.abs(q - r.q).max() <= TOL


def test_both_fmus_stop_at_the_runs_duration_for_the_same_human(tmp_path, monkeypatch):
    # a generated path's default duration is the time the human needs: the plant got the
    # pusher's (13.588 s here), the controller, which took no human, the leader's (13.516)
    import cobot_design.deploy.fmu as fmu
    from cobot_design.simulation.run import prepare

    built = []
    monkeypatch.setattr(fmu, "build_fmu", lambda model, out, v: built.append(model) or out)
    path = "generated:arc:3"
    plant = export_plant_fmu(tmp_path, path, "pusher")
    ctrl = export_controller_fmu(tmp_path, path=path, human="pusher")
    leader = export_controller_fmu(tmp_path, path=path)
    t_f = prepare(path, settings=resolve_settings(None, human="pusher")).settings["t_f"]
    assert plant.stop_time == ctrl.stop_time == t_f == built[1].stop_time
    assert abs(leader.stop_time - t_f) > 0.05  # the leader's duration is another


def test_an_out_dir_that_is_a_file_is_refused_in_one_line(tmp_path):
    # it was a FileExistsError ([Errno 17]) from the final write, after the build
    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(ValueError, match=r"^out_dir '.*afile' is a file, not a folder$"):
        export_plant_fmu(afile, t_f=0.2)
    assert afile.read_text() == "x"
