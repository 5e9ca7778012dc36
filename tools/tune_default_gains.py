"""Regenerate the default gains of the recommended law (``control/default_gains.json``).

Usage, from the repository root (so that its ``cobot_design`` is imported)::

    python -m tools.tune_default_gains [--config FILE] [--method M] [--budget N]
        [--out FILE] [--keep DIR] [--unseen N] [--force]

Runs ``cobot-design tune`` on the shipped example (``cobot-design tune
--print-example``: generated paths held out by path seed, leaders and pushers held out
by human model, three encoders, +-10 % masses and friction; or ``--config``), and
writes the gains of the design it chose on its validation set as the default gains of
the chosen structure, with their provenance: the configuration's digest, the method,
budget and simulations used, the training, validation and test figures of the chosen
design and of the start design, whether the search beat the start, the date and the
package version. When the search did not beat the start on validation, the start is
what ``tune`` recommends and what is written, and the provenance says so.

A validation set of a few dozen scenarios can choose gains that do worse on other
tasks, so the candidate is also scored against the current defaults on ``--unseen``
tasks of ``benchmarks/bench_generalisation.py`` (paths, humans and encoders no
configuration uses; 240 by default, drawn with a seed of their own so that the
benchmark's reported draw plays no part in the choice) and written only if it
completes at least as many;
otherwise the file is left as it is and the figures are printed (``--force`` writes
anyway).

This is a maintainer's tool: it writes into the package (the default ``--out``).
``benchmarks/bench_generalisation.py`` measures the result on tasks nobody tuned on.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
import tempfile
from pathlib import Path

from cobot_design._io import atomic_write_text
from cobot_design.cli import main as cli
from cobot_design.control.defaults import DEFAULT_GAINS_FILE, RECOMMENDED_CONTROLLER
from cobot_design.tuning.config import EXAMPLE_CONFIG, load_config

#: Seed of the unseen tasks of the adoption check (not the benchmark's reported draw).
CHECK_SEED = 7_000_001


def main(argv: list[str] | None = None) -> int:
    """Tune, then write the defaults file; 0 on success."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", type=Path, default=EXAMPLE_CONFIG)
    ap.add_argument("--method", default=None, help="override the config's method")
    ap.add_argument("--budget", type=int, default=None, help="override the config's budget")
    ap.add_argument("--out", type=Path, default=DEFAULT_GAINS_FILE)
    ap.add_argument("--keep", type=Path, default=None, help="keep tune's outputs here")
    ap.add_argument("--unseen", type=int, default=240, help="unseen tasks of the check")
    ap.add_argument("--force", action="store_true", help="write without the unseen check")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="cobot_defaults_") as tmp:
        out = args.keep or Path(tmp) / "tuned"
        cmd = ["tune", "--config", str(args.config), "--out", str(out), "--no-progress"]
        if args.method:
            cmd += ["--method", args.method]
        if args.budget:
            cmd += ["--budget", str(args.budget)]
        code = cli(cmd)
        if code != 0:
            print(f"tune failed (exit {code}); {args.out} left as it was", file=sys.stderr)
            return code
        gains_file = json.loads((out / "gains.json").read_text("utf-8"))
        validation = json.loads((out / "validation.json").read_text("utf-8"))
    controller = gains_file["controller"]
    if controller != RECOMMENDED_CONTROLLER:
        print(
            f"note: the search chose {controller!r}, not the recommended "
            f"{RECOMMENDED_CONTROLLER!r}; its defaults are written under its own name",
            file=sys.stderr,
        )
    sets = validation["sets"]

    def figures(design: str) -> dict[str, dict[str, float]]:
        return {
            name: {"cost": s["aggregate"], "task_completed_rate": s["task_completed_rate"]}
            for name, s in sets[design].items()
        }

    cfg = load_config(args.config)
    entry = {
        "gains": gains_file["gains"],
        "provenance": {
            "source": "tools/tune_default_gains.py: cobot-design tune on "
            + ("the shipped example" if args.config == EXAMPLE_CONFIG else str(args.config)),
            "config_digest": gains_file["config_digest"],
            "description": cfg.description,
            "method": gains_file["method"],
            "n_simulations": gains_file["n_simulations"],
            "selected": gains_file.get("selected"),
            "start_beaten": gains_file.get("start_beaten"),
            "selection_message": gains_file.get("selection_message"),
            "chosen": figures("tuned"),
            "start": figures("start"),
            "date": _dt.date.today().isoformat(),
            "version": gains_file["provenance"]["version"],
        },
    }
    data = json.loads(args.out.read_text("utf-8")) if args.out.is_file() else {"controllers": {}}
    current = data["controllers"].get(controller)
    if current is not None and not args.force:
        new, old = _unseen_check(controller, entry["gains"], current["gains"], args.unseen)
        entry["provenance"]["unseen_tasks"] = new
        if new["task_completed_rate"] < old["task_completed_rate"]:
            print(
                f"kept {args.out}: on {args.unseen} unseen tasks the tuned gains complete "
                f"{100 * new['task_completed_rate']:.1f} % against "
                f"{100 * old['task_completed_rate']:.1f} % for the current defaults (--force "
                "writes them anyway)"
            )
            return 0
    data["controllers"][controller] = entry
    atomic_write_text(args.out, json.dumps(data, indent=2) + "\n")
    print(f"wrote {args.out}: {controller} {entry['gains']}")
    return 0


def _unseen_check(
    controller: str, gains: dict[str, float], current: dict[str, float], n: int
) -> tuple[dict, dict]:
    """Completion of the tuned and the current gains on ``n`` unseen tasks."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_generalisation.py"
    spec = importlib.util.spec_from_file_location("bench_generalisation", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    from cobot_design.tuning import get_engine

    # a draw of its own: the benchmark's reported draw (seed 20261224) must not choose
    # the defaults it then reports on
    tasks = bench.unseen_tasks(n, CHECK_SEED)
    engine = get_engine("threads")
    try:
        scores = [bench.score(controller, g, tasks, engine) for g in (gains, current)]
    finally:
        engine.close()
    keep = ("task_completed_rate", "median_rms_mm_task_completed", "stalled")
    new, old = ({k: s[k] for k in keep} for s in scores)
    return new, old


if __name__ == "__main__":
    sys.exit(main())
