"""Cost of one run's cost gradient: CasADi VM, compiled AD (forward, reverse), finite differences.

Run: ``python benchmarks/bench_gradient.py [--quick] [--t-f T]``. A script, not a test:
timings depend on the machine (and on its load: every figure is the best of
``--repeat`` calls). One scenario: the circle, the velocity-ratio controller, the
prototype sensing (16384 counts, 30 Hz filter), the leader human, ``t_f`` = 30 s
(30001 samples). Design variables: the 4 gains, or the 4 gains and 8 robot parameters
(``m1 I1 b1 m2 I2 b2 r_r r_s``), i.e. 4 and 12 entries of the constants vector.

- ``sim``: one run of the compiled simulation loop (no derivatives);
- ``FD loop``: ``2n + 1`` runs of the compiled loop (central differences), one thread;
- ``FD batch``: the same through ``simulate_batch`` (gains only), 2 threads;
- ``AD fwd C``: compiled forward-mode sensitivities, ``n`` directions, one call; and
  with the straight-through quantiser the gradient method uses (the quantised step
  runs too);
- ``AD rev C``: compiled reverse mode, 2 adjoints (the gradients of a run's cost and
  of its constraint, what the method needs), record + backward sweep;
- ``AD VM``: the same Jacobian through CasADi's virtual machine (``mapaccum`` and a
  ``factory`` Jacobian, forward for 4 and reverse for 12); skipped with ``--quick``.
- ``build``: generating and compiling the sensitivity library once (a fresh cache).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def best(f, repeat: int) -> float:
    """Smallest wall time of ``repeat`` calls of ``f``, s."""
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the VM (slow, ~0.5 GB)")
    ap.add_argument("--t-f", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    os.environ["COBOT_DESIGN_CACHE"] = tempfile.mkdtemp(prefix="bench_gradient_")

    from cobot_design.experiments.setup import sensing_preset
    from cobot_design.simulation import prepare, simulate_batch
    from cobot_design.tuning import _sensitivity as S

    kw = sensing_preset("prototype")
    kw["t_f"] = args.t_f
    prep = prepare("circle", "velocity-ratio", **kw)
    sim = prep.sim
    z0, c, seq = prep.initial_vectors(None, "leader")
    n = prep.n_samples
    za0 = np.r_[z0, S.initial_accumulators()]
    c_st = c.copy()
    c_st[sim.c["resolution"]] = 0.0  # tangents of the exact-angle step along the run
    h = np.array([0.05, 0.005])
    gs = sim.c["gains"]
    p_names = list(prep.model.param_names)
    p_idx = [sim.c["p"].start + p_names.index(k)
             for k in ("m1", "I1", "b1", "m2", "I2", "b2", "r_r", "r_s")]  # fmt: skip
    rows = []
    t_sim = best(lambda: prep.advance(z0, c, seq[:n]), args.repeat)
    rows.append(("sim (1 run, compiled loop)", "-", t_sim))
    for nvar in (4, 12):
        idx = tuple(list(range(gs.start, gs.stop)) + p_idx)[:nvar]

        def fd(idx=idx):
            for j in range(2 * len(idx) + 1):
                cj = c.copy()
                if j:
                    cj[idx[(j - 1) // 2]] *= 1 + (1e-4 if j % 2 else -1e-4)
                prep.advance(z0, cj, seq[:n])

        rows.append((f"FD loop, {2 * nvar + 1} runs, 1 thread", nvar, best(fd, args.repeat)))
        if nvar == 4:
            g0 = c[gs]
            G = [g0 * (1 + 1e-4 * (j % 3 - 1)) for j in range(9)]
            rows.append(("FD batch (simulate_batch), 9 runs, 2 threads", 4,
                         best(lambda G=G: simulate_batch("circle", "velocity-ratio", "leader",
                                                         gains=G, workers=2, log_every=100,
                                                         **kw), args.repeat)))  # fmt: skip
        t0 = time.perf_counter()
        F = S.sensitivity(sim, "forward", idx, 0)
        rows.append(("build: forward library (generate + compile)", nvar,
                     time.perf_counter() - t0))  # fmt: skip
        rows.append(("AD fwd C", nvar, best(lambda F=F: F(za0, c, seq, h, n), args.repeat)))
        t_st = best(lambda F=F: F(za0, c, seq, h, n, c_deriv=c_st), args.repeat)
        rows.append(("AD fwd C, straight-through quantiser (the method's)", nvar, t_st))
        if nvar == 4:
            t0 = time.perf_counter()
            R = S.sensitivity(sim, "reverse", (), 2)
            rows.append(("build: reverse library (generate + compile)", "-",
                         time.perf_counter() - t0))  # fmt: skip
        seeds = np.zeros((za0.size, 2))  # two functionals: a run's cost and constraint
        seeds[sim.z.size + np.arange(6), 0] = 1.0
        seeds[sim.z.size + 5, 1] = 1.0

        def rev(R=R, seeds=seeds):
            _, _, tape = R.record(za0, c, seq, h, n)
            R.backward(tape, seeds)

        rows.append(("AD rev C (2 adjoints, any n)", nvar, best(rev, args.repeat)))
        if not args.quick:
            t0 = time.perf_counter()
            S.vm_value_and_jacobian(sim, idx, za0, c, seq, h, n)
            rows.append(("AD VM (mapaccum + factory jacobian), 1 call", nvar,
                         time.perf_counter() - t0))  # fmt: skip
    print(f"circle, velocity-ratio, prototype sensing, leader, t_f = {args.t_f:g} s "
          f"({n} samples); best of {args.repeat}")  # fmt: skip
    print(f"{'what':50s} {'n':>3s} {'time':>10s} {'/ sim':>7s}")
    for what, nv, t in rows:
        print(f"{what:50s} {nv!s:>3s} {t * 1e3:8.1f} ms {t / t_sim:7.1f}")


if __name__ == "__main__":
    main()
