"""Start-up cost: ``cobot-design --help``, ``import cobot_design`` and a warm ``simulate``.

Usage: ``python benchmarks/bench_startup.py [--repeat 7]``

Each command runs in a fresh interpreter ``--repeat`` times, alternating; the medians of
the wall time and of the CPU time (user + system of the child) are printed with the
difference to a baseline measured in the same run:

- ``--help`` against ``python -c "import numpy"`` (target: within 0.3 s of wall time);
- ``python -m cobot_design simulate --no-plots`` (the circle, ~10 ms of simulation) with
  warm caches (a private cache folder filled by a first run) against
  ``python -c "import numpy, casadi"`` (target: within 0.5 s of CPU time), with their
  ratio.

With ``--bytecode`` the children keep Python's bytecode cache in a private folder
(``PYTHONPYCACHEPREFIX``, filled by the first run), as an installed package has its
``.pyc`` files; without it they inherit the environment, and where that sets
``PYTHONDONTWRITEBYTECODE`` (the development machine does) every child compiles the
package's ~80 imported modules from source again (about 0.25 s), while numpy and
casadi have theirs from installation. The header says which.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def commands(out: str) -> dict[str, list[str]]:
    """The measured commands; ``out`` is the simulation's output folder."""
    py = sys.executable
    return {
        "baseline: import numpy": [py, "-c", "import numpy"],
        "import cobot_design": [py, "-c", "import cobot_design"],
        "cobot-design --help": [py, "-m", "cobot_design", "--help"],
        "cobot-design simulate --help": [py, "-m", "cobot_design", "simulate", "--help"],
        "baseline: import numpy, casadi": [py, "-c", "import numpy, casadi"],
        "cobot-design simulate --no-plots": [
            *(py, "-m", "cobot_design", "simulate", "--no-plots", "--out", out)
        ],
    }


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU time (user + system) of one run of ``cmd`` in a fresh process, s."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=env, cwd=REPO)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--bytecode", action="store_true", help="a private bytecode cache")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "COBOT_DESIGN_CACHE": str(Path(tmp) / "cache")}
        env["PYTHONPATH"] = str(REPO)
        if args.bytecode:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pycache")
        compiled = "PYTHONDONTWRITEBYTECODE" not in env
        print(f"bytecode cache: {'yes' if compiled else 'no (PYTHONDONTWRITEBYTECODE)'}")
        cmds = commands(str(Path(tmp) / "out"))
        for cmd in cmds.values():  # fills the caches (and the bytecode cache)
            timed(cmd, env)
        runs: dict[str, list[tuple[float, float]]] = {name: [] for name in cmds}
        for _ in range(args.repeat):
            for name, cmd in cmds.items():
                runs[name].append(timed(cmd, env))
    med = {
        name: (statistics.median(w for w, _ in r), statistics.median(c for _, c in r))
        for name, r in runs.items()
    }
    print(f"{'command':34s} {'wall s':>7s} {'cpu s':>7s}  (median of {args.repeat})")
    base = "baseline: import numpy"
    for name, (wall, cpu) in med.items():
        if name.startswith("baseline"):
            base = name
            print(f"{name:34s} {wall:7.3f} {cpu:7.3f}")
            continue
        bw, bc = med[base]
        print(
            f"{name:34s} {wall:7.3f} {cpu:7.3f}  (+{wall - bw:.3f} s wall, +{cpu - bc:.3f} s "
            f"CPU, CPU x{cpu / bc:.2f} over {base[10:]!r})"
        )
    # the targets' verdicts from this run's medians, not a restatement of the targets
    help_over = med["cobot-design --help"][0] - med["baseline: import numpy"][0]
    sim_cpu = med["cobot-design simulate --no-plots"][1]
    base_cpu = med["baseline: import numpy, casadi"][1]
    sim_over = sim_cpu - base_cpu
    print(
        f"target: cobot-design --help within 0.3 s (wall) of import numpy: +{help_over:.3f} s, "
        f"{'met' if help_over <= 0.3 else 'NOT met'}"
    )
    print(
        f"target: a warm simulate --no-plots within 0.5 s of CPU of import numpy, casadi: "
        f"+{sim_over:.3f} s, {'met' if sim_over <= 0.5 else 'NOT met'}"
    )
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
