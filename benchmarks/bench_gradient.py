"""Cost of one run's cost gradient: CasADi VM and JIT, compiled and cached AD, finite differences.

Run: ``python benchmarks/bench_gradient.py [--quick] [--t-f T]``. A script, not a test:
timings depend on the machine (and on its load: every figure is the best of
``--repeat`` calls). One scenario: the circle, the velocity-ratio controller, the
prototype sensing (16384 counts, 30 Hz filter), the leader human, ``t_f`` = 30 s
(30001 samples). Design variables: the 4 gains, or the 4 gains and 8 robot parameters
(``m1 I1 b1 m2 I2 b2 r_r r_s``), i.e. 4 and 12 entries of the constants vector.

- ``sim``: one run of the compiled simulation loop (no derivatives): the unit of the
  last column;
- ``FD loop``: ``2n + 1`` runs of the compiled loop (central differences), one thread,
  and ``n + 1`` (one-sided, what the method's budget counts per gradient);
- ``FD batch``: the same through ``simulate_batch`` (gains only), 2 threads;
- ``build``: generating and compiling the sensitivity library once (a fresh cache:
  "cold"); ``cached``: a new process finding it in the disk cache (generation of the
  source to name it, SHA-256 check, ``dlopen``; no compilation, checked);
- ``AD fwd C``: compiled forward-mode sensitivities, ``n`` directions, one call; and
  with the straight-through quantiser the gradient method uses (the quantised step
  runs too);
- ``AD rev C``: compiled reverse mode, 2 adjoints (the gradients of a run's cost and
  of its constraint, what the method needs), record + backward sweep, plain and with
  the straight-through quantiser;
- ``AD VM rev``: the same 2 gradients by CasADi reverse mode in its virtual machine
  (``mapaccum`` + ``jacobian``; :func:`~cobot_design.tuning._sensitivity.vm_gradient`),
  one call, with the resident memory it adds; ``AD JIT rev``: that Function compiled by
  CasADi's ``jit`` (not cached: the compile is paid per process), compile and call;
  their agreement with ``AD rev C`` is printed;
- ``AD VM jac``: the full Jacobian through the VM (``factory``, all ``n`` directions);
  skipped with ``--quick`` (15-26 s, ~1 GB).

The last lines give the gradient tuner's rule (``auto_mode`` of
:mod:`cobot_design.tuning.gradient`: forward mode up to ``FORWARD_MAX_VARIABLES``
variables, reverse beyond, never finite differences) against one-sided finite
differences through the compiled loop, as ratios of times measured in this run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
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


def rss_mb() -> float:
    """Resident memory of this process, MB (Linux ``/proc``; NaN elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except OSError:
        return float("nan")


_CACHED = """
import sys, time
from cobot_design.experiments.setup import sensing_preset
from cobot_design.simulation import prepare
from cobot_design.tuning import _sensitivity as S
kw = sensing_preset("prototype")
kw["t_f"] = float(sys.argv[1])
sim = prepare("circle", "velocity-ratio", **kw).sim
idx = tuple(int(i) for i in sys.argv[3].split(",")) if sys.argv[3] else ()
t0 = time.perf_counter()
S.sensitivity(sim, sys.argv[2], idx, 2 if sys.argv[2] == "reverse" else 0)
print(time.perf_counter() - t0, S.compile_count())
"""


def cached_load(t_f: float, mode: str, idx: tuple[int, ...]) -> float:
    """Seconds for a new process to get the library from the disk cache (no compile)."""
    out = subprocess.run(
        [sys.executable, "-c", _CACHED, str(t_f), mode, ",".join(map(str, idx))],
        check=True,
        capture_output=True,
        text=True,
        env=os.environ,
    ).stdout.split()
    if int(out[1]) != 0:
        raise RuntimeError("the cached library was compiled again in a new process")
    return float(out[0])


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
    p_idx = [
        sim.c["p"].start + p_names.index(k)
        for k in ("m1", "I1", "b1", "m2", "I2", "b2", "r_r", "r_s")
    ]
    rows = []
    fd_one: dict[int, float] = {}
    method: dict[int, dict[str, float]] = {}
    agree: dict[int, tuple[float, float]] = {}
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

        def fd1(idx=idx):
            for j in range(len(idx) + 1):
                cj = c.copy()
                if j:
                    cj[idx[j - 1]] *= 1 + 1e-4
                prep.advance(z0, cj, seq[:n])

        t_fd1 = best(fd1, args.repeat)
        fd_one[nvar] = t_fd1
        rows.append((f"FD loop one-sided, {nvar + 1} runs, 1 thread", nvar, t_fd1))
        if nvar == 4:
            g0 = c[gs]
            G = [g0 * (1 + 1e-4 * (j % 3 - 1)) for j in range(9)]
            rows.append(
                (
                    "FD batch (simulate_batch), 9 runs, 2 threads",
                    4,
                    best(
                        lambda G=G: simulate_batch(
                            "circle",
                            "velocity-ratio",
                            "leader",
                            gains=G,
                            workers=2,
                            log_every=100,
                            **kw,
                        ),
                        args.repeat,
                    ),
                )
            )
        t0 = time.perf_counter()
        F = S.sensitivity(sim, "forward", idx, 0)
        rows.append(
            ("build: forward library, cold (generate + compile)", nvar, time.perf_counter() - t0)
        )
        rows.append(
            ("cached: forward library, new process", nvar, cached_load(args.t_f, "forward", idx))
        )
        rows.append(("AD fwd C", nvar, best(lambda F=F: F(za0, c, seq, h, n), args.repeat)))
        t_st = best(lambda F=F: F(za0, c, seq, h, n, c_deriv=c_st), args.repeat)
        method[nvar] = {"forward": t_st}
        rows.append(("AD fwd C, straight-through quantiser (the method's)", nvar, t_st))
        if nvar == 4:
            t0 = time.perf_counter()
            R = S.sensitivity(sim, "reverse", (), 2)
            rows.append(
                (
                    "build: reverse library, cold (generate + compile)",
                    "-",
                    time.perf_counter() - t0,
                )
            )
            rows.append(
                ("cached: reverse library, new process", "-", cached_load(args.t_f, "reverse", ()))
            )
        seeds = np.zeros((za0.size, 2))  # two functionals: a run's cost and constraint
        seeds[sim.z.size + np.arange(6), 0] = 1.0
        seeds[sim.z.size + 5, 1] = 1.0

        def rev(R=R, seeds=seeds):
            _, _, tape = R.record(za0, c, seq, h, n)
            R.backward(tape, seeds)

        rows.append(("AD rev C (2 adjoints, any n)", nvar, best(rev, args.repeat)))

        def rev_st(R=R, seeds=seeds):
            _, _, tape = R.record(za0, c, seq, h, n)
            return R.backward(tape, seeds, c_deriv=c_st)

        t_rst = best(rev_st, args.repeat)
        method[nvar]["reverse"] = t_rst
        rows.append(("AD rev C, straight-through quantiser (the method's)", nvar, t_rst))
        _, _, tape = R.record(za0, c, seq, h, n)
        g_c = R.backward(tape, seeds)[list(idx)]
        m0 = rss_mb()
        t0 = time.perf_counter()
        f_vm, g_vm = S.vm_gradient(sim, idx, za0, c, seq, h, n, seeds)
        t_vm = time.perf_counter() - t0
        rows.append((f"AD VM rev (build + call), +{rss_mb() - m0:.0f} MB resident", nvar, t_vm))
        del f_vm
        t0 = time.perf_counter()
        f_jit, g_jit = S.vm_gradient(sim, idx, za0, c, seq, h, n, seeds, jit=True)
        rows.append(
            ("AD JIT rev, cold (CasADi jit compile + call)", nvar, time.perf_counter() - t0)
        )
        args_jit = (c[list(idx)], za0, c, seq[:n].T, h)
        rows.append(
            (
                "AD JIT rev, call only (compiled in this process)",
                nvar,
                best(lambda f=f_jit, a=args_jit: f(*a), args.repeat),
            )
        )
        scale = np.abs(g_vm).max()
        agree[nvar] = (np.abs(g_c - g_vm).max() / scale, np.abs(g_jit - g_vm).max() / scale)
        if not args.quick:
            t0 = time.perf_counter()
            S.vm_value_and_jacobian(sim, idx, za0, c, seq, h, n)
            rows.append(
                ("AD VM (mapaccum + factory jacobian), 1 call", nvar, time.perf_counter() - t0)
            )
    print(
        f"circle, velocity-ratio, prototype sensing, leader, t_f = {args.t_f:g} s "
        f"({n} samples); best of {args.repeat}"
    )
    print(f"{'what':50s} {'n':>3s} {'time':>10s} {'/ sim':>7s}")
    for what, nv, t in rows:
        print(f"{what:50s} {nv!s:>3s} {t * 1e3:8.1f} ms {t / t_sim:7.1f}")
    from cobot_design.tuning.gradient import auto_mode

    for nvar in (4, 12):
        d_c, d_jit = agree[nvar]
        print(
            f"n = {nvar:2d}: max |grad - VM grad| / max |VM grad|: compiled C {d_c:.1e}, "
            f"CasADi JIT {d_jit:.1e}"
        )
    for nvar in (4, 12):
        mode = auto_mode(nvar)
        t_m = method[nvar][mode]
        other = method[nvar]["reverse" if mode == "forward" else "forward"]
        print(
            f"tuner rule, n = {nvar:2d}: mode auto -> {mode} {t_m * 1e3:.1f} ms = "
            f"{t_m / fd_one[nvar]:.2f} x FD one-sided ({fd_one[nvar] * 1e3:.1f} ms), "
            f"{t_m / other:.2f} x the other mode: "
            f"{'faster than FD' if t_m < fd_one[nvar] else 'SLOWER than FD'}"
        )


if __name__ == "__main__":
    main()
