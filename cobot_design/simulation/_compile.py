"""Compile a CasADi Function to C once, cache it on disk, and call it through ctypes.

The generated source is hashed (SHA-256 together with the compiler command); the shared
library lives in the user cache folder (``$COBOT_DESIGN_CACHE``, else
``$XDG_CACHE_HOME/cobot_design``, else ``~/.cache/cobot_design``), so each structure is
compiled once per machine. Calls go straight to the generated entry point through
``ctypes`` with preallocated numpy buffers: no CasADi conversion per call, and the GIL
is released during the call, so threads run batches in parallel.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["CompiledFunction", "compile_function", "cache_dir", "find_compiler"]

_CFLAGS = ["-O2", "-shared", "-fPIC"]


def cache_dir() -> Path:
    """Folder of the compiled-function cache (created on demand)."""
    env = os.environ.get("COBOT_DESIGN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cobot_design"


def find_compiler() -> str | None:
    """The C compiler command (``$CC``, else ``cc``, ``gcc``, ``clang``), or ``None``."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


class CompiledFunction:
    """A compiled CasADi Function with dense inputs and outputs, called via ctypes.

    Parameters
    ----------
    fn : casadi.Function
        The function that was generated (for its input and output shapes).
    library : pathlib.Path
        The shared library.
    """

    def __init__(self, fn: ca.Function, library: Path) -> None:
        self.name = fn.name()
        self.library = library
        self._lib = ctypes.CDLL(str(library))
        self._entry = getattr(self._lib, self.name)
        self._entry.restype = ctypes.c_int
        self._entry.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        work = getattr(self._lib, f"{self.name}_work")
        sz = [ctypes.c_longlong() for _ in range(4)]
        work(*[ctypes.byref(s) for s in sz])
        self._sz = [int(s.value) for s in sz]
        self.shape_in = [fn.size_in(i) for i in range(fn.n_in())]
        self.shape_out = [fn.size_out(i) for i in range(fn.n_out())]
        for i in range(fn.n_in()):
            if fn.nnz_in(i) != fn.numel_in(i):
                raise ValueError(f"input {i} of {self.name} must be dense")
        for i in range(fn.n_out()):
            if fn.nnz_out(i) != fn.numel_out(i):
                raise ValueError(f"output {i} of {self.name} must be dense")
        self._local = threading.local()

    def _buffers(self):
        loc = self._local
        if not hasattr(loc, "w"):
            loc.w = np.zeros(max(self._sz[3], 1))
            loc.iw = np.zeros(max(self._sz[2], 1), dtype=np.int64)
            loc.arg = (ctypes.c_void_p * max(self._sz[0], 1))()
            loc.res = (ctypes.c_void_p * max(self._sz[1], 1))()
        return loc

    def __call__(
        self, *inputs: np.ndarray, out: dict[int, np.ndarray] | None = None
    ) -> list[np.ndarray]:
        """Evaluate.

        Inputs are float arrays holding each input in column-major order (a C-ordered
        array of shape ``(cols, rows)``, or a vector); outputs are returned the same way,
        as C-ordered arrays of shape ``(cols, rows)`` (the transpose of CasADi's).
        ``out`` maps output indices to preallocated C-contiguous arrays to write into.
        """
        loc = self._buffers()
        keep = []
        for i, (x, shape) in enumerate(zip(inputs, self.shape_in, strict=True)):
            a = np.ascontiguousarray(x, dtype=float)
            if a.size != shape[0] * shape[1]:
                raise ValueError(f"input {i} of {self.name} needs {shape}, got {np.shape(x)}")
            keep.append(a)
            loc.arg[i] = a.ctypes.data
        outs = []
        for j, shape in enumerate(self.shape_out):
            o = out.get(j) if out else None
            if o is None:
                o = np.empty((shape[1], shape[0]))
            elif not (o.flags.c_contiguous and o.size == shape[0] * shape[1]
                      and o.dtype == np.float64):  # fmt: skip
                raise ValueError(
                    f"out[{j}] must be a C-contiguous float array of {shape[0] * shape[1]} entries"
                )
            outs.append(o)
            loc.res[j] = o.ctypes.data
        rc = self._entry(loc.arg, loc.res, loc.iw.ctypes.data, loc.w.ctypes.data, 0)
        if rc != 0:
            raise RuntimeError(f"compiled function {self.name} returned {rc}")
        return outs


def compile_function(fn: ca.Function, *, verbose: bool = False) -> CompiledFunction | None:
    """Generate C for ``fn``, compile it with the system compiler (cached), load it.

    Parameters
    ----------
    fn : casadi.Function
    verbose : bool
        Print when a compilation happens.

    Returns
    -------
    CompiledFunction or None
        ``None`` when no C compiler is available or compilation fails.
    """
    cc = find_compiler()
    if cc is None:
        return None
    name = fn.name()
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{name}.c"
        gen = ca.CodeGenerator(src.name, {"with_header": False})
        gen.add(fn)
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            gen.generate()
        finally:
            os.chdir(cwd)
        code = src.read_bytes()
    digest = hashlib.sha256(code + " ".join([cc, *_CFLAGS]).encode()).hexdigest()[:20]
    folder = cache_dir()
    lib = folder / f"{name}_{digest}.so"
    if not lib.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_bytes(code)
            out = Path(tmp) / lib.name
            if verbose:
                print(f"compiling {name} ({len(code) / 1e3:.0f} kB of C) with {cc} -O2 ...")
            proc = subprocess.run([cc, *_CFLAGS, str(src), "-o", str(out), "-lm"],
                                  capture_output=True, text=True)  # fmt: skip
            if proc.returncode != 0:
                return None
            os.replace(out, lib)  # atomic: concurrent processes never load a partial file
    return CompiledFunction(fn, lib)
