"""A 30 s simulation in a fresh process with warm caches: no SymPy, nothing derived.

Usage: ``python benchmarks/bench_warm_simulate.py [--repeat 5] [--t-f 30]``

In a private temporary cache folder (filled by a first run), each case runs in a fresh
interpreter ``--repeat`` times, alternating, and the medians are printed:

- ``warm``: the compiled loop and the model's Functions are in the cache;
- ``model derived``: the model-function files are removed before each run, so the
  process imports SymPy and derives the model as every process did before the cache.

For each: process wall time, process CPU time (user + system), time to ``import
cobot_design.simulation.run``, time from the end of that import to the finished
``simulate`` (target for ``warm``: within 1 s), and whether ``sympy`` and ``control``
(python-control) were in ``sys.modules`` at the end. The baseline ``python -c "import
numpy, casadi"`` runs alternated with them, and each case's CPU time is printed as a
difference to and a ratio of the baseline's.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CHILD = """
import time
t0 = time.perf_counter()
import json, sys
from cobot_design.simulation.run import simulate
t1 = time.perf_counter()
r = simulate("circle", "velocity-ratio", "leader", t_f={t_f})
t2 = time.perf_counter()
print(json.dumps({{"import": t1 - t0, "simulate": t2 - t1, "sympy": "sympy" in sys.modules,
                  "control": "control" in sys.modules, "status": r.status}}))
"""


BASELINE = """
import json, numpy, casadi
print(json.dumps({"import": 0.0, "simulate": 0.0, "sympy": False, "control": False}))
"""


def run(cache: Path, t_f: float, code: str | None = None) -> dict:
    """One fresh process; its timings and the process wall and CPU time, s."""
    env = {**os.environ, "COBOT_DESIGN_CACHE": str(cache), "PYTHONPATH": str(REPO)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", CHILD.format(t_f=t_f) if code is None else code],
        env=env,
        cwd=REPO,
        check=True,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {**json.loads(out.stdout.strip().splitlines()[-1]), "wall": wall, "cpu": cpu}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--t-f", type=float, default=30.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        run(cache, args.t_f)  # fills both caches
        runs: dict[str, list[dict]] = {"numpy, casadi": [], "warm": [], "model derived": []}
        for _ in range(args.repeat):
            runs["numpy, casadi"].append(run(cache, args.t_f, BASELINE))
            runs["warm"].append(run(cache, args.t_f))
            for f in cache.glob("model_functions_*"):
                f.unlink()
            runs["model derived"].append(run(cache, args.t_f))
    print(
        f"{'case':<15} {'wall s':>7} {'cpu s':>6} {'import s':>9} {'simulate s':>11}  sympy  "
        f"control  (median of {args.repeat}, t_f = {args.t_f:g} s)"
    )
    base_cpu = statistics.median(r["cpu"] for r in runs["numpy, casadi"])
    for name, rs in runs.items():
        keys = ("wall", "cpu", "import", "simulate")
        med = {k: statistics.median(r[k] for r in rs) for k in keys}
        sympy = sorted({r["sympy"] for r in rs})
        control = sorted({r["control"] for r in rs})
        extra = (
            ""
            if name == "numpy, casadi"
            else f"  CPU +{med['cpu'] - base_cpu:.2f} s, x{med['cpu'] / base_cpu:.2f} of baseline"
        )
        print(
            f"{name:<15} {med['wall']:7.2f} {med['cpu']:6.2f} {med['import']:9.2f} "
            f"{med['simulate']:11.2f}  {sympy} {control}{extra}"
        )


if __name__ == "__main__":
    main()
