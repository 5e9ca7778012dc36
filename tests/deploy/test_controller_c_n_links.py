"""Exported controllers of a three-link chain, compiled, vs the Python controllers.

Same criterion as tests/deploy/test_controller_c.py: ``|c - b| <= 1e-12 max(1, |b|)``.
Skipped without a C compiler.
"""

import ctypes
import subprocess

import numpy as np
import pytest

from cobot_design import numeric_model
from cobot_design.control.registry import get_controller
from cobot_design.deploy import export_controller_c
from cobot_design.params import example_chain
from tests.codegen._clib import CC, CFLAGS, CLib, _compile, needs_cc
from tests.control.test_controllers_n_links import chain_states

RTOL = 1e-12


@pytest.fixture(scope="module")
def model3():
    return numeric_model(example_chain(3))


def _c_eval(lib, name, states, gains, gains_as_input, n_out):
    """``NAME_controller`` per state through the C ABI, ``n_out`` motor commands."""
    keys = ["q", "dq", "w_s", "q_d", "dq_d", "X_d", "dX_d", "t"]
    cols = [states[k] for k in keys] + ([gains] if gains_as_input else [])
    cols.append(np.zeros((states["q"].shape[0], 0)))
    bufs = [np.zeros(max(1, c.shape[1])) for c in cols]
    out = np.zeros(n_out)
    fname = f"{name}_controller"
    info = lib.info[fname]
    preal = ctypes.POINTER(ctypes.c_double)
    arg = (preal * max(1, info.sz_arg))(*[b.ctypes.data_as(preal) for b in bufs])
    res = (preal * max(1, info.sz_res))(out.ctypes.data_as(preal))
    iw = (lib.int * max(1, info.sz_iw))()
    w = (ctypes.c_double * max(1, info.sz_w))()
    fn = getattr(lib.lib, fname)
    rows = np.empty((states["q"].shape[0], n_out))
    for i in range(rows.shape[0]):
        for b, c in zip(bufs, cols, strict=True):
            b[: c.shape[1]] = c[i]
        assert fn(arg, res, iw, w, 0) == 0
        rows[i] = out
    return rows


@needs_cc
@pytest.mark.parametrize(
    ("name", "gains_as_input"),
    [("velocity-ratio", False), ("cartesian", True), ("cartesian-dls", False)],
)
def test_c_controller_of_three_links_matches_python(model3, tmp_path, name, gains_as_input):
    ctrl = get_controller(name, n_links=3)
    out = export_controller_c(
        name,
        tmp_path / "out",
        model=model3,
        gains_as_input=gains_as_input,
        sensors=None,
        example=False,
    )
    assert out.functions[0].inputs[0] == ("q", 3, 1)
    assert out.functions[0].outputs[0] == ("w_s_cmd", 2, 1)  # one command per gear
    lib = CLib(_compile(out, tmp_path), out)
    states = chain_states(model3, 1000, seed=5)
    rng = np.random.default_rng(1)
    gains = ctrl.gains * (
        rng.uniform(0.5, 2.0, (1000, ctrl.gains.size))
        if gains_as_input
        else np.ones((1000, ctrl.gains.size))
    )
    f = ctrl.function(model3).map(1000)
    args = {k: v.T for k, v in states.items()}
    want = np.array(f(**args, gains=gains.T, memory=np.zeros((0, 1000)))["w_s_cmd"]).T
    got = _c_eval(lib, out.name, states, gains, gains_as_input, 2)
    assert np.all(np.isfinite(got)) and np.all(np.isfinite(want))
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert err.max() <= RTOL, f"max scaled error {err.max():.3g}"


@needs_cc
def test_example_board_loop_of_three_links_builds_and_runs(model3, tmp_path):
    out = export_controller_c("velocity-ratio", tmp_path / "src", model=model3)
    build = subprocess.run(
        ["make", f"CC={CC}", f"CFLAGS={' '.join(CFLAGS)}", "example"],
        cwd=tmp_path / "src",
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    run = subprocess.run(
        ["./example"], cwd=tmp_path / "src", capture_output=True, text=True, check=True
    )
    got = np.array([[float(x) for x in line.split()] for line in run.stdout.splitlines()])
    # each line: sample, dq_hat (3), w_s_cmd (2); replay the loop in CasADi
    f = out.casadi_functions
    ex = out.example
    q_all = float(ex["resolution"]) * ex["counts"].astype(float)
    state = np.array(f["velocity_ratio_estimator_init"](q_all[0], ex["dq0"])).ravel()
    A, S = model3.gear_matrix()
    w_s = np.linalg.solve(S, A @ ex["dq0"])
    rows = []
    for k in range(len(ex["t"])):
        dq, state = (np.array(v).ravel() for v in f["velocity_ratio_estimator"](q_all[k], state))
        w_cmd, _ = (
            np.array(v).ravel()
            for v in f["velocity_ratio_controller"](
                q_all[k],
                dq,
                w_s,
                ex["q_d"][k],
                ex["dq_d"][k],
                ex["X_d"][k],
                ex["dX_d"][k],
                ex["t"][k],
                np.zeros(0),
            )
        )
        w_s = np.clip(w_cmd, -float(ex["w_max"]), float(ex["w_max"]))
        rows.append(np.r_[k, dq, w_cmd])
    want = np.array(rows)
    assert got.shape == want.shape == (20, 6)
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert err.max() <= RTOL and np.ptp(got[:, 4]) > 0
