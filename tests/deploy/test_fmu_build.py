"""The generic FMU packager, checked through FMPy on a small sampled model."""

from __future__ import annotations

import subprocess
import zipfile

import casadi as ca
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from cobot_design.deploy.fmu_build import build_fmu, c_array, fmu_platform
from cobot_design.deploy.fmu_model import FmuModel, FmuVariable
from cobot_design.simulation._compile import find_compiler

from ._fmi_client import Slave, moved_copy

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")

T_S = 0.01
X_START = 0.5

# x_{k+1} = x_k + g T_s u_k, y = x: a discrete integrator with a tunable gain
_CODE = r"""
void model_reset(ModelData* d) {
  memcpy(d->r, MODEL_START, sizeof d->r);
  d->x[0] = X0[0];
}
int model_outputs(ModelData* d, long k, const char** why) {
  (void)k;
  (void)why;
  d->r[VR_y] = d->x[0];
  return 0;
}
int model_sample(ModelData* d, long k, const char** why) {
  (void)k;
  d->arg[0] = d->x;
  d->arg[1] = &d->r[VR_u];
  d->arg[2] = &d->r[VR_g];
  d->res[0] = d->x_next;
  if (toy_step(d->arg, d->res, d->iw, d->w, 0) != 0) {
    *why = "toy_step failed";
    return 1;
  }
  d->x[0] = d->x_next[0];
  d->r[VR_y] = d->x[0];
  return 0;
}
"""


def _toy(k_max: int = -1) -> FmuModel:
    x, u, g = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("g")
    f = ca.Function("toy_step", [x, u, g], [x + g * T_S * u], ["x", "u", "g"], ["x_next"])
    return FmuModel(
        identifier="toy",
        description="discrete integrator",
        variables=(
            FmuVariable("u", "input", "discrete", "rate input", "rad/s", 0.0),
            FmuVariable("y", "output", "discrete", "integral", "rad", X_START),
            FmuVariable("g", "parameter", "tunable", "gain", None, 1.0),
        ),
        functions=(f,),
        n_state=1,
        constants={"X0": np.array([X_START])},
        code=_CODE,
        T_s=T_S,
        stop_time=1.0,
        k_max=k_max,
        k_max_why="a test's limit",
    )


VERSIONS = ["2.0", "3.0"]


@pytest.fixture(scope="module", params=VERSIONS)
def toy_fmu(request, tmp_path_factory):
    return build_fmu(_toy(), tmp_path_factory.mktemp("fmu") / "out", request.param)


def test_layout_and_validator(toy_fmu):
    assert validate_fmu(str(toy_fmu)) == []
    with zipfile.ZipFile(toy_fmu) as zf:
        names = set(zf.namelist())
        xml = zf.read("modelDescription.xml").decode()
    v = 3 if 'fmiVersion="3.0"' in xml else 2
    platform = fmu_platform("3.0" if v == 3 else "2.0")[0]
    assert platform == ("x86_64-linux" if v == 3 else "linux64")
    assert {
        "modelDescription.xml",
        f"binaries/{platform}/toy.so",
        f"sources/fmu_fmi{v}.c",
        "sources/model.c",
        "sources/model.h",
        "sources/toy_casadi.c",
        f"sources/fmi{v}Functions.h",
    } <= names
    assert ("sources/buildDescription.xml" in names) == (v == 3)


def test_runs_in_fmpy_with_tunable_gain_and_held_input(toy_fmu):
    signal = np.array([(0.0, 2.0), (1.0, 2.0)], dtype=[("time", float), ("u", float)])
    r = simulate_fmu(
        str(toy_fmu), input=signal, start_values={"g": 3.0}, stop_time=0.1, output=["y"]
    )
    k = np.round(r["time"] / T_S)
    np.testing.assert_allclose(r["y"], X_START + 3.0 * T_S * 2.0 * k, rtol=0, atol=1e-12)


def test_loads_when_unzipped_elsewhere_and_no_build_path_inside(toy_fmu, tmp_path):
    data = toy_fmu.read_bytes()
    assert b"cobot-fmu-" not in data  # the build folder's name is in no file
    fmu = moved_copy(toy_fmu, tmp_path / "elsewhere")  # the folder it was built in is gone
    s = Slave(fmu, tmp_path / "unzipped").start()
    s.set(["u"], [1.0])
    s.step(0.0, T_S)
    assert s.get(["y"]) == [X_START + T_S]
    s.close()


@pytest.fixture(params=VERSIONS)
def toy(request, tmp_path):
    return build_fmu(_toy(), tmp_path / "out", request.param)


def test_two_instances_are_independent_and_reset_restarts(toy, tmp_path):
    a = Slave(toy, tmp_path / "a", "a").start()
    b = Slave(toy, tmp_path / "b", "b").start()
    a.set(["u"], [1.0])
    b.set(["u"], [-1.0])
    for k in range(3):
        a.step(k * T_S, T_S)
        b.step(k * T_S, T_S)
    np.testing.assert_allclose(a.get(["y"]), [X_START + 3 * T_S], rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.get(["y"]), [X_START - 3 * T_S], rtol=0, atol=1e-15)
    a.fmu.reset()
    assert a.get(["y", "u", "g"]) == [X_START, 0.0, 1.0]  # start values, initial state
    if a.v3:
        a.fmu.enterInitializationMode(startTime=0.0)
    else:
        a.fmu.setupExperiment(startTime=0.0)
        a.fmu.enterInitializationMode()
    a.fmu.exitInitializationMode()
    a.step(0.0, T_S)  # time restarts at 0
    a.close()
    b.close()


def test_get_and_set_every_variable(toy, tmp_path):
    s = Slave(toy, tmp_path / "s").start()
    assert s.get(["u", "y", "g"]) == [0.0, X_START, 1.0]
    s.set(["u", "g"], [0.25, 4.0])
    assert s.get(["u", "g"]) == [0.25, 4.0]
    with pytest.raises(FMICallException):
        s.set(["y"], [1.0])  # an output
    assert "y (value reference 1) is an output" in s.log[-1][1]
    s.close()


def test_bad_value_reference_is_an_error_with_a_message(toy, tmp_path):
    s = Slave(toy, tmp_path / "s").start()
    get, put = (s.fmu.getFloat64, s.fmu.setFloat64) if s.v3 else (s.fmu.getReal, s.fmu.setReal)
    for call in (lambda: get([7]), lambda: put([3], [0.0])):
        n = len(s.log)
        with pytest.raises(FMICallException, match="status 3"):
            call()
        assert len(s.log) == n + 1 and s.log[-1][0] == 3  # fmi2Error, logged
        assert "variable has value reference" in s.log[-1][1]
    assert s.get(["y"]) == [X_START]  # the instance still works
    s.close()


def test_steps_must_be_whole_samples_at_the_fmus_time(toy, tmp_path):
    s = Slave(toy, tmp_path / "s").start()
    s.set(["u"], [1.0])
    with pytest.raises(FMICallException):
        s.step(0.0, 0.5 * T_S)
    assert "not a whole number of sample periods" in s.log[-1][1]
    with pytest.raises(FMICallException):
        s.step(T_S, T_S)
    assert "is not the FMU's time" in s.log[-1][1]
    s.step(0.0, 3 * T_S)  # three samples under the held input
    np.testing.assert_allclose(s.get(["y"]), [X_START + 3 * T_S], rtol=0, atol=1e-15)
    s.step(3 * T_S, T_S)
    s.close()


def test_state_get_set_and_serialise(toy, tmp_path):
    s = Slave(toy, tmp_path / "s").start()
    s.set(["u"], [1.0])
    f = s.fmu
    get, put, save, load = (
        (f.getFMUState, f.setFMUState, f.serializeFMUState, f.deserializeFMUState)
        if s.v3
        else (f.getFMUstate, f.setFMUstate, f.serializeFMUstate, f.deSerializeFMUstate)
    )
    state = get()
    s.step(0.0, 2 * T_S)
    y2 = s.get(["y"])
    put(load(save(state)))
    assert s.get(["y"]) == [X_START]
    s.step(0.0, 2 * T_S)  # the same steps again from the restored state
    assert s.get(["y"]) == y2
    s.close()


def test_limit_on_samples(tmp_path):
    fmu = build_fmu(_toy(k_max=2), tmp_path / "out")
    s = Slave(fmu, tmp_path / "s").start()
    s.step(0.0, 2 * T_S)
    with pytest.raises(FMICallException):
        s.step(2 * T_S, T_S)
    assert "a test's limit" in s.log[-1][1]
    s.close()


def test_the_shipped_sources_build_the_binary(toy, tmp_path):
    with zipfile.ZipFile(toy) as zf:
        zf.extractall(tmp_path)
    src = sorted(p.name for p in (tmp_path / "sources").glob("*.c"))
    cmd = [find_compiler(), "-std=c99", "-Wall", "-Wextra", "-pedantic", "-fPIC", "-shared"]
    out = subprocess.run(
        [*cmd, *src, "-o", "rebuilt.so", "-lm"],
        cwd=tmp_path / "sources",
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    assert "warning" not in out.stderr.replace("-Wno", ""), out.stderr


def test_duplicate_names_are_refused(tmp_path):
    bad = _toy()
    with pytest.raises(ValueError, match="unique"):
        build_fmu(
            FmuModel(**{**bad.__dict__, "variables": bad.variables + bad.variables[:1]}),
            tmp_path,
        )
    with pytest.raises(ValueError, match="fmi_version"):
        build_fmu(bad, tmp_path, "1.0")  # type: ignore[arg-type]
    assert c_array([]) == "{0}" and float(c_array([0.1]).strip("{} \n")) == 0.1
