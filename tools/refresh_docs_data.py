"""Regenerate the measured data the documentation site tables (``docs/_data/``).

Usage: ``python -m tools.refresh_docs_data [--only reproduce bench-model ...]``

Runs, on the machine at hand, ``cobot-design reproduce`` (full runs, prototype sensing,
robustness study) and the benchmarks ``bench_model.py``, ``bench_controller.py``,
``bench_onboard.py``, ``bench_tuning.py``, ``bench_loop_floor.py`` and
``bench_stability.py`` (a few minutes) with ``--json``; copies their JSON outputs into
``docs/_data/`` and the reproduction's Fig. 11 into ``docs/figures/`` (the README's
figure), writes the front page's animation, singularity map and tuning figures there
(jobs ``animation``, ``front-page``), and records in ``docs/_data/provenance.json``
which command wrote each file, when (UTC) and on what machine. The site's tables
(``docs/_ext/results_tables.py``) read only these files.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "_data"
FIGURES = ROOT / "docs" / "figures"
#: Reproduction figures copied for the README and the site.
COPIED_FIGURES = ("fig11_ellipse_motor.png",)
JOBS = (
    "reproduce",
    "bench-model",
    "bench-controller",
    "bench-onboard",
    "bench-tuning",
    "bench-loop-floor",
    "bench-stability",
    "animation",
    "front-page",
)
#: The front page's figures besides the animation and Fig. 11: the singularity map and
#: a tuning run's convergence and sensitivity.
FRONT_PAGE_FIGURES = ("workspace_maps.png", "convergence.png", "sensitivity.png")
#: The tuning run of the front page: the shipped example (``cobot-design tune --print-example``).
FRONT_PAGE_TUNE = ["--config", "cobot_design/tuning/example_tune.toml"]


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}"


def _run(cmd: list[str]) -> float:
    print("+", " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True)
    return time.perf_counter() - t0


def _record(
    prov: dict, files: list[str], command: str, load: tuple[float, ...], wall: float
) -> None:
    from cobot_design import __version__

    for f in files:
        prov[f] = {
            "command": command,
            "when_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
            "machine": _machine(),
            "load_average": f"{load[0]:.1f} at start",
            "wall_s": round(wall, 1),
            "version": __version__,
        }


def main(argv: list[str] | None = None) -> int:
    """Run the selected jobs and update ``docs/_data``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=JOBS, default=list(JOBS))
    args = ap.parse_args(argv)
    DATA.mkdir(parents=True, exist_ok=True)
    FIGURES.mkdir(parents=True, exist_ok=True)
    prov_path = DATA / "provenance.json"
    prov = json.loads(prov_path.read_text()) if prov_path.is_file() else {}
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="docs_data_") as tmp:
        if "reproduce" in args.only:
            load = os.getloadavg()
            wall = _run([py, "-m", "cobot_design", "reproduce", "--out", f"{tmp}/repro"])
            for f in ("reproduction.json", "robustness.json"):
                shutil.copyfile(f"{tmp}/repro/{f}", DATA / f)
            for f in COPIED_FIGURES:
                shutil.copyfile(f"{tmp}/repro/{f}", FIGURES / f)
            _record(
                prov,
                ["reproduction.json", "robustness.json"],
                "cobot-design reproduce",
                load,
                wall,
            )
        for job, script in (
            ("bench-model", "bench_model"),
            ("bench-controller", "bench_controller"),
            ("bench-onboard", "bench_onboard"),
            ("bench-tuning", "bench_tuning"),
            ("bench-loop-floor", "bench_loop_floor"),
            ("bench-stability", "bench_stability"),
        ):
            if job in args.only:
                load = os.getloadavg()
                wall = _run([py, f"benchmarks/{script}.py", "--json", f"{tmp}/{script}.json"])
                shutil.copyfile(f"{tmp}/{script}.json", DATA / f"{script}.json")
                _record(prov, [f"{script}.json"], f"python benchmarks/{script}.py", load, wall)
        if "animation" in args.only:  # the front page's: a pushed generated segment
            load = os.getloadavg()
            cmd = ["simulate", "--path", "generated:segment:12", "--human", "pusher"]
            cmd += ["--reference", "path", "--settings", "prototype", "--no-plots"]
            cmd += ["--animate", "--out", f"{tmp}/anim"]
            wall = _run([py, "-m", "cobot_design", *cmd])
            shutil.copyfile(f"{tmp}/anim/animation.gif", FIGURES / "animation.gif")
            _record(prov, ["animation.gif"], "cobot-design " + " ".join(cmd[:-1]), load, wall)
        if "front-page" in args.only:
            load = os.getloadavg()
            cmd = ["manipulability", "--path", "ellipse", "--resolution", "200"]
            wall = _run([py, "-m", "cobot_design", *cmd, "--out", f"{tmp}/man"])
            shutil.copyfile(f"{tmp}/man/workspace_maps.png", FIGURES / "workspace_maps.png")
            _record(prov, ["workspace_maps.png"], "cobot-design " + " ".join(cmd), load, wall)
            load = os.getloadavg()
            cmd = ["tune", *FRONT_PAGE_TUNE, "--no-progress"]
            wall = _run([py, "-m", "cobot_design", *cmd, "--out", f"{tmp}/tune"])
            for f in ("convergence.png", "sensitivity.png"):
                shutil.copyfile(f"{tmp}/tune/{f}", FIGURES / f)
            _record(
                prov,
                ["convergence.png", "sensitivity.png"],
                "cobot-design " + " ".join(cmd),
                load,
                wall,
            )
    prov_path.write_text(json.dumps(prov, indent=2, sort_keys=True) + "\n")
    for f in [*DATA.glob("*.json"), *FIGURES.glob("*.png"), *FIGURES.glob("*.gif")]:
        f.chmod(0o644)  # committed files: ordinary permissions
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
