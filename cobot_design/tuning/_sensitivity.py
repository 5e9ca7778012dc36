r"""Compiled sensitivities of a run's smooth cost accumulators (forward or reverse mode).

The simulator's step ``(z, c, seq_k) -> (z_next, y_k)`` is augmented with accumulators
of the smooth per-run cost (:mod:`~cobot_design.tuning.smooth_cost`), summed over the
logged samples ``k = 0 .. N-1`` of the run:

====  =========================================================================
``a``  accumulator (``e_k`` path error in mm, ``r_k = w_s / w_max`` per motor)
====  =========================================================================
0     ``sum e_k^2``
1     ``M_e``: running max of ``e_k`` (a shift, no meaning of its own)
2     ``S_e = sum exp((e_k - M_e) / tau_e)``, rescaled as ``M_e`` grows
3     ``sum |w_s|^2`` over samples and motors
4     ``M_r``: running max of ``|r_k|``
5     ``S_r = sum exp((+-r_k - M_r) / tau_r)`` over both signs and every motor
====  =========================================================================

``M + tau ln S`` is the log-sum-exp ``tau ln sum exp(x_k / tau)`` for *any* path of the
shift ``M`` (it cancels identically), so its derivative is the log-sum-exp's whatever
branch ``fmax`` takes; the shift only keeps ``exp`` from overflowing
(derivations/smooth_run_cost.md). The temperatures ``h = (tau_e, tau_r)`` are runtime
inputs.

The derivatives of the final augmented state ``za_N`` with respect to the design
entries ``c[idx]`` (gains and model parameters of the constants vector) come from

- **forward mode** (:class:`ForwardSensitivity`): ``dza_{k+1} = A_k dza_k + B_k``
  propagated with the state, ``n = len(idx)`` directional derivatives (CasADi SX
  ``jtimes``) per sample; memory independent of the run length;
- **reverse mode** (:class:`ReverseSensitivity`): the run is stored (``za_k``,
  ``n_za x N``), then ``m`` adjoints are swept back (``jtimes`` transposed), giving the
  gradients of ``m`` given linear functionals of ``za_N``, whatever ``n``.

Both are C: CasADi's code generator writes the step functions, a small driver (below)
runs the sample loop, the library is compiled once and cached on disk in the compiled
loop's cache (:mod:`~cobot_design.simulation._cache`: private folder, SHA-256 verified
before loading, atomic publish under a per-library lock), named by
:func:`~cobot_design.simulation._compile.cache_key` of the generated source, the
compiler command and flags and the CasADi version (all of which determine the
binary). Calls go through ``ctypes`` and release the GIL, so threads evaluate scenarios
in parallel. :func:`vm_value_and_jacobian` is the same quantity
through CasADi's virtual machine (``mapaccum`` + ``factory`` Jacobian), and
:func:`vm_gradient` the reverse-mode gradients of given functionals through it (optionally
JIT-compiled by CasADi, not cached), for checks and measurements.

Only entries of ``c`` are design entries: the initial state ``z0`` and the per-sample
inputs ``seq`` are held fixed, so a parameter that also moves the initial state or the
joint reference (the link lengths, through the inverse kinematics) is refused by the
caller (:func:`~cobot_design.tuning.gradient.check_param_variables`).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal, overload

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK
from ..simulation import _cache
from ..simulation._cache import CacheRefused
from ..simulation._compile import cache_key, cflags, find_compiler, verified_library
from ..simulation.loop import Simulator

__all__ = [
    "N_ACC",
    "augmented_step",
    "initial_accumulators",
    "ForwardSensitivity",
    "ReverseSensitivity",
    "sensitivity",
    "vm_value_and_jacobian",
    "vm_gradient",
    "compile_count",
]

#: Number of cost accumulators appended to the simulator state.
N_ACC = 6

_COMPILES = 0  # C compilations done by this process (the disk cache test reads it)
_LOCK = threading.Lock()
# CasADi's symbolic construction is not thread-safe (reference counts): one build at a time
BUILD_LOCK = CASADI_LOCK  # CasADi construction is not thread-safe (cobot_design._threads)
_LOADED: dict[tuple, _Compiled] = {}


def compile_count() -> int:
    """Number of C compilations of sensitivity libraries done by this process.

    Returns
    -------
    int
        Incremented only when no cached library matched (a cache hit does not count).
    """
    return _COMPILES


def augmented_step(sim: Simulator) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """The step with the cost accumulators, as SX expressions.

    Parameters
    ----------
    sim : Simulator

    Returns
    -------
    za, c, seq, h : casadi.SX
        Symbols: augmented state ``(sim.z.size + N_ACC)``, constants, one per-sample
        input row, temperatures ``(tau_e [mm], tau_r [-])``.
    za_next : casadi.SX
        The next augmented state (module docstring for the accumulators).
    """
    nz = sim.z.size
    za = ca.SX.sym("za", nz + N_ACC)
    c = ca.SX.sym("c", sim.c.size)
    sk = ca.SX.sym("seq", sim.seq.size)
    h = ca.SX.sym("h", 2)
    z_next, y = sim.step(za[:nz], c, sk)
    a = za[nz:]
    tau_e, tau_r = h[0], h[1]
    e = 1e3 * y[sim.y["path_error"]]  # mm
    w = y[sim.y["w_s"]]
    r = w / c[sim.c["w_max"]]
    # log-sum-exp with a running shift (derivations/smooth_run_cost.md, Eq. (2))
    M_e = ca.fmax(a[1], e)
    S_e = a[2] * ca.exp((a[1] - M_e) / tau_e) + ca.exp((e - M_e) / tau_e)
    M_r = ca.fmax(a[4], ca.mmax(ca.fabs(r)))
    S_r = a[5] * ca.exp((a[4] - M_r) / tau_r)
    for j in range(r.numel()):
        S_r += ca.exp((r[j] - M_r) / tau_r) + ca.exp((-r[j] - M_r) / tau_r)
    a_next = ca.vertcat(a[0] + e**2, M_e, S_e, a[3] + ca.sumsqr(w), M_r, S_r)
    return za, c, sk, h, ca.vertcat(z_next, a_next)


def initial_accumulators() -> np.ndarray:
    """Accumulators before the first sample: zero sums, shift 0, empty ``S``.

    Returns
    -------
    numpy.ndarray, (N_ACC,)
        With ``M = 0`` and ``S = 0`` the first sample's update gives
        ``S = exp((x_0 - M_0)/tau)`` with ``M_0 = max(0, x_0)`` (errors and speed
        ratios are non-negative), the log-sum-exp of one sample.
    """
    return np.zeros(N_ACC)


_DRIVERS = r"""

/* ---- cobot_design: sample loops of the augmented step and its derivatives ------- */
/* ok(): finite state and |dq| <= max_speed (the simulator's divergence test). */
static int PFX_ok(const casadi_real* z, casadi_real max_speed) {
  casadi_int i;
  for (i = 0; i < NZA; ++i) if (!(z[i] - z[i] == 0)) return 0;
  for (i = DQ0; i < DQ1; ++i) if (z[i] > max_speed || z[i] < -max_speed) return 0;
  return 1;
}

/* Forward mode: za and dza = dza/dd (NZA x ND, column-major) carried over n samples.
   The run uses the constants c; the tangents are those of the step with the constants
   c_d (c itself, or c with exact angles: the straight-through quantiser), taken along
   the run. Returns the number of good samples (n if none diverged). */
CASADI_SYMBOL_EXPORT casadi_int PFX_forward(const casadi_real* za0, const casadi_real* c,
    const casadi_real* c_d, const casadi_real* seq, const casadi_real* h,
    casadi_real* za_out, casadi_real* dza_out, casadi_int n, casadi_real max_speed) {
  casadi_real w[SZ_W + 1], za[NZA], zn[NZA], zs[NZA], dza[NZA * ND], dzn[NZA * ND];
  casadi_int iw[SZ_IW + 1];
  const casadi_real* arg[SZ_ARG + 1];
  casadi_real* res[SZ_RES + 1];
  casadi_int k, i, done = n;
  for (i = 0; i < NZA; ++i) za[i] = za0[i];
  for (i = 0; i < NZA * ND; ++i) dza[i] = 0;
  for (k = 0; k < n; ++k) {
    arg[0] = za; arg[1] = dza; arg[2] = c_d; arg[3] = seq + k * NSEQ; arg[4] = h;
    res[0] = c_d == c ? zn : zs; res[1] = dzn;
    FWD(arg, res, iw, w, 0);
    if (c_d != c) {
      arg[0] = za; arg[1] = c; arg[2] = seq + k * NSEQ; arg[3] = h;
      res[0] = zn;
      STEP(arg, res, iw, w, 0);
    }
    if (!PFX_ok(zn, max_speed)) { done = k; break; }
    for (i = 0; i < NZA; ++i) za[i] = zn[i];
    for (i = 0; i < NZA * ND; ++i) dza[i] = dzn[i];
  }
  for (i = 0; i < NZA; ++i) za_out[i] = za[i];
  for (i = 0; i < NZA * ND; ++i) dza_out[i] = dza[i];
  return done;
}

/* Reverse mode, pass 1: the run, storing za_k (k = 0..n-1) column by column in traj. */
CASADI_SYMBOL_EXPORT casadi_int PFX_record(const casadi_real* za0, const casadi_real* c,
    const casadi_real* seq, const casadi_real* h, casadi_real* traj, casadi_real* za_out,
    casadi_int n, casadi_real max_speed) {
  casadi_real w[SZ_W + 1], za[NZA], zn[NZA];
  casadi_int iw[SZ_IW + 1];
  const casadi_real* arg[SZ_ARG + 1];
  casadi_real* res[SZ_RES + 1];
  casadi_int k, i, done = n;
  for (i = 0; i < NZA; ++i) za[i] = za0[i];
  for (k = 0; k < n; ++k) {
    for (i = 0; i < NZA; ++i) traj[k * NZA + i] = za[i];
    arg[0] = za; arg[1] = c; arg[2] = seq + k * NSEQ; arg[3] = h;
    res[0] = zn;
    STEP(arg, res, iw, w, 0);
    if (!PFX_ok(zn, max_speed)) { done = k; break; }
    for (i = 0; i < NZA; ++i) za[i] = zn[i];
  }
  for (i = 0; i < NZA; ++i) za_out[i] = za[i];
  return done;
}

/* Reverse mode, pass 2: NM adjoints (NZA x NM, column-major) of za_n swept back to
   za_0 through the step with constants c (c_d of the forward mode) along the recorded
   run; the adjoints of c accumulated in adj_c (NC x NM). */
CASADI_SYMBOL_EXPORT void PFX_backward(const casadi_real* c, const casadi_real* seq,
    const casadi_real* h, const casadi_real* traj, const casadi_real* adj_n,
    casadi_real* adj_c, casadi_int n) {
  casadi_real w[SZ_W + 1], adj[NZA * NM], adj_p[NZA * NM], ac[NC * NM];
  casadi_int iw[SZ_IW + 1];
  const casadi_real* arg[SZ_ARG + 1];
  casadi_real* res[SZ_RES + 1];
  casadi_int k, i;
  for (i = 0; i < NZA * NM; ++i) adj[i] = adj_n[i];
  for (i = 0; i < NC * NM; ++i) adj_c[i] = 0;
  for (k = n - 1; k >= 0; --k) {
    arg[0] = traj + k * NZA; arg[1] = c; arg[2] = seq + k * NSEQ; arg[3] = h; arg[4] = adj;
    res[0] = adj_p; res[1] = ac;
    REV(arg, res, iw, w, 0);
    for (i = 0; i < NZA * NM; ++i) adj[i] = adj_p[i];
    for (i = 0; i < NC * NM; ++i) adj_c[i] += ac[i];
  }
}
"""


def _functions(sim: Simulator, idx: tuple[int, ...], n_adj: int) -> list[ca.Function]:
    za, c, sk, h, za_next = augmented_step(sim)
    nza, nc = za.numel(), c.numel()
    x = ca.vertcat(za, c)
    tag = hashlib.sha256(sim.step.serialize().encode()).hexdigest()[:10]
    step = ca.Function(f"cg_step_{tag}", [za, c, sk, h], [za_next])
    fns = [step]
    if idx:
        dza = ca.SX.sym("dza", nza, len(idx))
        E = np.zeros((nc, len(idx)))
        E[list(idx), range(len(idx))] = 1.0
        fwd = ca.jtimes(za_next, x, ca.vertcat(dza, ca.DM(E)))
        fns.append(ca.Function(f"cg_fwd_{tag}", [za, dza, c, sk, h], [za_next, fwd]))
    if n_adj:
        adj = ca.SX.sym("adj", nza, n_adj)
        rev = ca.jtimes(za_next, x, adj, True)
        fns.append(ca.Function(f"cg_rev_{tag}", [za, c, sk, h, adj], [rev[:nza, :], rev[nza:, :]]))
    return fns


def _library(sim: Simulator, idx: tuple[int, ...], n_adj: int) -> tuple[Path, str]:
    """Generate, compile (or find cached) and return the library and its functions."""
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found: compiled sensitivities are unavailable")
    fns = _functions(sim, idx, n_adj)
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("sens.c", {"with_header": False})
        for f in fns:
            gen.add(f)
        gen.generate(tmp + os.sep)  # a folder prefix: no chdir, which threads would race
        code = (Path(tmp) / "sens.c").read_text()
    sz = {k: max(getattr(f, k)() for f in fns) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
    step = fns[0]
    names = {"STEP": step.name()}
    if idx:
        names["FWD"] = fns[1].name()
    if n_adj:
        names["REV"] = fns[-1].name()
    digest_src = code  # the functions; the driver is added below and hashed with them
    pfx = "cgs_" + hashlib.sha256(digest_src.encode()).hexdigest()[:12]
    dq = sim.z["dq"]
    subs = {
        "PFX": pfx,
        "SZ_W": sz["sz_w"],
        "SZ_IW": sz["sz_iw"],
        "SZ_ARG": sz["sz_arg"],
        "SZ_RES": sz["sz_res"],
        "NZA": sim.z.size + N_ACC,
        "NSEQ": sim.seq.size,
        "NC": sim.c.size,
        "ND": max(len(idx), 1),
        "NM": max(n_adj, 1),
        "DQ0": dq.start,
        "DQ1": dq.stop,
        **names,
    }
    driver = _DRIVERS
    if not idx:  # drop the forward driver
        driver = (
            driver.split("/* Forward mode")[0]
            + "/* Reverse mode"
            + driver.split("/* Reverse mode", 1)[1]
        )
    if not n_adj:
        driver = driver.split("/* Reverse mode")[0]
    for key in sorted(subs, key=len, reverse=True):
        driver = driver.replace(key, str(subs[key]))
    marker = '#ifdef __cplusplus\n} /* extern "C" */'
    code = code.replace(marker, driver + "\n" + marker) if marker in code else code + driver
    src = code.encode()
    flags = cflags()
    name = f"sens_{cache_key(src, [cc, *flags])}.so"
    try:
        return _verified(src, cc, flags, _cache.open_cache_dir(), name), pfx
    except (CacheRefused, OSError) as exc:
        warnings.warn(
            f"compiled-loop cache folder {_cache.cache_dir()} refused ({exc}): "
            "building the sensitivities in a private temporary folder",
            RuntimeWarning,
            stacklevel=3,
        )
    return _verified(src, cc, flags, _cache.private_dir(), name), pfx


def _verified(src: bytes, cc: str, flags: list[str], folder: Path, name: str) -> Path:
    """The library ``folder/name``, verified by the simulation cache, built if needed.

    A write that fails without naming its file (a full disk; ``EFBIG`` beyond
    ``RLIMIT_FSIZE``: "File too large", found by ``benchmarks/soak_tune.py``) is raised
    again naming the library.
    """
    try:
        out = verified_library(src, cc, flags, folder, name, on_build=_count_compile)
    except OSError as exc:
        if exc.filename is None and exc.errno is not None:
            raise OSError(exc.errno, exc.strerror or str(exc), str(folder / name)) from None
        raise
    if out is None:
        raise RuntimeError(f"compiling the sensitivities {name} with {cc} failed")
    return out


def _count_compile() -> None:
    global _COMPILES
    _COMPILES += 1


class _Compiled:
    """Common part: the loaded library and the sizes."""

    def __init__(self, sim: Simulator, idx: tuple[int, ...], n_adj: int) -> None:
        self.sim = sim
        self.idx = tuple(int(i) for i in idx)
        self.n_adj = int(n_adj)
        self.nza = sim.z.size + N_ACC
        self.nc = sim.c.size
        self.nseq = sim.seq.size
        self.library, pfx = _library(sim, self.idx, self.n_adj)
        self._lib = ctypes.CDLL(str(self.library))
        self._pfx = pfx

    def _entry(self, name: str, n_ptr: int, tail: list) -> Any:  # a ctypes foreign function
        f = getattr(self._lib, f"{self._pfx}_{name}")
        f.argtypes = [ctypes.c_void_p] * n_ptr + tail
        return f

    def _check(self, za0: np.ndarray, c: np.ndarray, seq: np.ndarray, n: int):
        za0 = np.ascontiguousarray(za0, dtype=float)
        c = np.ascontiguousarray(c, dtype=float)
        seq = np.ascontiguousarray(seq, dtype=float)
        if za0.size != self.nza or c.size != self.nc:
            raise ValueError(f"za0 needs {self.nza} and c {self.nc} entries")
        if seq.ndim != 2 or seq.shape[1] != self.nseq or seq.shape[0] < n:
            raise ValueError(f"seq must be (>= {n}, {self.nseq}), got {seq.shape}")
        return za0, c, seq


class ForwardSensitivity(_Compiled):
    """Forward-mode sensitivities ``dza_N / dc[idx]`` of the run (module docstring).

    Parameters
    ----------
    sim : Simulator
    idx : tuple of int
        Entries of the constants vector ``c`` to differentiate with respect to.
    """

    def __init__(self, sim: Simulator, idx: tuple[int, ...]) -> None:
        if not idx:
            raise ValueError("idx must name at least one entry of c")
        super().__init__(sim, idx, 0)
        self._fwd = self._entry("forward", 7, [ctypes.c_longlong, ctypes.c_double])
        self._fwd.restype = ctypes.c_longlong

    def __call__(
        self,
        za0: np.ndarray,
        c: np.ndarray,
        seq: np.ndarray,
        h: Any,
        n: int,
        max_speed: float = np.inf,
        c_deriv: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """Run ``n`` samples; the final augmented state and its derivatives.

        Parameters
        ----------
        za0 : numpy.ndarray, (nza,)
            Initial state with the accumulators (:func:`initial_accumulators`).
        c : numpy.ndarray, (nc,)
        seq : numpy.ndarray, (>= n, nseq)
        h : array_like, (2,)
            Temperatures ``(tau_e [mm], tau_r)``.
        n : int
            Samples.
        max_speed : float
            Divergence bound on ``|dq|``, rad/s.
        c_deriv : numpy.ndarray, optional
            Constants of the step whose tangents are propagated along the run (default
            ``c``); ``c`` with ``resolution = 0`` is the straight-through quantiser.

        Returns
        -------
        za_n : numpy.ndarray, (nza,)
        dza_n : numpy.ndarray, (nza, len(idx))
        n_done : int
            Good samples (``< n`` when the run diverged).
        """
        za0, c, seq = self._check(za0, c, seq, n)
        cd = c if c_deriv is None else self._check(za0, c_deriv, seq, n)[1]
        h = np.ascontiguousarray(h, dtype=float)
        za = np.empty(self.nza)
        dza = np.empty((len(self.idx), self.nza))  # column-major (nza, nd)
        done = self._fwd(
            za0.ctypes.data,
            c.ctypes.data,
            cd.ctypes.data,
            seq.ctypes.data,
            h.ctypes.data,
            za.ctypes.data,
            dza.ctypes.data,
            int(n),
            float(max_speed),
        )
        return za, dza.T.copy(), int(done)


class ReverseSensitivity(_Compiled):
    """Reverse-mode gradients of ``n_adj`` linear functionals of ``za_N`` (module docstring).

    Parameters
    ----------
    sim : Simulator
    n_adj : int
        Number of adjoint directions swept together.
    """

    def __init__(self, sim: Simulator, n_adj: int) -> None:
        if n_adj < 1:
            raise ValueError(f"n_adj must be >= 1, got {n_adj}")
        super().__init__(sim, (), n_adj)
        self._record = self._entry("record", 6, [ctypes.c_longlong, ctypes.c_double])
        self._record.restype = ctypes.c_longlong
        self._backward = self._entry("backward", 6, [ctypes.c_longlong])
        self._backward.restype = None

    def record(
        self,
        za0: np.ndarray,
        c: np.ndarray,
        seq: np.ndarray,
        h: Any,
        n: int,
        max_speed: float = np.inf,
    ) -> tuple[np.ndarray, int, tuple]:
        """Pass 1: run ``n`` samples storing the trajectory.

        Parameters
        ----------
        za0, c, seq, h, n, max_speed
            As :meth:`ForwardSensitivity.__call__`.

        Returns
        -------
        za_n : numpy.ndarray, (nza,)
        n_done : int
        tape : tuple
            What :meth:`backward` needs.
        """
        za0, c, seq = self._check(za0, c, seq, n)
        h = np.ascontiguousarray(h, dtype=float)
        traj = np.empty((int(n), self.nza))
        za = np.empty(self.nza)
        done = self._record(
            za0.ctypes.data,
            c.ctypes.data,
            seq.ctypes.data,
            h.ctypes.data,
            traj.ctypes.data,
            za.ctypes.data,
            int(n),
            float(max_speed),
        )
        return za, int(done), (c, seq, h, traj, int(n))

    def backward(
        self, tape: tuple, adj_n: np.ndarray, c_deriv: np.ndarray | None = None
    ) -> np.ndarray:
        """Pass 2: the adjoints of ``c`` for the seeds ``adj_n`` on ``za_N``.

        Parameters
        ----------
        tape : tuple
            From :meth:`record`.
        adj_n : numpy.ndarray, (nza, n_adj)
            Seeds: column ``j`` is the gradient of functional ``j`` w.r.t. ``za_N``.
        c_deriv : numpy.ndarray, optional
            Constants of the step differentiated along the recorded run (default: the
            run's; see :meth:`ForwardSensitivity.__call__`).

        Returns
        -------
        numpy.ndarray, (nc, n_adj)
            Column ``j``: the gradient of functional ``j`` with respect to ``c``.
        """
        c, seq, h, traj, n = tape
        if c_deriv is not None:
            c = np.ascontiguousarray(c_deriv, dtype=float)
            if c.size != self.nc:
                raise ValueError(f"c_deriv needs {self.nc} entries")
        adj = np.ascontiguousarray(np.asarray(adj_n, dtype=float).reshape(self.nza, self.n_adj).T)
        out = np.empty((self.n_adj, self.nc))
        self._backward(
            c.ctypes.data,
            seq.ctypes.data,
            h.ctypes.data,
            traj.ctypes.data,
            adj.ctypes.data,
            out.ctypes.data,
            int(n),
        )
        return out.T.copy()


@overload
def sensitivity(
    sim: Simulator, mode: Literal["forward"], idx: tuple[int, ...], n_adj: int
) -> ForwardSensitivity: ...
@overload
def sensitivity(
    sim: Simulator, mode: Literal["reverse"], idx: tuple[int, ...], n_adj: int
) -> ReverseSensitivity: ...
def sensitivity(sim: Simulator, mode: str, idx: tuple[int, ...], n_adj: int) -> _Compiled:
    """A loaded (cached in memory and on disk) sensitivity library.

    Parameters
    ----------
    sim : Simulator
    mode : {"forward", "reverse"}
    idx : tuple of int
        Design entries of ``c`` (forward mode).
    n_adj : int
        Adjoint directions (reverse mode).

    Returns
    -------
    ForwardSensitivity or ReverseSensitivity
    """
    tag = hashlib.sha256(sim.step.serialize().encode()).hexdigest()
    key = (tag, mode, tuple(idx) if mode == "forward" else (), n_adj if mode == "reverse" else 0)
    with _LOCK:
        obj = _LOADED.get(key)
    if obj is None:
        if mode not in ("forward", "reverse"):
            raise ValueError(f"mode must be 'forward' or 'reverse', got {mode!r}")
        with BUILD_LOCK:
            with _LOCK:
                obj = _LOADED.get(key)
            if obj is None:
                if mode == "forward":
                    obj = ForwardSensitivity(sim, tuple(idx))
                else:
                    obj = ReverseSensitivity(sim, n_adj)
                with _LOCK:
                    _LOADED[key] = obj
    return obj


def vm_value_and_jacobian(
    sim: Simulator,
    idx: Sequence[int],
    za0: np.ndarray,
    c: np.ndarray,
    seq: np.ndarray,
    h: Any,
    n: int,
) -> tuple[np.ndarray, np.ndarray]:
    """``za_N`` and ``dza_N / dc[idx]`` through CasADi's virtual machine (for checks).

    Parameters
    ----------
    sim : Simulator
    idx : sequence of int
    za0, c, seq, h, n
        As :meth:`ForwardSensitivity.__call__`.

    Returns
    -------
    za_n : numpy.ndarray, (nza,)
    dza_n : numpy.ndarray, (nza, len(idx))
    """
    za, cs, sk, hs, za_next = augmented_step(sim)
    step = ca.Function("astep", [za, cs, sk, hs], [za_next])
    acc = step.mapaccum("acc", int(n), [0], [0])
    d = ca.MX.sym("d", len(idx))
    cm = ca.MX.sym("c", sim.c.size)
    parts = [cm[i] for i in range(sim.c.size)]
    for j, i in enumerate(idx):
        parts[i] = d[j]
    z0 = ca.MX.sym("z0", za.numel())
    sq = ca.MX.sym("seq", sim.seq.size, int(n))
    hm = ca.MX.sym("h", 2)
    zN = acc(z0, ca.vertcat(*parts), sq, hm)[:, -1]
    F = ca.Function("F", [d, z0, cm, sq, hm], [zN], ["d", "z0", "c", "seq", "h"], ["zN"])
    G = F.factory("G", ["d", "z0", "c", "seq", "h"], ["zN", "jac:zN:d"])
    c = np.asarray(c, dtype=float)
    out = G(c[list(idx)], za0, c, np.asarray(seq, dtype=float)[: int(n)].T, h)
    return np.array(out[0]).ravel(), np.array(out[1])


def vm_gradient(
    sim: Simulator,
    idx: Sequence[int],
    za0: np.ndarray,
    c: np.ndarray,
    seq: np.ndarray,
    h: Any,
    n: int,
    seeds: np.ndarray,
    jit: bool = False,
) -> tuple[ca.Function, np.ndarray]:
    """Gradients of ``seeds^T za_N`` w.r.t. ``c[idx]`` by reverse mode in CasADi (checks).

    The uncompiled counterpart of :meth:`ReverseSensitivity.backward`: the augmented
    step ``mapaccum``-ed over ``n`` samples, ``casadi.jacobian`` of the ``m`` functionals
    (reverse mode, ``m`` adjoints), in CasADi's virtual machine or, with ``jit``, compiled
    by CasADi's own JIT (``compiler="shell"``, ``-O1``; rebuilt by every call: the cost
    issue 13 measured, for comparison with the cached libraries).

    Parameters
    ----------
    sim : Simulator
    idx : sequence of int
        Design entries of ``c``.
    za0, c, seq, h, n
        As :meth:`ForwardSensitivity.__call__`.
    seeds : numpy.ndarray, (nza, m)
        Column ``j``: the gradient of functional ``j`` with respect to ``za_N``.
    jit : bool
        Compile the gradient Function with CasADi's JIT.

    Returns
    -------
    f : casadi.Function
        ``f(d, z0, c, seq, h) -> (m, len(idx))`` Jacobian (reusable for timing).
    grad : numpy.ndarray, (len(idx), m)
        Column ``j``: the gradient of functional ``j``.
    """
    za, cs, sk, hs, za_next = augmented_step(sim)
    step = ca.Function("astep", [za, cs, sk, hs], [za_next])
    acc = step.mapaccum("acc", int(n), [0], [0])
    d = ca.MX.sym("d", len(idx))
    cm = ca.MX.sym("c", sim.c.size)
    parts = [cm[i] for i in range(sim.c.size)]
    for j, i in enumerate(idx):
        parts[i] = d[j]
    z0 = ca.MX.sym("z0", za.numel())
    sq = ca.MX.sym("seq", sim.seq.size, int(n))
    hm = ca.MX.sym("h", 2)
    seeds = np.asarray(seeds, dtype=float).reshape(za.numel(), -1)
    L = ca.mtimes(ca.DM(seeds).T, acc(z0, ca.vertcat(*parts), sq, hm)[:, -1])
    opts: dict[str, Any] = {}
    if jit:
        opts = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"]}}
    f = ca.Function("vm_grad", [d, z0, cm, sq, hm], [ca.jacobian(L, d)], opts)
    c = np.asarray(c, dtype=float)
    out = f(c[list(idx)], za0, c, np.asarray(seq, dtype=float)[: int(n)].T, h)
    return f, np.array(out).T
