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


_DRIVER = r"""

/* ---- cobot_design: the sampled-data loop around the generated step ------------- */
/* Runs n samples of STEP(z, c, seq_k) -> (z_next, y_k), z carried in place. Stops at
   the first sample whose log is not finite or whose |dq| exceeds max_speed; returns
   the number of samples logged before it (n if none). The log is column-major:
   entry i of sample k at y[i * ld + k], so every logged signal is contiguous. */
CASADI_SYMBOL_EXPORT casadi_int NAME(const casadi_real* z0, const casadi_real* c,
                                     const casadi_real* seq, casadi_real* y,
                                     casadi_real* z_out, casadi_int n,
                                     casadi_real max_speed, casadi_int ld) {
  casadi_real w[SZ_W + 1], z[NZ], zn[NZ], yk[NY];
  casadi_int iw[SZ_IW + 1];
  const casadi_real* arg[SZ_ARG + 1];
  casadi_real* res[SZ_RES + 1];
  casadi_int k, i;
  for (i = 0; i < NZ; ++i) z[i] = z0[i];
  for (k = 0; k < n; ++k) {
    int bad = 0;
    arg[0] = z; arg[1] = c; arg[2] = seq + k * NSEQ;
    res[0] = zn; res[1] = yk;
    STEP(arg, res, iw, w, 0);
    for (i = 0; i < NY; ++i) if (!(yk[i] - yk[i] == 0)) { bad = 1; break; }
    for (i = DQ0; i < DQ1; ++i) if (yk[i] > max_speed || yk[i] < -max_speed) bad = 1;
    for (i = 0; i < NY; ++i) y[i * ld + k] = yk[i];
    if (bad) { for (i = 0; i < NZ; ++i) z_out[i] = z[i]; return k; }
    for (i = 0; i < NZ; ++i) z[i] = zn[i];
  }
  for (i = 0; i < NZ; ++i) z_out[i] = z[i];
  return n;
}
"""


class CompiledLoop:
    """A compiled sample loop (generated step + C driver), called through ctypes.

    Parameters
    ----------
    step : casadi.Function
        ``(z, c, seq) -> (z_next, y)``, dense.
    library : pathlib.Path
    entry : str
        Name of the driver function.
    """

    def __init__(self, step: ca.Function, library: Path, entry: str) -> None:
        self.library = library
        self._lib = ctypes.CDLL(str(library))
        self._run = getattr(self._lib, entry)
        self._run.restype = ctypes.c_longlong
        self._run.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_longlong, ctypes.c_double,
                                                       ctypes.c_longlong]
        self.nz = step.nnz_in(0)
        self.nc = step.nnz_in(1)
        self.nseq = step.nnz_in(2)
        self.ny = step.nnz_out(1)

    def run(
        self, z0: np.ndarray, c: np.ndarray, seq: np.ndarray, y: np.ndarray, n: int,
        max_speed: float, start: int = 0,
    ) -> tuple[np.ndarray, int]:
        """Run ``n`` samples from row ``start`` of ``seq`` into column ``start`` of ``y``.

        Parameters
        ----------
        z0, c : numpy.ndarray
            State at sample ``start`` and constants.
        seq : numpy.ndarray
            C-ordered ``(rows, nseq)`` per-sample inputs.
        y : numpy.ndarray
            C-ordered ``(ny, rows)`` log, written column-major (one row per signal).
        n : int
            Samples to run.
        max_speed : float
            Divergence bound on the logged joint speeds.
        start : int
            First sample.

        Returns
        -------
        z_final : numpy.ndarray
            State after the last good sample.
        n_done : int
            Samples logged before a non-finite or too fast one (``n`` if none).
        """
        z0 = np.ascontiguousarray(z0, dtype=float)
        c = np.ascontiguousarray(c, dtype=float)
        if not (seq.flags.c_contiguous and seq.dtype == np.float64 and seq.ndim == 2
                and seq.shape[1] == self.nseq and seq.shape[0] >= start + n):  # fmt: skip
            raise ValueError(f"seq must be C-contiguous float (>= {start + n}, {self.nseq})")
        if not (y.flags.c_contiguous and y.dtype == np.float64 and y.ndim == 2
                and y.shape[0] == self.ny and y.shape[1] >= start + n):  # fmt: skip
            raise ValueError(f"y must be C-contiguous float ({self.ny}, >= {start + n})")
        if z0.size != self.nz or c.size != self.nc:
            raise ValueError(f"z0 needs {self.nz} and c {self.nc} entries")
        z_out = np.empty(self.nz)
        done = self._run(z0.ctypes.data, c.ctypes.data, seq.ctypes.data + 8 * start * self.nseq,
                         y.ctypes.data + 8 * start, z_out.ctypes.data, int(n), float(max_speed),
                         int(y.shape[1]))  # fmt: skip
        return z_out, int(done)


def compile_loop(step: ca.Function, dq_slice: slice, *, verbose: bool = False
                 ) -> CompiledLoop | None:
    """Generate C for ``step`` plus a sample-loop driver, compile (cached) and load it.

    Parameters
    ----------
    step : casadi.Function
        ``(z, c, seq) -> (z_next, y)`` with dense inputs and outputs.
    dq_slice : slice
        Where the joint velocities sit in ``y`` (divergence check).
    verbose : bool
        Print when a compilation happens.

    Returns
    -------
    CompiledLoop or None
        ``None`` when no C compiler is available or compilation fails.
    """
    cc = find_compiler()
    if cc is None:
        return None
    name = step.name()
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        gen.add(step)
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            gen.generate()
        finally:
            os.chdir(cwd)
        code = (Path(tmp) / f"{name}.c").read_text()
    sz_arg, sz_res, sz_iw, sz_w = step.sz_arg(), step.sz_res(), step.sz_iw(), step.sz_w()
    entry = f"{name}_run"
    driver = _DRIVER
    for key, val in (("NAME", entry), ("STEP", name), ("SZ_W", sz_w), ("SZ_IW", sz_iw),
                     ("SZ_ARG", sz_arg), ("SZ_RES", sz_res), ("NZ", step.nnz_in(0)),
                     ("NY", step.nnz_out(1)), ("NSEQ", step.nnz_in(2)),
                     ("DQ0", dq_slice.start), ("DQ1", dq_slice.stop)):  # fmt: skip
        driver = driver.replace(key, str(val))
    marker = "#ifdef __cplusplus\n} /* extern \"C\" */"
    code = code.replace(marker, driver + "\n" + marker) if marker in code else code + driver
    src = code.encode()
    digest = hashlib.sha256(src + " ".join([cc, *_CFLAGS]).encode()).hexdigest()[:20]
    folder = cache_dir()
    lib = folder / f"{name}_{digest}.so"
    if not lib.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            c_file = Path(tmp) / f"{name}.c"
            c_file.write_bytes(src)
            out = Path(tmp) / lib.name
            if verbose:
                print(f"compiling {name} ({len(src) / 1e3:.0f} kB of C) with {cc} -O2 ...")
            proc = subprocess.run([cc, *_CFLAGS, str(c_file), "-o", str(out), "-lm"],
                                  capture_output=True, text=True)  # fmt: skip
            if proc.returncode != 0:
                return None
            os.replace(out, lib)
    return CompiledLoop(step, lib, entry)
