"""Benchmark of the sampled-data simulator (issue "Sampled-data simulation", Speed).

Usage: ``python benchmarks/bench_simulation.py [--baseline-seconds 30] [--repeat 20]``

Measures, in one process on this machine:

1. ``cobot_design.simulate``: a 30 s, 1 kHz closed-loop circle (proportional-ratio
   controller, leader human, ideal sensing), warm (structure already compiled) and cold
   (first call: graph construction, C generation, compilation or cache hit), and the
   overhead around the loop (``simulate`` wall time minus the loop's own, each run;
   target < 0.5 ms);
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
   logs (3.4 MB per run) or every 10th sample (``log_every=10``, metrics still at 1 kHz);
4. the CasADi virtual-machine fallback for one run.

Every printed figure is measured in the run that prints it. Against targets it prints met
or NOT met: 1000x faster than real time (30 s in < 30 ms), the overhead under 0.5 ms,
100 runs/s for the batch. Against the plain-Python loops it prints the measured ratios
only: the former ">= 100x" target was set against the loop over CasADi from Python
(the weak baseline above), not against the ``math`` loop.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _plain_cobot, when loaded by path

from _plain_cobot import CONTROLLER, HUMAN, PATH, paper_loop  # noqa: E402

import cobot_design as cd  # noqa: E402
from cobot_design.control.registry import get_controller  # noqa: E402
from cobot_design.paths.curves import from_experiment  # noqa: E402
from cobot_design.paths.reference import joint_path  # noqa: E402
from cobot_design.simulation import get_human, simulate, simulate_batch  # noqa: E402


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

    ``benchmarks/_plain_cobot.py``'s :func:`paper_loop` (the plant of
    ``derivations/paper_cobot.md``, the motor, the leader on the circle of Eq. (11), the
    proportional-ratio law clipped to 100 rad/s), the loop ``bench_peers.py`` gives the
    other tools. The joint reference is the same table as :func:`python_loop`'s (made
    before timing).
    """
    loop = paper_loop(t_f, T_s, substeps)
    step, position, n = loop["step"], loop["X"], loop["n"]
    x, X_log = loop["x0"], [(0.0, 0.0)] * loop["n"]
    start = time.perf_counter()
    for k in range(n):
        X_log[k] = position(x)
        x = step(x, k)
    return time.perf_counter() - start, np.array(X_log)


def _met(ok: bool) -> str:
    """``met`` or ``NOT met``: a target's verdict from a figure of this run."""
    return "met" if ok else "NOT met"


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
    warm, around = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        r = simulate(PATH, CONTROLLER, HUMAN, settings="ideal")
        warm.append(time.perf_counter() - t0)
        around.append(warm[-1] - r.metadata["wall_time_s"])  # simulate() around its loop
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
    rt = 30.0 / t_warm
    print(f"   -> {rt:.0f}x real time (target >= 1000x, i.e. < 30 ms: {_met(rt >= 1000)})")
    over = statistics.median(around)
    print(
        f"   overhead around the loop (simulate wall - loop wall, per run): median "
        f"{1e3 * over:.3f} ms, least {1e3 * min(around):.3f} ms (target < 0.5 ms: "
        f"{_met(over < 0.5e-3)})"
    )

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
    print(f"   -> simulate() is {t_m30 / t_warm:.0f}x faster than it (wall time, this run)")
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
                f"{64 / t:.0f} runs/s ({ok}/64 not diverged; target >= 100 runs/s: "
                f"{_met(64 / t >= 100)}); "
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
