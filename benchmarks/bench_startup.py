"""Start-up cost: ``cobot-design --help`` and ``import cobot_design`` against numpy's import.

Usage: ``python benchmarks/bench_startup.py [--repeat 7]``

Each command runs in a fresh interpreter ``--repeat`` times; the median wall time is
printed with the difference to the baseline ``python -c "import numpy"`` measured in the
same run (target: ``--help`` within 0.3 s of it).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "baseline: import numpy": [sys.executable, "-c", "import numpy"],
    "import cobot_design": [sys.executable, "-c", "import cobot_design"],
    "cobot-design --help": [sys.executable, "-m", "cobot_design", "--help"],
    "cobot-design simulate --help": [sys.executable, "-m", "cobot_design", "simulate", "--help"],
}


def median_time(cmd: list[str], repeat: int) -> float:
    """Median wall time of ``cmd`` over ``repeat`` runs, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    base = None
    for name, cmd in COMMANDS.items():
        t = median_time(cmd, args.repeat)
        base = t if base is None else base
        extra = "" if t is base else f"  (+{t - base:.3f} s over the baseline)"
        print(f"{name:32s} {t:.3f} s{extra}")
    print("target: cobot-design --help within 0.3 s of the baseline")


if __name__ == "__main__":
    main()
