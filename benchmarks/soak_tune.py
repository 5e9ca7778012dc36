"""Soak test of ``cobot-design tune``: interrupted and resumed runs never mix output sets.

Usage: ``python benchmarks/soak_tune.py [--n 200] [--seed 0] [--keep DIR] [--json FILE]``
(from the repository root; about 5 s of CPU per trial).

Each trial starts a ``tune`` run of a tiny configuration (two gains, one 1 s training
run per design, CMA-ES, a budget of 13 runs: seconds) in a child process and disturbs
it, drawn at random:

- ``SIGINT``, ``SIGTERM`` or ``SIGKILL`` at a uniform time between 0.2 s and 1.15 times
  an undisturbed run's wall time (so from the imports to after the last write);
- a nearly full disk: ``RLIMIT_FSIZE`` set in the child (``resource.setrlimit``, no root
  needed) to 2-120 KB, so any write of a file beyond that fails with ``EFBIG`` ("File
  too large"), as a full disk fails with ``ENOSPC``; CPython ignores ``SIGXFSZ``, so the
  write raises.

Half the trials run into an empty folder, half resume (``--resume --budget 13``) a
folder holding a complete earlier set of a smaller budget (8), so that "the previous
set" is a real one. After the disturbed run the folder must hold either the previous
output set (the five files byte for byte) or a complete new one (all five files, written
after the run started, their digests, budgets and run counts agreeing), never a mix or
a part; its exit code must be 0, 2 (one line on stderr, the disk), 130, 143 or -9, or -2/-15
(the default action of a signal that came while the interpreter started or exited,
outside the command's handlers: counted apart, the output rule still holds); a stale
lock must not block the next run. Then the run is completed (``--resume`` when a
checkpoint exists, else afresh) without disturbance, and its gains and cost must equal
those of an undisturbed run of the same kind (bit for bit).

A ``SIGKILL`` while the five files move in (a window of milliseconds) may leave a mix
with the ``INCOMPLETE`` marker naming it: counted apart, and the completing run must
repair it. A hard kill also leaves its staging folder ``INCOMPLETE-tune-*``; the next
run into the folder removes it (counted).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _tiny_tune, when loaded by path
from _tiny_tune import TUNE_OUTPUTS as OUTPUTS  # noqa: E402
from _tiny_tune import tune_config  # noqa: E402

CONFIG = tune_config()

#: Budget of the earlier set a resumed trial starts from, and of every trial's run.
EARLIER_BUDGET, BUDGET = 8, 13


def _tune(
    config: Path,
    out: Path,
    *,
    budget: int,
    resume: bool,
    fsize: int | None = None,
    signal_after: float | None = None,
    sig: int | None = None,
    sent: list[float] | None = None,
) -> tuple[int, str, float]:
    """Run ``tune`` in a child process, disturbed as asked; (exit code, stderr, wall s)."""
    cmd = [sys.executable, "-m", "cobot_design", "tune", "--config", str(config)]
    cmd += ["--out", str(out), "--budget", str(budget), "--no-progress"]
    if resume:
        cmd.append("--resume")

    def limit() -> None:
        # as a user's Ctrl-C finds it: a soak started in a script's background inherits
        # SIGINT ignored, and its SIGINT trials then ran to the end (exit 0)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    t0 = time.perf_counter()
    # stderr into a file, not a pipe: a child never blocks on a full pipe while waited on
    with tempfile.TemporaryFile("w+") as log:
        proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=log, text=True, preexec_fn=limit
        )
        if signal_after is not None:
            try:
                proc.wait(timeout=signal_after)
            except subprocess.TimeoutExpired:
                proc.send_signal(sig)
                if sent is not None:  # when it went (a run may end before its signal)
                    sent.append(time.perf_counter())
        try:
            proc.wait(timeout=120)
            hung = ""
        except subprocess.TimeoutExpired:  # a hang is a finding
            proc.kill()
            proc.wait()
            hung = "\n(hung: killed after 120 s)"
        log.seek(0)
        err = log.read() + hung
    return (-999 if hung else proc.returncode), err, time.perf_counter() - t0


def _files(out: Path) -> dict[str, str]:
    """SHA-256 of each output present in ``out``."""
    return {
        f: hashlib.sha256((out / f).read_bytes()).hexdigest()
        for f in OUTPUTS
        if (out / f).is_file()
    }


def _complete_and_consistent(out: Path, started: float | None, budget: int) -> str | None:
    """Why ``out`` is not one run's complete set (``None`` when it is).

    ``started``: the files must all be newer than this time (a new set), or ``None``.
    """
    missing = [f for f in OUTPUTS if not (out / f).is_file()]
    if missing:
        return f"missing {missing}"
    if started is not None:
        old = [f for f in OUTPUTS if (out / f).stat().st_mtime < started]
        if old:
            return f"older than the run: {old}"
    try:
        gains = json.loads((out / "gains.json").read_text())
        hist = json.loads((out / "history.json").read_text())
        val = json.loads((out / "validation.json").read_text())
    except (OSError, ValueError) as exc:
        return f"unreadable: {exc}"
    if not gains["config_digest"] == hist["config_digest"]:
        return "gains.json and history.json of different configurations"
    if gains["n_simulations"] != hist["result"]["n_simulations"]:
        return "gains.json and history.json of different runs"
    if val["budget"]["total"] != budget or gains["n_simulations"] > budget:
        return f"validation.json of budget {val['budget']['total']}, expected {budget}"
    if gains["cost"] != val["sets"]["tuned"]["train"]["objective"]:
        return "gains.json and validation.json of different designs"
    for png in ("convergence.png", "sensitivity.png"):
        if (out / png).read_bytes()[:8] != b"\x89PNG\r\n\x1a\n":
            return f"{png} is not a PNG"
    return None


def _result(out: Path) -> tuple[dict, float]:
    gains = json.loads((out / "gains.json").read_text())
    return gains["gains"], gains["cost"]


def main(argv: list[str] | None = None) -> int:
    """Run the soak; exit 1 when a trial breaks a rule."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="trials (default 200)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the disturbances")
    ap.add_argument("--keep", default=None, help="keep the trials' folders here")
    ap.add_argument("--json", default=None, help="write the counts to this file")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    root = Path(args.keep or tempfile.mkdtemp(prefix="soak-tune-"))
    root.mkdir(parents=True, exist_ok=True)
    config = root / "tune.toml"
    config.write_text(CONFIG)

    # references: an undisturbed fresh run, and an undisturbed resume of an earlier set
    earlier = root / "earlier"
    shutil.rmtree(earlier, ignore_errors=True)
    rc, err, _ = _tune(config, earlier, budget=EARLIER_BUDGET, resume=False)
    assert rc == 0, err
    fresh_ref = root / "ref-fresh"
    shutil.rmtree(fresh_ref, ignore_errors=True)
    rc, err, t_full = _tune(config, fresh_ref, budget=BUDGET, resume=False)
    assert rc == 0, err
    over_ref = root / "ref-over"
    shutil.rmtree(over_ref, ignore_errors=True)
    shutil.copytree(earlier, over_ref)
    rc, err, t_over = _tune(config, over_ref, budget=BUDGET, resume=True)
    assert rc == 0, err
    refs = {"fresh": _result(fresh_ref), "over": _result(over_ref)}
    print(
        f"reference runs: fresh {t_full:.1f} s, resumed {t_over:.1f} s; "
        f"gains {refs['fresh'][0]} cost {refs['fresh'][1]:.6g}",
        flush=True,
    )

    counts: Counter[str] = Counter()
    failures: list[str] = []
    latencies: list[float] = []  # s from a SIGINT/SIGTERM to the exit
    t_start = time.perf_counter()
    for i in range(args.n):
        kind = "over" if i % 2 else "fresh"
        out = root / f"trial-{i:04d}"
        shutil.rmtree(out, ignore_errors=True)
        if kind == "over":
            shutil.copytree(earlier, out)
        before = _files(out)
        disturbance = rng.choice(["SIGINT", "SIGTERM", "SIGKILL", "SIGKILL", "disk"])
        span = t_over if kind == "over" else t_full
        after = rng.uniform(0.2, 1.15 * span)
        time.sleep(0.02)  # file times of the earlier set strictly before the run
        started = time.time()
        if disturbance == "disk":
            fsize = rng.choice([2, 4, 8, 16, 30, 60, 120]) * 1024
            rc, err, _ = _tune(config, out, budget=BUDGET, resume=kind == "over", fsize=fsize)
            label = f"disk<{fsize // 1024}KB"
        else:
            sig = getattr(signal, disturbance)
            sent: list[float] = []
            rc, err, _ = _tune(
                config,
                out,
                budget=BUDGET,
                resume=kind == "over",
                signal_after=after,
                sig=sig,
                sent=sent,
            )
            t_exit = time.perf_counter()
            label = f"{disturbance}@{after:.2f}s"
            if sent and rc == 0:  # a sent SIGINT/SIGTERM must end the run (held: after the moves)
                failures.append(f"trial {i} ({kind}, {label}): the signal was not acted on")
            elif sent and disturbance != "SIGKILL":
                latencies.append(t_exit - sent[0])
            elif not sent:
                counts[f"{kind} {disturbance}: the run ended before the signal"] += 1
        counts[f"{kind} {disturbance} exit {rc}"] += 1
        where = f"trial {i} ({kind}, {label}, exit {rc})"
        n_failed = len(failures)
        # the exit code and the message
        lines = [ln for ln in err.strip().splitlines() if ln.startswith("cobot-design tune:")]
        # one-line warnings before the refusal are not part of it (a full disk refuses
        # the compiled-loop cache first: "warning: ... cache folder ... refused")
        lines = [ln for ln in lines if not ln.startswith("cobot-design tune: warning")]
        # a signal while the interpreter starts or shuts down, outside the command's
        # handlers: the default action (-2, -15); the output rule below still holds
        early = rc in (-2, -15)
        if early:
            counts["killed by the default action (interpreter start or exit)"] += 1
        elif rc not in (0, 2, 130, 143, -9) or "Traceback" in err:
            failures.append(f"{where}: unexpected end: {err.strip()[-300:]}")
        elif rc == 2 and (len(lines) != 1 or "error:" not in lines[0]):
            failures.append(f"{where}: exit 2 without one error line: {err.strip()[-300:]}")
        elif rc == 2 and disturbance != "disk":
            failures.append(f"{where}: exit 2 on a signal: {lines[0]}")
        elif rc == 2:  # how a full disk is reported (paths and sizes left out)
            counts["disk message: " + re.sub(r"'[^']*'|\S*/\S*|\d+", "_", lines[0])] += 1
        # the end state: the previous set or a complete new one, never a mix
        now = _files(out)
        marker = (out / "INCOMPLETE").exists()
        if now == before:
            state = "previous"
        elif _complete_and_consistent(out, started, BUDGET) is None:
            state = "new"
        elif marker and disturbance == "SIGKILL":
            state = "marked mix (SIGKILL while moving)"
        else:
            why = _complete_and_consistent(out, started, BUDGET)
            state = "MIX"
            failures.append(f"{where}: neither the previous nor a complete new set: {why}")
        if rc == 0 and state != "new":
            failures.append(f"{where}: exit 0 but {state} set")
        if early and state not in ("previous", "new"):
            failures.append(f"{where}: killed by the default action with a {state} set")
        counts[f"end state {state}"] += 1
        stages = [p.name for p in out.glob("INCOMPLETE-*")] if out.exists() else []
        if stages:
            counts["staging folder left (hard kill)"] += 1
        # completing the run, undisturbed
        resume = (out / "checkpoint.json").is_file()
        rc2, err2, _ = _tune(config, out, budget=BUDGET, resume=resume)
        if rc2 != 0:
            failures.append(f"{where}: the completing run failed ({rc2}): {err2.strip()[-300:]}")
            for f in failures[n_failed:]:
                print("FAILURE " + f, flush=True)
            continue
        why = _complete_and_consistent(out, None, BUDGET)
        if why is not None:
            failures.append(f"{where}: after completing: {why}")
        left = [p.name for p in out.iterdir() if p.name.startswith(("INCOMPLETE", ".cobot"))]
        if left:
            failures.append(f"{where}: after completing, left behind: {left}")
        if _result(out) != refs[kind]:
            failures.append(
                f"{where}: completed with {_result(out)}, an undisturbed run {refs[kind]}"
            )
        else:
            counts["completed with the undisturbed gains"] += 1
        for f in failures[n_failed:]:
            print("FAILURE " + f, flush=True)
        if not args.keep:
            shutil.rmtree(out, ignore_errors=True)
        if (i + 1) % 10 == 0:
            print(
                f"{i + 1}/{args.n} trials, {len(failures)} failures "
                f"({time.perf_counter() - t_start:.0f} s)",
                flush=True,
            )

    print(f"\n{args.n} trials ({time.perf_counter() - t_start:.0f} s):")
    for k, v in sorted(counts.items()):
        print(f"  {v:5d}  {k}")
    if latencies:
        lat = sorted(latencies)
        print(
            f"SIGINT/SIGTERM to exit: {len(lat)} signals, median {lat[len(lat) // 2]:.2f} s, "
            f"max {lat[-1]:.2f} s"
        )
    print(f"failures: {len(failures)}")
    for f in failures:
        print("  " + f)
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {"n": args.n, "counts": counts, "failures": failures, "latencies": latencies},
                indent=2,
            )
        )
    if not args.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 1 if failures else 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    sys.exit(main())
