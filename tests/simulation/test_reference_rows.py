"""The time-indexed reference written into rows: ``time_indexed``'s bits, compiled or not."""

import subprocess
import warnings
from importlib import resources

import casadi as ca
import numpy as np
import pytest

from cobot_design.codegen import _sx_numpy
from cobot_design.paths.curves import from_experiment, parametric_curve
from cobot_design.paths.reference import joint_path
from cobot_design.simulation import _reference_rows as rr
from tests.codegen._clib import CC, CFLAGS, needs_cc
from tests.paths.test_reference import REFERENCES, _polar


def _touching_ring():
    # closed, |P| = 0.55 m (the outer boundary) at s = pi only: the branch flips there
    return parametric_curve(
        lambda s: _polar(0.5 - 0.05 * ca.cos(s), s), 0.0, 2 * np.pi, closed=True, name="ring"
    )


ROWS_REFERENCES = {
    **REFERENCES,
    "circle-elbow-down": joint_path(from_experiment("circle"), elbow=-1),
    "ring-flip": joint_path(_touching_ring()),
    "ring-keep": joint_path(_touching_ring(), through_boundary="keep"),
}
#: Where the compiled kernel must run (closed, two links, away from boundary touches in
#: at least one block); the others are ``time_indexed`` copied.
KERNEL_CASES = {"circle", "circle-elbow-down", "spline-closed", "ring-flip", "ring-keep"}


@pytest.fixture
def fresh_kernel(monkeypatch):
    """The module's kernel state and the registered sincos, restored afterwards."""
    monkeypatch.setattr(rr, "_STATE", {"kernel": None, "tried": False, "checked": False})
    monkeypatch.setattr(_sx_numpy, "_SINCOS_FN", [_sx_numpy._SINCOS_FN[0]])
    copies = []
    original = rr._copy_time_indexed

    def counted(jp, *args, **kwargs):
        copies.append(jp)
        return original(jp, *args, **kwargs)

    monkeypatch.setattr(rr, "_copy_time_indexed", counted)
    return copies


def _rows(jp, t, pace, width, cols):
    out = np.full((t.size, width), np.nan)
    rr.time_indexed_rows(jp, t, out, cols, pace)
    return out


@pytest.mark.parametrize("use_kernel", [True, False])
@pytest.mark.parametrize("name", list(ROWS_REFERENCES))
@pytest.mark.parametrize("pace", [1.0, 0.37])
def test_rows_are_time_indexeds_bits(name, pace, use_kernel, fresh_kernel, monkeypatch):
    """The rows hold exactly the bits of ``time_indexed`` (signed zeros included), in
    blocks with and without points next to a boundary touch and late in a long run,
    compiled or not; the other columns are untouched."""
    monkeypatch.setattr(rr, "USE_KERNEL", use_kernel)
    jp = ROWS_REFERENCES[name]
    if name == "ring-flip":
        assert jp.boundary_s.size == 1
    cols = {"X_d": 1, "dX_d": 3, "q_d": 5, "dq_d": 5 + jp.q_grid.shape[1]}
    width = 5 + 2 * jp.q_grid.shape[1] + 1
    blocks = (np.arange(0.0, 3 * jp.curve.t_f, 1e-3), 2999.0 + np.arange(8192) * 1e-3)
    for t in blocks:
        want = jp.time_indexed(t, pace)
        out = _rows(jp, t, pace, width, cols)
        for key, c in cols.items():
            got = out[:, c : c + want[key].shape[1]]
            assert np.array_equal(got.view(np.int64), want[key].view(np.int64)), key
        assert np.isnan(out[:, 0]).all() and np.isnan(out[:, -1]).all()  # others untouched
    rr.time_indexed_rows(jp, np.zeros(0), np.zeros((0, width)), cols, pace)  # no rows: none
    if use_kernel and rr._kernel() is not None:
        # copied: blocks the kernel does not take, the empty one, and the first check
        if name in KERNEL_CASES:
            assert len(fresh_kernel) < 3, len(fresh_kernel)


@needs_cc
def test_the_kernel_runs_and_registers_sincos(fresh_kernel):
    jp = ROWS_REFERENCES["circle"]
    t = np.arange(4096) * 1e-3
    cols = {"X_d": 0, "dX_d": 2, "q_d": 4, "dq_d": 6}
    _rows(jp, t, 1.0, 8, cols)
    k = rr._STATE["kernel"]
    assert k is not None and rr._STATE["checked"]
    assert len(fresh_kernel) == 1  # the check's reference, once per process
    _rows(jp, t + 7.0, 1.0, 8, cols)
    assert len(fresh_kernel) == 1
    registered = _sx_numpy._SINCOS_FN[0]
    assert (registered is not None) == rr._sincos_is_numpys(k)
    if registered is not None:
        assert registered.__self__ is k


@needs_cc
def test_a_kernel_with_other_bits_is_dropped_for_numpys(fresh_kernel, monkeypatch):
    """A kernel whose rows differ from numpy's in one bit is caught by the first block's
    check: numpy's rows are written instead, with a warning, and for the rest of the
    process the kernel and its sincos are not used."""
    k = rr._kernel()
    assert k is not None
    real_post = k.post

    class OneUlpOff:
        def __init__(self):
            self.pre, self.sincos = k.pre, k.sincos

        def post(self, *args):
            real_post(*args)
            out = np.ctypeslib.as_array(
                (np.ctypeslib.ctypes.c_double * (args[0] * args[22])).from_address(args[21])
            )
            out[args[23]] = np.nextafter(out[args[23]], np.inf)  # X_d of the first row

    monkeypatch.setitem(rr._STATE, "kernel", OneUlpOff())
    jp = ROWS_REFERENCES["circle"]
    t = np.arange(2048) * 1e-3
    cols = {"X_d": 0, "dX_d": 2, "q_d": 4, "dq_d": 6}
    with pytest.warns(RuntimeWarning, match="differs from numpy's in the last bits"):
        out = _rows(jp, t, 1.0, 8, cols)
    want = jp.time_indexed(t)
    assert np.array_equal(out[:, 0:2], want["X_d"])
    assert rr._STATE["kernel"] is None and _sx_numpy._SINCOS_FN[0] is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = _rows(jp, t, 1.0, 8, cols)
    assert np.array_equal(again, out)


def test_a_sincos_with_other_bits_is_refused():
    class Off:
        def sincos(self, x, s, c):
            np.sin(x, out=s)
            np.cos(x, out=c)
            c[x.size // 2] = np.nextafter(c[x.size // 2], 0.0)

    assert not rr._sincos_is_numpys(Off())


@needs_cc
def test_the_kernel_source_is_strict_c99(tmp_path):
    src = resources.files("cobot_design.simulation").joinpath("templates/reference_rows.c.in")
    c_file = tmp_path / "reference_rows.c"
    c_file.write_bytes(src.read_bytes())
    cmd = [CC, *CFLAGS, "-ffp-contract=off", "-shared", "-fPIC", str(c_file), "-o"]
    proc = subprocess.run([*cmd, str(tmp_path / "k.so"), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
