"""compile_loop on a tiny step: no change of directory, threads, the cache key."""

import os
import threading
import time

import casadi as ca
import numpy as np
import pytest

from cobot_design.simulation import _compile
from cobot_design.simulation._compile import cache_key, compile_loop
from tests.codegen._clib import needs_cc

pytestmark = needs_cc


def tiny_step(k: float = 2.0, name: str = "tiny_step") -> ca.Function:
    """(z, c, seq) -> (z + c seq, [z; k z]): the compiled-loop signature, a few SX ops."""
    z, c, s = ca.SX.sym("z", 2), ca.SX.sym("c", 1), ca.SX.sym("s", 1)
    return ca.Function(name, [z, c, s], [z + c * s, ca.vertcat(z, k * z)])


def _check(loop, k: float = 2.0):
    z_f, y = loop(np.array([1.0, -1.0]), np.array([0.5]), np.ones((4, 1)))
    assert np.allclose(z_f, [[3.0, 1.0]])
    z = np.array([1.0, -1.0]) + 0.5 * np.arange(4)[:, None]
    assert np.allclose(y, np.hstack([z, k * z]))


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path / "cache"))


def test_compile_never_changes_the_working_directory(monkeypatch, tmp_path):
    def no_chdir(path):
        raise AssertionError(f"os.chdir({path!r}) called: process-wide, unsafe beside threads")

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(os, "chdir", no_chdir)
    loop = compile_loop(tiny_step(), slice(2, 4))
    assert os.getcwd() == str(tmp_path)
    _check(loop)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]  # no stray C files


def test_threads_compile_different_structures_at_once(tmp_path, monkeypatch):
    real_chdir = os.chdir

    def slow_chdir(path):  # widens the window in which another thread sees a wrong cwd
        real_chdir(path)
        time.sleep(0.05)

    monkeypatch.setattr(os, "chdir", slow_chdir)
    steps = [tiny_step(k, f"tiny_step_{i}") for i, k in enumerate((2.0, 3.0, 4.0, 5.0))]
    cwd = os.getcwd()
    out, errors = {}, []
    seen_cwd = set()
    stop = threading.Event()

    def watch():  # the cwd seen by another thread during the builds
        while not stop.is_set():
            seen_cwd.add(os.getcwd())

    def build(i):
        try:
            out[i] = compile_loop(steps[i], slice(2, 4))
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    watcher = threading.Thread(target=watch)
    watcher.start()
    threads = [threading.Thread(target=build, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    stop.set()
    watcher.join()
    assert not errors and seen_cwd == {cwd}
    for i, k in enumerate((2.0, 3.0, 4.0, 5.0)):
        _check(out[i], k)
    assert len(list((tmp_path / "cache").glob("*.so"))) == 4


def test_the_key_covers_source_command_and_casadi_version(monkeypatch):
    src = b"int x;"
    base = cache_key(src, ["cc", "-O2"])
    assert len(base) == 20 and base == cache_key(src, ["cc", "-O2"])
    assert cache_key(b"int y;", ["cc", "-O2"]) != base
    assert cache_key(src, ["cc", "-O3"]) != base
    assert cache_key(src, ["clang", "-O2"]) != base
    monkeypatch.setattr(ca, "__version__", "0.0.0")
    assert cache_key(src, ["cc", "-O2"]) != base


def test_the_library_name_carries_the_key(tmp_path):
    loop = compile_loop(tiny_step(), slice(2, 4))
    src = _compile._source(tiny_step(), slice(2, 4)).encode()
    key = cache_key(src, [_compile.find_compiler(), *_compile.cflags()])
    assert loop.library == tmp_path / "cache" / f"tiny_step_{key}.so"


def test_a_failing_compiler_warns_and_returns_none(tmp_path, monkeypatch):
    cc = tmp_path / "badcc"
    cc.write_text("#!/bin/sh\necho 'badcc: error: no such thing' >&2\nexit 3\n")
    cc.chmod(0o700)
    monkeypatch.setenv("CC", str(cc))
    with pytest.warns(RuntimeWarning, match=r"failed \(exit 3\): badcc: error: no such thing"):
        assert compile_loop(tiny_step(), slice(2, 4)) is None
    assert [p.suffix for p in (tmp_path / "cache").iterdir()] == [".lock"]  # no tmp* left


def _minmax_step(name: str) -> ca.Function:
    z, c, s = ca.SX.sym("z", 2), ca.SX.sym("c", 2), ca.SX.sym("s", 1)
    out = ca.vertcat(ca.fmax(z[0], c[0]), ca.fmin(z[1], c[1]), ca.fabs(z[0]) + z[1] ** 2)
    return ca.Function(name, [z, c, s], [z, out])


def test_helpers_are_local_and_keep_c99_fmax_fmin_semantics(tmp_path):
    # the helpers are not exported (so they are inlined, not called through the PLT) ...
    loop = compile_loop(_minmax_step("minmax_step"), slice(0, 2))
    import ctypes

    lib = ctypes.CDLL(str(loop.library))
    assert hasattr(lib, "minmax_step_run")
    for helper in ("sq", "fmax", "fmin", "fabs"):
        assert not hasattr(lib, f"minmax_step_{helper}"), helper
    # ... and fmax/fmin still return the other argument when one is NaN (C99, numpy's fmax)
    nan = np.nan
    for z, c in (
        ([1.0, 2.0], [3.0, -4.0]),
        ([nan, 2.0], [3.0, nan]),
        ([1.0, nan], [nan, 5.0]),
        ([nan, nan], [nan, nan]),
        ([-0.0, 0.0], [0.0, -0.0]),
    ):
        y = np.empty((1, 3))
        loop.run(np.array(z), np.array(c), np.zeros((1, 1)), y, 1, np.inf)
        expect = [np.fmax(z[0], c[0]), np.fmin(z[1], c[1]), abs(z[0]) + z[1] ** 2]
        np.testing.assert_array_equal(y[0], expect)


def test_inlined_helpers_give_the_same_bits_as_exported_ones(monkeypatch):
    # an open spline, encoder sensing and a motor that saturates in speed and acceleration:
    # every fmin/fmax/fabs/floor of the step is exercised
    from cobot_design.paths.curves import waypoint_spline
    from cobot_design.simulation import Motor, Sensors, prepare
    from cobot_design.simulation._run_inputs import run_inputs as _inputs

    th = np.linspace(-0.5, 2.5, 7)
    arc = waypoint_spline(
        np.c_[0.3 + 0.1 * np.cos(th), -0.1 + 0.1 * np.sin(th)], t_f=1.0, name="arc"
    )
    prep = prepare(
        arc,
        "velocity-ratio",
        sensors=Sensors.encoder(4096, 30),
        motor=Motor(speed_limit=1.0, accel_limit=50.0),
    )
    z0, c, seq, *_ = _inputs(prep, None, "pusher", None, None)
    monkeypatch.setattr(_compile, "_INLINE_HELPERS", False)
    exported = compile_loop(prep.sim.step, prep.sim.y.slices)
    monkeypatch.setattr(_compile, "_INLINE_HELPERS", True)
    inlined = compile_loop(prep.sim.step, prep.sim.y.slices)
    assert exported.library != inlined.library
    z_a, y_a = exported(z0, c, seq[: prep.n_samples])
    z_b, y_b = inlined(z0, c, seq[: prep.n_samples])
    sat = prep.sim.y["sat_speed"].start, prep.sim.y["sat_accel"].start
    assert y_a[:, sat[0]].any() and y_a[:, sat[1]].any()  # both limits were hit
    np.testing.assert_array_equal(y_a, y_b)
    np.testing.assert_array_equal(z_a, z_b)


def test_the_driver_template_fills_as_the_string_it_replaced():
    """driver.c.in filled with fixed sizes equals the text main's str.replace produced."""
    from pathlib import Path

    expected = (Path(__file__).parent / "data" / "driver_expected.c").read_text()
    text = _compile._driver_template().substitute(
        NAME="loop_ab12_run",
        STEP="loop_ab12",
        SZ_W=11,
        SZ_IW=3,
        SZ_ARG=5,
        SZ_RES=4,
        NZ=17,
        NY=23,
        NSEQ=6,
        DQ0=2,
        DQ1=4,
        RES="res[0] = zn; res[1] = yk;",  # the step in CasADi's order (no order output)
        BODY="casadi_f0",
    )
    assert text == expected


@pytest.mark.parametrize("backend", ["compiled", "vm"])
@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_a_non_finite_log_stops_the_run_at_its_sample(backend, bad):
    """The driver's finiteness test (partial sums of ``y - y``) catches inf and NaN."""
    from cobot_design.simulation import prepare

    prep = prepare("circle", "velocity-ratio", t_f=0.5, backend=backend)
    z0, c, seq = prep.initial_vectors(None, "leader")
    seq = seq.copy()
    seq[123, prep.sim.seq["noise"]] = [bad, 0.0]  # the human's force at sample 123
    run = prep.sim.run(z0, c, seq, prep.n_samples, max_joint_speed=1e3)
    assert (run.n_valid, run.diverged) == (123, "non-finite state")
    clean = prep.sim.run(z0, c, prep.seq_ref, prep.n_samples, max_joint_speed=1e3)
    assert clean.n_valid == prep.n_samples and clean.diverged is None


def _decaying_step() -> ca.Function:
    """(z, c, seq) -> (z / 2, z): a state halving at every sample, into the subnormals."""
    z, c, s = ca.SX.sym("z", 1), ca.SX.sym("c", 1), ca.SX.sym("s", 1)
    return ca.Function("decaying_step", [z, c, s], [z / 2 + 0 * c * s, z])


@pytest.mark.skipif(
    __import__("platform").machine().lower() not in ("x86_64", "amd64", "aarch64", "arm64"),
    reason="subnormals are flushed on x86-64 and AArch64 only",
)
def test_subnormals_are_flushed_inside_the_loop_only(monkeypatch):
    """A state decaying through the subnormal range reads 0 there in the compiled loop
    (each operation on a subnormal costs ~100 cycles on x86), the values above it are
    the same bits, and the caller's floating-point control is restored: numpy still
    makes subnormals after the call."""
    tiny = np.finfo(float).tiny
    step = _decaying_step()
    monkeypatch.setattr(_compile, "_FLUSH_SUBNORMALS", False)
    plain = compile_loop(step, slice(0, 0))
    monkeypatch.setattr(_compile, "_FLUSH_SUBNORMALS", True)
    flushed = compile_loop(step, slice(0, 0))
    assert plain.library != flushed.library
    z0, c, seq = np.array([1e-300]), np.array([0.0]), np.zeros((80, 1))
    _, y_plain = plain(z0, c, seq)
    _, y_flush = flushed(z0, c, seq)
    normal = np.abs(y_plain[:, 0]) >= tiny
    assert 0 < normal.sum() < 80 and (y_plain[~normal, 0] > 0).any()  # it went subnormal
    assert np.array_equal(y_flush[normal], y_plain[normal])
    assert (y_flush[~normal] == 0).all()
    assert (np.array([1e-300]) * 1e-10)[0] > 0  # FTZ is off again for the caller
