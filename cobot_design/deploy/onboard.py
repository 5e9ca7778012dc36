r"""The whole on-board controller step: reference, velocity estimator, law and motor limit.

:func:`onboard_step` builds, for one run structure (robot, controller and gains, path,
sensing, sample period, reference mode), the CasADi Functions of what the robot's board
computes each sample ``t_k = k T_s``, from the encoder angles alone::

    NAME_step(q_meas[N], t, state[n_x]) -> (w_s_cmd[G], state_next[n_x])

It is the simulator's own controller half
(:attr:`~cobot_design.simulation.loop.Simulator.controller_function`: the velocity
estimator, the path-indexed reference with the simulator's Newton projection and seam
rules, the law, the clip to the motor's speed limit) with

- the time-indexed reference computed from ``t`` by :mod:`cobot_design.deploy.reference`
  (in the simulation it is a precomputed input table), and
- every constant bound: the robot's parameters, the gains, ``T_s``, the encoder
  resolution, the filter, the speed limit, a spline path's cells, the joint path's
  tables. They form one vector :attr:`OnboardStep.constants`, an input of
  :attr:`OnboardStep.core`, so the C code (:mod:`cobot_design.deploy.onboard_c`) holds
  them in one ``static const`` array instead of the instruction stream.

The state is the controller's part of the simulator's state
(:attr:`~cobot_design.simulation.loop.Simulator.xc`): the command held since the last
sample ``u`` (G), the previous measured angles (N), the velocity filter's states
(``N n_f``), the law's memory, the reference's progress ``s_r`` and, path-indexed, the
curve point ``(P, dP/ds, d2P/ds2)`` at ``s_r`` (6). :attr:`OnboardStep.init` gives it
from a first reading, as :func:`~cobot_design.simulation.simulate` initialises it: the
command at the gear's speed ``S^-1 A dq_0`` (Eq. (4) of [1]_), the filter at steady
state, and, path-indexed, ``s_r`` the nearest point of the curve to ``X(q_meas)`` (the
dense search and four Newton steps of :meth:`~cobot_design.paths.curves.Curve.nearest`).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK
from .._validate import identifier, unknown_keys
from ..simulation.loop import Layout, Simulator
from ..simulation.run import PreparedRun, prepare
from .reference import ChainIK, reference_tables, time_reference

__all__ = ["OnboardStep", "onboard_step", "onboard_step_for"]

#: Samples of the dense nearest-point search of the initialisation (Curve.nearest's).
_NEAREST_SAMPLES = 2001


@dataclass(frozen=True)
class OnboardStep:
    """The board's controller step of one run structure (module notes).

    Attributes
    ----------
    name : str
        Base name of the exported functions (``NAME_step``, ``NAME_step_init``).
    function : casadi.Function
        ``NAME_step``: ``(q_meas[N], t, state[n_x]) -> (w_s_cmd[G], state_next[n_x])``
        with the constants bound; with ideal velocity sensing a second input
        ``dq_meas[N]`` (rad/s) follows ``q_meas``. ``q_meas`` are the encoder angles
        (rad), ``t`` the time since the start (s), ``w_s_cmd`` the motor (sun gear) speed
        command (rad/s) already clipped to the speed limit, to be held until the next
        sample.
    init : casadi.Function
        ``NAME_step_init``: ``(q_meas[N], dq0[N]) -> state[n_x]``: the state for a
        first reading and the joints' velocity (0 at rest), rad and rad/s.
    core, init_core : casadi.Function
        The same with the constants as a last input ``k`` (what the C code calls with
        its ``static const`` table); ``core`` has a third output, the signals
        :attr:`signals` (layout of :attr:`Simulator.yc`).
    constants : numpy.ndarray
        The value of ``k``: the simulator's constants (layout ``sim.c``) then, for a
        time-indexed reference, its tables (:func:`~.reference.reference_tables`).
    state0 : numpy.ndarray
        The state at the start of the run :func:`onboard_step` was built for (the
        simulator's initial controller state).
    state : Layout
        Blocks of the state (the simulator's ``xc``).
    signals : Layout
        Blocks of ``core``'s third output (the simulator's ``yc``).
    reference : {"time", "path"}
        The reference mode.
    n_links, n_gears : int
        N and G.
    T_s : float
        Sample period the step is built for, s.
    prepared : PreparedRun
        The simulation structure it was built from (plant, sensors, path).
    """

    name: str
    function: ca.Function
    init: ca.Function
    core: ca.Function
    init_core: ca.Function
    constants: np.ndarray
    state0: np.ndarray
    state: Layout
    signals: Layout
    reference: str
    n_links: int
    n_gears: int
    T_s: float
    prepared: PreparedRun

    @property
    def state_size(self) -> int:
        """``n_x``, entries of the state."""
        return self.state.size

    @property
    def gains_slice(self) -> slice:
        """Where the gains sit in :attr:`constants` (``Controller.gain_names`` order)."""
        return self.prepared.sim.c["gains"]

    @property
    def ideal_velocity(self) -> bool:
        """Whether the step takes measured velocities (ideal velocity sensing)."""
        return self.prepared.sensors.velocity == "ideal"


def _point(sim: Simulator, c: ca.SX):
    """``s -> (P, dP/ds)`` by the simulator's own curve evaluation (spline cells from ``c``)."""

    def point(s: ca.SX) -> tuple[ca.SX, ca.SX]:
        v = sim.curve_point(s, c)
        return v[0:2], v[2:4]

    return point


def _nearest_search(sim: Simulator) -> tuple[ca.Function, int]:
    """The dense part of :meth:`Curve.nearest`: a ``fold`` (a loop in C) over the samples.

    ``(acc0, samples (3, m), X) -> acc``: the first minimum of the squared distance from
    ``X`` to the samples ``(x_i, y_i, s_i)``, ``acc = (d_min, s_min)``; ``m`` is returned.
    """
    curve = sim.curve
    m = _NEAREST_SAMPLES - 1 if curve.closed else _NEAREST_SAMPLES  # the seam maps to s0
    acc, pt, Xs = ca.SX.sym("acc", 2), ca.SX.sym("pt", 3), ca.SX.sym("X", 2)
    d = (pt[0] - Xs[0]) ** 2 + (pt[1] - Xs[1]) ** 2
    better = d < acc[0]
    body = ca.Function(
        "nearest_sample",
        [acc, pt, Xs],
        [ca.vertcat(ca.if_else(better, d, acc[0]), ca.if_else(better, pt[2], acc[1]))],
    )
    return body.fold(m), m


def _newton4(sim: Simulator, s: ca.SX, X: ca.SX, c: ca.SX) -> ca.SX:
    """The four Newton steps of :meth:`Curve.nearest` from ``s``, clipped to ``[s0, s1]``."""
    curve = sim.curve
    for _ in range(4):  # Newton on g(s) = |X - P(s)|^2 / 2
        v = sim.curve_point(s, c)
        e = X - v[0:2]
        dP, ddP = v[2:4], v[4:6]
        g1 = -ca.dot(e, dP)
        g2 = ca.fmax(ca.dot(dP, dP) - ca.dot(e, ddP), 0.5 * ca.dot(dP, dP))
        s = ca.fmin(ca.fmax(s - g1 / g2, curve.s0), curve.s1)
    return s


def _dense_points(sim: Simulator) -> np.ndarray:
    """The nearest-point search's samples ``(x_i, y_i, s_i)``, one after the other (m)."""
    s, P = sim.curve.dense(_NEAREST_SAMPLES)
    rows = np.column_stack([P, s])
    return (rows[:-1] if sim.curve.closed else rows).ravel()


def onboard_step_for(
    prep: PreparedRun,
    gains: dict[str, float] | Sequence[float] | np.ndarray | None = None,
    *,
    name: str | None = None,
    chain_ik: ChainIK = "exact",
) -> OnboardStep:
    """The on-board step of a prepared simulation structure (module notes).

    Parameters
    ----------
    prep : PreparedRun
        From :func:`cobot_design.simulation.prepare`: robot, controller, path, sensing,
        ``T_s`` and reference mode.
    gains : dict or array_like, optional
        The controller's gains (its defaults otherwise).
    name : str, optional
        Base name; default the controller's name with ``-`` replaced by ``_``.
    chain_ik : {"exact", "table"}
        Time-indexed reference of a chain of N > 2 links
        (:func:`~cobot_design.deploy.reference.time_reference`).

    Returns
    -------
    OnboardStep

    Raises
    ------
    ValueError
        A bad ``prep``, ``gains``, ``name`` (not a C identifier) or ``chain_ik``.
    """
    if not isinstance(prep, PreparedRun):
        raise ValueError(f"prep must be a PreparedRun (simulation.prepare), got {prep!r}")
    if chain_ik not in ("exact", "table"):
        raise ValueError(f"chain_ik must be 'exact' or 'table', got {chain_ik!r}")
    sim = prep.sim
    n, g = prep.model.n_links, prep.model.n_gears
    base = prep.controller.name.replace("-", "_") if name is None else identifier("name", name)
    z0, c_vec, _ = prep.initial_vectors(gains=gains)
    _, xc0 = sim.split_state(z0)
    ref = sim.reference
    tables = reference_tables(prep.jp, chain_ik) if ref == "time" else np.zeros(0)
    dense = _dense_points(sim) if ref == "path" else np.zeros(0)
    k_vec = np.concatenate([c_vec, tables, dense])
    ideal = prep.sensors.velocity == "ideal"
    f_ctl = sim.controller_function
    with CASADI_LOCK:
        qm, t = ca.SX.sym("q_meas", n), ca.SX.sym("t")
        dq = ca.SX.sym("dq_meas", n) if ideal else ca.SX.zeros(n)
        x = ca.SX.sym("state", sim.xc.size)
        k = ca.SX.sym("k", k_vec.size)
        nc, nt = c_vec.size, tables.size
        cs, tab = k[:nc], k[nc : nc + nt]
        rows = {"t": t, "noise": ca.SX.zeros(2)}
        if ref == "time":
            r = time_reference(prep.jp, t, tab, _point(sim, cs), chain_ik=chain_ik)
            rows.update({key: r[key] for key in ("q_d", "dq_d", "X_d", "dX_d")})
        seq = ca.vertcat(*[rows[key] for key in sim.seq.slices])
        u, x_next, yc = f_ctl(qm, dq, x, cs, seq)
        ins = [qm] + ([dq] if ideal else []) + [t, x]
        names = ["q_meas"] + (["dq_meas"] if ideal else []) + ["t", "state"]
        outs = [ca.densify(u), ca.densify(x_next), ca.densify(yc)]
        core = ca.Function(
            f"{base}_step_core",
            [*ins, k],
            outs,
            [*names, "k"],
            ["w_s_cmd", "state_next", "signals"],
        )
        init_core = _init_core(prep, base, nc, nt, k_vec.size)
        function = _bound(core, k_vec, f"{base}_step", 2)
        init = _bound(init_core, k_vec, f"{base}_step_init", 1)
    xc0.setflags(write=False)  # shared: a C step writes its state in place
    k_vec.setflags(write=False)
    return OnboardStep(
        name=base,
        function=function,
        init=init,
        core=core,
        init_core=init_core,
        constants=k_vec,
        state0=xc0,
        state=sim.xc,
        signals=sim.yc,
        reference=ref,
        n_links=n,
        n_gears=g,
        T_s=prep.T_s,
        prepared=prep,
    )


def _init_core(prep: PreparedRun, base: str, nc: int, nt: int, nk: int) -> ca.Function:
    """``(q_meas, dq0, k) -> state``: the simulator's initial controller state.

    One SX function of the whole ``k`` (its slices cost nothing there) and, path-indexed,
    the dense nearest-point search as a ``fold`` over the samples in ``k``.
    """
    sim, model = prep.sim, prep.model
    n, g = model.n_links, model.n_gears
    qm, dq0, k = ca.SX.sym("q_meas", n), ca.SX.sym("dq0", n), ca.SX.sym("k", nk)
    s_best = ca.SX.sym("s_best")
    cs = k[:nc]
    p = cs[sim.c["p"]]
    A, S = model.functions["gear_matrix"](p)
    A, S = ca.reshape(A, g, n), ca.reshape(S, g, g)
    blocks: dict[str, Any] = {
        "u": ca.solve(S, A @ dq0),  # Eq. (4): the gear fixes the motor's speed
        "q_prev": qm,
        "mem": ca.SX.zeros(prep.controller.n_memory),
    }
    nf = prep.sensors.n_filter_states
    if nf:
        Ad, Bd, _ = prep.sensors.discrete_filter(prep.T_s)
        gain = ca.DM(np.linalg.solve(np.eye(nf) - Ad, Bd))  # steady state per unit speed
        blocks["xf"] = ca.vertcat(*[gain * dq0[i] for i in range(n)])
    else:
        blocks["xf"] = ca.SX.zeros(0)
    X = model.functions["forward_kinematics"](qm, p)
    if sim.reference == "path":
        s_r = _newton4(sim, s_best, X, cs)
        blocks["s_r"] = s_r
        blocks["P_r"] = sim.curve_point(s_r, cs)
    else:
        blocks["s_r"] = ca.SX(prep.curve.s0)
    state = ca.vertcat(*[ca.reshape(ca.SX(blocks[b]), -1, 1) for b in sim.xc.slices])
    names = ["q_meas", "dq0", "k"]
    if sim.reference != "path":
        return ca.Function(
            f"{base}_step_init_core", [qm, dq0, k], [ca.densify(state)], names, ["state"]
        )
    finish = ca.Function("init_state", [qm, dq0, s_best, k], [ca.densify(state)])
    where = ca.Function("init_point", [qm, k], [X])
    search, m = _nearest_search(sim)
    qM, dqM, kM = ca.MX.sym("q_meas", n), ca.MX.sym("dq0", n), ca.MX.sym("k", nk)
    first = ca.MX(ca.DM([np.inf, float(prep.curve.s0)]))
    samples = ca.reshape(kM[nc + nt : nc + nt + 3 * m], 3, m)
    s0 = search(first, samples, where(qM, kM))[1]
    return ca.Function(
        f"{base}_step_init_core", [qM, dqM, kM], [finish(qM, dqM, s0, kM)], names, ["state"]
    )


def _bound(f: ca.Function, k_vec: np.ndarray, name: str, n_out: int) -> ca.Function:
    """``f`` with its last input (the constants) bound to ``k_vec``; first ``n_out`` outputs."""
    ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in() - 1)]
    outs = f.call([*ins, ca.MX(ca.DM(k_vec))])[:n_out]
    return ca.Function(name, ins, outs, f.name_in()[:-1], f.name_out()[:n_out])


def check_prepare_options(options: dict[str, Any], where: str) -> None:
    """Refuse keyword arguments that :func:`~cobot_design.simulation.prepare` does not take.

    Parameters
    ----------
    options : dict
        The ``**options`` passed on to ``prepare``.
    where : str
        The public function named in the message.

    Raises
    ------
    ValueError
        Naming the unknown keywords and the accepted ones.
    """
    allowed = [k for k in inspect.signature(prepare).parameters if k not in ("path", "controller")]
    unknown = unknown_keys(options, allowed)
    if unknown:
        raise ValueError(f"{where}: unknown option(s) {unknown}; accepted: {sorted(allowed)}")


def onboard_step(
    path: Any = "circle",
    controller: Any = None,
    *,
    gains: dict[str, float] | Sequence[float] | np.ndarray | None = None,
    name: str | None = None,
    settings: Any = "prototype",
    chain_ik: ChainIK = "exact",
    **options: Any,
) -> OnboardStep:
    """The on-board controller step for a path, controller and robot (module notes).

    Parameters
    ----------
    path, controller
        As for :func:`cobot_design.simulate` (controller default: the recommended
        velocity-ratio law).
    gains : dict or array_like, optional
        The controller's gains (its defaults otherwise).
    name : str, optional
        Base name of the functions; default the controller's name, ``-`` -> ``_``.
    settings : RunSettings or str
        Run settings (default ``"prototype"``: 16384 counts/rev encoders, 30 Hz filter,
        1 ms sample period).
    chain_ik : {"exact", "table"}
        Time-indexed reference of a chain of N > 2 links.
    **options
        Further keyword arguments of :func:`cobot_design.simulation.prepare`
        (``params``, ``reference``, ``T_s``, ``sensors``, ``t_f``, ...).

    Returns
    -------
    OnboardStep

    Raises
    ------
    ValueError
        What :func:`~cobot_design.simulation.prepare` rejects.

    Examples
    --------
    >>> step = onboard_step("circle", "velocity-ratio", reference="path", t_f=1.0)
    >>> step.function.name_in(), step.function.name_out()
    (['q_meas', 't', 'state'], ['w_s_cmd', 'state_next'])
    """
    args = () if controller is None else (controller,)
    # only the split halves of the loop are used: no need to compile the loop itself
    options.setdefault("backend", "vm")
    check_prepare_options(options, "onboard_step")
    prep = prepare(path, *args, settings=settings, **options)
    return onboard_step_for(prep, gains, name=name, chain_ik=chain_ik)
