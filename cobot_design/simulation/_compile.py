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

__all__ = [
    "CompiledLoop",
    "compile_loop",
    "cache_dir",
    "find_compiler",
    "ACC_FIELDS",
    "new_accumulator",
]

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
/* Runs n samples (global indices start .. start + n - 1) of
   STEP(z, c, seq_k) -> (z_next, y_k), z carried in place. Stops at the first sample
   whose log is not finite or whose |dq| exceeds max_speed; returns the number of samples
   run before it (n if none) and records why in acc[ACC_BAD] (1 non-finite, 2 speed).
   Sample g is logged when g % every == 0, in column g / every of the column-major log
   (entry i at y[i * ld + g / every]: every logged signal is contiguous).
   The figures of merit are accumulated in acc (layout: ACC_* below, kept by the
   caller between calls) over the samples up to and including the first one that
   completes the task (end effector within tol of the path's end, progress within
   tol_s of it: mp = {end_x, end_y, tol_m^2, s_end - tol_s}), as compute_metrics does
   from a full log. */
#define ACC_N 0
#define ACC_DONE 1
#define ACC_K_DONE 2
#define ACC_SUM_E2 3
#define ACC_MAX_E 4
#define ACC_MAX_PROG 5
#define ACC_MAX_W 6
#define ACC_SUM_W2 7
#define ACC_MAX_WCMD 8
#define ACC_MAX_RES 9
#define ACC_MIN_DET 10
#define ACC_E 11
#define ACC_N_SAT_S 14
#define ACC_N_SAT_A 15
#define ACC_FIRST_SAT_S 16
#define ACC_FIRST_SAT_A 17
#define ACC_BAD 18
static casadi_real cobot_fabs(casadi_real x) { return x < 0 ? -x : x; }
CASADI_SYMBOL_EXPORT casadi_int NAME(const casadi_real* z0, const casadi_real* c,
                                     const casadi_real* seq, casadi_real* y,
                                     casadi_real* z_out, casadi_int n,
                                     casadi_real max_speed, casadi_int ld,
                                     casadi_int start, casadi_int every,
                                     const casadi_real* mp, casadi_real* acc) {
  casadi_real w[SZ_W + 1], z[NZ], zn[NZ], yk[NY];
  casadi_int iw[SZ_IW + 1];
  const casadi_real* arg[SZ_ARG + 1];
  casadi_real* res[SZ_RES + 1];
  casadi_int k, i;
  for (i = 0; i < NZ; ++i) z[i] = z0[i];
  for (k = 0; k < n; ++k) {
    casadi_int g = start + k;
    int bad = 0;
    arg[0] = z; arg[1] = c; arg[2] = seq + g * NSEQ;
    res[0] = zn; res[1] = yk;
    STEP(arg, res, iw, w, 0);
    for (i = 0; i < NY; ++i) if (!(yk[i] - yk[i] == 0)) { bad = 1; break; }
    if (!bad) for (i = DQ0; i < DQ1; ++i) if (yk[i] > max_speed || yk[i] < -max_speed) bad = 2;
    if (g % every == 0) for (i = 0; i < NY; ++i) y[i * ld + g / every] = yk[i];
    if (bad) {
      acc[ACC_BAD] = bad;
      for (i = 0; i < NZ; ++i) z_out[i] = z[i];
      return k;
    }
    if (acc[ACC_DONE] == 0) {
      casadi_real e = yk[Y_PE], dx = yk[Y_X] - mp[0], dy = yk[Y_X + 1] - mp[1], v;
      acc[ACC_N] += 1;
      acc[ACC_SUM_E2] += e * e;
      if (e > acc[ACC_MAX_E]) acc[ACC_MAX_E] = e;
      if (yk[Y_SH] > acc[ACC_MAX_PROG]) acc[ACC_MAX_PROG] = yk[Y_SH];
      for (i = Y_W0; i < Y_W1; ++i) {
        v = cobot_fabs(yk[i]);
        if (v > acc[ACC_MAX_W]) acc[ACC_MAX_W] = v;
        acc[ACC_SUM_W2] += yk[i] * yk[i];
      }
      for (i = Y_WC0; i < Y_WC1; ++i) {
        v = cobot_fabs(yk[i]);
        if (v > acc[ACC_MAX_WCMD]) acc[ACC_MAX_WCMD] = v;
      }
      for (i = Y_R0; i < Y_R1; ++i) {
        v = cobot_fabs(yk[i]);
        if (v > acc[ACC_MAX_RES]) acc[ACC_MAX_RES] = v;
      }
      v = cobot_fabs(yk[Y_DET]);
      if (v < acc[ACC_MIN_DET]) acc[ACC_MIN_DET] = v;
      for (i = 0; i < 3; ++i) acc[ACC_E + i] = yk[Y_E + i];
      if (yk[Y_SATS] > 0.5) {
        acc[ACC_N_SAT_S] += 1;
        if (acc[ACC_FIRST_SAT_S] < 0) acc[ACC_FIRST_SAT_S] = g;
      }
      if (yk[Y_SATA] > 0.5) {
        acc[ACC_N_SAT_A] += 1;
        if (acc[ACC_FIRST_SAT_A] < 0) acc[ACC_FIRST_SAT_A] = g;
      }
      if (dx * dx + dy * dy <= mp[2] && yk[Y_SH] >= mp[3]) {
        acc[ACC_DONE] = 1;
        acc[ACC_K_DONE] = g;
      }
    }
    for (i = 0; i < NZ; ++i) z[i] = zn[i];
  }
  for (i = 0; i < NZ; ++i) z_out[i] = z[i];
  return n;
}
"""

#: Entries of the figures-of-merit accumulator (see the driver's comment).
ACC_FIELDS = (
    "n", "done", "k_done", "sum_e2", "max_e", "max_prog", "max_w", "sum_w2", "max_wcmd",
    "max_res", "min_det", "E_h", "E_m", "E_f", "n_sat_s", "n_sat_a", "first_sat_s",
    "first_sat_a", "bad",
)  # fmt: skip


def new_accumulator() -> np.ndarray:
    """A fresh figures-of-merit accumulator for :meth:`CompiledLoop.run`.

    Returns
    -------
    numpy.ndarray, (len(ACC_FIELDS),)
        Counts and sums at zero, maxima at ``-inf``, the minimum at ``inf``, first
        indices at ``-1``.
    """
    acc = np.zeros(len(ACC_FIELDS))
    for name in ("max_e", "max_prog", "max_w", "max_wcmd", "max_res"):
        acc[ACC_FIELDS.index(name)] = -np.inf
    acc[ACC_FIELDS.index("min_det")] = np.inf
    acc[ACC_FIELDS.index("first_sat_s")] = acc[ACC_FIELDS.index("first_sat_a")] = -1
    return acc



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
            ctypes.c_longlong,
            ctypes.c_longlong,
            ctypes.c_void_p,
            ctypes.c_void_p,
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
        *,
        every: int = 1,
        targets: np.ndarray | None = None,
        acc: np.ndarray | None = None,
    ) -> tuple[np.ndarray, int]:
        """Run samples ``start .. start + n - 1``, logging every ``every``-th one.

        Parameters
        ----------
        z0, c : numpy.ndarray
            State at sample ``start`` and constants.
        seq : numpy.ndarray
            C-ordered ``(rows, nseq)`` per-sample inputs (row ``g`` for sample ``g``).
        y : numpy.ndarray
            C-ordered ``(ny, cols)`` log, written column-major (one row per signal):
            sample ``g`` goes to column ``g // every`` when ``g % every == 0``.
        n : int
            Samples to run.
        max_speed : float
            Divergence bound on the logged joint speeds.
        start : int
            First sample.
        every : int
            Log decimation (1: every sample).
        targets : numpy.ndarray, optional
            ``(end_x, end_y, tol_m**2, s_end - tol_s)`` of the task-completion test of
            the figures of merit (default: never completes).
        acc : numpy.ndarray, optional
            Figures-of-merit accumulator (:func:`new_accumulator`), updated in place
            and carried between calls of one run.

        Returns
        -------
        z_final : numpy.ndarray
            State after the last good sample.
        n_done : int
            Samples run before a non-finite or too fast one (``n`` if none).
        """
        z0 = np.ascontiguousarray(z0, dtype=float)
        c = np.ascontiguousarray(c, dtype=float)
        every = int(every)
        if every < 1:
            raise ValueError(f"every must be a positive integer, got {every!r}")
        if not (seq.flags.c_contiguous and seq.dtype == np.float64 and seq.ndim == 2
                and seq.shape[1] == self.nseq and seq.shape[0] >= start + n):  # fmt: skip
            raise ValueError(f"seq must be C-contiguous float (>= {start + n}, {self.nseq})")
        cols = -(-(start + n) // every)
        if not (y.flags.c_contiguous and y.dtype == np.float64 and y.ndim == 2
                and y.shape[0] == self.ny and y.shape[1] >= cols):  # fmt: skip
            raise ValueError(f"y must be C-contiguous float ({self.ny}, >= {cols})")
        if z0.size != self.nz or c.size != self.nc:
            raise ValueError(f"z0 needs {self.nz} and c {self.nc} entries")
        if targets is None:
            targets = np.array([0.0, 0.0, -1.0, np.inf])
        targets = np.ascontiguousarray(targets, dtype=float)
        if acc is None:
            acc = new_accumulator()
        if not (acc.flags.c_contiguous and acc.dtype == np.float64
                and acc.shape == (len(ACC_FIELDS),)) or targets.shape != (4,):  # fmt: skip
            raise ValueError("acc must be a new_accumulator() array and targets 4 floats")
        z_out = np.empty(self.nz)
        done = self._run(z0.ctypes.data, c.ctypes.data, seq.ctypes.data, y.ctypes.data,
                         z_out.ctypes.data, int(n), float(max_speed), int(y.shape[1]),
                         int(start), every, targets.ctypes.data, acc.ctypes.data)  # fmt: skip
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
    step: ca.Function, y_slices: dict[str, slice], *, verbose: bool = False
) -> CompiledLoop | None:
    """Generate C for ``step`` plus a sample-loop driver, compile (cached) and load it.

    Parameters
    ----------
    step : casadi.Function
        ``(z, c, seq) -> (z_next, y)`` with dense inputs and outputs.
    y_slices : dict of str to slice
        Where the logged signals sit in ``y``: ``dq`` (divergence check) and those the
        figures of merit read (``path_error, s_h, X, w_s, w_s_cmd, residual, det_J,
        sat_speed, sat_accel, E``).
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
                     ("DQ0", y_slices["dq"].start), ("DQ1", y_slices["dq"].stop)):  # fmt: skip
        driver = driver.replace(key, str(val))
    index = {"Y_PE": "path_error", "Y_SH": "s_h", "Y_X": "X", "Y_DET": "det_J",
             "Y_SATS": "sat_speed", "Y_SATA": "sat_accel", "Y_E": "E"}  # fmt: skip
    defines = [f"#define {k} {y_slices[v].start}" for k, v in index.items()]
    for k, v in (("W", "w_s"), ("WC", "w_s_cmd"), ("R", "residual")):
        defines += [f"#define Y_{k}0 {y_slices[v].start}", f"#define Y_{k}1 {y_slices[v].stop}"]
    driver = "\n" + "\n".join(defines) + driver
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
