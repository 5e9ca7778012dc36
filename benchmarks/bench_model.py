"""Per-call cost of the model functions: Python API, CasADi batch, compiled C, lambdify.

Run: ``python benchmarks/bench_model.py [--quick]``. A script, not a test: timings
depend on the machine. Measured in one run, for ``mass_matrix`` and
``constrained_dynamics`` of the paper's robot (Table 1, parameters bound):

- ``lambdify``: ``sympy.lambdify`` (numpy module, default options) of the same
  expressions, called point by point: the baseline. For the constrained dynamics the
  lambdified expression is SymPy's solution of the saddle-point system of
  ``derivations/paper_cobot.md`` ("Constrained equations of motion"), by ``LUsolve``.
- ``python API``: :class:`cobot_design.NumericModel` methods (input validation,
  numpy conversion, CasADi virtual machine), point by point.
- ``casadi call``: the bound ``casadi.Function`` called with numpy arrays, point by point.
- ``casadi map``: ``f.map(n)`` evaluated once on a batch of n points, numpy in and
  out; time / n. ``DM in/out``: the same without the numpy <-> DM conversions (which
  CasADi does element by element), i.e. the virtual machine alone. ``jit -O2``: the
  mapped Function compiled by CasADi's ``jit`` option (``cc -O2``).
- ``C -O2``: the code of :func:`cobot_design.export_c` compiled with ``cc -O2``, a C
  loop of many calls with inputs changing every iteration (the function lives in
  another translation unit, so nothing is inlined or hoisted); best of 3 runs.

Targets (issue 3): C ``constrained_dynamics`` < 200 ns/call; the CasADi batch >= 50x
faster per evaluation than lambdify point by point.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp
from _machine import machine_record  # benchmarks/_machine.py (run as a script)

from cobot_design import CobotParams, derive, export_c, numeric_model
from cobot_design._io import atomic_write_text

FUNCS = ("mass_matrix", "constrained_dynamics")

BENCH_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "cobot_model.h"

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char** argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000000L, i;
  double sink = 0.0, t0, best_m = 1e30, best_c = 1e30;
  int rep;
  casadi_real q[2], dq[2] = {0.3, -0.4}, w_s[1] = {2.0}, dw_s[1] = {5.0},
              F[2] = {1.0, -2.0}, M[4], ddq[2], lam[1];
  const casadi_real* arg_m[mass_matrix_SZ_ARG + 1] = {q};
  casadi_real* res_m[mass_matrix_SZ_RES + 1] = {M};
  const casadi_real* arg_c[constrained_dynamics_SZ_ARG + 1] = {q, dq, w_s, dw_s, F};
  casadi_real* res_c[constrained_dynamics_SZ_RES + 1] = {ddq, lam};
  casadi_int iw[constrained_dynamics_SZ_IW + mass_matrix_SZ_IW + 1];
  casadi_real w[constrained_dynamics_SZ_W + mass_matrix_SZ_W + 1];
  for (rep = 0; rep < 3; ++rep) {
    t0 = now();
    for (i = 0; i < n; ++i) {
      q[0] = 0.1 + 1e-7 * (double)i;
      q[1] = 0.5 - 1e-7 * (double)i;
      mass_matrix(arg_m, res_m, iw, w, 0);
      sink += M[0] + M[3];
    }
    t0 = (now() - t0) / (double)n;
    if (t0 < best_m) best_m = t0;
    t0 = now();
    for (i = 0; i < n; ++i) {
      q[0] = 0.1 + 1e-7 * (double)i;
      q[1] = 0.5 - 1e-7 * (double)i;
      constrained_dynamics(arg_c, res_c, iw, w, 0);
      sink += ddq[0] + ddq[1] + lam[0];
    }
    t0 = (now() - t0) / (double)n;
    if (t0 < best_c) best_c = t0;
  }
  printf("mass_matrix %.3f\n", 1e9 * best_m);
  printf("constrained_dynamics %.3f\n", 1e9 * best_c);
  printf("sink %.17g\n", sink);
  return 0;
}
"""


def _per_call(fn, args_list, repeat: int = 3) -> float:
    """Best-of-``repeat`` mean seconds per call of ``fn(*args)`` over ``args_list``."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for args in args_list:
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / len(args_list))
    return best


def _map_time(batch_fn, data, names, n, convert: bool) -> float:
    """Per-evaluation time of a mapped Function, best of 3.

    ``convert``: from numpy inputs to numpy outputs (what a Python caller pays: CasADi
    converts element by element); otherwise DM in, DM out (the evaluation alone).
    """
    arrays = [np.ascontiguousarray(data[k][:n].T) for k in names]
    dms = [ca.DM(a) for a in arrays]
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        if convert:
            [r.full() for r in batch_fn.call([ca.DM(a) for a in arrays])]
        else:
            batch_fn.call(dms)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def _inputs(rng: np.random.Generator, n: int) -> dict[str, list[np.ndarray]]:
    return {
        "q": rng.uniform(-np.pi, np.pi, (n, 2)),
        "dq": rng.uniform(-3, 3, (n, 2)),
        "w_s": rng.uniform(-50, 50, (n, 1)),
        "dw_s": rng.uniform(-500, 500, (n, 1)),
        "F": rng.uniform(-30, 30, (n, 2)),
    }


def _lambdified(params: CobotParams):
    """Baseline callables: sympy.lambdify (numpy) of M and of the KKT solution."""
    m = derive(params)
    values = m.subs_params(params.symbol_values())
    M = m.M.subs(values)
    q, dq, F = list(m.q), list(m.dq), list(m.F)
    dw = sp.Symbol("dw_s", real=True)
    h = m.J.T * m.F - m.C * m.dq - m.B * m.dq
    K = sp.Matrix(sp.BlockMatrix([[m.M, -m.A.T], [m.A, sp.zeros(1, 1)]]))
    rhs = sp.Matrix([*h, (m.S * sp.Matrix([dw]))[0]])
    sol = K.LUsolve(rhs).subs(values)
    f_m = sp.lambdify(q, M, "numpy")
    f_c = sp.lambdify([*q, *dq, m.w_s[0], dw, *F], sol, "numpy")
    return (
        lambda q_: f_m(*q_),
        lambda q_, dq_, w_, dw_, F_: f_c(*q_, *dq_, w_[0], dw_[0], *F_),
    )


def _c_timings(n_calls: int) -> dict[str, float] | str:
    cc = shutil.which("cc")
    if cc is None:
        return "no C compiler (cc) on PATH"
    with tempfile.TemporaryDirectory() as tmp:
        out = export_c(list(FUNCS), tmp, example=False)
        (Path(tmp) / "bench.c").write_text(BENCH_C)
        exe = Path(tmp) / "bench"
        subprocess.run(
            [cc, "-std=c99", "-O2", "-o", str(exe), "bench.c", out.source.name, "-lm"],
            cwd=tmp,
            check=True,
            capture_output=True,
            text=True,
        )
        run = subprocess.run([str(exe), str(n_calls)], check=True, capture_output=True, text=True)
    times = {}
    for line in run.stdout.splitlines():
        key, value = line.split()
        if key in FUNCS:
            times[key] = float(value) * 1e-9
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer calls (a smoke run)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON (docs tables)")
    args = ap.parse_args(argv)
    n_py = 300 if args.quick else 3000
    n_map = 2000 if args.quick else 100_000
    n_c = 100_000 if args.quick else 1_000_000

    params = CobotParams()
    model = numeric_model(params)
    rng = np.random.default_rng(0)
    data = _inputs(rng, max(n_py, n_map))
    lam_m, lam_c = _lambdified(params)
    names_in = {f: model.function(f).name_in() for f in FUNCS}

    def pts(f, n):
        return [[data[k][i] for k in names_in[f]] for i in range(n)]

    rows: dict[str, dict[str, float | str]] = {f: {} for f in FUNCS}
    rows["mass_matrix"]["lambdify"] = _per_call(lam_m, pts("mass_matrix", n_py))
    rows["constrained_dynamics"]["lambdify"] = _per_call(lam_c, pts("constrained_dynamics", n_py))
    for f in FUNCS:
        rows[f]["python API"] = _per_call(getattr(model, f), pts(f, n_py))
        fn = model.function(f)
        rows[f]["casadi call"] = _per_call(fn, pts(f, n_py))
        batch_fn = fn.map(n_map)
        rows[f]["casadi map"] = _map_time(batch_fn, data, names_in[f], n_map, convert=True)
        rows[f]["casadi map, DM in/out"] = _map_time(
            batch_fn, data, names_in[f], n_map, convert=False
        )
        sym = batch_fn.mx_in()
        jit = (
            ca.Function(
                f"{f}_batch",
                sym,
                batch_fn.call(sym),
                {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O2"]}},
            )
            if shutil.which("cc")
            else None
        )
        rows[f]["casadi map, jit -O2, DM in/out"] = (
            _map_time(jit, data, names_in[f], n_map, convert=False)
            if jit is not None
            else "no C compiler"
        )
    c = _c_timings(n_c)
    for f in FUNCS:
        rows[f]["C -O2"] = c[f] if isinstance(c, dict) else c

    cc_version = ""
    if shutil.which("cc"):
        cc_version = subprocess.run(["cc", "--version"], capture_output=True, text=True)
        cc_version = cc_version.stdout.splitlines()[0]
    print(
        f"machine: {platform.machine()} {platform.processor() or ''}; python "
        f"{platform.python_version()}; casadi {ca.__version__}; sympy {sp.__version__}; "
        f"{cc_version}"
    )
    print(f"calls: point by point {n_py}, map batch {n_map}, C loop {n_c} (best of 3)\n")
    print("| function | path | ns/call | speed-up vs lambdify |")
    print("|---|---|---:|---:|")
    for f in FUNCS:
        base = rows[f]["lambdify"]
        for path, t in rows[f].items():
            if isinstance(t, str):
                print(f"| {f} | {path} | n/a ({t}) | |")
            else:
                print(f"| {f} | {path} | {t * 1e9:,.1f} | {base / t:,.1f}x |")
    print()
    t_c = rows["constrained_dynamics"]["C -O2"]
    if isinstance(t_c, float):
        verdict = "met" if t_c < 200e-9 else "NOT met"
        print(f"target C constrained_dynamics < 200 ns/call: {t_c * 1e9:.1f} ns -> {verdict}")
    else:
        print(f"target C constrained_dynamics < 200 ns/call: not measured ({t_c})")
    for f in FUNCS:
        for path in ("casadi map", "casadi map, DM in/out", "casadi map, jit -O2, DM in/out"):
            t = rows[f][path]
            if isinstance(t, str):
                continue
            r = rows[f]["lambdify"] / t
            verdict = "met" if r >= 50 else "NOT met"
            print(f"target {path} >= 50x lambdify ({f}): {r:.0f}x -> {verdict}")
    if args.json:
        _write_json(
            args.json,
            rows,
            {"point by point": n_py, "map batch": n_map, "C loop": n_c},
            cc_version,
            args.quick,
        )
    return 0


def _write_json(path: str, rows: dict, calls: dict, cc_version: str, quick: bool) -> None:
    """Write ``rows`` (ns per call, or the reason it was not measured) for the docs."""
    doc = {
        **machine_record("bench_model"),
        "sympy": sp.__version__,
        "cc": cc_version,
        "quick": quick,
        "calls": calls,
        "ns_per_call": {
            f: {k: (v * 1e9 if isinstance(v, float) else v) for k, v in r.items()}
            for f, r in rows.items()
        },
    }
    atomic_write_text(path, json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
