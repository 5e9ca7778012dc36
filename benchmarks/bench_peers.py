"""The same closed loop in the tools a user would pick instead: CPU per 30 s run, ratios.

Usage: ``python benchmarks/bench_peers.py [--peer-seconds 10] [--repeat 5]``

The loop is the paper's 2-link cobot on the circle (Eq. (11)) with the leader human
(spring-damper towards the circle's point, 300 N/m, 30 N s/m), the first-order motor
(10 ms, 100 rad/s) and the proportional-ratio law, sampled at 1 kHz: the plant, motor,
human and law of ``benchmarks/bench_simulation.py``'s ``math_loop``, written here once
in plain ``math``-module floats (``derivations/paper_cobot.md``: the index-reduced gear
constraint solved with its multiplier) and given to each peer:

- ``cobot_design``: :func:`cobot_design.simulate` (the compiled loop), warm;
- ``plain Python``: the sampled loop (law, held command, one RK4 step per sample) in a
  Python ``for`` loop;
- ``python-control, discrete``: the same sample as the update function of a
  discrete-time ``control.nlsys`` (``dt = T_s``), run by ``input_output_response``;
- ``python-control, continuous``: the law applied continuously (no hold; the reference
  interpolated between samples) in a continuous-time ``nlsys``, integrated by
  ``input_output_response`` (``scipy``'s RK45, ``max_step = T_s``, outputs at the
  samples);
  and again with RK45 choosing its own steps (``max_step`` unbounded: fewer steps,
  larger errors);
- ``scipy solve_ivp, continuous``: that continuous loop in one ``solve_ivp`` call
  (RK45, ``max_step = T_s``, ``t_eval`` at the samples);
- ``scipy solve_ivp, per sample``: the sampled loop with one ``solve_ivp`` call (RK45)
  per sample over the held command: the sampled-data system exactly, as scipy offers it;
- ``Drake``: when ``pydrake`` is importable (skipped with a message otherwise), the
  sampled loop as a Python ``LeafSystem`` with a periodic discrete update, run by a
  ``Simulator``.

CPU time is ``time.process_time`` (minimum over ``--repeat`` runs for ``cobot_design``;
the peers' modules imported before any timing); each peer simulates ``--peer-seconds``
of the run and its time is scaled to 30 s (the work per simulated second is constant).
Each line gives the largest distance between
its end-effector positions and ``simulate``'s over the samples it ran (the continuous
variants differ by the hold; ``simulate``'s human aims at the point expanded within the
sample, 1e-11 m from ``P(t)``), and its ratio to ``cobot_design``'s CPU per 30 s run.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Callable

import numpy as np

import cobot_design as cd
from cobot_design.control.registry import get_controller
from cobot_design.paths.curves import from_experiment
from cobot_design.paths.reference import joint_path
from cobot_design.simulation import get_human, simulate

PATH, CONTROLLER, HUMAN = "circle", "proportional-ratio", "leader"
T_S, T_F, W_MAX, TAU_M = 1e-3, 30.0, 100.0, 0.01


def paper_loop() -> dict:
    """The closed loop's pieces in ``math`` floats: ``rhs(x, t, u)``, ``law(x, k)``, ``X(x)``.

    ``x = (q1, q2, dq1, dq2, w_s)``. The plant (``derivations/paper_cobot.md``):
    ``M ddq - A^T lam = J^T F - C dq - B dq``, ``A ddq = S dw_s``, so
    ``lam = (S dw_s - A M^-1 r) / (A M^-1 A^T)`` and ``ddq = M^-1 (r + A^T lam)``; the
    motor ``dw_s = (u - w_s) / 0.01``; the human ``F = K (P(t) - X) + D (dP(t) - V)``
    towards ``P(t) = (0.38 + 0.08 cos a, -0.20 - 0.08 sin a)``, ``a = 2 pi t / 30 - pi``
    (Eq. (11)); the law ``u = S^-1 A (dq + k_p (sqrt(dq.dq + eps^2) - eps) (q_d - q))``
    clipped to 100 rad/s, ``q_d`` the time-indexed joint reference at the sample.
    """
    model = cd.numeric_model()
    p = model.params
    L1, L2, d1, d2, m1, m2 = p.L1, p.L2, p.d1, p.d2, p.m1, p.m2
    I1, I2, b1, b2, rr, rs = p.I1, p.I2, p.b1, p.b2, p.r_r, p.r_s
    a1, a2 = rr + rs, -rr  # A = [r_r + r_s, -r_r], S = [r_s]
    curve = from_experiment(PATH)
    ctrl = get_controller(CONTROLLER)
    k_p, eps = float(ctrl.gains[0]), ctrl.epsilon
    human = get_human(HUMAN)
    K, D = human.stiffness, human.damping
    n = int(round(T_F / T_S)) + 1
    q_d = joint_path(curve, model.params).time_indexed(np.arange(n) * T_S)["q_d"].tolist()
    om = 2 * math.pi / T_F

    def rhs(x, t, u):
        q1, q2, dq1, dq2, w = x
        dw = (u - w) / TAU_M
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        s2, c2 = math.sin(q2), math.cos(q2)
        X, Y = L1 * c1 + L2 * c12, L1 * s1 + L2 * s12
        j11, j12, j21, j22 = -L1 * s1 - L2 * s12, -L2 * s12, L1 * c1 + L2 * c12, L2 * c12
        Vx, Vy = j11 * dq1 + j12 * dq2, j21 * dq1 + j22 * dq2
        a = om * t - math.pi
        Px, Py = 0.38 + 0.08 * math.cos(a), -0.20 - 0.08 * math.sin(a)
        dPx, dPy = -0.08 * om * math.sin(a), -0.08 * om * math.cos(a)
        Fx, Fy = K * (Px - X) + D * (dPx - Vx), K * (Py - Y) + D * (dPy - Vy)
        h = L1 * d2 * m2 * s2
        M11 = I1 + I2 + L1 * L1 * m2 + 2 * L1 * d2 * m2 * c2 + d1 * d1 * m1 + d2 * d2 * m2
        M12 = I2 + L1 * d2 * m2 * c2 + d2 * d2 * m2
        M22 = I2 + d2 * d2 * m2
        r1 = j11 * Fx + j21 * Fy + h * dq2 * (2 * dq1 + dq2) - b1 * dq1
        r2 = j12 * Fx + j22 * Fy - h * dq1 * dq1 - b2 * dq2
        det = M11 * M22 - M12 * M12
        i11, i12, i22 = M22 / det, -M12 / det, M11 / det
        y1, y2 = i11 * r1 + i12 * r2, i12 * r1 + i22 * r2  # M^-1 r
        z1, z2 = i11 * a1 + i12 * a2, i12 * a1 + i22 * a2  # M^-1 A^T
        lam = (rs * dw - (a1 * y1 + a2 * y2)) / (a1 * z1 + a2 * z2)
        return (dq1, dq2, y1 + z1 * lam, y2 + z2 * lam, dw)

    def law_at(x, qd1, qd2):
        q1, q2, dq1, dq2, _ = x
        speed = math.sqrt(dq1 * dq1 + dq2 * dq2 + eps * eps) - eps
        v1, v2 = dq1 + k_p * speed * (qd1 - q1), dq2 + k_p * speed * (qd2 - q2)
        return min(max((a1 * v1 + a2 * v2) / rs, -W_MAX), W_MAX)

    def law(x, k):
        return law_at(x, *q_d[k])

    def law_continuous(x, t):  # the reference interpolated between its samples
        s = min(t / T_S, n - 1.000001)
        k = int(s)
        f = s - k
        (a, b), (c, d) = q_d[k], q_d[k + 1]
        return law_at(x, a + f * (c - a), b + f * (d - b))

    def step(x, k):
        """One sample: the law at ``t_k``, its command held over one RK4 step."""
        t, u, h = k * T_S, law(x, k), T_S
        k1 = rhs(x, t, u)
        k2 = rhs([xi + h / 2 * ki for xi, ki in zip(x, k1, strict=True)], t + h / 2, u)
        k3 = rhs([xi + h / 2 * ki for xi, ki in zip(x, k2, strict=True)], t + h / 2, u)
        k4 = rhs([xi + h * ki for xi, ki in zip(x, k3, strict=True)], t + h, u)
        return [
            xi + h / 6 * (e1 + 2 * e2 + 2 * e3 + e4)
            for xi, e1, e2, e3, e4 in zip(x, k1, k2, k3, k4, strict=True)
        ]

    def position(x):
        c1, c12 = math.cos(x[0]), math.cos(x[0] + x[1])
        s1, s12 = math.sin(x[0]), math.sin(x[0] + x[1])
        return (L1 * c1 + L2 * c12, L1 * s1 + L2 * s12)

    x0 = [float(v) for v in curve.q0] + [0.0, 0.0, 0.0]
    return {
        "rhs": rhs,
        "law": law,
        "law_continuous": law_continuous,
        "step": step,
        "X": position,
        "x0": x0,
    }


def plain_python(loop: dict, n: int) -> np.ndarray:
    x, X = loop["x0"], []
    for k in range(n):
        X.append(loop["X"](x))
        x = loop["step"](x, k)
    return np.array(X)


def control_discrete(loop: dict, n: int) -> np.ndarray:
    import control as ct

    step, pos = loop["step"], loop["X"]
    sys = ct.nlsys(
        lambda t, x, u, params: step(list(x), int(round(t / T_S))),
        lambda t, x, u, params: pos(x),
        inputs=0,
        outputs=2,
        states=5,
        dt=T_S,
    )
    res = ct.input_output_response(sys, np.arange(n) * T_S, 0, loop["x0"])
    return np.asarray(res.outputs).T


def control_continuous(loop: dict, n: int, max_step: float = T_S) -> np.ndarray:
    import control as ct

    rhs, law, pos = loop["rhs"], loop["law_continuous"], loop["X"]
    sys = ct.nlsys(
        lambda t, x, u, params: rhs(x, t, law(x, t)),
        lambda t, x, u, params: pos(x),
        inputs=0,
        outputs=2,
        states=5,
    )
    res = ct.input_output_response(
        sys, np.arange(n) * T_S, 0, loop["x0"], solve_ivp_kwargs={"max_step": max_step}
    )
    return np.asarray(res.outputs).T


def scipy_continuous(loop: dict, n: int) -> np.ndarray:
    from scipy.integrate import solve_ivp

    rhs, law = loop["rhs"], loop["law_continuous"]
    t = np.arange(n) * T_S
    sol = solve_ivp(
        lambda tt, x: rhs(x, tt, law(x, tt)), (0.0, t[-1]), loop["x0"], t_eval=t, max_step=T_S
    )
    return np.array([loop["X"](x) for x in sol.y.T])


def scipy_per_sample(loop: dict, n: int) -> np.ndarray:
    from scipy.integrate import solve_ivp

    rhs, law = loop["rhs"], loop["law"]
    x, X = loop["x0"], []
    for k in range(n):
        X.append(loop["X"](x))
        u, t = law(x, k), k * T_S
        sol = solve_ivp(lambda tt, xx, u=u: rhs(xx, tt, u), (t, t + T_S), x)
        x = sol.y[:, -1].tolist()
    return np.array(X)


def drake(loop: dict, n: int) -> np.ndarray:
    from pydrake.systems.analysis import Simulator as DrakeSimulator
    from pydrake.systems.framework import BasicVector, LeafSystem

    step, pos = loop["step"], loop["X"]
    log: list = []

    class Loop(LeafSystem):
        def __init__(self) -> None:
            super().__init__()
            self.DeclareDiscreteState(5)
            self.DeclarePeriodicDiscreteUpdateEvent(T_S, 0.0, self.update)

        def update(self, context, state) -> None:
            x = list(context.get_discrete_state_vector().CopyToVector())
            log.append(pos(x))
            k = int(round(context.get_time() / T_S))
            state.get_mutable_vector().SetFromVector(step(x, k))

    system = Loop()
    sim = DrakeSimulator(system)
    ctx = sim.get_mutable_context()
    ctx.SetDiscreteState(BasicVector(loop["x0"]).value())
    sim.AdvanceTo((n - 1) * T_S + T_S / 2)
    return np.array(log[:n])


PEERS: dict[str, Callable[[dict, int], np.ndarray]] = {
    "plain Python (math floats, RK4)": plain_python,
    "python-control nlsys, discrete (same loop)": control_discrete,
    "python-control nlsys, continuous (RK45)": control_continuous,
    "python-control nlsys, continuous, own steps": lambda loop, n: control_continuous(
        loop, n, np.inf
    ),
    "scipy solve_ivp, continuous (RK45)": scipy_continuous,
    "scipy solve_ivp, one call per sample": scipy_per_sample,
    "Drake LeafSystem, periodic update": drake,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer-seconds", type=float, default=10.0, help="simulated s per peer")
    ap.add_argument("--repeat", type=int, default=5, help="runs of cobot_design (least CPU)")
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"{os.cpu_count()} CPUs, load average {load:.2f}: compare the ratios")
    simulate(PATH, CONTROLLER, HUMAN, t_f=T_F)  # compile outside the timing
    best, r = float("inf"), None
    for _ in range(args.repeat):
        c0 = time.process_time()
        r = simulate(PATH, CONTROLLER, HUMAN, t_f=T_F)
        best = min(best, time.process_time() - c0)
    assert r is not None
    print(f"  {'cobot_design.simulate (compiled loop)':44s} CPU {1e3 * best:9.1f} ms per 30 s run")
    loop = paper_loop()
    for module in ("control", "scipy.integrate", "pydrake.systems.analysis"):
        try:  # imported outside the timing (python-control alone takes ~1 s)
            __import__(module)
        except ImportError:
            pass
    n = int(round(args.peer_seconds / T_S)) + 1
    for name, run in PEERS.items():
        try:
            c0 = time.process_time()
            X = run(loop, n)
            cpu = (time.process_time() - c0) * T_F / args.peer_seconds
        except ImportError as exc:
            print(f"  {name:44s} skipped: {exc.name or exc} is not installed")
            continue
        gap = float(np.max(np.linalg.norm(X - r.X[: X.shape[0]], axis=1)))
        print(
            f"  {name:44s} CPU {1e3 * cpu:9.1f} ms per 30 s run  {cpu / best:7.1f}x  "
            f"(max |X - X_simulate| {gap:.1e} m)"
        )


if __name__ == "__main__":
    main()
