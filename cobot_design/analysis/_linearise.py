"""The linearisation machinery shared by :mod:`.linear` and :mod:`.linear_maps`.

Package-private (``linearise_batch``): the method, its equations and references are in
:mod:`cobot_design.analysis.linear`'s docstring; this module holds the loop it linearises
(:class:`Loop`), the Jacobians of one step, the structural reduction and the batch
linearisation (:func:`linearise_batch`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import numpy as np
import scipy.linalg

from .._threads import CASADI_LOCK
from .._validate import real_array
from ..control.base import Controller
from ..paths.curves import Curve
from ..simulation.human import HumanModel, get_human
from ..simulation.run import PreparedRun, prepare
from . import _batched
from ._batched import dense, evaluate
from ._compiled import CompiledLinearisation, compile_linearisation

Input = Literal["force", "q_d"]
Output = Literal["X", "e_n", "w_s"]
#: Input channels of the linear model (:mod:`.linear` notes).
INPUTS: tuple[str, ...] = ("force", "q_d")
#: Output channels of the linear model (:mod:`.linear` notes).
OUTPUTS_LINEAR: tuple[str, ...] = ("X", "e_n", "w_s")
# Tolerances of the structural checks: exact zeros from AD are exact; the invariant
# G A = G holds to round-off of the RK4 step (about 1e-13 in practice).
ZERO = 0.0
INVARIANT_TOL = 1e-8
#: Step Jacobians of one call from which the linearisation is compiled to C (about 1.5 s
#: of CasADi's virtual machine, what building the library costs once; it is cached).
NATIVE_WORK = 50_000


def finite_times(name: str, t: Any) -> np.ndarray:
    """One or more finite times, s, as a 1-d array."""
    arr = np.atleast_1d(real_array(name, t, unit="s"))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty sequence of times in s, got {t!r}")
    return arr


def layout_state_names(layout) -> list[str]:
    names = []
    for k, s in layout.slices.items():
        n = s.stop - s.start
        names += [k] if n == 1 else [f"{k}[{i}]" for i in range(n)]
    return names


# -- the loop: operating points and Jacobians ------------------------------------------
@dataclass
class Loop:
    """A prepared closed loop with its nominal vectors and Jacobian Functions (internal)."""

    prep: PreparedRun
    human: HumanModel
    gains: np.ndarray
    z0: np.ndarray
    c: np.ndarray
    c_lin: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    jac: ca.Function = field(repr=False)
    out_jac: ca.Function = field(repr=False)
    input_names: list[str] = field(default_factory=list)
    output_names: list[str] = field(default_factory=list)
    input_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    #: What was built for this loop: mapped Functions (:mod:`._batched`), window
    #: integrators, the compiled library (:meth:`native`).
    maps: dict = field(default_factory=dict, repr=False)

    @property
    def sim(self):
        return self.prep.sim

    def native(self, work: int) -> CompiledLinearisation | None:
        """The compiled Jacobians and step (:mod:`._compiled`), when worth building.

        ``work`` is the number of step evaluations the caller is about to make. The
        library is built (or loaded from the cache) once per loop, on the first call
        with ``work >= NATIVE_WORK``; ``None`` before that, on the virtual-machine
        backend, or when the library cannot be built: the callers then evaluate in
        CasADi's virtual machine (the same numbers).
        """
        if "native" not in self.maps:
            if self.sim.compiled is None:
                self.maps["native"] = None
            elif work >= NATIVE_WORK:
                self.maps["native"] = compile_linearisation(
                    [self.jac, self.out_jac], self.sim.step
                )
        return self.maps.get("native")

    def window_integrator(self, n: int) -> ca.Function:
        """``n`` steps of the loop (``mapaccum``), built once per ``n``."""
        key = ("window", n)
        if key not in self.maps:
            with CASADI_LOCK:
                self.maps[key] = self.prep.step_function().mapaccum("lin_window", n)
        return self.maps[key]

    def states(self, ks: Sequence[int] | np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """The nominal state ``z_k`` (before step ``k``) at each sample index of ``ks``.

        Advanced by :meth:`~cobot_design.simulation.run.PreparedRun.advance`: exactly
        the state the simulator holds (same Function, same order).
        """
        seq = self.prep.seq_ref
        c = self.c if c is None else c
        order = np.argsort(ks)
        out = np.empty((len(ks), self.sim.z.size))
        z, pos = self.z0.copy(), 0
        for j in order:
            k = int(ks[j])
            if k > pos:
                z, pos = self.prep.advance(z, c, seq[pos:k]), k
            out[j] = z
        return out


def prepare_loop(
    path: str | os.PathLike[str] | Curve,
    controller: str | Controller,
    gains: Any,
    human: str | HumanModel | None,
    inputs: Sequence[str],
    outputs: Sequence[str],
    settings: dict[str, Any],
) -> Loop:
    _check_signals(inputs, outputs)
    prep = prepare(path, controller, **settings)
    if "q_d" in inputs and prep.settings["reference"] != "time":
        raise ValueError("input 'q_d' needs the time-indexed reference (reference='time')")
    human = get_human(prep.run_settings.human if human is None else human)
    g_vec = prep.controller.gain_vector(gains)
    z0, c, _ = prep.initial_vectors(g_vec, human)
    sim = prep.sim
    c_lin = c.copy()
    c_lin[sim.c["resolution"]] = 0.0  # ideal angles for the Jacobians (module notes)

    zs = ca.SX.sym("z", sim.z.size)
    cs = ca.SX.sym("c", sim.c.size)
    ss = ca.SX.sym("seq", sim.seq.size)
    # the carried curve points are functions of the progresses (Simulator.carried), not
    # states of the loop: the step reads them as such, so A holds d/ds through them
    z_in = ca.SX(zs)
    for block, progress in sim.carried.items():
        z_in[sim.z[block]] = sim.curve_point(zs[sim.z[progress]], cs)
    z_next, _ = prep.step_function()(z_in, cs, ss)
    input_names: list[str] = []
    for name in inputs:
        sl = sim.seq["noise"] if name == "force" else sim.seq["q_d"]
        n = sl.stop - sl.start
        input_names += (
            [f"F_{a}" for a in "xy"] if name == "force" else [f"q_d[{i}]" for i in range(n)]
        )
    jac = ca.Function(
        "loop_jacobian",
        [zs, cs, ss],
        [ca.jacobian(z_next, zs), ca.jacobian(z_next, ss)],
        ["z", "c", "seq"],
        ["A", "B_seq"],
    )

    out_jac, output_names = _output_jacobian(prep, zs, cs, outputs)
    # the input columns of B inside the seq Jacobian
    idx = []
    for name in inputs:
        sl = sim.seq["noise"] if name == "force" else sim.seq["q_d"]
        idx += list(range(sl.start, sl.stop))
    return Loop(
        prep,
        human,
        g_vec,
        z0,
        c,
        c_lin,
        tuple(inputs),
        tuple(outputs),
        jac,
        out_jac,
        input_names,
        output_names,
        np.array(idx, dtype=int),
    )


def _check_signals(inputs: Sequence[str], outputs: Sequence[str]) -> None:
    """Refuse an empty or unknown input or output name of :func:`prepare_loop`."""
    for name, value, allowed in (("inputs", inputs, INPUTS), ("outputs", outputs, OUTPUTS_LINEAR)):
        if isinstance(value, str) or not len(value):
            raise ValueError(
                f"{name} must be a non-empty sequence of {list(allowed)}, got {value!r}"
            )
        for v in value:
            if v not in allowed:
                raise ValueError(f"unknown {name[:-1]} {v!r}; choose from {list(allowed)}")


def _output_jacobian(
    prep: PreparedRun, zs: ca.SX, cs: ca.SX, outputs: Sequence[str]
) -> tuple[ca.Function, list[str]]:
    """``C = dy/dz`` (nearest path point held fixed, module notes) and the output names."""
    sim = prep.sim
    model, curve = prep.model, prep.curve
    fns = model.functions
    p = cs[sim.c["p"]]
    q = zs[sim.z["q"]]
    s_fix = ca.SX.sym("s_fix")
    ys, output_names = [], []
    X = fns["forward_kinematics"](q, p)
    for name in outputs:
        if name == "X":
            ys.append(X)
            output_names += ["x", "y"]
        elif name == "e_n":
            P, dP = curve.functions["P"](s_fix), curve.functions["dP"](s_fix)
            t_hat = dP / ca.norm_2(dP)
            n_hat = ca.vertcat(-t_hat[1], t_hat[0])
            ys.append(ca.dot(n_hat, X - P))
            output_names.append("e_n")
        else:
            xm = zs[sim.z["xm"]]
            nm = prep.motor.n_states
            for g in range(model.n_gears):
                ys.append(prep.motor.speed(xm[g * nm : (g + 1) * nm]))
                output_names.append("w_s" if model.n_gears == 1 else f"w_s[{g}]")
    yv = ca.vertcat(*ys)
    out_jac = ca.Function(
        "loop_output_jacobian", [zs, cs, s_fix], [ca.jacobian(yv, zs)], ["z", "c", "s"], ["C"]
    )
    return out_jac, output_names


def sample_indices(prep: PreparedRun, times: np.ndarray, name: str = "times") -> np.ndarray:
    """Sample indices of ``times`` (s), rounded to the grid; ValueError outside the run."""
    t_last = (prep.n_samples - 2) * prep.T_s
    bad = times[(times < -0.5 * prep.T_s) | (times > t_last + 0.5 * prep.T_s)]
    if bad.size:
        raise ValueError(
            f"{name} must lie within the run, 0 <= t <= {t_last:g} s (t_f = "
            f"{prep.settings['t_f']:g} s, T_s = {prep.T_s:g} s); got t = {float(bad[0])!r} s"
        )
    return np.clip(np.rint(times / prep.T_s).astype(int), 0, prep.n_samples - 2)


def step_jacobians(
    loop: Loop, Z: np.ndarray, C_const: np.ndarray, ks: np.ndarray, workers: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched ``A, B, C`` at states ``Z`` (n, nz), constants ``C_const`` (n, nc), samples ks.

    Over the batch (the gain grid of a stability map, or the points along a path), on
    ``workers`` threads: in compiled C once :meth:`Loop.native` has built it, else by
    mapped calls of CasADi's virtual machine (:mod:`._batched`); the same numbers.
    """
    sim, seq = loop.sim, loop.prep.seq_ref
    s_h = Z[:, sim.z["s_h"]][:, 0]
    native = loop.native(len(ks))
    if native is not None:
        A_nz, Bs_nz = native.evaluate(loop.jac.name(), [Z, C_const, seq[ks]], workers)
        (C_nz,) = native.evaluate(loop.out_jac.name(), [Z, C_const, s_h], workers)
    else:
        A_nz, Bs_nz = evaluate(loop.maps, loop.jac, [Z, C_const, seq[ks]], workers)
        (C_nz,) = evaluate(loop.maps, loop.out_jac, [Z, C_const, s_h], workers)
    A = dense(A_nz, loop.jac.sparsity_out(0))
    B = dense(Bs_nz, loop.jac.sparsity_out(1))[:, :, loop.input_idx]
    C = dense(C_nz, loop.out_jac.sparsity_out(0))
    return A, B, C


def reduce_structure(loop: Loop, A: np.ndarray, C: np.ndarray) -> tuple:
    """Masks of the structural modes (module notes): ``(keep, V, structural, note)``."""
    sim, model = loop.sim, loop.prep.model
    names = layout_state_names(sim.z)
    nz = sim.z.size
    # the carried curve points are functions of the progresses: no modes of their own
    cached = {i for b in sim.carried for i in range(sim.z[b].start, sim.z[b].stop)}
    keep = [i for i in range(nz) if i not in cached]
    structural: list[dict[str, Any]] = []
    changed = True
    while changed:
        changed = False
        for i in list(keep):
            others = [j for j in keep if j != i]
            read = np.any(A[:, others, i] != ZERO) or np.any(C[:, :, i] != ZERO)
            if not read:
                keep.remove(i)
                diag = A[:, i, i]
                structural.append(
                    {
                        "state": names[i],
                        "eigenvalue": float(diag[np.argmax(np.abs(diag))]),
                        "reason": "unread: no other state or output depends on it",
                    }
                )
                changed = True
    # gear invariant rows over the kept states: G = [.., A (dq), -S C_m (xm), ..]
    Ag, Sg = model.gear_matrix()
    Cm = loop.prep.motor.C[0]
    nm = loop.prep.motor.n_states
    G = np.zeros((model.n_gears, nz))
    dq, xm = sim.z["dq"], sim.z["xm"]
    G[:, dq] = Ag
    for g in range(model.n_gears):
        for h in range(model.n_gears):
            G[g, xm.start + h * nm : xm.start + (h + 1) * nm] = -Sg[g, h] * Cm
    Gk = G[:, keep]
    A_keep = A[:, keep][:, :, keep]
    scale = max(1.0, float(np.abs(A_keep).max()))
    err = float(np.abs(Gk @ A_keep - Gk).max()) / scale
    lost = np.abs(G).sum(axis=1) - np.abs(Gk).sum(axis=1)
    note = ""
    if err <= INVARIANT_TOL and np.all(lost == 0):
        V = scipy.linalg.null_space(Gk)
        for g in range(model.n_gears):
            structural.append(
                {
                    "state": "A dq - S w_s" + ("" if model.n_gears == 1 else f"[{g}]"),
                    "eigenvalue": 1.0,
                    "reason": "gear constraint invariant (Eq. 1), conserved exactly; "
                    f"|G A - G| = {err:.1e}",
                }
            )
    else:
        V = np.eye(len(keep))
        note = f"gear invariant not exact here (|G A - G| = {err:.1e}): not masked"
    return np.array(keep, dtype=int), V, structural, note


def eigenvalues_of(Ar: np.ndarray) -> np.ndarray:
    """Eigenvalues of a stack of matrices, each row sorted by decreasing ``|z|``."""
    ev = np.linalg.eigvals(Ar)
    idx = np.argsort(-np.abs(ev) - 1e-12 * ev.imag, axis=-1, kind="stable")
    return np.take_along_axis(ev, idx, axis=-1)


def window_exponents(
    loop: Loop,
    Z0: np.ndarray,
    Cs: np.ndarray,
    k: int,
    n: int,
    *,
    c_traj: np.ndarray | None = None,
    workers: int = 1,
) -> tuple[np.ndarray, list]:
    r"""Finite-time Lyapunov exponents of the reduced loop over ``n`` samples from ``k``.

    For each row ``g`` (a state ``Z0[g]`` at sample ``k`` and simulator constants
    ``Cs[g]``), the nominal trajectory is continued for ``n`` samples, the reduced
    Jacobians ``A_r`` along it are multiplied with QR re-orthonormalisation
    (:math:`A_{r,j} Q_{j} = Q_{j+1} R_{j}`), and the exponents are
    :math:`\lambda_i = \sum_j \ln |R_{j,ii}| / (n T_s)`, 1/s, sorted decreasingly: the
    growth rates of the time-varying linear loop over the window, which frozen-time
    eigenvalues only approximate. With ``c_traj`` every row follows the one trajectory
    from ``Z0[0]`` with constants ``c_traj`` (the frozen operating point) and only the
    Jacobians use ``Cs``.

    The rows go in groups of :data:`WINDOW_JACOBIANS` Jacobians (the structural
    reduction is that of each group's Jacobians; the memory of a group is bounded); the
    trajectories and the Jacobians of a group are evaluated as mapped calls on
    ``workers`` threads (:mod:`._batched`), and the QR products of consecutive groups
    go in stacks of up to :data:`QR_JACOBIANS` Jacobians (fewer, larger batched QR
    calls). Rows whose reduced loop has fewer modes than the widest are NaN-padded.
    Returns the exponents ``(len(Z0), modes)`` and the structural modes of the last
    group.
    """
    if k + n > loop.prep.n_samples:
        raise ValueError(
            f"the window of {n} samples from t = {k * loop.prep.T_s:g} s runs "
            f"past the end of the run ({loop.prep.settings['t_f']:g} s)"
        )
    G = len(Z0)
    loop.native(G * n)  # compile the Jacobians when the whole window is worth it
    per = max(1, WINDOW_JACOBIANS // n)
    stack_rows = max(per, QR_JACOBIANS // n)
    shared = (
        None if c_traj is None else _trajectories(loop, Z0[:1], c_traj[None, :], k, n, workers)
    )
    parts: list[np.ndarray] = []
    pending: list[np.ndarray] = []
    structural: list = []
    for a in range(0, G, per):
        rows = slice(a, min(a + per, G))
        if shared is None:
            traj = _trajectories(loop, Z0[rows], Cs[rows], k, n, workers)
        else:
            traj = np.repeat(shared, rows.stop - rows.start, axis=0)
        Ar, structural = _reduced_window(loop, traj, Cs[rows], k, n, workers)
        if pending and (
            pending[0].shape[2:] != Ar.shape[2:] or sum(map(len, pending)) + len(Ar) > stack_rows
        ):
            parts.append(_qr_exponents(np.concatenate(pending), loop.prep.T_s))
            pending = []
        pending.append(Ar)
    parts.append(_qr_exponents(np.concatenate(pending), loop.prep.T_s))
    width = max(p.shape[1] for p in parts)
    lam = np.full((G, width), np.nan)
    row = 0
    for p in parts:
        lam[row : row + len(p), : p.shape[1]] = p
        row += len(p)
    return lam, structural


#: Jacobians per group of :func:`window_exponents` (bounds the memory of a group).
WINDOW_JACOBIANS = 4000
#: Jacobians per stack of batched QR products in :func:`window_exponents`.
QR_JACOBIANS = 16000


def _trajectories(
    loop: Loop, starts: np.ndarray, consts: np.ndarray, k: int, n: int, workers: int
) -> np.ndarray:
    """``(len(starts), n, nz)``: the states of samples ``k .. k + n - 1`` of each row."""
    seq, nz = loop.prep.seq_ref, loop.sim.z.size
    native = loop.native(0)  # built by window_exponents when the window is worth it
    if native is not None:
        return native.trajectories(starts, consts, seq[k : k + n - 1], workers)
    traj = starts[:, None, :]
    if n > 1:
        rows = np.ascontiguousarray(seq[k : k + n - 1]).ravel()
        zs, _ = evaluate(
            loop.maps,
            loop.window_integrator(n - 1),
            # column-major (nc, n - 1) and (nseq, n - 1) per row: the sample-major rows
            [starts, np.tile(consts, (1, n - 1)), np.broadcast_to(rows, (len(starts), rows.size))],
            workers,
            block=max(1, _batched.BLOCK // (n - 1)),
        )
        traj = np.concatenate([traj, zs.reshape(len(starts), n - 1, nz)], axis=1)
    return traj


def _reduced_window(
    loop: Loop, traj: np.ndarray, Cs: np.ndarray, k: int, n: int, workers: int
) -> tuple[np.ndarray, list]:
    """Reduced Jacobians ``(G, n, r, r)`` along ``traj`` and the structural modes."""
    G, nz = len(traj), loop.sim.z.size
    c_lin = Cs.copy()
    c_lin[:, loop.sim.c["resolution"]] = 0.0
    Zw = traj.reshape(G * n, nz)  # gain-major
    Cw = np.repeat(c_lin, n, axis=0)
    ks = np.tile(np.arange(k, k + n), G)
    A, _, C = step_jacobians(loop, Zw, Cw, ks, workers)
    keep, V, structural, _ = reduce_structure(loop, A, C)
    r = V.shape[1]
    return (V.T @ A[:, keep][:, :, keep] @ V).reshape(G, n, r, r), structural


def _qr_exponents(Ar: np.ndarray, T_s: float) -> np.ndarray:
    """Exponents, 1/s, of the products of ``Ar`` ``(G, n, r, r)`` (NaN where not finite)."""
    G, n, r = Ar.shape[:3]
    finite = np.all(np.isfinite(Ar.reshape(G, -1)), axis=1)
    Ar = np.where(finite[:, None, None, None], Ar, 0.0)
    Q = np.repeat(np.eye(r)[None], G, axis=0)
    total = np.zeros((G, r))
    with np.errstate(divide="ignore"):
        for j in range(n):
            Q, R = np.linalg.qr(Ar[:, j] @ Q)
            total += np.log(np.abs(np.diagonal(R, axis1=1, axis2=2)))
    lam = np.sort(total / (n * T_s), axis=1)[:, ::-1]
    lam[~finite] = np.nan
    return lam


def saturated_at(
    loop: Loop, Z: np.ndarray, ks: np.ndarray, c: np.ndarray, workers: int = 1
) -> np.ndarray:
    sim, step, S = loop.sim, loop.prep.step_function(), loop.prep.seq_ref[ks]
    native = loop.native(len(ks))
    if native is not None:
        _, Y = native.evaluate(step.name(), [Z, c, S], workers)
    else:
        _, Y = evaluate(loop.maps, step, [Z, c, S], workers)
    return (Y[:, sim.y["sat_speed"]][:, 0] > 0.5) | (Y[:, sim.y["sat_accel"]][:, 0] > 0.5)


def plain_data(obj: Any) -> Any:
    """JSON-normalised copy (tuples to lists), so saved and loaded metadata compare equal."""
    return json.loads(json.dumps(obj))


def loop_metadata(loop: Loop) -> dict[str, Any]:
    prep = loop.prep
    return {
        "path": prep.curve.name,
        "controller": prep.controller.name,
        "gain_names": list(prep.controller.gain_names),
        "gains": loop.gains.tolist(),
        "human": loop.human.describe(),
        "sensors": prep.sensors.describe(),
        "motor": prep.motor.describe(),
        "params": {
            "type": type(prep.model.params).__name__,
            "values": prep.model.params.symbol_values(),
        },
        "T_s": prep.T_s,
        "t_f": prep.settings["t_f"],
        "reference": prep.settings["reference"],
        "inputs": list(loop.inputs),
        "outputs": list(loop.outputs),
        "linearised_with": "ideal angles (quantisation as noise), saturation inactive",
    }


def linearise_batch(
    loop: Loop, Z: np.ndarray, Cc: np.ndarray, ks: np.ndarray, workers: int = 1
) -> dict[str, Any]:
    """Full and reduced models and eigenvalues for a batch (internal, shared by the maps)."""
    A, B, C = step_jacobians(loop, Z, Cc, ks, workers)
    keep, V, structural, note = reduce_structure(loop, A, C)
    Ak = A[:, keep][:, :, keep]
    A_r = V.T @ Ak @ V
    B_r = V.T @ B[:, keep, :]
    C_r = C[:, :, keep] @ V
    D = np.zeros((len(ks), C.shape[1], B.shape[2]))
    finite = np.all(np.isfinite(A_r), axis=(1, 2))
    if not finite.all():  # eigvals refuses it with "Array must not contain infs or NaNs"
        k = int(np.asarray(ks)[np.argmin(finite)])
        raise ValueError(
            f"the linearised step at t = {k * loop.prep.T_s:g} s is not finite: the run "
            f"diverges there (simulate reports it); no operating point to linearise"
        )
    ev = eigenvalues_of(A_r)
    return {
        "A": A,
        "B": B,
        "C": C,
        "D": D,
        "keep": keep,
        "V": V,
        "A_r": A_r,
        "B_r": B_r,
        "C_r": C_r,
        "D_r": D.copy(),
        "eigenvalues": ev,
        "structural": structural,
        "note": note,
    }
