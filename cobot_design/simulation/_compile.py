"""Compile the simulation step to C once, cache it on disk, and call it through ctypes.

:func:`compile_loop` generates C for the step Function with CasADi's code generator,
appends a small sample-loop driver (the step called ``n`` times with the state carried,
divergence checked, the chosen signals logged row by row) and compiles it. The cache key is the
SHA-256 of the generated source, the compiler command (``-O2`` by default,
``$COBOT_DESIGN_CFLAGS`` replaces it, e.g. ``"-O3 -march=native"``) and the CasADi
version, so each structure is compiled once per machine. Calls go straight to the
driver through ``ctypes`` with numpy buffers: no CasADi conversion per call, and the
GIL is released during the call, so threads run batches in parallel.

Cache policy (details in :mod:`~cobot_design.simulation._cache`): the folder
(``$COBOT_DESIGN_CACHE``, else ``$XDG_CACHE_HOME/cobot_design``, else
``~/.cache/cobot_design``) must be absolute, owned by the user and not writable by
others, and is created with mode 0700; a library is loaded only after its SHA-256
matches the digest recorded when this user built it, and is rebuilt (with a
:class:`RuntimeWarning`) otherwise; when the folder is refused or cannot be written,
the library is built in a private temporary folder for the process (with a warning),
and only when nothing can be written does :func:`compile_loop` return ``None`` (the
caller then runs the CasADi virtual machine). The C is generated in memory
(:meth:`casadi.CodeGenerator.dump`: no file, and the working directory is never
changed); the compiler runs in its own process group and is killed with all its
children when Python is interrupted; a build's ``tmp*`` folder is removed on any
exception, and abandoned ones (a process killed outright) by a later build after an
hour.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import re
import shutil
import signal
import string
import subprocess
import warnings
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np

from .._versions import casadi_version
from . import _cache
from ._cache import CacheRefused, cache_dir
from ._loop_schedule import (
    Instruction,
    critical_path_first,
    instruction_table,
    strip_order_output,
)

__all__ = [
    "CompiledLoop",
    "compile_loop",
    "cache_dir",
    "find_compiler",
    "ACC_FIELDS",
    "new_accumulator",
    "finiteness_entries",
]

_CFLAGS = ["-O2", "-shared", "-fPIC"]

#: Make every symbol but the exported entry points local to the library (``#pragma GCC
#: visibility``), so the compiler inlines CasADi's small helpers (``casadi_sq``,
#: ``casadi_fmax``, ``casadi_fabs``, ...) instead of calling them through the PLT, where
#: a shared library's exported functions may be interposed. The arithmetic is the same
#: (the helpers' bodies are unchanged), so the results are bit-identical; only calls go.
_INLINE_HELPERS = True
#: Generate the step's instructions critical path first (:mod:`._loop_schedule`): the
#: same operations on the same operands, so the same values, in an order the processor
#: overlaps better (the loop 6% and its floor 3% faster on the bench machine).
_CRITICAL_PATH_FIRST = True
#: Flush subnormal numbers to zero while a compiled loop runs (``templates/driver.c.in``):
#: a run coming to rest otherwise spends ~100 cycles on each operation on one.
_FLUSH_SUBNORMALS = True
_VISIBILITY = (
    "#include <math.h>\n"  # libm's declarations stay default (external)
    "#if defined(__GNUC__)\n#define GCC_HASCLASSVISIBILITY\n"
    "#pragma GCC visibility push(hidden)\n#endif\n"
    # C99 fmax/fmin (a NaN argument gives the other one), inlined: without
    # -ffinite-math-only the compiler calls libm's through the PLT instead
    "static inline double cobot_fmax(double x, double y) "
    "{ return (x > y || y != y) ? x : y; }\n"
    "static inline double cobot_fmin(double x, double y) "
    "{ return (x < y || y != y) ? x : y; }\n"
    "#define fmax cobot_fmax\n#define fmin cobot_fmin\n"
)


def cflags() -> list[str]:
    """Compiler flags: ``-O2`` unless ``$COBOT_DESIGN_CFLAGS`` says otherwise."""
    extra = os.environ.get("COBOT_DESIGN_CFLAGS")
    return [*(extra.split() if extra else _CFLAGS[:1]), *_CFLAGS[1:]]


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


@functools.cache
def _driver_template() -> string.Template:
    """The C loop around the generated step (``templates/driver.c.in``, package data)."""
    # beside this file (package data); not importlib.resources: the cache's child-process
    # tests load this module under a bare stand-in package without a spec
    text = (Path(__file__).parent / "templates" / "driver.c.in").read_text("utf-8")
    return string.Template(text)


#: Entries of the figures-of-merit accumulator (see the driver's comment).
ACC_FIELDS = (
    "n",
    "done",
    "k_done",
    "sum_e2",
    "max_e",
    "max_prog",
    "max_w",
    "sum_w2",
    "max_wcmd",
    "max_res",
    "min_det",
    "E_h",
    "E_m",
    "E_f",
    "n_sat_s",
    "n_sat_a",
    "first_sat_s",
    "first_sat_a",
    "bad",
)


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
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_longlong,
            ctypes.c_void_p,
        ]
        self.nz = step.nnz_in(0)
        self.nc = step.nnz_in(1)
        self.nseq = step.nnz_in(2)
        self.ny = step.nnz_out(1)
        self._all = np.arange(self.ny, dtype=np.int64)
        self._no_targets = np.array([0.0, 0.0, -1.0, np.inf])

    def _check_logs(
        self,
        y: np.ndarray,
        columns: np.ndarray | None,
        flags: np.ndarray | None,
        rows_needed: int,
    ) -> np.ndarray:
        """The logged columns (all by default), once ``y`` and ``flags`` fit :meth:`run`."""
        if columns is None:
            columns = self._all
        elif not (
            columns.dtype == np.int64
            and columns.ndim == 1
            and columns.flags.c_contiguous
            and ((columns >= 0) & (columns < self.ny)).all()
        ):
            raise ValueError(f"columns must be C-contiguous int64 entries of 0 .. {self.ny - 1}")
        width = columns.size
        if not (
            y.flags.c_contiguous
            and y.dtype == np.float64
            and y.ndim == 2
            and y.shape[1] == width
            and y.shape[0] >= rows_needed
        ):
            raise ValueError(f"y must be C-contiguous float (>= {rows_needed}, {width})")
        if flags is not None and not (
            flags.dtype == np.uint8
            and flags.ndim == 1
            and flags.flags.c_contiguous
            and flags.size >= rows_needed
        ):
            raise ValueError(f"flags must be C-contiguous uint8 (>= {rows_needed},)")
        return columns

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
        seq_start: int = 0,
        columns: np.ndarray | None = None,
        flags: np.ndarray | None = None,
    ) -> tuple[np.ndarray, int]:
        """Run samples ``start .. start + n - 1``, logging every ``every``-th one.

        Parameters
        ----------
        z0, c : numpy.ndarray
            State at sample ``start`` and constants.
        seq : numpy.ndarray
            C-ordered ``(rows, nseq)`` per-sample inputs: row ``g - seq_start`` for sample
            ``g`` (by default the whole run's table, row ``g`` for sample ``g``).
        y : numpy.ndarray
            C-ordered ``(rows, len(columns))`` log, one row per logged sample: sample
            ``g`` goes to row ``g // every`` when ``g % every == 0`` (one contiguous
            write per sample).
        n : int
            Samples to run.
        max_speed : float
            Divergence bound on the logged joint speeds.
        start : int
            First sample.
        every : int
            Log decimation (1: every sample).
        targets : numpy.ndarray, optional
            ``(end_x, end_y, tol_m**2, s_end - tol_s)`` of the end-reached test of
            the figures of merit (default: the end is never reached).
        acc : numpy.ndarray, optional
            Figures-of-merit accumulator (:func:`new_accumulator`), updated in place
            and carried between calls of one run.
        seq_start : int
            Sample of ``seq``'s first row: a run driven chunk by chunk passes each chunk
            of inputs with its first sample, so no table of the whole run is needed.
        columns : numpy.ndarray of int64, optional
            The entries of the step's ``y`` to log, in order (default: all ``ny``).
        flags : numpy.ndarray of uint8, optional
            One byte per logged sample (``flags[g // every]``): bit 0 the speed limit,
            bit 1 the acceleration limit (a loop built with figures of merit only).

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
        first = int(start) - int(seq_start)  # seq's row of sample ``start``
        if first < 0:
            raise ValueError(f"seq starts at sample {seq_start}, after start = {start}")
        if not (
            seq.flags.c_contiguous
            and seq.dtype == np.float64
            and seq.ndim == 2
            and seq.shape[1] == self.nseq
            and seq.shape[0] >= first + n
        ):
            raise ValueError(f"seq must be C-contiguous float (>= {first + n}, {self.nseq})")
        rows_needed = -(-(start + n) // every)
        columns = self._check_logs(y, columns, flags, rows_needed)
        if z0.size != self.nz or c.size != self.nc:
            raise ValueError(f"z0 needs {self.nz} and c {self.nc} entries")
        targets = self._no_targets if targets is None else np.ascontiguousarray(targets, float)
        if acc is None:
            acc = new_accumulator()
        if not (
            acc.flags.c_contiguous and acc.dtype == np.float64 and acc.shape == (len(ACC_FIELDS),)
        ) or targets.shape != (4,):
            raise ValueError("acc must be a new_accumulator() array and targets 4 floats")
        z_out = np.empty(self.nz)
        rows = seq.ctypes.data + first * self.nseq * seq.itemsize
        done = self._run(
            z0.ctypes.data,
            c.ctypes.data,
            rows,
            y.ctypes.data,
            z_out.ctypes.data,
            int(n),
            float(max_speed),
            int(start),
            every,
            targets.ctypes.data,
            acc.ctypes.data,
            columns.ctypes.data,
            columns.size,
            None if flags is None else flags.ctypes.data,
        )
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
        y = np.empty((seq.shape[0], self.ny))
        z_f, _ = self.run(z0, c, seq, y, seq.shape[0], np.inf)
        return z_f.reshape(1, -1), y


#: Operations whose value is 0 or 1 whatever their operands (NaN included).
_BOOLEAN = {ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_NOT, ca.OP_AND, ca.OP_OR}


def finiteness_entries(
    step: ca.Function, out: int = 1, table: list[Instruction] | None = None
) -> list[int]:
    """The entries of output ``out`` whose finiteness the others' does not imply.

    An entry that holds the same value as an earlier one (the same instruction's result,
    or the same input entry: ``dq_meas`` is ``dq`` with ideal velocities) and an entry
    that is finite whatever the inputs (a comparison's 0 or 1, a constant, an ``fmax``,
    ``fmin`` or ``if_else`` of such) are left out. The driver's finiteness test adds the
    rest (module driver template).

    Parameters
    ----------
    step : casadi.Function
        An SX Function.
    out : int
        The output (the log: 1).
    table : list of tuple, optional
        Its :func:`~._loop_schedule.instruction_table`, if read already.

    Returns
    -------
    list of int
        Entries of output ``out``, ascending; all of them if ``step`` is not an SX Function.
    """
    if not step.is_a("SXFunction"):
        return list(range(step.nnz_out(out)))
    holds: dict[int, tuple] = {}  # work slot -> the value it holds (its source)
    finite: set[tuple] = set()
    seen: set[tuple] = set()
    entries = []
    table = instruction_table(step) if table is None else table
    for k, (op, ins, outs) in enumerate(table):
        if op == ca.OP_OUTPUT:
            src = holds[ins[0]]
            if outs[0] == out and src not in seen and src not in finite:
                seen.add(src)
                entries.append(outs[1])
            continue
        if op == ca.OP_INPUT:
            holds[outs[0]] = ("input", *ins)
            continue
        if op == ca.OP_CALL:
            for i, o in enumerate(outs):
                holds[o] = (k, i)
            continue
        src = (k, 0)
        operands = [holds[i] for i in ins] if op != ca.OP_CONST else []
        if (
            op in _BOOLEAN
            or op == ca.OP_CONST
            and np.isfinite(step.instruction_constant(k))
            or op in (ca.OP_FMAX, ca.OP_FMIN)
            and all(x in finite for x in operands)
            or op == ca.OP_IF_ELSE_ZERO
            and operands[-1] in finite
        ):
            finite.add(src)
        holds[outs[0]] = src
    return sorted(entries)


def _fin_sum(step: ca.Function, table: list[Instruction] | None) -> str:
    """C of the sum of the log's :func:`finiteness_entries` in ``yk``, in four partial sums."""
    parts: list[list[str]] = [[], [], [], []]
    for j, e in enumerate(finiteness_entries(step, 1, table)):
        parts[j % 4].append(f"yk[{e}]")
    terms = [f"({' + '.join(p)})" for p in parts if p] or ["0.0"]
    return " + ".join(terms)


def _body(code: str, name: str) -> str:
    """The C name of ``name``'s body in CasADi's ``code`` (its exported wrapper if unseen).

    The driver calls the static body: the exported ``name`` is called through the PLT.
    """
    m = re.search(rf"/\* {re.escape(name)}:\(.*\*/\nstatic int (casadi_f\d+)\(", code)
    return m.group(1) if m else name


def _generated(f: ca.Function) -> str:
    """CasADi's C for ``f`` (what ``gen.generate()`` writes, without banner and guard)."""
    gen = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
    gen.add(f)
    return gen.dump()


def _source(step: ca.Function, y_slices: dict[str, slice] | slice) -> str:
    """The generated C of ``step`` with the driver, built in memory (no file, no chdir)."""
    name = step.name()
    code, f = None, step
    table = instruction_table(step) if step.is_a("SXFunction") else None
    ordered = critical_path_first(step, table) if _CRITICAL_PATH_FIRST and table else None
    if ordered is not None:  # the same values in another order (module _loop_schedule)
        code, f = strip_order_output(_generated(ordered), ordered), ordered
    if code is None:
        code, f = _generated(step), step
    sz_arg, sz_res, sz_iw, sz_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
    # the ordered step's first output (the order) is not stored: res[0] is null
    res = "res[0] = 0; res[1] = zn; res[2] = yk;" if f is not step else "res[0] = zn; res[1] = yk;"
    metrics = isinstance(y_slices, dict)  # a bare slice: the dq rows only, no metrics
    dq = y_slices["dq"] if isinstance(y_slices, dict) else y_slices
    driver = _driver_template().substitute(
        NAME=f"{name}_run",
        STEP=name,
        SZ_W=sz_w,
        SZ_IW=sz_iw,
        SZ_ARG=sz_arg,
        SZ_RES=sz_res,
        NZ=step.nnz_in(0),
        NY=step.nnz_out(1),
        NSEQ=step.nnz_in(2),
        DQ0=dq.start,
        DQ1=dq.stop,
        RES=res,
        BODY=_body(code, f.name()),
    )
    # where the figures of merit read the log (see the driver's comment)
    index = {
        "Y_PE": "path_error",
        "Y_SH": "s_h",
        "Y_X": "X",
        "Y_DET": "det_J",
        "Y_SATS": "sat_speed",
        "Y_SATA": "sat_accel",
        "Y_E": "E",
    }

    def at(v: str, end: str = "start") -> int:
        return getattr(y_slices[v], end) if isinstance(y_slices, dict) else 0

    defines = [
        f"#define COBOT_METRICS {int(metrics)}",
        f"#define COBOT_FLUSH_SUBNORMALS {int(_FLUSH_SUBNORMALS)}",
        f"#define COBOT_FIN_SUM {_fin_sum(step, table)}",
    ]
    defines += [f"#define {k} {at(v)}" for k, v in index.items()]
    for k, v in (("W", "w_s"), ("WC", "w_s_cmd"), ("R", "residual")):
        defines += [f"#define Y_{k}0 {at(v)}", f"#define Y_{k}1 {at(v, 'stop')}"]
    driver = "\n" + "\n".join(defines) + driver
    visibility = _VISIBILITY if _INLINE_HELPERS else ""
    return (
        f"/* Generated by CasADi {casadi_version()} for cobot_design. */\n"
        f'{visibility}#ifdef __cplusplus\nextern "C" {{\n#endif\n\n'
        f"{code}{driver}\n"
        '#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'
    )


def cache_key(src: bytes, command: list[str]) -> str:
    """The cache key of a library: everything that determines its bytes.

    Parameters
    ----------
    src : bytes
        The C source.
    command : list of str
        Compiler and flags.

    Returns
    -------
    str
        20 hex digits of the SHA-256 of the source, the command and the CasADi version.
    """
    meta = "\0".join([" ".join(command), f"casadi {casadi_version()}"]).encode()
    return hashlib.sha256(src + b"\0" + meta).hexdigest()[:20]


def _kill_group(proc: subprocess.Popen) -> None:
    """Kill the compiler and everything it started (``cc1``, ``as``), then reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError, AttributeError):
        proc.kill()
    proc.wait()


def _run_compiler(cmd: list[str], cwd: Path) -> tuple[int, str]:
    """Run the compiler in its own process group; kill the group on any interruption."""
    with subprocess.Popen(
        cmd,
        cwd=cwd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    ) as proc:
        try:
            out, _ = proc.communicate()
        except BaseException:  # KeyboardInterrupt included: leave no cc1 behind
            _kill_group(proc)
            raise
    return proc.returncode, out


def build_library(
    src: bytes, cc: str, flags: list[str], folder: Path, lib: Path, verbose: bool
) -> bool:
    """Compile ``src`` into ``lib`` through a ``tmp*`` folder; False if the compiler fails."""
    _cache.remove_stale_builds(folder)
    with _cache.build_folder(folder) as tmp:
        c_name = f"{lib.stem}.c"
        (tmp / c_name).write_bytes(src)
        if verbose:
            print(f"compiling {lib.name} ({len(src) / 1e3:.0f} kB of C) with {cc} {flags[0]} ...")
        # relative names in the build folder: the bytes do not depend on the folder
        rc, out = _run_compiler([cc, *flags, c_name, "-o", lib.name, "-lm"], tmp)
        if rc != 0:
            last = out.strip().splitlines()[-1:] or [""]
            warnings.warn(
                f"compiling {lib.name} with {cc} failed (exit {rc}): {last[0]}",
                RuntimeWarning,
                stacklevel=4,
            )
            return False
        _cache.publish(tmp / lib.name, lib)
    return True


def verified_library(
    src: bytes,
    cc: str,
    flags: list[str],
    folder: Path,
    name: str,
    *,
    verbose: bool = False,
    rebuild: bool = False,
    on_build: Callable[[], None] | None = None,
) -> Path | None:
    """``folder/name`` once it passes the cache's verification, (re)built if needed.

    The one place of the cache policy (module docstring) for every compiled library
    of the package (the loop, the tuner's sensitivities, the linearisation): a library
    is used only after :func:`~._cache.verify` accepts it; one that is missing, refused
    (with a warning when something was there) or ``rebuild`` is compiled from ``src``
    and verified again.

    Parameters
    ----------
    src : bytes
        The C source.
    cc, flags
        Compiler and flags (:func:`find_compiler`, :func:`cflags`).
    folder : pathlib.Path
        The cache folder (or a private one).
    name : str
        The library's file name (keyed by :func:`cache_key`).
    verbose : bool
        Print when a compilation happens.
    rebuild : bool
        Compile even if the cached library is verified (it could not be loaded).
    on_build : callable, optional
        Called after each successful compilation (a counter of the caller's).

    Returns
    -------
    pathlib.Path or None
        The verified library, or ``None`` when the compiler failed (warned).
    """
    lib = folder / name
    with _cache.build_lock(lib):  # serialises builders in threads and processes
        if not rebuild:
            try:
                _cache.verify(lib)
                return lib
            except CacheRefused as why:
                if os.path.lexists(lib) or os.path.lexists(_cache.record_path(lib)):
                    warnings.warn(
                        f"refused cached library {lib}: {why}; rebuilding",
                        RuntimeWarning,
                        stacklevel=3,
                    )
        if not build_library(src, cc, flags, folder, lib, verbose):
            return None
        if on_build is not None:
            on_build()
        _cache.verify(lib)  # what is loaded is what was just built
        return lib


def _load_or_build(
    step: ca.Function,
    src: bytes,
    cc: str,
    flags: list[str],
    folder: Path,
    lib_name: str,
    verbose: bool,
) -> CompiledLoop | None:
    """Load the verified library from ``folder``, (re)building it first if needed."""
    entry = f"{step.name()}_run"
    lib = verified_library(src, cc, flags, folder, lib_name, verbose=verbose)
    if lib is None:
        return None
    try:
        return CompiledLoop(step, lib, entry)
    except (OSError, AttributeError) as exc:  # verified, yet not loadable
        warnings.warn(
            f"refused cached library {lib}: cannot be loaded ({exc}); rebuilding",
            RuntimeWarning,
            stacklevel=3,
        )
    lib = verified_library(src, cc, flags, folder, lib_name, verbose=verbose, rebuild=True)
    return None if lib is None else CompiledLoop(step, lib, entry)


def compile_loop(
    step: ca.Function, y_slices: dict[str, slice] | slice, *, verbose: bool = False
) -> CompiledLoop | None:
    """Generate C for ``step`` plus a sample-loop driver, compile (cached) and load it.

    The library is taken from the cache only after it passes verification, and is
    rebuilt otherwise; the module docstring gives the cache policy and its fallbacks.

    Parameters
    ----------
    step : casadi.Function
        ``(z, c, seq) -> (z_next, y)`` with dense inputs and outputs.
    y_slices : dict of str to slice, or slice
        Where the logged signals sit in ``y``: ``dq`` (divergence check) and those the
        figures of merit read (``path_error, s_h, X, w_s, w_s_cmd, residual, det_J,
        sat_speed, sat_accel, E``); a bare slice gives the ``dq`` rows of a loop that
        accumulates no figures of merit.
    verbose : bool
        Print when a compilation happens.

    Returns
    -------
    CompiledLoop or None
        ``None`` when no C compiler is available, compilation fails, or no folder can
        be written (a :class:`RuntimeWarning` says which, except for a missing
        compiler, which the caller reports).

    Warns
    -----
    RuntimeWarning
        A cached library was refused and rebuilt, the cache folder was refused or
        not writable (the library is then built in a private temporary folder), or the
        compiler failed.
    """
    cc = find_compiler()
    if cc is None:
        return None
    src = _source(step, y_slices).encode()
    flags = cflags()
    lib_name = f"{step.name()}_{cache_key(src, [cc, *flags])}.so"
    try:
        folder = _cache.open_cache_dir()
        return _load_or_build(step, src, cc, flags, folder, lib_name, verbose)
    except (CacheRefused, OSError) as exc:
        why = f"{exc}" if isinstance(exc, CacheRefused) else f"cannot be written ({exc})"
        warnings.warn(
            f"compiled-loop cache folder {cache_dir()} refused: {why}; building "
            "in a private temporary folder for this process",
            RuntimeWarning,
            stacklevel=2,
        )
    try:
        return _load_or_build(step, src, cc, flags, _cache.private_dir(), lib_name, verbose)
    except (CacheRefused, OSError) as exc:
        warnings.warn(
            f"no folder can hold the compiled loop ({exc}): falling back to "
            "CasADi's virtual machine",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
