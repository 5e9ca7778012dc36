"""ctypes access to C exported with the CasADi calling convention (shared by the tests).

The C code is compiled with the system compiler (``cc -std=c99 -pedantic -Wall -Wextra -Werror
-O2 -shared -fPIC``) and called through ctypes, i.e. through the raw C ABI, without
CasADi.
"""

import ctypes
import shutil
import subprocess

import numpy as np
import pytest

CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler: `cc` is not on PATH")
CFLAGS = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2"]

_INT_TYPES = {"long long int": ctypes.c_longlong, "int": ctypes.c_int}


class CLib:
    """ctypes access to functions exported with the CasADi calling convention."""

    def __init__(self, path, export, int_type="long long int", real=ctypes.c_double):
        self.lib = ctypes.CDLL(str(path))
        self.int = _INT_TYPES[int_type]
        self.real = real
        self.dtype = np.float64 if real is ctypes.c_double else np.float32
        self.info = {f.name: f for f in export.functions}

    def work(self, name):
        fn = getattr(self.lib, f"{name}_work")
        sizes = [self.int() for _ in range(4)]
        assert fn(*[ctypes.byref(s) for s in sizes]) == 0
        return tuple(s.value for s in sizes)

    def __call__(self, name, *inputs):
        info = self.info[name]
        preal = ctypes.POINTER(self.real)
        ins = [np.ascontiguousarray(x, dtype=self.dtype).ravel(order="F") for x in inputs]
        outs = [np.zeros(r * c, dtype=self.dtype) for _, r, c in info.outputs]
        arg = (preal * max(1, info.sz_arg))()
        res = (preal * max(1, info.sz_res))()
        for i, x in enumerate(ins):
            arg[i] = x.ctypes.data_as(preal)
        for j, y in enumerate(outs):
            res[j] = y.ctypes.data_as(preal)
        iw = (self.int * max(1, info.sz_iw))()
        w = (self.real * max(1, info.sz_w))()
        assert getattr(self.lib, name)(arg, res, iw, w, 0) == 0
        return outs


def _compile(out, tmp, extra=()):
    so = tmp / f"lib{out.name}.so"
    cmd = [CC, *CFLAGS, *extra, "-shared", "-fPIC", "-o", str(so), str(out.source), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return so
