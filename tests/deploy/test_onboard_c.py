"""The exported on-board step: clean C99 (-pedantic -Wall -Wextra), no heap, true headers."""

import ctypes
import subprocess

import numpy as np
import pytest

from cobot_design.deploy import export_onboard_c, onboard_step
from cobot_design.params import example_chain
from tests.codegen._clib import CC, CFLAGS, needs_cc


@pytest.fixture(scope="module")
def step():
    return onboard_step("ellipse", "velocity-ratio", reference="path", t_f=0.3)


@needs_cc
@pytest.mark.parametrize("real_type", ["double", "float"])
def test_export_compiles_cleanly_and_has_no_heap(tmp_path, step, real_type):
    out = export_onboard_c(step, tmp_path, real_type=real_type, command="cobot-design export-c x")
    src = out.source.read_text()
    for call in ("malloc(", "calloc(", "realloc(", "free("):
        assert call not in src
    assert "#include <stdio.h>" not in src and "#include <stdlib.h>" not in src
    so = tmp_path / "libstep.so"
    cmd = [CC, *CFLAGS, "-shared", "-fPIC", "-o", str(so), str(out.source), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    head = out.header.read_text()
    assert "Path 'ellipse'" in head and "path-indexed reference" in head
    assert "the paper's robot (Table 1)" in head and "cobot-design export-c x" in head
    assert f"#define velocity_ratio_STATE_SIZE {step.state_size}" in head
    if real_type == "double":  # the C step equals the CasADi step through the raw ABI
        lib = ctypes.CDLL(str(so))
        pd = ctypes.POINTER(ctypes.c_double)
        f = lib.velocity_ratio_step
        f.argtypes = [pd, ctypes.c_double, pd, pd]
        q = np.array(step.prepared.jp.q(1.0)) + 1e-3
        x = np.array(step.state0, dtype=float)  # a copy: the C step writes it
        w = np.zeros(1)
        assert f(q.ctypes.data_as(pd), 1e-3, x.ctypes.data_as(pd), w.ctypes.data_as(pd)) == 0
        w_ref, x_ref = step.function(q, 1e-3, step.state0)
        assert abs(w[0] - float(w_ref)) <= 1e-12 * max(1.0, abs(w[0]))
        np.testing.assert_allclose(x, np.array(x_ref).ravel(), rtol=1e-12, atol=1e-15)


@needs_cc
def test_chain_time_indexed_export_names_the_chain(tmp_path):
    step = onboard_step("ellipse", "cartesian", params=example_chain(3), t_f=0.3)
    out = export_onboard_c(step, tmp_path)
    head = out.header.read_text()
    assert "3-link chain" in head and "time-indexed reference" in head
    r = subprocess.run(
        [CC, *CFLAGS, "-c", "-o", str(tmp_path / "s.o"), str(out.source)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]


@needs_cc
def test_main_c_prints_the_commands_of_the_casadi_step(tmp_path):
    """The board's loop of main.c, compiled, gives the commands of the step in CasADi."""
    step = onboard_step("ellipse", "velocity-ratio", params=example_chain(3), t_f=0.3)
    out = export_onboard_c(step, tmp_path)
    assert {f.name for f in out.files} >= {"main.c", "Makefile"}
    exe = tmp_path / "example"
    cmd = [CC, *CFLAGS, "-o", str(exe), str(tmp_path / "main.c"), str(out.source), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    got = np.array([[float(v) for v in line.split()] for line in run.stdout.splitlines()])
    want = out.example["w_s_cmd"]
    assert got.shape == (want.shape[0], 1 + want.shape[1])
    np.testing.assert_array_equal(got[:, 0], np.arange(want.shape[0]))
    assert np.max(np.abs(want)) > 0.1  # the commands are not all zero
    np.testing.assert_allclose(got[:, 1:], want, rtol=1e-12, atol=1e-12)


@needs_cc
def test_step_with_a_constants_table_of_the_callers_tunes_the_gains(tmp_path, step):
    out = export_onboard_c(step, tmp_path)
    so = tmp_path / "libstep.so"
    cmd = [CC, *CFLAGS, "-shared", "-fPIC", "-o", str(so), str(out.source), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    lib = ctypes.CDLL(str(so))
    pd = ctypes.POINTER(ctypes.c_double)
    lib.velocity_ratio_default_constants.restype = pd
    lib.velocity_ratio_step_with.argtypes = [pd, pd, ctypes.c_double, pd, pd, pd]
    head = out.header.read_text()
    off = step.gains_slice.start
    assert f"#define velocity_ratio_GAINS_OFFSET {off}" in head
    k = np.ctypeslib.as_array(lib.velocity_ratio_default_constants(), (out.n_constants,))
    np.testing.assert_array_equal(k, step.constants)
    mine = np.array(step.constants)
    mine[step.gains_slice] = [0.2, 0.3, 0.01, 0.02]
    q = np.array(step.prepared.q0) + np.array([2e-3, -1e-3])  # off the start, unsaturated
    x = np.array(step.state0, dtype=float)
    w, sig = np.zeros(1), np.zeros(step.signals.size)
    args = [a.ctypes.data_as(pd) for a in (mine, q)]
    rest = [a.ctypes.data_as(pd) for a in (x, w, sig)]
    assert lib.velocity_ratio_step_with(*args, 1e-3, *rest) == 0
    w_ref, x_ref, _ = step.core(q, 1e-3, step.state0, mine)
    w_default, _ = step.function(q, 1e-3, step.state0)
    assert abs(float(w_default)) < 50.0  # not at the speed limit
    assert abs(float(w_ref) - float(w_default)) > 1e-6  # the gains changed the command
    assert abs(w[0] - float(w_ref)) <= 1e-12 * max(1.0, abs(w[0]))
