"""Compile the simulation step to C once, cache it on disk, and call it through ctypes.

:func:`compile_loop` generates C for the step Function with CasADi's code generator,
appends a small sample-loop driver (the step called ``n`` times with the state carried,
divergence checked, logs written column-major) and compiles it. The generated source is
hashed (SHA-256 together with the compiler command; ``-O2`` by default,
``$COBOT_DESIGN_CFLAGS`` replaces it, e.g. ``"-O3 -march=native"``); the shared
library lives in the user cache folder (``$COBOT_DESIGN_CACHE``, else
``$XDG_CACHE_HOME/cobot_design``, else ``~/.cache/cobot_design``), so each structure is
compiled once per machine. Calls go straight to the driver through ``ctypes`` with numpy
buffers: no CasADi conversion per call, and the GIL is released during the call, so
threads run batches in parallel.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["CompiledLoop", "compile_loop", "cache_dir", "find_compiler"]

_CFLAGS = ["-O2", "-shared", "-fPIC"]


def _cflags() -> list[str]:
    """Compiler flags: ``-O2`` unless ``$COBOT_DESIGN_CFLAGS`` says otherwise."""
    extra = os.environ.get("COBOT_DESIGN_CFLAGS")
    return [*(extra.split() if extra else _CFLAGS[:1]), *_CFLAGS[1:]]


def cache_dir() -> Path:
    """Folder of the compiled-function cache (created on demand).

    Returns
    -------
    pathlib.Path
        ``$COBOT_DESIGN_CACHE`` if set, else ``$XDG_CACHE_HOME/cobot_design`` (default
        ``~/.cache/cobot_design``); it may not exist yet.
    """
    env = os.environ.get("COBOT_DESIGN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cobot_design"


def find_compiler() -> str | None:
    """The C compiler command to build compiled loops with.

    Returns
    -------
    str or None
        The first of ``$CC``, ``cc``, ``gcc``, ``clang`` found on ``PATH``, or ``None``
        when there is none (the loop then falls back to the CasADi virtual machine).
    """
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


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
        self._run.argtypes = [ctypes.c_void_p] * 5 + [
            ctypes.c_longlong,
            ctypes.c_double,
            ctypes.c_longlong,
        ]
        self.nz = step.nnz_in(0)
        self.nc = step.nnz_in(1)
        self.nseq = step.nnz_in(2)
        self.ny = step.nnz_out(1)

    def run(
        self,
        z0: np.ndarray,
        c: np.ndarray,
        seq: np.ndarray,
        y: np.ndarray,
        n: int,
        max_speed: float,
        start: int = 0,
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

    def __call__(
        self, z0: np.ndarray, c: np.ndarray, seq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Run the rows of ``seq`` (C-ordered ``(K, nseq)``) from ``z0``, no speed bound.

        Stops early only at a non-finite sample (the rest of ``y`` is then undefined).

        Returns
        -------
        z_final : numpy.ndarray, (1, nz)
        y : numpy.ndarray, (K, ny)
            The log, one row per sample.
        """
        seq = np.ascontiguousarray(seq, dtype=float)
        y = np.empty((self.ny, seq.shape[0]))
        z_f, _ = self.run(z0, c, seq, y, seq.shape[0], np.inf)
        return z_f.reshape(1, -1), y.T


def compile_loop(
    step: ca.Function, dq_slice: slice, *, verbose: bool = False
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
        # into tmp by prefix, not by chdir: the working directory is the process's, and
        # threads build loops of different structures concurrently
        code = Path(gen.generate(tmp + os.sep)).read_text()
    sz_arg, sz_res, sz_iw, sz_w = step.sz_arg(), step.sz_res(), step.sz_iw(), step.sz_w()
    entry = f"{name}_run"
    driver = _DRIVER
    for key, val in (("NAME", entry), ("STEP", name), ("SZ_W", sz_w), ("SZ_IW", sz_iw),
                     ("SZ_ARG", sz_arg), ("SZ_RES", sz_res), ("NZ", step.nnz_in(0)),
                     ("NY", step.nnz_out(1)), ("NSEQ", step.nnz_in(2)),
                     ("DQ0", dq_slice.start), ("DQ1", dq_slice.stop)):  # fmt: skip
        driver = driver.replace(key, str(val))
    marker = '#ifdef __cplusplus\n} /* extern "C" */'
    code = code.replace(marker, driver + "\n" + marker) if marker in code else code + driver
    src = code.encode()
    flags = _cflags()
    digest = hashlib.sha256(src + " ".join([cc, *flags]).encode()).hexdigest()[:20]
    folder = cache_dir()
    lib = folder / f"{name}_{digest}.so"
    if not lib.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            c_file = Path(tmp) / f"{name}.c"
            c_file.write_bytes(src)
            out = Path(tmp) / lib.name
            if verbose:
                print(f"compiling {name} ({len(src) / 1e3:.0f} kB of C) with {cc} {flags[0]} ...")
            proc = subprocess.run([cc, *flags, str(c_file), "-o", str(out), "-lm"],
                                  capture_output=True, text=True)  # fmt: skip
            if proc.returncode != 0:
                return None
            os.replace(out, lib)
    return CompiledLoop(step, lib, entry)
