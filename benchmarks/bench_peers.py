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
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _plain_cobot, when loaded by path

from _plain_cobot import CONTROLLER, HUMAN, PATH, T_F, T_S, paper_loop  # noqa: E402

from cobot_design.simulation import simulate  # noqa: E402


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
    simulate(PATH, CONTROLLER, HUMAN, t_f=T_F, settings="ideal")  # compile outside the timing
    best, r = float("inf"), None
    for _ in range(args.repeat):
        c0 = time.process_time()
        r = simulate(PATH, CONTROLLER, HUMAN, t_f=T_F, settings="ideal")  # exact sensing, as here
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
