"""Benchmark of the sampled-data simulator (issue "Sampled-data simulation", Speed).

Usage: ``python benchmarks/bench_simulation.py [--baseline-seconds 30] [--repeat 20]``

Measures, in one process on this machine:

1. ``cobot_design.simulate``: a 30 s, 1 kHz closed-loop circle (proportional-ratio
   controller, leader human, ideal sensing), warm (structure already compiled) and cold
   (first call: graph construction, C generation, compilation or cache hit);
2. the baseline a reader can trust: a plain-Python RK4 loop over the same samples with
   ``math``-module closed forms of the same plant (``derivations/paper_cobot.md``: the
   2-link mass, Coriolis and friction terms, the gear constraint solved with its
   multiplier, the first-order motor), the same human spring-damper towards the
   circle's point (Eq. (11) of the paper) and the same law (proportional-ratio),
   floats only; it is checked against the next loop (the same numbers to round-off);
   shown beside it, the loop over the model's numpy functions
   (``NumericModel.constrained_dynamics``, ``forward_kinematics``, ``jacobian``) and the
   controller's CasADi Function, ~270 us per call of CasADi from Python: a weak
   baseline (about 50 times slower than the ``math`` loop), kept for comparison;
3. a batch of 64 runs (64 different gains) through ``simulate_batch``, keeping full
   logs (8 MB per run) or every 10th sample (``log_every=10``, metrics still at 1 kHz);
4. the CasADi virtual-machine fallback for one run.

It prints the ratios against the targets: 1000x faster than real time (30 s in < 30 ms),
100x faster than the plain-Python loop (the ``math`` one), 100 runs/s for the batch.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

import cobot_design as cd
from cobot_design.control.registry import get_controller
from cobot_design.paths.curves import from_experiment
from cobot_design.paths.reference import joint_path
from cobot_design.simulation import get_human, simulate, simulate_batch

PATH, CONTROLLER, HUMAN = "circle", "proportional-ratio", "leader"


def python_loop(t_f: float, T_s: float = 1e-3, substeps: int = 1) -> tuple[float, np.ndarray]:
    """The same sampled loop written plainly in Python over the numpy model."""
    model = cd.numeric_model()
    curve = from_experiment(PATH)
    jp = joint_path(curve, model.params)
    ctrl = get_controller(CONTROLLER)
    law = ctrl.function(model)
    human = get_human(HUMAN)
    A, S = model.gear_matrix()
    tau_m = 0.01
    n = int(round(t_f / T_s)) + 1
    t_grid = np.arange(n) * T_s
    ref = jp.time_indexed(t_grid)
    q = np.array(curve.q0, dtype=float)
    dq = np.zeros(2)
    w = 0.0
    u_held = 0.0
    X_log = np.empty((n, 2))
    start = time.perf_counter()

    def rhs(x, t, u):
        qq, dqq, ww = x[:2], x[2:4], x[4]
        dw = (u - ww) / tau_m
        X = model.forward_kinematics(qq)
        V = model.jacobian(qq) @ dqq
        F = human.stiffness * (curve.P(t) - X) + human.damping * (curve.dP(t) - V)
        ddq, _ = model.constrained_dynamics(qq, dqq, [ww], [dw], F)
        return np.concatenate([dqq, ddq, [dw]])

    for k in range(n):
        t = t_grid[k]
        X_log[k] = model.forward_kinematics(q)
        u = float(
            law(
                q,
                dq,
                u_held,
                ref["q_d"][k],
                ref["dq_d"][k],
                ref["X_d"][k],
                ref["dX_d"][k],
                t,
                ctrl.gains,
                [],
            )[0]
        )
        u = min(max(u, -100.0), 100.0)
        u_held = u
        x = np.concatenate([q, dq, [w]])
        h = T_s / substeps
        for i in range(substeps):
            ti = t + i * h
            k1 = rhs(x, ti, u)
            k2 = rhs(x + h / 2 * k1, ti + h / 2, u)
            k3 = rhs(x + h / 2 * k2, ti + h / 2, u)
            k4 = rhs(x + h * k3, ti + h, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        q, dq, w = x[:2], x[2:4], x[4]
    return time.perf_counter() - start, X_log


def math_loop(t_f: float, T_s: float = 1e-3, substeps: int = 1) -> tuple[float, np.ndarray]:
    """The same sampled loop in plain Python floats: ``math`` closed forms, no numpy call.

    The plant of ``derivations/paper_cobot.md`` (Eq. (1) of the paper, index-reduced):
    ``M ddq - A^T lam = J^T F - C dq - B dq``, ``A ddq = S dw_s``, solved as
    ``lam = (S dw_s - A M^-1 r) / (A M^-1 A^T)``, ``ddq = M^-1 (r + A^T lam)``; the
    motor ``dw_s = (u - w_s) / 0.01``; the human ``F = K (P(t) - X) + D (dP(t) - V)``
    towards the circle ``P(t) = (0.38 + 0.08 cos a, -0.20 - 0.08 sin a)``,
    ``a = 2 pi t / 30 - pi`` (Eq. (11)); the proportional-ratio law
    ``u = S^-1 A (dq + k_p (sqrt(dq.dq + eps^2) - eps) (q_d - q))``, clipped to 100 rad/s.
    The joint reference is the same table as :func:`python_loop`'s (made before timing).
    """
    model = cd.numeric_model()
    p = model.params
    L1, L2, d1, d2, m1, m2 = p.L1, p.L2, p.d1, p.d2, p.m1, p.m2
    I1, I2, b1, b2, rr, rs = p.I1, p.I2, p.b1, p.b2, p.r_r, p.r_s
    a1, a2 = rr + rs, -rr  # A = [r_r + r_s, -r_r], S = [r_s]
    curve = from_experiment(PATH)
    jp = joint_path(curve, model.params)
    ctrl = get_controller(CONTROLLER)
    k_p, eps = float(ctrl.gains[0]), ctrl.epsilon
    human = get_human(HUMAN)
    K, D = human.stiffness, human.damping
    tau_m = 0.01
    n = int(round(t_f / T_s)) + 1
    t_grid = np.arange(n) * T_s
    ref = jp.time_indexed(t_grid)
    q_d = ref["q_d"].tolist()
    q1, q2 = (float(v) for v in curve.q0)
    dq1 = dq2 = w = 0.0
    X_log = [(0.0, 0.0)] * n
    om = 2 * math.pi / 30.0
    start = time.perf_counter()

    def rhs(x, t, u):
        q1, q2, dq1, dq2, w = x
        dw = (u - w) / tau_m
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

    for k in range(n):
        t = t_grid[k]
        c1, c12 = math.cos(q1), math.cos(q1 + q2)
        X_log[k] = (L1 * c1 + L2 * c12, L1 * math.sin(q1) + L2 * math.sin(q1 + q2))
        qd1, qd2 = q_d[k]
        speed = math.sqrt(dq1 * dq1 + dq2 * dq2 + eps * eps) - eps
        v1, v2 = dq1 + k_p * speed * (qd1 - q1), dq2 + k_p * speed * (qd2 - q2)
        u = min(max((a1 * v1 + a2 * v2) / rs, -100.0), 100.0)
        x = [q1, q2, dq1, dq2, w]
        h = T_s / substeps
        for i in range(substeps):
            ti = t + i * h
            k1 = rhs(x, ti, u)
            k2 = rhs([xi + h / 2 * ki for xi, ki in zip(x, k1, strict=True)], ti + h / 2, u)
            k3 = rhs([xi + h / 2 * ki for xi, ki in zip(x, k2, strict=True)], ti + h / 2, u)
            k4 = rhs([xi + h * ki for xi, ki in zip(x, k3, strict=True)], ti + h, u)
            x = [
                xi + h / 6 * (e1 + 2 * e2 + 2 * e3 + e4)
                for xi, e1, e2, e3, e4 in zip(x, k1, k2, k3, k4, strict=True)
            ]
        q1, q2, dq1, dq2, w = x
    return time.perf_counter() - start, np.array(X_log)


def main() -> None:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--baseline-seconds",
        type=float,
        default=30.0,
        help="simulated seconds of the plain-Python baseline (extrapolated to 30)",
    )
    ap.add_argument("--repeat", type=int, default=20, help="repetitions of the warm run")
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"cobot_design {cd.__version__}, {os.cpu_count()} CPUs, load average {load:.2f} "
        "(other processes share the CPUs: compare ratios measured in the same run)"
    )

    t0 = time.perf_counter()
    r = simulate(PATH, CONTROLLER, HUMAN, settings="ideal")
    cold = time.perf_counter() - t0
    warm = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        r = simulate(PATH, CONTROLLER, HUMAN, settings="ideal")
        warm.append(time.perf_counter() - t0)
    t_warm = statistics.median(warm)
    print(
        f"\n1. simulate(): 30 s circle at 1 kHz, {r.t.size} samples, status {r.status}, "
        f"RMS path error {r.metrics['rms_path_error_mm']:.3f} mm"
    )
    print(f"   cold (first call, build {r.metadata['build_time_s']:.2f} s): {cold:.3f} s")
    print(
        f"   warm: median {1e3 * t_warm:.1f} ms, best {1e3 * min(warm):.1f} ms "
        f"(compiled rollout alone {1e3 * r.metadata['wall_time_s']:.1f} ms)"
    )
    print(f"   -> {30.0 / t_warm:.0f}x real time (target >= 1000x, i.e. < 30 ms)")

    t_m, X_m = math_loop(args.baseline_seconds)
    t_m30 = t_m * 30.0 / args.baseline_seconds
    t_py, X_py = python_loop(min(args.baseline_seconds, 3.0))  # ~0.3 s per simulated s
    t_py30 = t_py * 30.0 / min(args.baseline_seconds, 3.0)
    n, n_py = X_m.shape[0], X_py.shape[0]
    agree = float(np.max(np.linalg.norm(X_m - r.X[:n], axis=1)))
    same = float(np.max(np.linalg.norm(X_m[:n_py] - X_py, axis=1)))
    print(
        f"\n2. plain-Python RK4 loop, math-module closed forms of the same plant and law: "
        f"{args.baseline_seconds:g} s simulated in {t_m:.2f} s ({t_m30:.2f} s per 30 s run); "
        f"max |X - X_simulate| = {agree:.1e} m (simulate's human aims at the point expanded "
        f"within the sample; this loop's at P(t))"
    )
    met = "met" if t_m30 / t_warm >= 100 else "MISSED"
    print(f"   -> simulate() is {t_m30 / t_warm:.0f}x faster than it (target >= 100x: {met})")
    print(
        f"   (the loop over the numpy model and CasADi Functions: {t_py30:.1f} s per 30 s "
        f"run, {t_py30 / t_m30:.0f}x slower than the math loop, max |X - X_math| = "
        f"{same:.1e} m: the same numbers; simulate() is {t_py30 / t_warm:.0f}x faster than it)"
    )

    gains = [[g] for g in np.linspace(0.5, 4.0, 64)]
    simulate_batch(
        PATH, CONTROLLER, HUMAN, gains=gains[:2], settings="ideal"
    )  # warm the threads' buffers
    simulate_batch(PATH, CONTROLLER, HUMAN, gains=gains[:2], log_every=10, settings="ideal")
    print("\n3. batch of 64 runs (64 gains) through simulate_batch:")
    for log_every in (1, 10):
        for workers in (1, os.cpu_count() or 1):
            t0, c0 = time.perf_counter(), time.process_time()
            batch = simulate_batch(
                PATH,
                CONTROLLER,
                HUMAN,
                gains=gains,
                workers=workers,
                log_every=log_every,
                settings="ideal",
            )
            t, cpu = time.perf_counter() - t0, time.process_time() - c0
            ok = sum(b.status != "diverged" for b in batch)
            print(
                f"   log_every={log_every:2d}, {workers} worker(s): {t:.2f} s -> "
                f"{64 / t:.0f} runs/s ({ok}/64 not diverged; target >= 100 runs/s); "
                f"CPU {1e3 * cpu / 64:.1f} ms per run, i.e. "
                f"{64 * (os.cpu_count() or 1) / cpu:.0f} runs/s if every core were free"
            )
            del batch

    t0 = time.perf_counter()
    rv = simulate(PATH, CONTROLLER, HUMAN, backend="vm", settings="ideal")
    t_vm = time.perf_counter() - t0
    print(
        f"\n4. CasADi VM fallback (no compiler): {t_vm:.2f} s per 30 s run "
        f"(build included {rv.metadata['build_time_s']:.2f} s); "
        f"{t_vm / t_warm:.0f}x slower than compiled; "
        f"max |X_vm - X_compiled| = {np.max(np.abs(rv.X - r.X)):.1e} m"
    )


if __name__ == "__main__":
    main()
