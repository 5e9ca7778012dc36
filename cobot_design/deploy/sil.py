r"""Software in the loop: the exported, compiled C controller step against the simulated world.

:func:`run_sil` runs a simulation in which the controller is the C code a board would
run: the on-board step (:mod:`cobot_design.deploy.onboard`) written by
:func:`~cobot_design.deploy.onboard_c.export_onboard_c`, compiled with the local C
compiler (as the simulation's own loop is, :mod:`cobot_design.simulation._compile`)
and called through ``ctypes``, sample by sample. The world is the simulator's other half:
at each sample ``t_k = k T_s``

1. the encoders read the plant (:attr:`~cobot_design.simulation.loop.Simulator.measure_function`:
   quantised angles ``q_meas``);
2. the C step ``NAME_step_signals(q_meas, t_k, state, w_s_cmd, signals)`` gives the
   command (its state lives in a numpy buffer; it was initialised by the C
   ``NAME_step_init`` from the first reading);
3. the plant, the motor and the human advance over ``[t_k, t_k + T_s]`` under the held
   command (:attr:`~cobot_design.simulation.loop.Simulator.plant_function`, compiled to
   C as well, a library of its own).

The logs are assembled in the simulator's layout and turned into a normal
:class:`~cobot_design.simulation.SimulationResult` (``metadata["backend"] == "sil"``)
by :meth:`~cobot_design.simulation.PreparedRun.result`. Compared with
:func:`~cobot_design.simulate` of the same settings, the joint angles agree to round-off
(``tests/deploy/test_sil.py``; the figures are in ``docs/code-export.md``).
"""

from __future__ import annotations

import ctypes
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK
from ..codegen.c_export import silence_unused_parameters
from ..simulation import PreparedRun, SimulationResult, _cache, prepare
from ..simulation._compile import cache_key, cflags, find_compiler, verified_library
from ..simulation.human import HumanModel
from ..simulation.loop import SimulatorRun
from .onboard import OnboardStep, check_prepare_options, onboard_step_for
from .onboard_c import export_onboard_c
from .reference import ChainIK

__all__ = ["CompiledStep", "compile_onboard", "run_sil", "run_sil_for"]

_PD = ctypes.POINTER(ctypes.c_double)


def _ptr(a: np.ndarray) -> Any:
    return a.ctypes.data_as(_PD)


def _library(src: str, name: str) -> Path:
    """Compile ``src`` (one C file) into a verified shared library in the cache."""
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("software in the loop needs a C compiler (none of $CC, cc, gcc, clang)")
    flags = cflags()
    data = src.encode()
    lib_name = f"{name}_{cache_key(data, [cc, *flags])}.so"
    for folder in (_cache.open_cache_dir, _cache.private_dir):
        try:
            lib = verified_library(data, cc, flags, folder(), lib_name)
        except (_cache.CacheRefused, OSError):
            continue  # the cache folder refused: the private one
        if lib is None:
            break
        return lib
    raise RuntimeError(f"compiling {name} failed (see the warning)")


@dataclass
class CompiledStep:
    """The exported C step, compiled and loaded (:func:`compile_onboard`).

    Attributes
    ----------
    step : OnboardStep
        What was exported.
    library : pathlib.Path
        The shared library.
    source : str
        The C that was compiled (the exported ``NAME.c`` with ``NAME.h`` inlined).
    """

    step: OnboardStep
    library: Path
    source: str

    def __post_init__(self) -> None:
        self._lib = ctypes.CDLL(str(self.library))
        N = self.step.name
        self._step = getattr(self._lib, f"{N}_step_signals")
        self._init = getattr(self._lib, f"{N}_step_init")
        n_ptr = 5 if self.step.ideal_velocity else 4
        self._step.argtypes = [_PD] * (n_ptr - 3) + [ctypes.c_double] + [_PD] * 3
        self._step.restype = ctypes.c_int
        self._init.argtypes = [_PD] * 3
        self._init.restype = ctypes.c_int

    def init(self, q_meas: np.ndarray, dq0: np.ndarray) -> np.ndarray:
        """``NAME_step_init``: the state for a first reading, rad, and velocity, rad/s.

        Parameters
        ----------
        q_meas, dq0 : numpy.ndarray, (N,)

        Returns
        -------
        numpy.ndarray, (n_x,)
        """
        q = np.ascontiguousarray(q_meas, dtype=float)
        v = np.ascontiguousarray(dq0, dtype=float)
        x = np.zeros(self.step.state_size)
        if self._init(_ptr(q), _ptr(v), _ptr(x)) != 0:
            raise RuntimeError("the C initialisation returned an error")
        return x

    def __call__(
        self,
        q_meas: np.ndarray,
        t: float,
        state: np.ndarray,
        w_s_cmd: np.ndarray,
        signals: np.ndarray,
        dq_meas: np.ndarray | None = None,
    ) -> None:
        """``NAME_step_signals``: one sample; ``state``, ``w_s_cmd``, ``signals`` written.

        Parameters
        ----------
        q_meas : numpy.ndarray, (N,)
            Encoder angles, rad (C-contiguous float64).
        t : float
            Time, s.
        state : numpy.ndarray, (n_x,)
            Updated in place.
        w_s_cmd, signals : numpy.ndarray
            Outputs (G,) rad/s and (n_signals,).
        dq_meas : numpy.ndarray, optional
            Measured velocities, rad/s (ideal velocity sensing only).
        """
        args = [_ptr(q_meas)] + ([_ptr(dq_meas)] if dq_meas is not None else [])
        if self._step(*args, float(t), _ptr(state), _ptr(w_s_cmd), _ptr(signals)) != 0:
            raise RuntimeError("the C step returned an error")


def compile_onboard(step: OnboardStep, out_dir: str | Path | None = None) -> CompiledStep:
    """Export the step's C (:func:`~.onboard_c.export_onboard_c`), compile and load it.

    Parameters
    ----------
    step : OnboardStep
    out_dir : path-like, optional
        Where to write the exported files (a temporary folder by default).

    Returns
    -------
    CompiledStep

    Raises
    ------
    RuntimeError
        No C compiler, or the compilation failed.
    """
    with tempfile.TemporaryDirectory(prefix="cobot_sil_") as tmp:
        out = export_onboard_c(step, tmp if out_dir is None else out_dir)
        header = out.header.read_text()
        source = out.source.read_text().replace(f'#include "{step.name}.h"', header)
    return CompiledStep(step, _library(source, f"sil_{step.name}"), source)


class _World:
    """The plant and encoders compiled in C (one library), called through ctypes."""

    def __init__(self, prep: PreparedRun) -> None:
        sim = prep.sim
        self.plant, self.measure = sim.plant_function, sim.measure_function
        with CASADI_LOCK:
            plant = ca.Function(
                "sil_plant", self.plant.sx_in(), self.plant.call(self.plant.sx_in())
            )
            meas = ca.Function(
                "sil_measure", self.measure.sx_in(), self.measure.call(self.measure.sx_in())
            )
            cg = ca.CodeGenerator("sil_world", {"with_header": False, "verbose": False})
            cg.add(plant)
            cg.add(meas)
            src = silence_unused_parameters(cg.dump())
        lib = ctypes.CDLL(str(_library(src, "sil_world")))
        self._fns = {}
        for f in (plant, meas):
            fn = getattr(lib, f.name())
            fn.restype = ctypes.c_int
            sz_arg, sz_res, sz_iw, sz_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
            self._fns[f.name()] = (
                fn,
                (_PD * max(1, sz_arg))(),
                (_PD * max(1, sz_res))(),
                (ctypes.c_longlong * max(1, sz_iw))(),
                np.zeros(max(1, sz_w)),
            )

    def call(self, name: str, ins: Sequence[np.ndarray], outs: Sequence[np.ndarray]) -> None:
        fn, arg, res, iw, w = self._fns[name]
        for i, a in enumerate(ins):
            arg[i] = _ptr(a)
        for j, b in enumerate(outs):
            res[j] = _ptr(b)
        if fn(arg, res, iw, _ptr(w), 0) != 0:
            raise RuntimeError(f"{name} returned an error")


def run_sil_for(
    prep: PreparedRun,
    gains: dict[str, float] | Sequence[float] | np.ndarray | None = None,
    human: str | HumanModel | None = None,
    *,
    compiled: CompiledStep | None = None,
    chain_ik: ChainIK = "exact",
) -> SimulationResult:
    """Software in the loop for a prepared structure (module notes).

    Parameters
    ----------
    prep : PreparedRun
        From :func:`cobot_design.simulation.prepare`.
    gains : dict or array_like, optional
        Controller gains (the controller's defaults otherwise).
    human : str or HumanModel, optional
        The human (default: the settings').
    compiled : CompiledStep, optional
        A step compiled for ``prep`` and ``gains`` (compiled here by default).
    chain_ik : {"exact", "table"}
        Time-indexed reference of a chain of N > 2 links
        (:func:`~cobot_design.deploy.reference.time_reference`).

    Returns
    -------
    SimulationResult
        As :func:`~cobot_design.simulate` returns it; ``metadata["backend"]`` is
        ``"sil"``.
    """
    t0 = time.perf_counter()
    sim = prep.sim
    if compiled is None:
        compiled = compile_onboard(onboard_step_for(prep, gains, chain_ik=chain_ik))
    world = _World(prep)
    z0, c, seq = prep.initial_vectors(gains=gains, human=human)
    c = np.ascontiguousarray(c, dtype=float)
    n = prep.n_samples
    xp0, _ = sim.split_state(z0)
    xp = np.ascontiguousarray(xp0, dtype=float)
    xp_next = np.empty_like(xp)
    N, G = prep.model.n_links, prep.model.n_gears
    q_meas, q, dq, X = np.empty(N), np.empty(N), np.empty(N), np.empty(2)
    world.call("sil_measure", [xp, c], [q_meas, q, dq, X])
    state = compiled.init(q_meas, prep.dq0)
    u = np.empty(G)
    # the signals of each sample written straight into their rows (C-contiguous)
    yp_all = np.full((n, sim.yp.size), np.nan)
    sig_all = np.full((n, compiled.step.signals.size), np.nan)
    seq = np.ascontiguousarray(seq[:n], dtype=float)
    ideal = compiled.step.ideal_velocity
    max_speed = prep.settings["max_joint_speed"]
    dq_cols = sim.yp["dq"]
    n_valid, diverged = n, None
    for k in range(n):
        row, yp, sig = seq[k], yp_all[k], sig_all[k]
        world.call("sil_measure", [xp, c], [q_meas, q, dq, X])
        compiled(q_meas, row[0], state, u, sig, dq if ideal else None)
        world.call("sil_plant", [xp, u, c, row], [xp_next, yp])
        speed = float(np.max(np.abs(yp[dq_cols])))
        if not speed <= max_speed or not np.isfinite(sig).all() or not np.isfinite(yp).all():
            n_valid = k
            bad = not (np.isfinite(sig).all() and np.isfinite(yp).all())
            diverged = "non-finite state" if bad else f"joint speed above {max_speed:g} rad/s"
            break
        xp, xp_next = xp_next, xp
    logs = np.full((sim.y.size, n), np.nan)
    for name in sim.yp.slices:
        logs[sim.y[name]] = yp_all[:, sim.yp[name]].T
    for name in compiled.step.signals.slices:
        if name in sim.y.slices:
            logs[sim.y[name]] = sig_all[:, compiled.step.signals[name]].T
    run = SimulatorRun(logs, n_valid, diverged, time.perf_counter() - t0, "sil")
    return prep.result(run, gains, human)


def run_sil(
    path: Any = "circle",
    controller: Any = None,
    human: str | HumanModel | None = None,
    *,
    gains: dict[str, float] | Sequence[float] | np.ndarray | None = None,
    settings: Any = "prototype",
    chain_ik: ChainIK = "exact",
    **options: Any,
) -> SimulationResult:
    """Simulate with the exported C controller step in the loop (module notes).

    Parameters
    ----------
    path, controller, human
        As for :func:`cobot_design.simulate`.
    gains : dict or array_like, optional
        Controller gains.
    settings : RunSettings or str
        Run settings (default ``"prototype"``: encoders and a filtered difference, as
        on a board).
    chain_ik : {"exact", "table"}
        Time-indexed reference of a chain of N > 2 links.
    **options
        Further keyword arguments of :func:`cobot_design.simulation.prepare`
        (``params``, ``reference``, ``t_f``, ``T_s``, ...).

    Returns
    -------
    SimulationResult

    Raises
    ------
    RuntimeError
        No C compiler.
    ValueError
        What :func:`cobot_design.simulate` rejects.
    """
    args = () if controller is None else (controller,)
    # only the split halves of the loop are used: no need to compile the loop itself
    options.setdefault("backend", "vm")
    check_prepare_options(options, "run_sil")
    prep = prepare(path, *args, settings=settings, **options)
    return run_sil_for(prep, gains, human, chain_ik=chain_ik)
