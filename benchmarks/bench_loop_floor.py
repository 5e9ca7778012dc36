"""The compiled sample loop against the minimal loop of the same plant (issue 13).

Usage: ``python benchmarks/bench_loop_floor.py [--t-f 30] [--repeat 51] [--controller C ...]
[--json FILE]`` (default: velocity-ratio and hold-ratio)

Builds, in one process:

- the **floor**: the same plant (the model's ``forward_kinematics``, ``jacobian`` and
  ``constrained_dynamics``, the same motor servo) integrated by one RK4 step per
  sample, driven by the same human spring-damper pulling towards the aimed point of the
  circle (expanded to second order within the sample, as the loop does), with a
  trivial controller (the held command is a constant) and ``dq`` as its only log, in
  the same C driver;
- the **loop** of :func:`cobot_design.simulate` for the circle (velocity-ratio by
  default, leader human, ideal sensing, time-indexed reference).

For each it prints the SX instruction count of one step, the number of ``sin``/``cos``,
and the measured time per sample (median of ``--repeat`` alternated runs of ``--t-f``
seconds), and the ratios loop / floor. The floor and the loop are also timed with
their instructions in CasADi's order (the build before the critical-path-first order of
``simulation/_loop_schedule.py``; the same values), and the loop with the historical
flags (``-O2 -shared -fPIC``, where CasADi's helpers ``casadi_sq``, ``casadi_fmax``,
``casadi_fabs`` are exported and called through the PLT, in CasADi's order) against the
current build (helpers local to the library, so the compiler inlines them). All these
libraries hold the same step, so those rows differ only by the build. The last
rows are measurements, not modes of the simulator: the same step logging only the
signals the in-loop figures of merit read, and the loop built without one of its
features (the path tracking of ``s_h``, with the progress frozen at its initial value;
the human's push along the tangent; the controller's law, replaced by the held command)
so that each row's ratio minus the loop's is what that feature costs.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import statistics
import time

import casadi as ca
import numpy as np
from _machine import machine_record  # benchmarks/_machine.py (run as a script)

from cobot_design._io import atomic_write_text
from cobot_design.simulation import _compile, prepare
from cobot_design.simulation._compile import compile_loop, new_accumulator
from cobot_design.simulation.loop import Simulator

#: The loop's CPU per sample over the floor's that issue 24 asks for (issue 13: 1.25).
TARGET_RATIO = 1.35


def op_counts(f: ca.Function) -> tuple[int, int]:
    """SX instructions of ``f`` and how many of them are ``sin`` or ``cos``."""
    trig = sum(f.instruction_id(k) in (ca.OP_SIN, ca.OP_COS) for k in range(f.n_instructions()))
    return f.n_instructions(), trig


def floor_step(prep) -> ca.Function:
    """The minimal sampled loop of the same plant: RK4, a constant command, log ``dq``."""
    sim, m = prep.sim, prep.model
    n, g = m.n_links, m.n_gears
    nm = prep.motor.n_states
    fns = m.functions
    z = ca.SX.sym("z", 2 * n + g * nm)
    c = ca.SX.sym("c", m.p.size + 6)
    seq = ca.SX.sym("seq", 1)
    p = c[: m.p.size]
    K, D, Dh, u, a_max, T_s = (c[m.p.size + i] for i in range(6))
    curve = prep.curve
    rate = (curve.s1 - curve.s0) / curve.t_f
    sig = curve.s0 + rate * seq[0]
    f = curve.functions
    Xh0, Vh0, Ah0 = f["P"](sig), f["dP"](sig) * rate, f["ddP"](sig) * rate**2
    fk, jac, dyn = fns["forward_kinematics"], fns["jacobian"], fns["constrained_dynamics"]

    def rhs(x: ca.SX, tau: ca.SX) -> ca.SX:
        q, dq, xm = x[:n], x[n : 2 * n], x[2 * n :]
        dxm, dws, w_s = [], [], []
        for k in range(g):
            xk = xm[k * nm : (k + 1) * nm]
            dxk, dwk, _ = prep.motor.derivative(xk, u, a_max)
            dxm.append(dxk)
            dws.append(dwk)
            w_s.append(prep.motor.speed(xk))
        Xe, Ve = fk(q, p), jac(q, p) @ dq
        F = K * (Xh0 + tau * Vh0 + 0.5 * tau**2 * Ah0 - Xe) + D * (Vh0 + tau * Ah0 - Ve) - Dh * Ve
        ddq, _ = dyn(q, dq, ca.vertcat(*w_s), ca.vertcat(*dws), F, p)
        return ca.vertcat(dq, ddq, *dxm)

    h = T_s
    k1 = rhs(z, 0.0)
    k2 = rhs(z + h / 2 * k1, h / 2)
    k3 = rhs(z + h / 2 * k2, h / 2)
    k4 = rhs(z + h * k3, h)
    zn = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    outs = [ca.densify(zn), ca.densify(z[n : 2 * n])]
    if hasattr(ca, "cse"):
        outs = ca.cse(outs)
    del sim
    return ca.Function("cobot_floor", [z, c, seq], outs, ["z", "c", "seq"], ["z_next", "y"])


#: The logged signals the figures of merit accumulated in the loop read.
METRIC_SIGNALS = (
    "dq",
    "path_error",
    "s_h",
    "X",
    "w_s",
    "w_s_cmd",
    "residual",
    "det_J",
    "sat_speed",
    "sat_accel",
    "E",
)


def metrics_only_step(sim) -> tuple[ca.Function, dict[str, slice]]:
    """The loop's step logging only :data:`METRIC_SIGNALS` (what a metrics-only run needs).

    A measurement of what dropping the other logged signals would save (the kinetic
    energy, the measured angles, the force...), not a mode of the simulator.
    """
    f = sim.step
    zs, cs, ss = (ca.SX.sym(k, f.size1_in(i)) for i, k in enumerate(("z", "c", "seq")))
    zn, y = f(zs, cs, ss)
    slices, off = {}, 0
    for k in METRIC_SIGNALS:
        m = sim.y[k].stop - sim.y[k].start
        slices[k], off = slice(off, off + m), off + m
    ym = ca.vertcat(*[y[sim.y[k]] for k in METRIC_SIGNALS])
    outs = [ca.densify(zn), ca.densify(ym)]
    if hasattr(ca, "cse"):
        outs = ca.cse(outs)
    return ca.Function(
        "cobot_metrics_step", [zs, cs, ss], outs, ["z", "c", "seq"], ["z_next", "y"]
    ), slices


class _Without(Simulator):
    """The loop without one feature (``drop``): a measurement, not a mode."""

    drop = ""

    def _estimate(self, v) -> None:
        super()._estimate(v)
        if self.drop in ("tracking", "push"):
            v.tangent = ca.SX.zeros(2, 1)  # no push along the tangent
        if self.drop == "tracking":  # the progress frozen: no Newton step, no curve point
            v.s_h, v.P_h_next = v.z["s_h"], v.z["P_h"]
            v.path_error = ca.norm_2(v.X - v.z["P_h"][0:2])

    def _control(self, v) -> None:
        super()._control(v)
        if self.drop == "controller":
            v.w_cmd = v.z["u"]


def without(sim: Simulator, drop: str) -> Simulator:
    """``sim``'s structure built without ``drop`` (see :class:`_Without`)."""
    cls = type(f"Without_{drop}", (_Without,), {"drop": drop})
    return cls(
        sim.model,
        sim.controller,
        sim.curve,
        sim.motor,
        sim.sensors,
        sim.reference,
        sim.joint_path,
        sim.substeps,
        sim.chunk,
        "compiled",
    )


def per_sample(loop, z0, c, seq, n, every=None, targets=None) -> float:
    """CPU seconds per sample of one run of ``n`` samples through a compiled loop.

    The calling thread's CPU time (the loop runs in it): less sensitive than wall time
    to the other processes sharing the cores.
    """
    every = n if every is None else every
    y = np.empty((-(-n // every), loop.ny))
    acc = new_accumulator()
    t0 = time.thread_time()
    loop.run(z0, c, seq, y, n, np.inf, every=every, targets=targets, acc=acc)
    return (time.thread_time() - t0) / n


def measure(controller: str, t_f: float, repeat: int) -> dict:
    """The floor and the loop's variants for ``controller``: instructions, trig, times."""
    from cobot_design.simulation._run_inputs import run_inputs as _inputs
    from cobot_design.simulation._run_logs import end_targets as _targets

    prep = prepare("circle", controller, t_f=t_f, settings="ideal")  # as documented
    sim = prep.sim
    z0, c, seq, *_ = _inputs(prep, None, "leader", None, None)
    n = prep.n_samples
    targets = _targets(prep)

    fstep = floor_step(prep)
    floor = compile_loop(fstep, slice(0, prep.model.n_links))
    human = c[sim.c["human"]]
    w0 = float(np.asarray(z0)[sim.z["u"]][0])
    fc = np.concatenate(
        [prep.model.p, [human[0], human[1], human[2], w0, prep.motor.accel_limit, prep.T_s]]
    )
    fz0 = np.concatenate([z0[sim.z["q"]], z0[sim.z["dq"]], z0[sim.z["xm"]]])
    fseq = np.ascontiguousarray(seq[:, sim.seq["t"]])

    # the same step built as before the helpers were inlined: exported helpers, called
    # through the PLT, in CasADi's order
    saved = _compile._INLINE_HELPERS, _compile._CRITICAL_PATH_FIRST
    _compile._INLINE_HELPERS = _compile._CRITICAL_PATH_FIRST = False
    try:
        plt_loop = compile_loop(sim.step, sim.y.slices)
    finally:
        _compile._INLINE_HELPERS, _compile._CRITICAL_PATH_FIRST = saved
    # the floor and the loop with their instructions in CasADi's order (the same values)
    saved = _compile._CRITICAL_PATH_FIRST
    _compile._CRITICAL_PATH_FIRST = False
    try:
        floor_cas = compile_loop(fstep, slice(0, prep.model.n_links))
        loop_cas = compile_loop(sim.step, sim.y.slices)
    finally:
        _compile._CRITICAL_PATH_FIRST = saved
    mstep, mslices = metrics_only_step(sim)
    ablations = {
        "  without path tracking": without(sim, "tracking"),
        "  without the push term": without(sim, "push"),
        "  without the control law": without(sim, "controller"),
    }
    loops = {
        "floor": (floor, fz0, fc, fseq, None),
        "floor (CasADi's order)": (floor_cas, fz0, fc, fseq, None),
        "loop (CasADi's order)": (loop_cas, z0, c, seq, targets),
        "loop (helpers via PLT)": (plt_loop, z0, c, seq, targets),
        "loop (helpers inlined)": (sim.compiled, z0, c, seq, targets),
        "  logging the metrics' signals": (compile_loop(mstep, mslices), z0, c, seq, targets),
        **{k: (a.compiled, z0, c, seq, targets) for k, a in ablations.items()},
    }
    times: dict[str, list[float]] = collections.defaultdict(list)
    for _ in range(repeat):
        for name, (lp, zz, cc, ss, tg) in loops.items():
            times[name].append(per_sample(lp, zz, cc, ss, n, targets=tg))
    med = {k: statistics.median(v) for k, v in times.items()}
    counts = {
        "floor": op_counts(fstep),
        "floor (CasADi's order)": op_counts(fstep),
        "loop (CasADi's order)": op_counts(sim.step),
        "loop (helpers via PLT)": op_counts(sim.step),
        "loop (helpers inlined)": op_counts(sim.step),
        "  logging the metrics' signals": op_counts(mstep),
        **{k: op_counts(a.step) for k, a in ablations.items()},
    }
    return {
        "samples": n,
        "ratio_casadi_order": med["loop (CasADi's order)"] / med["floor (CasADi's order)"],
        "rows": {
            k.strip(): {
                "sx_instructions": counts[k][0],
                "sin_cos": counts[k][1],
                "ns_per_sample": 1e9 * med[k],
                "ratio": med[k] / med["floor"],
            }
            for k in loops
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-f", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=51)
    ap.add_argument(
        "--controller", nargs="+", default=["velocity-ratio", "hold-ratio"], metavar="NAME"
    )
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = ap.parse_args()
    results = {}
    for ctrl in args.controller:
        res = results[ctrl] = measure(ctrl, args.t_f, args.repeat)
        rows = res["rows"]
        print(
            f"circle, {ctrl}, leader, ideal sensing, {args.t_f:g} s at 1 kHz "
            f"({res['samples']} samples), median of {args.repeat}, "
            f"load {os.getloadavg()[0]:.1f}"
        )
        print(
            f"{'':32s}{'SX instr':>9s}{'ratio':>7s}{'sin+cos':>8s}{'us/sample':>11s}{'ratio':>7s}"
        )
        fi = rows["floor"]["sx_instructions"]
        for name, r in rows.items():
            label = name if name.startswith(("floor", "loop")) else "  " + name
            ni = r["sx_instructions"]
            print(
                f"{label:32s}{ni:9d}{ni / fi:7.2f}{r['sin_cos']:8d}"
                f"{r['ns_per_sample'] / 1e3:11.3f}{r['ratio']:7.2f}"
            )
    for ctrl, res in results.items():
        r = res["rows"]["loop (helpers inlined)"]["ratio"]
        verdict = "met" if r <= TARGET_RATIO else "NOT met"
        print(f"target: loop within {TARGET_RATIO}x of the floor ({ctrl}): {r:.2f}, {verdict}")
        print(f"  both in CasADi's order (before the reordering): {res['ratio_casadi_order']:.2f}")
    if args.json:
        doc = {
            **machine_record("bench_loop_floor"),
            "t_f": args.t_f,
            "repeat": args.repeat,
            "target_ratio": TARGET_RATIO,
            "controllers": results,
        }
        atomic_write_text(args.json, json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
