r"""Linearisation of the sampled closed loop about a nominal run, as python-control models.

The closed loop of :mod:`cobot_design.simulation.loop` is one CasADi Function per
sample, ``step(z, c, seq) -> (z_next, y)``: sensing, controller, zero-order hold, motor
and the plant of Eq. (1) of [1]_ integrated over ``T_s``, with the human in the loop.
Its Jacobians give the discrete-time linear model of the loop about a trajectory,

.. math::

    \delta z_{k+1} = A_k\,\delta z_k + B_k\,\delta u_k, \qquad
    \delta y_k = C_k\,\delta z_k + D_k\,\delta u_k,

    A_k = \partial z_{k+1}/\partial z_k, \quad B_k = \partial z_{k+1}/\partial u_k, \quad
    C_k = \partial y_k/\partial z_k,

evaluated exactly (CasADi's algorithmic differentiation of the very step the simulator
runs, RK4 stages included) and returned as ``control.StateSpace(A, B, C, D, T_s)``.

Operating point
    The loop is time-varying: the human moves the cobot along the path, so there is no
    equilibrium. The operating point at sample ``k`` is the state ``z_k`` of a nominal
    simulated run (same path, controller, gains, human, sensors and motor) at
    ``t_k = k T_s``; the eigenvalues of ``A_k`` are *frozen-time* eigenvalues, which
    describe the loop over times where it varies slowly compared with its own modes (the
    paper's circle takes 30 s; the loop's fast modes are 10-100 1/s). They are neither
    necessary nor sufficient for the stability of the time-varying loop; the tests and
    the README compare them with simulation.
Inputs (``inputs``)
    ``"force"``: an additive perturbation of the human force on the end effector, N
    (x, y), held over the sample (the ``noise`` entry of the step: it enters the plant
    through ``J^T F``, Eq. (1)); ``"q_d"``: a perturbation of the desired joint angles,
    rad (time-indexed reference only).
Outputs (``outputs``)
    ``"X"``: end-effector position, m (x, y); ``"e_n"``: the signed normal path error
    ``n_k . (X - P(s_k))``, m, with ``s_k`` and the unit normal ``n_k`` (the tangent
    turned by +90 degrees) of the nominal run's nearest path point held fixed, which is
    the smooth first-order version of the distance to the path (the distance itself,
    ``|X - P|``, has no derivative on the path); ``"w_s"``: motor speed, rad/s. The
    outputs are read at the start of the sample, so ``D = 0``.

Non-smooth pieces
    *Encoder quantisation* has derivative zero almost everywhere: differentiated as is
    it would cut the feedback. The Jacobians are therefore taken with ideal angles
    (resolution 0) about the operating point of the quantised nominal run; quantisation
    is left out of the linear model as additive measurement noise of variance
    :math:`\Delta^2/12` per joint (:math:`\Delta = 2\pi/\mathrm{counts}`).
    *Saturation* (motor speed clip, acceleration limit) is linearised in its inactive
    region; a point where it is active is flagged (``saturated``) because the
    linear model there has no feedback through the saturated channel. *Kinks* (the
    ``|.|`` and ``max`` of Omega, Eq. (9)) get CasADi's one-sided derivative.

Structural modes
    Two kinds of eigenvalues carry no information on stability and are masked from the
    reduced model ``(A_r, B_r, C_r, D_r)`` (and listed in ``structural``):

    - *unread states*: states no other state nor output depends on (the energy
      integrals ``E``, ``s_r`` for a time-indexed reference, the held command when the
      law does not read it, the previous angles with ideal velocities, ``s_h`` when the
      human does not push along the tangent); their column of ``A_k`` is
      ``A_k[i, i] e_i``, so their eigenvalue ``A_k[i, i]`` (1 for integrals, 0 for
      copies) splits off exactly;
    - *the gear invariant*: ``g = A \dot q - S w_s`` (Eq. (1): the constraint's
      residual, ``S w_s = S C_m x_m``) is conserved exactly by the integrator
      (:mod:`cobot_design.simulation.loop`), so ``G A_k = G`` with ``G = dg/dz``: an
      eigenvalue exactly 1 with left eigenvector ``G^T``. The reduced model is the
      restriction to the invariant subspace ``ker G`` (the constraint-consistent
      perturbations), ``A_r = V^T A V`` with ``V`` an orthonormal basis of ``ker G``.

    The physical marginal mode of a passive mechanism with nobody holding it (e.g. the
    position along the path with the ``"none"`` human) is *not* masked: it is an
    eigenvalue near 1 of the reduced model.

Frozen-time eigenvalues and the time-varying loop
    Along the paper's circle with its gains, the frozen-time spectral radius ranges
    over 0.99836-1.00833 (growth rates -1.6 to +8.3 1/s) although the run converges:
    two slow "steering" modes vary with the path as fast as they evolve, and Omega
    (Eq. (9)) switches the corrected joint. Finite-time Lyapunov exponents over a
    window (the reduced Jacobians along the run multiplied with QR
    re-orthonormalisation, :func:`_window_exponents`) describe the time-varying loop;
    :mod:`cobot_design.analysis.linear_maps` uses them for the gain maps.

Eigenvalues ``z`` are reported with the equivalent continuous poles
``s = ln(z) / T_s`` (1/s), damping ratios ``zeta = -Re(s) / |s|`` and the spectral
radius ``rho = max |z|``; a point is stable when ``rho < 1 - tol``.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import casadi as ca
import control
import numpy as np
import scipy.linalg

from .._pairs import check_arrays
from .._validate import positive, real_array
from ..control.base import Controller
from ..paths.curves import Curve
from ..simulation.human import Human, get_human
from ..simulation.simulate import PreparedRun, prepare
from ._results_io import SavedResult
from .manipulability import _frozen

__all__ = [
    "INPUTS",
    "OUTPUTS_LINEAR",
    "STABILITY_TOL",
    "LinearisedLoop",
    "linearise_loop",
    "continuous_poles",
    "damping_ratio",
]

Input = Literal["force", "q_d"]
Output = Literal["X", "e_n", "w_s"]
#: Input channels of the linear model (module notes).
INPUTS: tuple[str, ...] = ("force", "q_d")
#: Output channels of the linear model (module notes).
OUTPUTS_LINEAR: tuple[str, ...] = ("X", "e_n", "w_s")
#: A point is stable when its spectral radius is below ``1 - STABILITY_TOL``.
STABILITY_TOL = 1e-6
# Tolerances of the structural checks: exact zeros from AD are exact; the invariant
# G A = G holds to round-off of the RK4 step (about 1e-13 in practice).
_ZERO = 0.0
_INVARIANT_TOL = 1e-8


# -- small helpers ----------------------------------------------------------------------
def continuous_poles(z: np.ndarray, T_s: float) -> np.ndarray:
    r"""Equivalent continuous poles ``s = ln(z) / T_s``, 1/s (principal branch).

    A zero eigenvalue (a pure delay) maps to ``-inf``.

    Parameters
    ----------
    z : numpy.ndarray
        Discrete-time eigenvalues.
    T_s : float
        Sample period, s.

    Returns
    -------
    numpy.ndarray
        Complex continuous poles, 1/s, of the shape of ``z``.

    Examples
    --------
    >>> continuous_poles(np.array([np.exp(-0.01), 0.0]), 1e-3).real.round(6).tolist()
    [-10.0, -inf]
    """
    z = np.asarray(z, dtype=complex)
    zero = z == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(np.where(zero, 1.0, z)) / T_s
    return np.where(zero, -np.inf + 0j, s)


def damping_ratio(s: np.ndarray) -> np.ndarray:
    r"""Damping ratio ``zeta = -Re(s) / |s|`` of continuous poles (1 at ``-inf``, 0 at 0).

    Parameters
    ----------
    s : numpy.ndarray
        Continuous poles, 1/s.

    Returns
    -------
    numpy.ndarray
        Damping ratios, of the shape of ``s``.

    Examples
    --------
    >>> damping_ratio(np.array([-2.0, 1j, -1 + 1j])).round(4).tolist()
    [1.0, -0.0, 0.7071]
    """
    s = np.asarray(s, dtype=complex)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = -s.real / np.abs(s)
    zeta = np.where(np.isinf(s.real) & (s.real < 0), 1.0, zeta)
    return np.where(np.abs(s) == 0, 0.0, zeta)


def _finite_time(name: str, t: Any) -> np.ndarray:
    """One or more finite times, s, as a 1-d array."""
    arr = np.atleast_1d(real_array(name, t, unit="s"))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty sequence of times in s, got {t!r}")
    return arr


def _state_names(layout) -> list[str]:
    names = []
    for k, s in layout.slices.items():
        n = s.stop - s.start
        names += [k] if n == 1 else [f"{k}[{i}]" for i in range(n)]
    return names


# -- the loop: operating points and Jacobians ------------------------------------------
@dataclass
class _Loop:
    """A prepared closed loop with its nominal vectors and Jacobian Functions (internal)."""

    prep: PreparedRun
    human: Human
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

    @property
    def sim(self):
        return self.prep.sim

    def states(self, ks: Sequence[int], c: np.ndarray | None = None) -> np.ndarray:
        """The nominal state ``z_k`` (before step ``k``) at each sample index of ``ks``.

        Advanced by :meth:`~cobot_design.simulation.simulate.PreparedRun.advance`: exactly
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


def _prepare_loop(
    path: str | os.PathLike[str] | Curve,
    controller: str | Controller,
    gains: Any,
    human: str | Human,
    inputs: Sequence[str],
    outputs: Sequence[str],
    settings: dict[str, Any],
) -> _Loop:
    for name, value, allowed in (("inputs", inputs, INPUTS), ("outputs", outputs, OUTPUTS_LINEAR)):
        if isinstance(value, str) or not len(value):
            raise ValueError(f"{name} must be a non-empty sequence of {list(allowed)}, "
                             f"got {value!r}")  # fmt: skip
        for v in value:
            if v not in allowed:
                raise ValueError(f"unknown {name[:-1]} {v!r}; choose from {list(allowed)}")
    prep = prepare(path, controller, **settings)
    if "q_d" in inputs and prep.settings["reference"] != "time":
        raise ValueError("input 'q_d' needs the time-indexed reference (reference='time')")
    human = get_human(human)
    g_vec = prep.controller.gain_vector(gains)
    z0, c, _ = prep.initial_vectors(g_vec, human)
    sim = prep.sim
    c_lin = c.copy()
    c_lin[sim.c["resolution"]] = 0.0  # ideal angles for the Jacobians (module notes)

    zs = ca.SX.sym("z", sim.z.size)
    cs = ca.SX.sym("c", sim.c.size)
    ss = ca.SX.sym("seq", sim.seq.size)
    z_next, _ = prep.step_function()(zs, cs, ss)
    input_names: list[str] = []
    for name in inputs:
        sl = sim.seq["noise"] if name == "force" else sim.seq["q_d"]
        n = sl.stop - sl.start
        input_names += ([f"F_{a}" for a in "xy"] if name == "force"
                        else [f"q_d[{i}]" for i in range(n)])  # fmt: skip
    jac = ca.Function("loop_jacobian", [zs, cs, ss], [ca.jacobian(z_next, zs),
                      ca.jacobian(z_next, ss)], ["z", "c", "seq"], ["A", "B_seq"])  # fmt: skip

    # outputs, with the nominal nearest path point held fixed (module notes)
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
    out_jac = ca.Function("loop_output_jacobian", [zs, cs, s_fix],
                          [ca.jacobian(yv, zs)], ["z", "c", "s"], ["C"])  # fmt: skip
    # the input columns of B inside the seq Jacobian
    idx = []
    for name in inputs:
        sl = sim.seq["noise"] if name == "force" else sim.seq["q_d"]
        idx += list(range(sl.start, sl.stop))
    return _Loop(prep, human, g_vec, z0, c, c_lin, tuple(inputs), tuple(outputs), jac, out_jac,
                 input_names, output_names, np.array(idx, dtype=int))  # fmt: skip


def _sample_indices(prep: PreparedRun, times: np.ndarray, name: str = "times") -> np.ndarray:
    """Sample indices of ``times`` (s), rounded to the grid; ValueError outside the run."""
    t_last = (prep.n_samples - 2) * prep.T_s
    bad = times[(times < -0.5 * prep.T_s) | (times > t_last + 0.5 * prep.T_s)]
    if bad.size:
        raise ValueError(
            f"{name} must lie within the run, 0 <= t <= {t_last:g} s (t_f = "
            f"{prep.settings['t_f']:g} s, T_s = {prep.T_s:g} s); got t = {float(bad[0])!r} s"
        )
    return np.clip(np.rint(times / prep.T_s).astype(int), 0, prep.n_samples - 2)


def _jacobians(
    loop: _Loop, Z: np.ndarray, C_const: np.ndarray, ks: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batched ``A, B, C`` at states ``Z`` (n, nz), constants ``C_const`` (n, nc), samples ks.

    One ``Function.map`` call over the batch (the gain grid of a stability map, or the
    points along a path).
    """
    sim, seq = loop.sim, loop.prep.seq_ref
    n = len(ks)
    S = seq[ks]
    jm = loop.jac.map(n)
    A_all, Bs_all = jm(Z.T, C_const.T, S.T)
    nz = sim.z.size
    A = np.asarray(A_all).reshape(nz, n, nz).transpose(1, 0, 2)
    Bs = np.asarray(Bs_all).reshape(nz, n, sim.seq.size).transpose(1, 0, 2)
    B = Bs[:, :, loop.input_idx]
    s_h = Z[:, sim.z["s_h"]][:, 0]
    om = loop.out_jac.map(n)
    Cm = np.asarray(om(Z.T, C_const.T, s_h[None, :]))
    ny = len(loop.output_names)
    C = Cm.reshape(ny, n, nz).transpose(1, 0, 2)
    return A, B, C


def _structure(loop: _Loop, A: np.ndarray, C: np.ndarray) -> tuple:
    """Masks of the structural modes (module notes): ``(keep, V, structural, note)``."""
    sim, model = loop.sim, loop.prep.model
    names = _state_names(sim.z)
    nz = sim.z.size
    keep = list(range(nz))
    structural: list[dict[str, Any]] = []
    changed = True
    while changed:
        changed = False
        for i in list(keep):
            others = [j for j in keep if j != i]
            read = np.any(A[:, others, i] != _ZERO) or np.any(C[:, :, i] != _ZERO)
            if not read:
                keep.remove(i)
                diag = A[:, i, i]
                structural.append({
                    "state": names[i], "eigenvalue": float(diag[np.argmax(np.abs(diag))]),
                    "reason": "unread: no other state or output depends on it"})  # fmt: skip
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
    if err <= _INVARIANT_TOL and np.all(lost == 0):
        V = scipy.linalg.null_space(Gk)
        for g in range(model.n_gears):
            structural.append({"state": "A dq - S w_s" + ("" if model.n_gears == 1 else f"[{g}]"),
                               "eigenvalue": 1.0,
                               "reason": "gear constraint invariant (Eq. 1), conserved exactly; "
                                         f"|G A - G| = {err:.1e}"})  # fmt: skip
    else:
        V = np.eye(len(keep))
        note = f"gear invariant not exact here (|G A - G| = {err:.1e}): not masked"
    return np.array(keep, dtype=int), V, structural, note


def _eigs(Ar: np.ndarray) -> np.ndarray:
    """Eigenvalues of a stack of matrices, each row sorted by decreasing ``|z|``."""
    ev = np.linalg.eigvals(Ar)
    idx = np.argsort(-np.abs(ev) - 1e-12 * ev.imag, axis=-1, kind="stable")
    return np.take_along_axis(ev, idx, axis=-1)


def _window_exponents(
    loop: _Loop,
    Z0: np.ndarray,
    Cs: np.ndarray,
    k: int,
    n: int,
    *,
    c_traj: np.ndarray | None = None,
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
    """
    sim, seq = loop.sim, loop.prep.seq_ref
    if k + n > loop.prep.n_samples:
        raise ValueError(f"the window of {n} samples from t = {k * loop.prep.T_s:g} s runs "
                         f"past the end of the run ({loop.prep.settings['t_f']:g} s)")  # fmt: skip
    acc = loop.prep.step_function().mapaccum("lin_window", n - 1) if n > 1 else None
    trajs = []
    for g in range(len(Z0)):
        if c_traj is not None and g > 0:
            trajs.append(trajs[0])
            continue
        z, cg = Z0[g], (Cs[g] if c_traj is None else c_traj)
        if acc is None:
            trajs.append(z[None, :])
            continue
        zs, _ = acc(z, ca.repmat(ca.DM(cg), 1, n - 1), seq[k : k + n - 1].T)
        trajs.append(np.vstack([z[None, :], np.asarray(zs).T]))
    G = len(Z0)
    c_lin = Cs.copy()
    c_lin[:, sim.c["resolution"]] = 0.0
    Zw = np.concatenate(trajs)  # (G n, nz), gain-major
    Cw = np.repeat(c_lin, n, axis=0)
    ks = np.tile(np.arange(k, k + n), G)
    A, _, C = _jacobians(loop, Zw, Cw, ks)
    keep, V, structural, _ = _structure(loop, A, C)
    Ar = (V.T @ A[:, keep][:, :, keep] @ V).reshape(G, n, V.shape[1], V.shape[1])
    finite = np.all(np.isfinite(Ar.reshape(G, -1)), axis=1)
    Ar = np.where(finite[:, None, None, None], Ar, 0.0)
    Q = np.repeat(np.eye(V.shape[1])[None], G, axis=0)
    total = np.zeros((G, V.shape[1]))
    with np.errstate(divide="ignore"):
        for j in range(n):
            Q, R = np.linalg.qr(Ar[:, j] @ Q)
            total += np.log(np.abs(np.diagonal(R, axis1=1, axis2=2)))
    lam = np.sort(total / (n * loop.prep.T_s), axis=1)[:, ::-1]
    lam[~finite] = np.nan
    return lam, structural


def _saturated(loop: _Loop, Z: np.ndarray, ks: np.ndarray, c: np.ndarray) -> np.ndarray:
    sim = loop.sim
    n = len(ks)
    fm = loop.prep.step_function().map(n)
    _, Y = fm(Z.T, c.T, loop.prep.seq_ref[ks].T)
    Y = np.asarray(Y)
    return (Y[sim.y["sat_speed"]][0] > 0.5) | (Y[sim.y["sat_accel"]][0] > 0.5)


def _plain(obj: Any) -> Any:
    """JSON-normalised copy (tuples to lists), so saved and loaded metadata compare equal."""
    return json.loads(json.dumps(obj))


def _meta(loop: _Loop) -> dict[str, Any]:
    prep = loop.prep
    return {
        "path": prep.curve.name,
        "controller": prep.controller.name,
        "gain_names": list(prep.controller.gain_names),
        "gains": loop.gains.tolist(),
        "human": loop.human.describe(),
        "sensors": prep.sensors.describe(),
        "motor": prep.motor.describe(),
        "params": {"type": type(prep.model.params).__name__,
                   "values": prep.model.params.symbol_values()},
        "T_s": prep.T_s,
        "t_f": prep.settings["t_f"],
        "reference": prep.settings["reference"],
        "inputs": list(loop.inputs),
        "outputs": list(loop.outputs),
        "linearised_with": "ideal angles (quantisation as noise), saturation inactive",
    }  # fmt: skip


# -- result ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LinearisedLoop(SavedResult):
    r"""The sampled closed loop linearised at points of a nominal run.

    Attributes
    ----------
    t : numpy.ndarray, (n,)
        Times of the operating points, s (on the sample grid).
    k : numpy.ndarray of int, (n,)
        Their sample indices.
    T_s : float
        Sample period, s.
    A, B, C, D : numpy.ndarray, (n, nz, nz), (n, nz, nu), (n, ny, nz), (n, ny, nu)
        The full Jacobians in the simulator's state ``z`` (names in ``state_names``).
    keep : numpy.ndarray of int
        States kept after removing the unread ones.
    V : numpy.ndarray, (len(keep), nr)
        Orthonormal basis of the constraint-consistent subspace ``ker G``.
    A_r, B_r, C_r, D_r : numpy.ndarray
        The reduced model, ``A_r = V^T A[keep, keep] V`` etc. (module notes).
    eigenvalues : numpy.ndarray of complex, (n, nr)
        Eigenvalues of ``A_r``, sorted by decreasing modulus.
    structural : tuple of dict
        The masked modes: state, eigenvalue, reason.
    saturated : numpy.ndarray of bool, (n,)
        The motor's speed or acceleration limit is active at the point.
    X : numpy.ndarray, (n, 2)
        End-effector position at the points, m.
    exponents : numpy.ndarray, (n, nr)
        Finite-time Lyapunov exponents over ``[t, t + window]`` from each point, 1/s,
        decreasing (NaN when no window was asked for; module notes).
    state_names, input_names, output_names : tuple of str
    metadata : dict
        What produced it (path, controller, gains, human, sensors, motor, settings).
    """

    t: np.ndarray
    k: np.ndarray
    T_s: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    keep: np.ndarray
    V: np.ndarray
    A_r: np.ndarray
    B_r: np.ndarray
    C_r: np.ndarray
    D_r: np.ndarray
    eigenvalues: np.ndarray
    structural: tuple
    saturated: np.ndarray
    X: np.ndarray
    exponents: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple
    metadata: dict = field(default_factory=dict)

    @property
    def spectral_radius(self) -> np.ndarray:
        """``max |z|`` of the reduced model at each point."""
        return np.abs(self.eigenvalues).max(axis=1)

    @property
    def continuous_poles(self) -> np.ndarray:
        """Equivalent continuous poles ``ln(z) / T_s``, 1/s, (n, nr)."""
        return continuous_poles(self.eigenvalues, self.T_s)

    @property
    def damping(self) -> np.ndarray:
        """Damping ratios of :attr:`continuous_poles`, (n, nr)."""
        return damping_ratio(self.continuous_poles)

    @property
    def growth_rate(self) -> np.ndarray:
        """Largest ``Re(s) = ln(rho) / T_s`` at each point, 1/s (> 0: a growing mode)."""
        with np.errstate(divide="ignore"):
            return np.log(self.spectral_radius) / self.T_s

    @property
    def stable(self) -> np.ndarray:
        """``rho < 1 - STABILITY_TOL`` at each point (frozen-time)."""
        return self.spectral_radius < 1 - STABILITY_TOL

    def statespace(self, i: int = 0, *, reduced: bool = True) -> control.StateSpace:
        """The linear model at point ``i`` as ``control.StateSpace`` with ``dt = T_s``.

        Parameters
        ----------
        i : int
            Index of the operating point.
        reduced : bool
            The reduced model (structural modes masked) or the full one in ``z``.

        Returns
        -------
        control.StateSpace
            Discrete-time model with the loop's input, output and state names.
        """
        n = self.t.size
        if not isinstance(i, (int, np.integer)) or not -n <= i < n:
            raise ValueError(f"point index must be an integer in [0, {n}), got {i!r}")
        if reduced:
            m = (self.A_r[i], self.B_r[i], self.C_r[i], self.D_r[i])
            states = [f"x{j}" for j in range(self.A_r.shape[1])]
        else:
            m = (self.A[i], self.B[i], self.C[i], self.D[i])
            states = list(self.state_names)
        return control.ss(*m, self.T_s, inputs=list(self.input_names),
                          outputs=list(self.output_names), states=states)  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """Plain numbers: spectral radius range, worst point, slowest damping.

        Returns
        -------
        dict of str to Any
            JSON-able numbers.
        """
        rho = self.spectral_radius
        i = int(np.argmax(rho))
        s = self.continuous_poles
        return {
            "points": int(self.t.size),
            "rho_max": float(rho.max()),
            "rho_min": float(rho.min()),
            "t_rho_max": float(self.t[i]),
            "growth_rate_max_1_s": float(self.growth_rate.max()),
            "stable_fraction": float(np.mean(self.stable)),
            "dominant_poles_at_worst_1_s": [complex(v) for v in s[i][:2]],
            "structural": list(self.structural),
            "saturated_points": int(self.saturated.sum()),
            "window_exponent_max_1_s": (float(np.nanmax(self.exponents[:, 0]))
                                        if np.isfinite(self.exponents).any() else None),
            "window_exponent_min_1_s": (float(np.nanmin(self.exponents[:, 0]))
                                        if np.isfinite(self.exponents).any() else None),
        }  # fmt: skip

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {k: getattr(self, k) for k in ("t", "k", "A", "B", "C", "D", "keep", "V",
                                               "A_r", "B_r", "C_r", "D_r", "eigenvalues",
                                               "saturated", "X", "exponents")}  # fmt: skip
        meta = {"T_s": self.T_s, "structural": list(self.structural),
                "state_names": list(self.state_names), "input_names": list(self.input_names),
                "output_names": list(self.output_names), "metadata": self.metadata}  # fmt: skip
        return meta, arrays

    @classmethod
    def _from_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> LinearisedLoop:
        return cls(**{k: _frozen(v) for k, v in arr.items()}, T_s=float(meta["T_s"]),
                   structural=tuple(meta["structural"]),
                   state_names=tuple(meta["state_names"]),
                   input_names=tuple(meta["input_names"]),
                   output_names=tuple(meta["output_names"]),
                   metadata=meta["metadata"])  # fmt: skip

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
        positive("T_s", meta["T_s"])
        dims = {"nz": len(meta["state_names"]), "nu": len(meta["input_names"]),
                "ny": len(meta["output_names"])}  # fmt: skip
        shapes = {"t": ("n",), "k": ("n",), "A": ("n", "nz", "nz"), "B": ("n", "nz", "nu"),
                  "C": ("n", "ny", "nz"), "D": ("n", "ny", "nu"), "keep": ("nk",),
                  "V": ("nk", "nr"), "A_r": ("n", "nr", "nr"), "B_r": ("n", "nr", "nu"),
                  "C_r": ("n", "ny", "nr"), "eigenvalues": ("n", "nr"), "saturated": ("n",),
                  "X": ("n", 2)}  # fmt: skip
        # the times, sample indices and the models at them are what the analysis is of
        check_arrays(arr, shapes, dims=dims, finite=("t", "k", "keep", "A", "B", "C"),
                     bools=("saturated",), complex_ok=("eigenvalues",))  # fmt: skip


def _linearise(loop: _Loop, Z: np.ndarray, Cc: np.ndarray, ks: np.ndarray) -> dict[str, Any]:
    """Full and reduced models and eigenvalues for a batch (internal, shared by the maps)."""
    A, B, C = _jacobians(loop, Z, Cc, ks)
    keep, V, structural, note = _structure(loop, A, C)
    Ak = A[:, keep][:, :, keep]
    A_r = V.T @ Ak @ V
    B_r = V.T @ B[:, keep, :]
    C_r = C[:, :, keep] @ V
    D = np.zeros((len(ks), C.shape[1], B.shape[2]))
    ev = _eigs(A_r)
    return {"A": A, "B": B, "C": C, "D": D, "keep": keep, "V": V, "A_r": A_r, "B_r": B_r,
            "C_r": C_r, "D_r": D.copy(), "eigenvalues": ev, "structural": structural,
            "note": note}  # fmt: skip


def linearise_loop(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = "velocity-ratio",
    *,
    gains: dict[str, float] | Sequence[float] | None = None,
    human: str | Human = "leader",
    times: Sequence[float] | np.ndarray | None = None,
    n_points: int = 61,
    inputs: Sequence[Input] = ("force",),
    outputs: Sequence[Output] = ("X", "e_n", "w_s"),
    window: float | None = None,
    **settings: Any,
) -> LinearisedLoop:
    r"""Linearise the sampled closed loop at points of a nominal run (module notes).

    Parameters
    ----------
    path, controller
        As in :func:`cobot_design.simulate` (a preset name, a file or a Curve; a
        registered controller name or an instance).
    gains : dict or sequence, optional
        Controller gains (the controller's defaults otherwise).
    human : str or Human
        The human in the loop (default the ``"leader"`` impedance, 300 N/m, 30 N s/m).
    times : sequence of float, optional
        Times of the operating points, s, within ``[0, t_f - T_s]`` (rounded to the
        sample grid). Default: ``n_points`` evenly spaced over the run (over
        ``[0, t_f - window]`` when a ``window`` is asked for, so that every window fits).
    n_points : int
        Number of points when ``times`` is not given.
    inputs : sequence of {"force", "q_d"}
        Input channels (module notes).
    outputs : sequence of {"X", "e_n", "w_s"}
        Output channels (module notes).
    window : float, optional
        Also compute the finite-time Lyapunov exponents over ``[t, t + window]`` (s)
        from every point (``t + window`` must lie within the run).
    **settings
        Keyword arguments of :func:`cobot_design.simulate` (``t_f``, ``T_s``,
        ``motor``, ``sensors``, ``params``, ``reference``, ...).

    Returns
    -------
    LinearisedLoop

    Raises
    ------
    ValueError
        A time outside the run, an unknown input or output, an unknown controller or
        human, bad gains (naming the gain) or settings.

    Examples
    --------
    >>> lin = linearise_loop("circle", "velocity-ratio", times=[1.0], t_f=2.0)
    >>> sys = lin.statespace(0)
    >>> sys.dt, sys.ninputs, sys.noutputs
    (0.001, 2, 4)
    """
    if times is None:
        if isinstance(n_points, bool) or not float(n_points).is_integer() or n_points < 1:
            raise ValueError(f"n_points must be a positive integer, got {n_points!r}")
    if window is not None:
        window = positive("window", window)
    loop = _prepare_loop(path, controller, gains, human, inputs, outputs, settings)
    prep = loop.prep
    n_win = 0 if window is None else max(1, int(round(window / prep.T_s)))
    if times is None:
        t_last = (prep.n_samples - 2 - n_win) * prep.T_s
        if t_last < 0:
            raise ValueError(f"window = {window!r} s is longer than the run "
                             f"(t_f = {prep.settings['t_f']:g} s)")  # fmt: skip
        times = np.linspace(0.0, t_last, int(n_points))
    times = _finite_time("times", times)
    ks = _sample_indices(prep, times)
    if window is not None and np.any(ks + n_win > prep.n_samples):
        late = float(ks[np.argmax(ks + n_win > prep.n_samples)] * prep.T_s)
        latest = (prep.n_samples - n_win) * prep.T_s
        raise ValueError(f"times: the window of {window!r} s from t = {late:g} s runs past "
                         f"the end of the run (t_f = {prep.settings['t_f']:g} s); the latest "
                         f"time with a window is {latest:g} s")  # fmt: skip
    Z = loop.states(ks)
    if not np.all(np.isfinite(Z)):
        bad = int(ks[np.flatnonzero(~np.all(np.isfinite(Z), axis=1))[0]])
        raise ValueError(f"the nominal run is not finite at t = {bad * prep.T_s:g} s: "
                         "no operating point there")  # fmt: skip
    Cc = np.repeat(loop.c_lin[None, :], len(ks), axis=0)
    res = _linearise(loop, Z, Cc, ks)
    sat = _saturated(loop, Z, ks, np.repeat(loop.c[None, :], len(ks), axis=0))
    X = np.stack([prep.model.forward_kinematics(z[prep.sim.z["q"]]) for z in Z])
    exps = np.full(res["eigenvalues"].shape, np.nan)
    if window is not None:
        for i, k in enumerate(ks):
            exps[i] = _window_exponents(loop, Z[i : i + 1], loop.c[None, :], int(k),
                                        n_win)[0][0]  # fmt: skip
    meta = _meta(loop)
    meta["window"] = window
    if res["note"]:
        meta["note"] = res["note"]
    return LinearisedLoop(
        t=_frozen(ks * prep.T_s), k=_frozen(ks), T_s=prep.T_s,
        **{k: _frozen(res[k]) for k in ("A", "B", "C", "D", "keep", "V", "A_r", "B_r",
                                         "C_r", "D_r", "eigenvalues")},
        structural=tuple(_plain(res["structural"])), saturated=_frozen(sat), X=_frozen(X),
        exponents=_frozen(exps),
        state_names=tuple(_state_names(prep.sim.z)), input_names=tuple(loop.input_names),
        output_names=tuple(loop.output_names), metadata=_plain(meta),
    )  # fmt: skip
