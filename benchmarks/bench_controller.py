"""Per-call cost of the paper's two controllers: compiled C vs the Python Function call.

Run: ``python benchmarks/bench_controller.py [--quick]``. A script, not a test: timings
depend on the machine. For the velocity-ratio controller (Eq. 10) and the classical
controller (Eqs. 2-3) of the paper's robot (Table 1), exported by
:func:`cobot_design.deploy.export_controller_c` with the paper's circle gains
compiled in:

- ``python call``: the ``casadi.Function`` of ``Controller.function`` (gains as an
  input) called point by point with numpy arrays, as a Python caller (a test, a
  notebook, a hand-written loop) would; CasADi's virtual machine plus the numpy <-> DM
  conversions.
- ``python DM``: the same with ``DM`` inputs prepared in advance (``f.call``), the
  virtual machine and call overhead alone.
- ``C -O2``: the exported ``NAME_controller`` compiled with ``cc -O2``, a C loop of
  many calls whose inputs change every iteration (the function lives in another
  translation unit, so nothing is inlined or hoisted); best of 3 runs. Also the
  ``NAME_estimator`` step (backward difference + filter) and a whole board sample
  (estimator + controller + clip).

The ratio is python call / C: how much faster the board's code is than calling the
controller from Python.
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
from _machine import machine_record  # benchmarks/_machine.py (run as a script)

from cobot_design import numeric_model
from cobot_design._io import atomic_write_text
from cobot_design.control.registry import get_controller
from cobot_design.deploy import export_controller_c

CONTROLLERS = ("velocity-ratio", "classical")

BENCH_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "NAME.h"

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char** argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000000L, i;
  double sink = 0.0, t0, best_c = 1e30, best_e = 1e30, best_s = 1e30;
  int rep;
  casadi_real q[2], dq[2] = {0.3, -0.4}, w_s[1] = {2.0}, q_d[2], dq_d[2] = {0.31, -0.42},
              X_d[2] = {0.3, -0.2}, dX_d[2] = {0.02, 0.01}, t[1] = {0.5}, w_cmd[1],
              st[4] = {-1.2, -4.5, 0.0, 0.0}, st_next[4], dq_hat[2];
  const casadi_real* arg_c[NAME_controller_SZ_ARG + 1] = {q, dq, w_s, q_d, dq_d, X_d, dX_d, t, 0};
  casadi_real* res_c[NAME_controller_SZ_RES + 1] = {w_cmd, 0};
  const casadi_real* arg_e[NAME_estimator_SZ_ARG + 1] = {q, st};
  casadi_real* res_e[NAME_estimator_SZ_RES + 1] = {dq_hat, st_next};
  casadi_int iw[NAME_controller_SZ_IW + NAME_estimator_SZ_IW + 1];
  casadi_real w[NAME_controller_SZ_W + NAME_estimator_SZ_W + 1];
  for (rep = 0; rep < 3; ++rep) {
    t0 = now();
    for (i = 0; i < n; ++i) {
      q[0] = -1.2 + 1e-7 * (double)i;
      q[1] = -4.5 - 1e-7 * (double)i;
      q_d[0] = q[0] + 0.01;
      q_d[1] = q[1] - 0.01;
      NAME_controller(arg_c, res_c, iw, w, 0);
      sink += w_cmd[0];
    }
    t0 = (now() - t0) / (double)n;
    if (t0 < best_c) best_c = t0;
    t0 = now();
    for (i = 0; i < n; ++i) {
      q[0] = -1.2 + 1e-7 * (double)i;
      q[1] = -4.5 - 1e-7 * (double)i;
      NAME_estimator(arg_e, res_e, iw, w, 0);
      st[0] = st_next[0]; st[1] = st_next[1]; st[2] = st_next[2]; st[3] = st_next[3];
      sink += dq_hat[0];
    }
    t0 = (now() - t0) / (double)n;
    if (t0 < best_e) best_e = t0;
    t0 = now();
    arg_c[1] = dq_hat;
    for (i = 0; i < n; ++i) {
      q[0] = -1.2 + 1e-7 * (double)i;
      q[1] = -4.5 - 1e-7 * (double)i;
      q_d[0] = q[0] + 0.01;
      q_d[1] = q[1] - 0.01;
      NAME_estimator(arg_e, res_e, iw, w, 0);
      st[0] = st_next[0]; st[1] = st_next[1]; st[2] = st_next[2]; st[3] = st_next[3];
      NAME_controller(arg_c, res_c, iw, w, 0);
      w_s[0] = w_cmd[0] > 100.0 ? 100.0 : (w_cmd[0] < -100.0 ? -100.0 : w_cmd[0]);
      sink += w_s[0];
    }
    arg_c[1] = dq;
    t0 = (now() - t0) / (double)n;
    if (t0 < best_s) best_s = t0;
  }
  printf("controller %.3f\n", 1e9 * best_c);
  printf("estimator %.3f\n", 1e9 * best_e);
  printf("sample %.3f\n", 1e9 * best_s);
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


def _inputs(controller, rng: np.random.Generator, n: int) -> list[list[np.ndarray]]:
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    rows = []
    for k in range(n):
        rows.append(
            [
                q[k],
                rng.normal(0, 1, 2),
                rng.normal(0, 5, 1),
                q[k] + 0.01,
                rng.normal(0, 1, 2),
                rng.normal(0, 0.3, 2),
                rng.normal(0, 0.05, 2),
                np.array([0.5]),
                controller.gains,
                np.zeros(0),
            ]
        )
    return rows


def _c_times(name: str, out_dir: Path, n: int) -> dict[str, float] | None:
    cc = shutil.which("cc")
    if cc is None:
        return None
    (out_dir / "bench.c").write_text(BENCH_C.replace("NAME", name))
    exe = out_dir / "bench"
    subprocess.run(
        [
            cc,
            "-std=c99",
            "-O2",
            "-o",
            str(exe),
            str(out_dir / "bench.c"),
            str(out_dir / f"{name}.c"),
            "-lm",
        ],
        check=True,
    )
    run = subprocess.run([str(exe), str(n)], capture_output=True, text=True, check=True)
    vals = dict(line.split() for line in run.stdout.splitlines())
    return {k: float(vals[k]) for k in ("controller", "estimator", "sample")}


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls (noisier)")
    parser.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    args = parser.parse_args(argv)
    n_py = 2000 if args.quick else 20000
    n_c = 200_000 if args.quick else 5_000_000
    model = numeric_model()
    rng = np.random.default_rng(1)
    print(
        f"machine: {platform.machine()} {platform.processor() or ''}, "
        f"python {platform.python_version()}, casadi {ca.__version__}"
    )
    print(
        f"{'controller':<16} {'python call':>12} {'python DM':>12} {'C -O2':>10} "
        f"{'ratio':>8} {'C estimator':>12} {'C sample':>10}"
    )
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix="bench_ctrl_") as tmp:
        for cname in CONTROLLERS:
            ctrl = get_controller(cname)
            f = ctrl.function(model)
            data = _inputs(ctrl, rng, n_py)
            t_py = _per_call(f, data)
            dms = [[ca.DM(a) for a in row] for row in data]
            t_dm = _per_call(lambda *a, f=f: f.call(list(a)), dms)
            out = export_controller_c(ctrl, Path(tmp) / cname, model=model, example=False)
            c = _c_times(out.name, Path(tmp) / cname, n_c)
            c_ns = {} if c is None else {f"C {k}": v for k, v in c.items()}
            results[cname] = {"python call": 1e9 * t_py, "python DM": 1e9 * t_dm, **c_ns}
            if c is None:
                print(f"{cname:<16} {1e9 * t_py:>10.0f}ns {1e9 * t_dm:>10.0f}ns (no C compiler)")
                continue
            print(
                f"{cname:<16} {1e9 * t_py:>10.0f}ns {1e9 * t_dm:>10.0f}ns "
                f"{c['controller']:>8.1f}ns {1e9 * t_py / c['controller']:>7.0f}x "
                f"{c['estimator']:>10.1f}ns {c['sample']:>8.1f}ns"
            )
    print(
        "python call: casadi.Function called with numpy arrays; python DM: DM inputs "
        "prepared; C: best of 3 loops; ratio = python call / C; C sample = estimator "
        "+ controller + clip"
    )
    if args.json:
        doc = {
            **machine_record("bench_controller"),
            "quick": args.quick,
            "calls": {"python": n_py, "C loop": n_c},
            "ns_per_call": results,
        }
        atomic_write_text(args.json, json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
