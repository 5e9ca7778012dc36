"""A stability grid as one batch: points per second and CPU per point (issue 13).

Usage: ``python benchmarks/bench_stability.py [--n 20] [--t 15] [--window 0.5]
[--profile] [--json FILE]``

Measures, in one process, an ``n x n`` :func:`~cobot_design.analysis.stability_map`
(velocity-ratio, the circle, ``K11 x K21``, ``operating_point="per-gain"``, the paper's
other gains) with ``metric="frozen"`` and ``metric="window"``, two ways:

- *before*: the previous code path, kept callable here (:func:`old_path` puts back the
  previous helpers for the duration of a call): one ``loop.states`` task per grid point
  on a thread pool, a new ``Function.map(n)`` per Jacobian call, its ``DM`` result
  converted to numpy, the window trajectories one ``mapaccum`` call per point and one
  QR product per chunk of 4000 Jacobians;
- *now* (with every CPU, and with ``workers=1`` to show what the threads bring): the
  per-gain runs split into one task per thread; the window trajectories, the Jacobians
  and the saturation test in compiled C (``cobot_design.analysis._compiled``, the
  points split over the threads; CasADi's ``"thread"`` map straight into numpy,
  ``analysis._batched``, on the virtual-machine backend); the QR products in stacks
  of up to 16000 Jacobians.

Each line gives the wall time, points per second, the CPU time per point
(``time.process_time``: every thread of the process), the cores busy (CPU / wall) and
the CPU time of the calling thread (``time.thread_time``: the part that did not run on
worker threads), and the maps are checked equal (growth rate, damping, saturation)
between the ways. The 1-min load average is printed before and after: the machine is
shared, and a busy second core shows as ``cores busy`` below 2. ``--profile`` prints
where the time of each window map goes (cProfile, top functions by own time).
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import json
import os
import pstats
import time
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np
from _machine import machine_record  # benchmarks/_machine.py (run as a script)

from cobot_design._io import atomic_write_text
from cobot_design.analysis import _linearise as L
from cobot_design.analysis import linear_maps as M
from cobot_design.analysis.linear_maps import stability_map


# -- the previous code path (commit ff26950), for the baseline --------------------------
def _old_states_batch(loop, k, cs, workers):
    workers = os.cpu_count() or 1 if workers is None else max(1, int(workers))

    def one(c):
        return loop.states([k], c=c)[0]

    if workers == 1 or len(cs) == 1:
        return np.stack([one(c) for c in cs])
    with ThreadPoolExecutor(max_workers=workers) as ex:
        return np.stack(list(ex.map(one, cs)))


def _old_step_jacobians(loop, Z, C_const, ks, workers=1):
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


def _old_window_exponents(loop, Z0, Cs, k, n, *, c_traj=None, workers=1):
    sim, seq = loop.sim, loop.prep.seq_ref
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
    Zw = np.concatenate(trajs)
    Cw = np.repeat(c_lin, n, axis=0)
    ks = np.tile(np.arange(k, k + n), G)
    A, _, C = _old_step_jacobians(loop, Zw, Cw, ks)
    keep, V, structural, _ = L.reduce_structure(loop, A, C)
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


def _old_window_chunks(loop, Z0, Cs, k, n, *, c_traj=None, workers=1):
    """The previous stability_map's loop: one old window_exponents call per chunk."""
    lam, structural = None, []
    step = max(1, 4000 // n)
    for a in range(0, len(Z0), step):
        ex, structural = _old_window_exponents(
            loop, Z0[a : a + step], Cs[a : a + step], k, n, c_traj=c_traj
        )
        if lam is None:
            lam = np.full((len(Z0), ex.shape[1]), np.nan)
        lam[a : a + len(ex)] = ex
    return lam, structural


def _old_saturated_at(loop, Z, ks, c, workers=1):
    sim = loop.sim
    fm = loop.prep.step_function().map(len(ks))
    _, Y = fm(Z.T, c.T, loop.prep.seq_ref[ks].T)
    Y = np.asarray(Y)
    return (Y[sim.y["sat_speed"]][0] > 0.5) | (Y[sim.y["sat_accel"]][0] > 0.5)


@contextlib.contextmanager
def old_path():
    """Put the previous helpers back into the modules for the duration of the block."""
    saved = [
        (M, "_states_batch", _old_states_batch),
        (M, "window_exponents", _old_window_chunks),
        (M, "saturated_at", _old_saturated_at),
        (L, "step_jacobians", _old_step_jacobians),
    ]
    orig = [(mod, name, getattr(mod, name)) for mod, name, _ in saved]
    try:
        for mod, name, fn in saved:
            setattr(mod, name, fn)
        yield
    finally:
        for mod, name, fn in orig:
            setattr(mod, name, fn)


# -- measurement ------------------------------------------------------------------------
def timed(fn, profile: bool = False):
    """``(wall s, CPU s of the process, CPU s of this thread, fn(), profile or None)``."""
    prof = cProfile.Profile() if profile else None
    t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
    if prof:
        prof.enable()
    out = fn()
    if prof:
        prof.disable()
    t, c, m = time.perf_counter() - t0, time.process_time() - c0, time.thread_time() - m0
    return t, c, m, out, prof


def line(label: str, n: int, wall: float, cpu: float, main: float) -> dict:
    """Print one way's numbers; return them (the JSON row)."""
    print(
        f"  {label:26s} {wall:6.2f} s  {n / wall:6.1f} points/s  "
        f"CPU {1e3 * cpu / n:5.2f} ms/point  ({cpu / wall:.2f} cores busy; "
        f"main thread {main:5.2f} s CPU)"
    )
    return {
        "path": label.strip(),
        "wall_s": wall,
        "points_per_s": n / wall,
        "cpu_ms_per_point": 1e3 * cpu / n,
        "cores_busy": cpu / wall,
        "main_thread_cpu_s": main,
    }


def same(a, b) -> str:
    """Largest relative difference of the growth rates, and equality of the rest."""
    ga, gb = a.growth_rate, b.growth_rate
    fin = np.isfinite(ga)
    nan_ok = np.array_equal(fin, np.isfinite(gb))
    rel = float(np.max(np.abs(ga[fin] - gb[fin]) / np.maximum(np.abs(gb[fin]), 1e-300)))
    eq = np.array_equal(a.damping, b.damping, equal_nan=True) and np.array_equal(
        a.saturated, b.saturated
    )
    return f"growth rate max rel. diff {rel:.1e}, same NaNs {nan_ok}, damping/saturated equal {eq}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20)
    ap.add_argument("--t", type=float, default=15.0)
    ap.add_argument("--window", type=float, default=0.5)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args()
    n = args.n
    cpus = os.cpu_count() or 1
    kw = {
        "names": ("K11", "K21"),
        "x_values": np.geomspace(0.1, 1000.0, n),
        "y_values": np.geomspace(1e-4, 1.0, n),
        "t": args.t,
        "window": args.window,
        "operating_point": "per-gain",
    }
    # compile the loop and build the model outside the timing
    small = {**kw, "x_values": kw["x_values"][:2], "y_values": kw["y_values"][:1]}
    stability_map("circle", "velocity-ratio", metric="window", **small)
    with old_path():
        stability_map("circle", "velocity-ratio", metric="window", **small)
    load0 = os.getloadavg()[0]
    print(f"load {load0:.2f} (1 min), {cpus} CPUs")
    maps: dict[str, dict] = {}
    print(f"{n}x{n} stability map, velocity-ratio, circle, t = {args.t:g} s, per-gain")
    for metric in ("frozen", "window"):
        print(f"metric={metric!r}" + (f", window {args.window:g} s" if metric == "window" else ""))
        prof = args.profile and metric == "window"
        with old_path():
            w0, c0, m0, before, p0 = timed(
                lambda m=metric: stability_map("circle", "velocity-ratio", metric=m, **kw), prof
            )
        rows = [line("before (per-point tasks)", n * n, w0, c0, m0)]
        w1, c1, m1, now, p1 = timed(
            lambda m=metric: stability_map("circle", "velocity-ratio", metric=m, **kw), prof
        )
        rows.append(line(f"now (one batch, {cpus} workers)", n * n, w1, c1, m1))
        w2, c2, m2, one, _ = timed(
            lambda m=metric: stability_map("circle", "velocity-ratio", metric=m, workers=1, **kw)
        )
        rows.append(line("now (one batch, 1 worker)", n * n, w2, c2, m2))
        assert np.array_equal(one.growth_rate, now.growth_rate, equal_nan=True)
        check = same(now, before)
        print(f"  speed-up {w0 / w1:.2f}x wall, {c0 / c1:.2f}x CPU; {check}")
        maps[metric] = {"rows": rows, "speedup_wall": w0 / w1, "speedup_cpu": c0 / c1}
        maps[metric]["check"] = check
        for label, p in (("before", p0), ("now", p1)):
            if p is not None:
                print(f"  -- profile {label}: top functions by own time")
                pstats.Stats(p).sort_stats("tottime").print_stats(8)
    print(f"load {os.getloadavg()[0]:.2f} (1 min) after")
    if args.json:
        doc = {
            **machine_record("bench_stability"),
            "load_before": load0,
            "n": n,
            "t": args.t,
            "window": args.window,
            "maps": maps,
        }
        atomic_write_text(args.json, json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
