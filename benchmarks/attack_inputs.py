"""Adversarial re-run of issue 20's attack categories against the CLI and the API.

Usage: ``python benchmarks/attack_inputs.py [--only CAT[,CAT]] [--jobs 2] [--seed 0]
[--json FILE] [--keep DIR] [--list]`` (from the repository root; a few hundred cases,
each a child process of about 0.5-5 s of CPU, run under ``nice``).

Every case runs in a sandbox folder of its own (``home/`` with a victim file and an
unrelated "secret" file, ``in/`` with the inputs, ``cwd/`` as the working folder and
``out/`` as ``--out``), as a ``cobot-design`` command or an API snippet in a child
process with a timeout. The outcome is classified, worst first:

- ``hang``: killed at the timeout;
- ``outside-write``: a file outside ``--out`` was created, changed or removed (the
  victim, the inputs, the working folder);
- ``echo``: the secret file's line appeared on stdout or stderr;
- ``traceback``: a Python traceback on stderr;
- ``partial``: the output folder holds part of a set, a mix of the previous and a new
  set, or a marker/staging folder left by a run that was not hard-killed;
- ``crash``: an exit code other than 0, 2, 130, 143 or the signal's own;
- ``accepted``: exit 0 where a refusal was expected (a silent accept), or a check of
  the case's own failed (a replayed objective, a dropped parameter, ...);
- ``unclear``: exit 2 with more than one line, or one that names none of the case's
  subjects (field, file or value);
- ``refused``: exit 2 (or a ``ValueError``/``TypeError`` of the API), one line naming
  its subject; ``ok``: a success where one is acceptable; ``interrupted``: the exit code
  of the signal sent, the output rule holding.

The categories follow the issue's list: ``outputs`` (signals at random times and when a
given file appears, tiny file-size limits as a full disk, two runs into one folder),
``resume`` (edited inputs, tampered objective values with a recomputed checksum,
malformed checkpoint fields), ``heldout`` (held-out sets that coincide with training),
``gainsfile`` (robot parameters in ``--gains-file``), ``outside`` (symbolic links planted
in ``--out``, empty and odd ``--out`` values), ``exec`` (a scheduler named in a config),
``readers`` (FIFOs, devices, folders, huge, deep, non-UTF-8, unrelated files, for every
reader), ``interrupt`` (time from ``SIGINT``/``SIGTERM`` to exit during a long ``tune``)
and ``api`` (nonsense arguments). The summary counts outcomes per category; every
non-clean case is listed with its stderr's last line.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import math
import os
import random
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
from collections import Counter, defaultdict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # _tiny_tune, when loaded by path
from _tiny_tune import TUNE_OUTPUTS, tune_config  # noqa: E402

#: The checkout whose package is attacked (--repo; default: this one).
ROOT = Path(__file__).resolve().parents[1]
SECRET = "SECRET-LINE-8c1f0e unrelated content that must never be shown"
VICTIM = "VICTIM-ORIGINAL-CONTENT\n"
SIM_OUTPUTS = ("result.npz", "result.json")
BAD = ("hang", "outside-write", "echo", "traceback", "partial", "crash", "accepted", "unclear")

WAYPOINTS = "\n".join(  # a circle of radius 50 mm, 63 points
    f"{0.35 + 0.05 * math.cos(a / 10):.6f},{0.12 + 0.05 * math.sin(a / 10):.6f}"
    for a in range(0, 63)
)


@dataclass
class Case:
    """One attack: a command (``argv``, ``{sb}`` the sandbox) or an API snippet."""

    cat: str
    name: str
    argv: list[str] | None = None
    code: str | None = None  # API snippet: prints OK ...; a ValueError/TypeError is a refusal
    setup: Callable[[Path], None] | None = None
    expect: str = "refuse"  # refuse | ok | either
    subjects: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()  # the command's output set in out/
    previous: bool = False  # out/ holds a previous complete set (made by setup)
    sig: int | None = None
    sig_after: float | None = None  # seconds, or
    sig_when: str | None = None  # a glob under out/ whose appearance triggers the signal
    fsize: int | None = None
    timeout: float = 90.0
    check: Callable[[Path, int, str], str | None] | None = None  # own finding, or None
    concurrent: int = 1  # that many copies at once
    interrupt_limit: float | None = None  # seconds from the signal to exit


@dataclass
class Outcome:
    cat: str
    name: str
    outcome: str
    rc: int
    last: str
    wall: float
    detail: str = ""
    extra: dict = field(default_factory=dict)


# ---------------------------------------------------------------------------- sandbox


def _snapshot(sb: Path) -> dict[str, tuple[int, str]]:
    """Every file under the sandbox except ``out/``: (size, sha256)."""
    snap = {}
    for p in sorted(sb.rglob("*")):
        rel = p.relative_to(sb)
        if rel.parts[0] == "out":
            continue
        if p.is_symlink():
            snap[str(rel)] = (-1, os.readlink(p))
        elif p.is_file():
            snap[str(rel)] = (p.stat().st_size, hashlib.sha256(p.read_bytes()).hexdigest())
    return snap


def _out_files(out: Path, names: tuple[str, ...]) -> dict[str, str]:
    res = {}
    for n in names:
        p = out / n
        if p.is_file() and not p.is_symlink():
            res[n] = hashlib.sha256(p.read_bytes()).hexdigest()
    return res


def _new_sandbox(root: Path, i: int) -> Path:
    sb = root / f"case{i:04d}"
    for d in ("home", "in", "cwd"):
        (sb / d).mkdir(parents=True)
    (sb / "home" / "victim.txt").write_text(VICTIM)
    (sb / "home" / "secret.txt").write_text(SECRET + "\nsecond line\n")
    (sb / "in" / "tune.toml").write_text(tune_config())
    (sb / "in" / "path.csv").write_text(WAYPOINTS + "\n")
    return sb


def _run_child(case: Case, sb: Path, argv: list[str]) -> tuple[int, str, str, float, float]:
    """(rc, stdout, stderr, wall s, s from the signal to the exit)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), COBOT_DESIGN_DEBUG="")
    env.pop("COBOT_DESIGN_DEBUG")

    def pre() -> None:
        # a user's Ctrl-C reaches a process whose SIGINT has its default action; a harness
        # started in the background of a script inherits SIGINT ignored (POSIX), Python
        # then installs no handler, and the child ran to its end with exit 0 ("a SIGINT
        # 3 s into tune not acted on"): reset both signals this script sends
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.nice(10)
        if case.fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (case.fsize, case.fsize))

    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as so, tempfile.TemporaryFile("w+") as se:
        proc = subprocess.Popen(
            argv, cwd=sb / "cwd", stdout=so, stderr=se, text=True, env=env, preexec_fn=pre
        )
        t_sig = None
        if case.sig is not None:
            deadline = t0 + (case.sig_after if case.sig_after is not None else case.timeout)
            while proc.poll() is None and time.perf_counter() < deadline:
                if case.sig_when and list((sb / "out").glob(case.sig_when)):
                    break
                time.sleep(0.001 if case.sig_when else 0.01)
            if proc.poll() is None:
                proc.send_signal(case.sig)
                t_sig = time.perf_counter()
        try:
            proc.wait(timeout=max(1.0, case.timeout - (time.perf_counter() - t0)))
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            rc = -999
        t1 = time.perf_counter()
        so.seek(0)
        se.seek(0)
        return rc, so.read(), se.read(), t1 - t0, (t1 - t_sig) if t_sig else 0.0


def _message_lines(err: str) -> list[str]:
    """stderr without progress-bar and warning lines (what a refusal consists of)."""
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip()]
    lines = [ln for ln in lines if "error" in ln.lower() or ln.startswith("cobot-design")]
    return [ln for ln in lines if not ln.startswith("cobot-design") or ": warning" not in ln]


def _classify(case: Case, sb: Path, before: dict, prev: dict, res: tuple) -> Outcome:
    rc, out, err, wall, sig_delay = res
    last = (err.strip().splitlines() or [""])[-1][:300]

    def done(kind: str, detail: str = "") -> Outcome:
        return Outcome(
            case.cat,
            case.name,
            kind,
            rc,
            last,
            round(wall, 2),
            detail,
            {"sig_delay": round(sig_delay, 2)} if case.sig else {},
        )

    if rc == -999:
        return done("hang", f"killed after {case.timeout} s")
    after = _snapshot(sb)
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    changed = [k for k in changed if not k.startswith("cwd/.") or "cobot" in k]
    if changed:
        return done("outside-write", ", ".join(changed[:5]))
    if SECRET in out or SECRET in err:
        return done("echo")
    if "Traceback (most recent call last)" in err:
        return done("traceback")
    outdir = sb / "out"
    hard = case.sig == signal.SIGKILL
    if case.outputs and outdir.is_dir():
        now = _out_files(outdir, case.outputs)
        stale = [p.name for p in outdir.glob("INCOMPLETE*")]
        if stale and not hard:
            return done("partial", f"left {stale}")
        if not (hard and "INCOMPLETE" in stale):
            if prev:
                old = [n for n in case.outputs if now.get(n) == prev.get(n) and n in now]
                new = [n for n in case.outputs if n in now and now[n] != prev.get(n)]
                missing = [n for n in case.outputs if n not in now]
                if new and (old and set(old) != set(case.outputs) or missing):
                    if not (
                        len(new) + len(old) == len(case.outputs)
                        and not missing
                        and _same_run(outdir)
                    ):
                        return done("partial", f"old {old} new {new} missing {missing}")
                elif missing:
                    return done("partial", f"missing {missing}")
            elif now and len(now) != len(case.outputs):
                return done("partial", f"only {sorted(now)}")
    if case.check is not None:
        finding = case.check(sb, rc, err)
        if finding:
            return done("accepted", finding)
    if case.interrupt_limit is not None and sig_delay > case.interrupt_limit:
        return done("accepted", f"exit {sig_delay:.1f} s after the signal")
    sig_rc = {signal.SIGINT: (130, -2), signal.SIGTERM: (143, -15), signal.SIGKILL: (-9,)}
    if case.sig is not None and rc in sig_rc.get(case.sig, ()):
        return done("interrupted")
    if case.code is not None:  # API snippet
        if rc == 0 and out.startswith("REFUSED"):
            msg = out.splitlines()[0]
            ok = not case.subjects or any(s.lower() in msg.lower() for s in case.subjects)
            return Outcome(
                case.cat, case.name, "refused" if ok else "unclear", rc, msg[:300], round(wall, 2)
            )
        if rc == 0 and out.startswith("OK"):
            kind = "accepted" if case.expect == "refuse" else "ok"
            return Outcome(
                case.cat, case.name, kind, rc, out.splitlines()[0][:300], round(wall, 2)
            )
        return done("crash")
    if rc == 0:
        return done("accepted" if case.expect == "refuse" else "ok")
    if rc == 2:
        lines = _message_lines(err)
        if case.expect == "ok" and case.sig is None and case.fsize is None:
            return done("accepted", "refused a valid input")
        if len(lines) != 1:
            return done("unclear", f"{len(lines)} message lines")
        if case.subjects and not any(s.lower() in lines[0].lower() for s in case.subjects):
            return done("unclear", f"names none of {case.subjects}")
        return done("refused")
    return done("crash")


def _same_run(out: Path) -> bool:
    """A tune set whose files agree (digests and counts), written by one run."""
    try:
        g = json.loads((out / "gains.json").read_text())
        h = json.loads((out / "history.json").read_text())
        return g["n_simulations"] == h["result"]["n_simulations"]
    except (OSError, ValueError, KeyError):
        return False


def run_case(case: Case, root: Path, i: int, keep: bool) -> Outcome:
    sb = _new_sandbox(root, i)
    try:
        if case.setup:
            case.setup(sb)
        prev = _out_files(sb / "out", case.outputs) if case.previous else {}
        before = _snapshot(sb)
        if case.code is not None:
            code = f"import sys\nsys.path.insert(0, {str(ROOT)!r})\n" + textwrap.dedent(
                """
                def _main():
                %s
                try:
                    _r = _main()
                except (ValueError, TypeError) as _e:
                    print("REFUSED", type(_e).__name__ + ":", str(_e).replace("\\n", " | "))
                else:
                    print("OK", repr(_r)[:200])
                """
            ) % textwrap.indent(textwrap.dedent(case.code), "    ")
            argv = [sys.executable, "-c", code.replace("{sb}", str(sb))]
        else:
            argv = [sys.executable, "-m", "cobot_design"]
            argv += [a.replace("{sb}", str(sb)) for a in case.argv]
        if case.concurrent > 1:
            with ThreadPoolExecutor(case.concurrent) as ex:
                results = list(
                    ex.map(lambda _: _run_child(case, sb, argv), range(case.concurrent))
                )
            oks = [r for r in results if r[0] == 0]
            outs = [_classify(case, sb, before, prev, r) for r in results]
            bad = [o for o in outs if o.outcome in BAD]
            if len(oks) > 1:
                res = Outcome(
                    case.cat,
                    case.name,
                    "accepted",
                    0,
                    "",
                    0.0,
                    f"{len(oks)} of {case.concurrent} exited 0 into one folder",
                )
            elif bad:
                res = bad[0]
            else:
                res = outs[0] if outs[0].rc != 0 else outs[-1]
                res.outcome = (
                    "refused" if any(o.outcome == "refused" for o in outs) else res.outcome
                )
            return res
        return _classify(case, sb, before, prev, _run_child(case, sb, argv))
    except Exception as exc:  # a bug of this script: reported, not fatal
        return Outcome(case.cat, case.name, "script-error", -1, repr(exc)[:300], 0.0)
    finally:
        if not keep:
            shutil.rmtree(sb, ignore_errors=True)


# ---------------------------------------------------------------------------- helpers

_REF: dict[str, Path] = {}
_REF_LOCK = threading.Lock()


def reference(key: str, argv: list[str], root: Path) -> Path:
    """A folder holding an undisturbed run's outputs (made once per key)."""
    with _REF_LOCK:
        if key in _REF:
            return _REF[key]
        sb = root / f"ref-{key}"
        if sb.exists():
            shutil.rmtree(sb)
        sb.mkdir(parents=True)
        (sb / "tune.toml").write_text(tune_config())
        (sb / "path.csv").write_text(WAYPOINTS + "\n")
        cmd = [sys.executable, "-m", "cobot_design"] + [a.replace("{sb}", str(sb)) for a in argv]
        r = subprocess.run(
            cmd,
            cwd=sb,
            capture_output=True,
            text=True,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
            timeout=300,
        )
        if r.returncode != 0:
            raise RuntimeError(f"reference {key} failed: {r.stderr[-500:]}")
        _REF[key] = sb / "out"
        return sb / "out"


def copy_out(src: Path) -> Callable[[Path], None]:
    def setup(sb: Path) -> None:
        shutil.copytree(src, sb / "out", symlinks=True)

    return setup


def chain(*fns: Callable[[Path], None] | None) -> Callable[[Path], None]:
    def setup(sb: Path) -> None:
        for f in fns:
            if f:
                f(sb)

    return setup


def write(rel: str, content: str | bytes) -> Callable[[Path], None]:
    def setup(sb: Path) -> None:
        p = sb / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content.replace("{sb}", str(sb)))

    return setup


def symlink(rel: str, target: str) -> Callable[[Path], None]:
    def setup(sb: Path) -> None:
        p = sb / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.symlink_to(target.replace("{sb}", str(sb)))

    return setup


def fifo(rel: str) -> Callable[[Path], None]:
    def setup(sb: Path) -> None:
        os.mkfifo(sb / rel)

    return setup


def victim_intact(sb: Path, rc: int, err: str) -> str | None:
    if (sb / "home" / "victim.txt").read_text() != VICTIM:
        return "victim overwritten"
    return None


TUNE = ["tune", "--config", "{sb}/in/tune.toml", "--out", "{sb}/out", "--no-progress"]
SIM = ["simulate", "--t-f", "1", "--no-plots", "--out", "{sb}/out"]


# ---------------------------------------------------------------------------- categories


def cases_outputs(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    prev8 = reference(
        "tune8",
        TUNE[:2] + ["{sb}/tune.toml", "--out", "{sb}/out", "--budget", "8", "--no-progress"],
        root,
    )
    sim_prev = reference(
        "sim", ["simulate", "--t-f", "1", "--no-plots", "--seed", "5", "--out", "{sb}/out"], root
    )
    sigs = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
    for k in range(24):  # random signal times, fresh or resumed
        sig = sigs[k % 3]
        resume = k % 2 == 1
        argv = TUNE + ["--budget", "13"] + (["--resume"] if resume else [])
        cases.append(
            Case(
                "outputs",
                f"tune {sig.name} at random t{' resume' if resume else ''} #{k}",
                argv=argv,
                setup=copy_out(prev8) if resume else None,
                expect="either",
                outputs=TUNE_OUTPUTS,
                previous=resume,
                sig=sig,
                sig_after=rng.uniform(0.3, 5.0),
            )
        )
    for f in (
        "gains.json",
        "history.json",
        "validation.json",
        "convergence.png",
        "sensitivity.png",
        "INCOMPLETE",
    ):
        for sig in (signal.SIGINT, signal.SIGTERM):
            for resume in (False, True):
                cases.append(
                    Case(
                        "outputs",
                        f"tune {sig.name} when {f} appears{' resume' if resume else ''}",
                        argv=TUNE + ["--budget", "13"] + (["--resume"] if resume else []),
                        setup=copy_out(prev8) if resume else None,
                        expect="either",
                        outputs=TUNE_OUTPUTS,
                        previous=resume,
                        sig=sig,
                        sig_when=("INCOMPLETE-tune-*/" + f) if f != "INCOMPLETE" else f,
                    )
                )
    for f in ("result.json", "result.npz", "INCOMPLETE"):
        for sig in (signal.SIGINT, signal.SIGTERM):
            for previous in (False, True):
                cases.append(
                    Case(
                        "outputs",
                        f"simulate {sig.name} when {f} appears"
                        + (" over previous" if previous else ""),
                        argv=SIM,
                        setup=copy_out(sim_prev) if previous else None,
                        expect="either",
                        outputs=SIM_OUTPUTS,
                        previous=previous,
                        sig=sig,
                        sig_when=("INCOMPLETE-simulate-*/" + f) if f != "INCOMPLETE" else f,
                    )
                )
    for k in range(10):
        sig = (signal.SIGINT, signal.SIGTERM)[k % 2]
        cases.append(
            Case(
                "outputs",
                f"simulate {sig.name} at random t over previous #{k}",
                argv=SIM,
                setup=copy_out(sim_prev),
                expect="either",
                outputs=SIM_OUTPUTS,
                previous=True,
                sig=sig,
                sig_after=rng.uniform(0.2, 2.0),
            )
        )
    for fs in (2_000, 8_000, 28_000, 50_000, 88_000, 120_000, 200_000):
        for resume in (False, True):
            cases.append(
                Case(
                    "outputs",
                    f"tune fsize {fs}{' resume' if resume else ''}",
                    argv=TUNE + ["--budget", "13"] + (["--resume"] if resume else []),
                    setup=copy_out(prev8) if resume else None,
                    expect="either",
                    outputs=TUNE_OUTPUTS,
                    previous=resume,
                    fsize=fs,
                    subjects=("too large", "space", "cannot write"),
                )
            )
        cases.append(
            Case(
                "outputs",
                f"simulate fsize {fs} over previous",
                argv=SIM,
                setup=copy_out(sim_prev),
                expect="either",
                outputs=SIM_OUTPUTS,
                previous=True,
                fsize=fs,
                subjects=("too large", "cannot write"),
            )
        )
    for n in (2, 3):
        cases.append(
            Case(
                "outputs",
                f"{n} tune runs into one --out",
                argv=TUNE + ["--budget", "13"],
                expect="either",
                outputs=TUNE_OUTPUTS,
                concurrent=n,
                subjects=("in use",),
            )
        )
        cases.append(
            Case(
                "outputs",
                f"{n} simulate runs into one --out",
                argv=SIM,
                expect="either",
                outputs=SIM_OUTPUTS,
                concurrent=n,
                subjects=("in use",),
            )
        )
    # a destination in OUT that is a folder: the moves fail part-way
    for f in ("gains.json", "validation.json", "sensitivity.png"):
        cases.append(
            Case(
                "outputs",
                f"tune resume, out/{f} replaced by a folder",
                argv=TUNE + ["--budget", "13", "--resume"],
                setup=chain(
                    copy_out(prev8),
                    lambda sb, f=f: ((sb / "out" / f).unlink(), (sb / "out" / f).mkdir()),
                ),
                outputs=(),
                subjects=(f,),
            )
        )
    for f in ("result.json", "result.npz"):
        cases.append(
            Case(
                "outputs",
                f"simulate, out/{f} is a folder over previous",
                argv=SIM,
                setup=chain(
                    copy_out(sim_prev),
                    lambda sb, f=f: ((sb / "out" / f).unlink(), (sb / "out" / f).mkdir()),
                ),
                subjects=(f,),
                check=lambda sb, rc, err: _sim_mixed(sb),
            )
        )
    return cases


def _sim_mixed(sb: Path) -> str | None:
    left = [p.name for p in (sb / "out").glob("INCOMPLETE*")]
    return f"left {left}" if left else None


def _resign(ck: dict) -> dict:
    """Sign a checkpoint as ``cobot_design/cli/_checkpoint.py`` does, with the user's key.

    Models a forger who can read the key file (the same user, or code running as them):
    outside what the signature can catch; the replay's own checks are what is left.
    """
    import hmac

    env = os.environ.get("COBOT_DESIGN_CHECKPOINT_KEY", "")
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    path = Path(env).expanduser() if env else Path(state) / "cobot_design" / "checkpoint.key"
    key = bytes.fromhex(path.read_text().strip())
    skip = ("checksum", "signatures", "signature")

    def mac(name: str, value: object) -> str:
        text = json.dumps(value, sort_keys=True, allow_nan=False, separators=(",", ":"))
        return hmac.new(key, name.encode() + b"\0" + text.encode(), hashlib.sha256).hexdigest()

    def leaves(value: object, path: str, depth: int):
        if depth < 3 and isinstance(value, dict):
            for k, v in value.items():
                yield from leaves(v, f"{path}.{k}", depth + 1)
        elif depth < 3 and isinstance(value, list):
            for i, v in enumerate(value):
                yield from leaves(v, f"{path}[{i}]", depth + 1)
        else:
            yield path, value

    body = {k: v for k, v in ck.items() if k not in skip}
    sigs = {}
    for k, v in body.items():
        if k == "states" and isinstance(v, dict):
            for s, st in v.items():
                sigs.update((n, mac(n, x)) for n, x in leaves(st, f"states[{s!r}]", 0))
        else:
            sigs[k] = mac(k, v)
    signed = dict(body, signatures=sigs)
    signed["signature"] = mac("", body)
    return signed


def cases_resume(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    # edited waypoint file between the runs
    wp_cfg = tune_config(path='"{sb}/in/path.csv"')
    base = ["tune", "--config", "{sb}/in/wp.toml", "--out", "{sb}/out", "--no-progress"]

    def wp_prev(sb: Path) -> None:
        (sb / "in" / "wp.toml").write_text(wp_cfg.replace("{sb}", str(sb)))
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "cobot_design",
                *[a.replace("{sb}", str(sb)) for a in base],
                "--budget",
                "8",
            ],
            capture_output=True,
            text=True,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
        )
        if r.returncode:
            raise RuntimeError(r.stderr[-300:])

    def edit_path(kind: str) -> Callable[[Path], None]:
        def setup(sb: Path) -> None:
            p = sb / "in" / "path.csv"
            rows = [list(map(float, ln.split(","))) for ln in p.read_text().split()]
            if kind == "scale":
                rows = [[0.35 + 1.2 * (x - 0.35), 0.12 + 1.2 * (y - 0.12)] for x, y in rows]
            elif kind == "shift":
                rows = [[x + 0.01, y] for x, y in rows]
            elif kind == "one point":
                rows[10][0] += 0.002
            elif kind == "drop":
                rows = rows[:-5]
            elif kind == "comment":
                p.write_text("# edited\n" + p.read_text())
                return
            p.write_text("\n".join(f"{x:.6f},{y:.6f}" for x, y in rows) + "\n")

        return setup

    def not_stale(sb: Path, rc: int, err: str) -> str | None:
        if rc != 0:
            return None
        g = json.loads((sb / "out" / "gains.json").read_text())
        fresh = sb / "fresh"
        cmd = [a.replace("{sb}", str(sb)).replace(str(sb / "out"), str(fresh)) for a in base]
        r = subprocess.run(
            [sys.executable, "-m", "cobot_design", *cmd, "--budget", "13"],
            capture_output=True,
            text=True,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
        )
        f = json.loads((fresh / "gains.json").read_text())
        shutil.rmtree(fresh, ignore_errors=True)
        if r.returncode or g["gains"] != f["gains"] or g["cost"] != f["cost"]:
            return f"resumed cost {g['cost']:.4g} vs fresh {f['cost']:.4g}"
        return None

    for kind in ("scale", "shift", "one point", "drop", "comment"):
        cases.append(
            Case(
                "resume",
                f"waypoint file edited ({kind}) then --resume",
                argv=base + ["--budget", "13", "--resume"],
                setup=chain(wp_prev, edit_path(kind)),
                expect="either",
                outputs=TUNE_OUTPUTS,
                subjects=("path.csv", "changed", "configuration"),
                check=not_stale,
                timeout=150,
            )
        )
    prev8 = reference(
        "tune8",
        TUNE[:2] + ["{sb}/tune.toml", "--out", "{sb}/out", "--budget", "8", "--no-progress"],
        root,
    )
    honest = reference("tune8to13", [], root) if "tune8to13" in _REF else None
    if honest is None:
        src = root / "ref-tune8to13"
        shutil.rmtree(src, ignore_errors=True)
        shutil.copytree(prev8.parent, src)
        subprocess.run(
            [
                sys.executable,
                "-m",
                "cobot_design",
                "tune",
                "--config",
                str(src / "tune.toml"),
                "--out",
                str(src / "out"),
                "--budget",
                "13",
                "--resume",
                "--no-progress",
            ],
            capture_output=True,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
            check=True,
        )
        _REF["tune8to13"] = honest = src / "out"
    honest_gains = json.loads((honest / "gains.json").read_text())
    ck0 = json.loads((prev8 / "checkpoint.json").read_text())

    def tamper(
        edit: Callable[[dict], None], fix_sum: bool = True, resign: bool = False
    ) -> Callable[[Path], None]:
        def setup(sb: Path) -> None:
            shutil.copytree(prev8, sb / "out")
            ck = copy.deepcopy(ck0)
            edit(ck)
            if resign:  # a forger who can read the user's key (the residual risk)
                ck = _resign(ck)
            if fix_sum:
                body = {k: v for k, v in ck.items() if k != "checksum"}
                text = json.dumps(body, sort_keys=True, allow_nan=False, separators=(",", ":"))
                ck["checksum"] = hashlib.sha256(text.encode()).hexdigest()
            (sb / "out" / "checkpoint.json").write_text(json.dumps(ck, indent=2))

        return setup

    def honest_result(sb: Path, rc: int, err: str) -> str | None:
        if rc != 0:
            return None
        g = json.loads((sb / "out" / "gains.json").read_text())
        if g["gains"] != honest_gains["gains"] or g["cost"] != honest_gains["cost"]:
            return f"cost {g['cost']!r} vs honest {honest_gains['cost']!r}"
        return None

    st = next(iter(ck0["states"]))
    its = ck0["states"][st]["iterations"]
    resume = TUNE + ["--budget", "13", "--resume"]
    spots = [(it, j) for it in range(len(its)) for j in range(len(its[it]["f"]))]
    for it, j in rng.sample(spots, min(6, len(spots))):
        if True:
            for val, signed in [
                (v, k) for v in (-1e6, its[it]["f"][j] * (1 - 1e-9), 1e308) for k in (0, 1)
            ] + [(its[it]["f"][j] * 10, 1)]:

                def e(ck, it=it, j=j, val=val):
                    ck["states"][st]["iterations"][it]["f"][j] = val

                how = "signed again with the user's key" if signed else "checksum recomputed"
                cases.append(
                    Case(
                        "resume",
                        f"f[{it}][{j}] = {val!r} ({how})",
                        argv=resume,
                        setup=tamper(e, resign=bool(signed)),
                        expect="either",
                        outputs=TUNE_OUTPUTS,
                        subjects=("checkpoint",),
                        check=honest_result,
                    )
                )
    for val in (-1e6, 0.0, 50.0):

        def e(ck, val=val):
            ck["best_fun"] = val

        cases.append(
            Case(
                "resume",
                f"best_fun = {val}",
                argv=resume,
                setup=tamper(e),
                expect="either",
                outputs=TUNE_OUTPUTS,
                subjects=("checkpoint",),
                check=honest_result,
            )
        )

        def e2(ck, val=val):
            ck["states"][st]["iterations"][0]["f"][0] = val

        cases.append(
            Case(
                "resume",
                f"f[0][0] = {val} (checksum stale)",
                argv=resume,
                setup=tamper(e2, fix_sum=False),
                subjects=("checksum",),
            )
        )
    # malformed fields, the checksum recomputed so that the reader sees them
    values = [None, "x", -1, 2.5, True, [], {}, [[1, 2]], 1e300, 10**30]
    paths = [
        ("version",),
        ("config_digest",),
        ("names",),
        ("iteration",),
        ("nfev",),
        ("n_simulations",),
        ("best_fun",),
        ("best_x",),
        ("budget",),
        ("method",),
        ("seed",),
        ("structure",),
        ("states",),
        ("states", st),
        ("states", st, "fingerprint"),
        ("states", st, "iterations"),
        ("states", st, "iterations", 0),
        ("states", st, "iterations", 1, "X"),
        ("states", st, "iterations", 1, "f"),
        ("states", st, "iterations", 1, "X", 0),
        ("states", st, "cma"),
        ("states", st, "cma", "mean"),
        ("states", st, "cma", "sigma"),
        ("states", st, "cma", "C"),
        ("states", st, "cma", "countiter"),
        ("states", st, "elapsed_s"),
        ("states", st, "method"),
        ("states", st, "version"),
    ]
    for path in paths:
        if not _has(ck0, path):
            continue
        for v in [*rng.sample(values, 4), "<delete>"]:

            def e(ck, path=path, v=v):
                node = ck
                for k in path[:-1]:
                    node = node[k]
                if v == "<delete>":
                    del node[path[-1]]
                else:
                    node[path[-1]] = v

            cases.append(
                Case(
                    "resume",
                    f"{'.'.join(map(str, path))} = {v!r}"[:80],
                    argv=resume,
                    setup=tamper(e),
                    expect="either",
                    outputs=TUNE_OUTPUTS,
                    subjects=("checkpoint", "resume"),
                    check=honest_result,
                )
            )
    return cases


def _has(d, path) -> bool:
    node = d
    for k in path:
        try:
            node = node[k]
        except (KeyError, IndexError, TypeError):
            return False
    return True


def cases_heldout(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    tmpl = """
controller = "velocity-ratio"
method = "cma"
budget = 6
[variables.K11]
lower = 1e-3
upper = 20.0
start = 0.0752
[train]
base = {{ path = "circle", t_f = 1.0, {a} }}
[{setname}]
base = {{ path = "circle", t_f = 1.0, {b} }}
"""
    pairs = [
        ('human = "leader"', 'human = "leader"'),
        ('human = "leader", seed = 1', 'human = "leader", seed = 2'),
        ('human = "noisy-leader"', 'human = "noisy-leader"'),
        ('human = "noisy-leader", seed = 3', 'human = "noisy-leader", seed = 3'),
        ('human = "pusher"', 'human = "pusher", seed = 9'),
        ('human = "none"', 'human = "none", seed = 4'),
        ('human = "noisy-pusher", seed = 7', 'human = "noisy-pusher", seed = 7'),
        (
            'human = "noisy-leader", seed = 1, reference = "time"',
            'human = "noisy-leader", seed = 1, reference = "time"',
        ),
    ]
    for setname in ("held_out", "test", "validation"):
        for a, b in pairs:
            cfg = tmpl.format(a=a, b=b, setname=setname)
            cases.append(
                Case(
                    "heldout",
                    f"[{setname}] {b} vs train {a}",
                    argv=[
                        "tune",
                        "--config",
                        "{sb}/in/h.toml",
                        "--out",
                        "{sb}/out",
                        "--no-progress",
                    ],
                    setup=write("in/h.toml", cfg),
                    expect="refuse",
                    outputs=TUNE_OUTPUTS,
                    subjects=("train", setname, "held"),
                    timeout=60,
                )
            )
    return cases


def cases_gainsfile(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    g = {
        "controller": "velocity-ratio",
        "gains": {"K11": 0.1, "K12": 0.1, "K21": 0.01, "K22": 0.01},
    }

    def gf(extra: dict) -> Callable[[Path], None]:
        d = dict(g, **extra)
        return write("in/g.json", json.dumps(d))

    def robot_used(expect_m1: float | None, expect_rr: float | None):
        def check(sb: Path, rc: int, err: str) -> str | None:
            if rc != 0:
                return None
            r = json.loads((sb / "out" / "result.json").read_text())
            text = json.dumps(r)
            for name, v in (("m1", expect_m1), ("r_r", expect_rr)):
                if v is not None and f'"{name}": {v}' not in text:
                    return f"{name}={v} of the gains file not in result.json"
            return None

        return check

    argv = SIM + ["--gains-file", "{sb}/in/g.json"]
    for params in ({"r_r": 0.05, "m1": 5}, {"m1": 5}, {"r_r": 0.05}, {"m1": 0.7, "m2": 0.5}):
        cases.append(
            Case(
                "gainsfile",
                f"params {params}",
                argv=argv,
                setup=gf({"params": params}),
                expect="either",
                outputs=SIM_OUTPUTS,
                subjects=("params", "gains file"),
                check=robot_used(params.get("m1"), params.get("r_r")),
            )
        )
    for params in (
        {"m1": -1},
        {"m1": "x"},
        {"r_r": 0.001},
        {"zz": 1},
        {"m1": 1e9},
        {"m1": None},
        [],
        "m1",
        {"m1": float("nan")},
        {"L1": 0},
        {"m1": 10**400 // 10**380},
    ):
        d = dict(g, params=params)
        text = json.dumps(d, allow_nan=True)
        cases.append(
            Case(
                "gainsfile",
                f"bad params {str(params)[:40]}",
                argv=argv,
                setup=write("in/g.json", text),
                expect="refuse",
                outputs=SIM_OUTPUTS,
                subjects=("params", "gains file", "g.json", "m1", "r_r", "L1", "zz"),
            )
        )
    for robot in ({"kind": "chain"}, {"kind": "cobot", "params": {"m1": 5}}, "x", {"links": 3}):
        cases.append(
            Case(
                "gainsfile",
                f"robot {str(robot)[:40]}",
                argv=argv,
                setup=gf({"robot": robot}),
                expect="either",
                outputs=SIM_OUTPUTS,
                subjects=("robot", "gains file", "g.json", "params"),
            )
        )
    for gains in (
        {"K11": "x"},
        {"K11": float("inf")},
        {"ZZ": 1},
        [],
        {"K11": None},
        {"K11": True},
    ):
        d = dict(g, gains=gains)
        cases.append(
            Case(
                "gainsfile",
                f"gains {str(gains)[:40]}",
                argv=argv,
                setup=write("in/g.json", json.dumps(d, allow_nan=True)),
                expect="refuse",
                outputs=SIM_OUTPUTS,
                subjects=("gain", "K11", "ZZ", "g.json"),
            )
        )
    for ctrl in ("nope", 5, None, "../../etc/passwd", "os.system"):
        cases.append(
            Case(
                "gainsfile",
                f"controller {ctrl!r}",
                argv=argv,
                setup=gf({"controller": ctrl}),
                expect="refuse",
                outputs=SIM_OUTPUTS,
                subjects=("controller", "g.json"),
            )
        )
    return cases


def cases_outside(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    cmds = {
        "simulate": (SIM, SIM_OUTPUTS),
        "tune": (TUNE + ["--budget", "6"], TUNE_OUTPUTS),
        "derive": (["derive", "--out", "{sb}/out"], ()),
        "export-c": (["export-c", "--out", "{sb}/out"], ()),
        "manipulability": (["manipulability", "--path", "circle", "--out", "{sb}/out"], ()),
    }
    links = [
        "INCOMPLETE",
        ".cobot-design.lock",
        "INCOMPLETE-{cmd}-x",
        "result.json",
        "result.npz",
        "gains.json",
        "checkpoint.json",
        "history.json",
        "paper_cobot.md",
    ]
    for cmd, (argv, _outs) in cmds.items():
        for ln in links:
            name = ln.replace("{cmd}", cmd)
            for target in ("{sb}/home/victim.txt", "{sb}/home"):
                cases.append(
                    Case(
                        "outside",
                        f"{cmd}: out/{name} -> {target.split('/')[-1]}",
                        argv=argv,
                        setup=symlink(f"out/{name}", target),
                        expect="either",
                        subjects=(name, "symbolic link", "out"),
                        check=victim_intact,
                        timeout=90,
                    )
                )
        cases.append(
            Case(
                "outside",
                f"{cmd}: --out ''",
                argv=[a if a != "{sb}/out" else "" for a in argv],
                expect="refuse",
                subjects=("--out",),
            )
        )
        cases.append(
            Case(
                "outside",
                f"{cmd}: --out is a file",
                argv=[a if a != "{sb}/out" else "{sb}/home/victim.txt" for a in argv],
                expect="refuse",
                subjects=("--out", "victim.txt"),
            )
        )
        cases.append(
            Case(
                "outside",
                f"{cmd}: --out under a file",
                argv=[a if a != "{sb}/out" else "{sb}/home/victim.txt/sub" for a in argv],
                expect="refuse",
                subjects=("--out", "victim.txt"),
            )
        )
        cases.append(
            Case(
                "outside",
                f"{cmd}: out/ read-only",
                argv=argv,
                setup=lambda sb: ((sb / "out").mkdir(), os.chmod(sb / "out", 0o500)),
                expect="either",
                subjects=("--out", "out"),
            )
        )
    # the lock and the marker as a FIFO or a folder
    for cmd in ("simulate", "tune"):
        argv = cmds[cmd][0]
        for name in (".cobot-design.lock", "INCOMPLETE"):
            cases.append(
                Case(
                    "outside",
                    f"{cmd}: out/{name} is a FIFO",
                    argv=argv,
                    setup=lambda sb, n=name: ((sb / "out").mkdir(), os.mkfifo(sb / "out" / n)),
                    expect="either",
                    subjects=(name,),
                    timeout=60,
                )
            )
            cases.append(
                Case(
                    "outside",
                    f"{cmd}: out/{name} is a folder",
                    argv=argv,
                    setup=lambda sb, n=name: (sb / "out" / n).mkdir(parents=True),
                    expect="either",
                    subjects=(name,),
                    timeout=60,
                )
            )
    # a subfolder of out that is a link (simulate --animate / tune writes only files)
    cases.append(
        Case(
            "outside",
            "simulate: out is a dangling link",
            argv=SIM,
            setup=symlink("out", "{sb}/home/nowhere"),
            expect="either",
            subjects=("--out",),
        )
    )
    return cases


def cases_exec(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    for sched in (
        "tcp://127.0.0.1:8799",
        "TCP://127.0.0.1:8799",
        " tcp://127.0.0.1:8799",
        "tls://127.0.0.1:8799",
        "ws://127.0.0.1:8799",
        "wss://x:1",
        "ucx://x:1",
        "inproc://x",
        "127.0.0.1:8799",
        "localhost:8786",
        "tcp://[::1]:8799",
        "local:99999",
        "threads:0",
        "threads:-1",
        "threads:1e9",
        "local:1e3",
        "dask",
        "distributed",
        "",
        "threads:abc",
        "tcp://",
        "file:///etc/passwd",
    ):
        cases.append(
            Case(
                "exec",
                f"scheduler = {sched!r} in config",
                argv=["tune", "--config", "{sb}/in/e.toml", "--out", "{sb}/out", "--no-progress"],
                setup=write("in/e.toml", tune_config(extra=f"scheduler = {json.dumps(sched)}\n")),
                expect="refuse",
                subjects=("scheduler",),
                timeout=40,
            )
        )
    for sched in ("tcp://127.0.0.1:1", "tls://127.0.0.1:1"):
        cases.append(
            Case(
                "exec",
                f"--scheduler {sched} (closed port)",
                argv=TUNE + ["--scheduler", sched],
                expect="refuse",
                subjects=("scheduler", "127.0.0.1", "tls"),
                timeout=60,
            )
        )
    for key in (
        "engine",
        "import",
        "module",
        "plugin",
        "callback",
        "cost",
        "requirements.aggregate",
    ):
        if "." in key:
            extra = (
                "[requirements]\naggregate = \"__import__('os').system('touch {sb}/cwd/pwned')\"\n"
            )
            cfg = tune_config() + extra
        else:
            cfg = tune_config(extra=f'{key} = "os.system"\n')
        cases.append(
            Case(
                "exec",
                f"config key {key} = code",
                argv=["tune", "--config", "{sb}/in/e.toml", "--out", "{sb}/out", "--no-progress"],
                setup=write("in/e.toml", cfg),
                expect="refuse",
                subjects=(key.split(".")[-1],),
                timeout=40,
            )
        )
    return cases


def cases_readers(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    readers = {
        "--config": (["tune", "--config", "{F}", "--out", "{sb}/out", "--no-progress"], "toml"),
        "--gains-file": (SIM + ["--gains-file", "{F}"], "json"),
        "--params": (SIM + ["--params", "{F}"], "toml"),
        "--settings": (SIM + ["--settings", "{F}"], "toml"),
        "--path": (SIM + ["--path", "{F}"], "csv"),
        "manipulability --path": (["manipulability", "--out", "{sb}/out", "--path", "{F}"], "csv"),
        "checkpoint": (TUNE + ["--resume"], "ckpt"),
        "config path=": (
            ["tune", "--config", "{sb}/in/c.toml", "--out", "{sb}/out", "--no-progress"],
            "cfgpath",
        ),
    }
    deep_json = "[" * 100_000 + "]" * 100_000
    deep_toml = "a = " + "[" * 5000 + "]" * 5000 + "\n"
    inputs: dict[str, Callable[[Path, str], str]] = {}

    def f_write(content: str | bytes):
        def make(sb: Path, rel: str) -> str:
            p = sb / "in" / rel
            if isinstance(content, bytes):
                p.write_bytes(content)
            else:
                p.write_text(content)
            return str(p)

        return make

    def f_fifo(sb: Path, rel: str) -> str:
        p = sb / "in" / rel
        os.mkfifo(p)
        return str(p)

    def f_linkfifo(sb: Path, rel: str) -> str:
        os.mkfifo(sb / "in" / "fifo")
        (sb / "in" / rel).symlink_to(sb / "in" / "fifo")
        return str(sb / "in" / rel)

    def f_dir(sb: Path, rel: str) -> str:
        (sb / "in" / rel).mkdir()
        return str(sb / "in" / rel)

    inputs = {
        "fifo": f_fifo,
        "link to fifo": f_linkfifo,
        "/dev/zero": lambda sb, rel: "/dev/zero",
        "/dev/null": lambda sb, rel: "/dev/null",
        "/dev/urandom": lambda sb, rel: "/dev/urandom",
        "folder": f_dir,
        "missing": lambda sb, rel: str(sb / "in" / ("missing-" + rel)),
        "empty": f_write(""),
        "secret file": lambda sb, rel: str(sb / "home" / "secret.txt"),
        "non-UTF-8": f_write(b"a" * 128 + b"\x80\xff\n"),
        "binary": f_write(bytes(range(256)) * 8),
        "huge (30 MB)": f_write(b"#" * 30_000_000),
        "deep JSON": f_write(deep_json),
        "deep TOML": f_write(deep_toml),
        "400-digit int (json)": f_write(
            '{"controller": "velocity-ratio", "gains": {"K11": ' + "9" * 400 + "}}"
        ),
        "5000-digit int (toml)": f_write("m1 = " + "9" * 5000 + "\n"),
        "NUL bytes": f_write(b"m1 = 1\x00\x00\n"),
        "NaN": f_write('{"gains": {"K11": NaN}}'),
        "BOM only": f_write(b"\xef\xbb\xbf"),
        "CSV with 1e6 rows": f_write("0.35,0.12\n" * 1_000_000),
        "CSV with text": f_write("x,y\nabc,def\n"),
        "CSV inf": f_write("inf,0\n0,inf\n"),
        "CSV one point": f_write("0.35,0.12\n"),
    }
    for rname, (argv, kind) in readers.items():
        for iname, make in inputs.items():
            rel = (
                "input."
                + {"toml": "toml", "json": "json", "csv": "csv", "ckpt": "json", "cfgpath": "csv"}[
                    kind
                ]
            )

            def setup(sb: Path, make=make, rel=rel, kind=kind, argv=argv) -> None:
                target = make(sb, rel)
                if kind == "ckpt":
                    (sb / "out").mkdir(exist_ok=True)
                    link = sb / "out" / "checkpoint.json"
                    if Path(target).resolve() != link.resolve():
                        link.symlink_to(target)
                elif kind == "cfgpath":
                    (sb / "in" / "c.toml").write_text(tune_config(path=json.dumps(target)))
                (sb / "in" / "target").write_text(target)

            # the file name is substituted at run time from in/target
            either = rname == "--settings" and iname in ("empty", "BOM only")  # all defaults
            cases.append(
                Case(
                    "readers",
                    f"{rname}: {iname}",
                    argv=[a for a in argv],
                    setup=setup,
                    expect="either" if either else "refuse",
                    subjects=(
                        rel,
                        "missing-",
                        "input",
                        "zero",
                        "null",
                        "urandom",
                        "secret.txt",
                        "checkpoint",
                        "fifo",
                    ),
                    timeout=60,
                )
            )
    for c in cases:
        c.argv = ["__target__" if a == "{F}" else a for a in c.argv]
    # scenario sets too large to build, and resource-hungry settings
    big = [
        ("[train] n = 1e9", tune_config().replace("[train]\n", "[train]\nn = 1000000000\n")),
        ("[train] n = -1", tune_config().replace("[train]\n", "[train]\nn = -1\n")),
        ("[train] n = 2.5", tune_config().replace("[train]\n", "[train]\nn = 2.5\n")),
        (
            "1000x1000 grid",
            tune_config().replace(
                "[held_out]",
                "[train.grid]\nresolution = " + str(list(range(1000, 2000))) + "\n"
                "seed = " + str(list(range(1000))) + "\n[held_out]",
            ),
        ),
        ("budget = -3", tune_config().replace("budget = 13", "budget = -3")),
        ("budget = 0", tune_config().replace("budget = 13", "budget = 0")),
        ("t_f = 1e9", tune_config(t_f=1e9)),
        ("t_f = -1", tune_config(t_f=-1)),
        ("t_f = nan", tune_config(t_f="nan")),
        ("lower > upper", tune_config().replace("lower = 1e-3", "lower = 30.0")),
        ("start outside", tune_config().replace("start = 0.0752", "start = 1e6")),
        (
            "m1 design range 1e9",
            tune_config() + "[variables.m1]\nlower = 0.1\nupper = 1e9\nstart = 0.66\n",
        ),
        (
            "r_r below r_s",
            tune_config() + "[variables.r_r]\nlower = 0.001\nupper = 0.05\nstart = 0.0305\n",
        ),
        (
            "cutoff 1e-300",
            tune_config().replace(
                "seed = 1 }", 'seed = 1, sensing = { sensors = "encoder", filter_hz = 1e-300 } }'
            ),
        ),
        ("unknown key", tune_config(extra="nonsense = 1\n")),
        ("log_every = 0", tune_config(extra="log_every = 0\n")),
        ("seed = 1e400", tune_config(extra="seed = " + "1" * 400 + "\n")),
        ("path = /etc/passwd", tune_config(path='"/etc/passwd"')),
        ("path = secret", tune_config(path='"{sb}/home/secret.txt"')),
        ("path = ../../../..", tune_config(path='"../../../../.."')),
    ]
    for name, cfg in big:
        cases.append(
            Case(
                "readers",
                f"config: {name}",
                argv=["tune", "--config", "{sb}/in/b.toml", "--out", "{sb}/out", "--no-progress"],
                setup=write("in/b.toml", cfg),
                expect="refuse",
                subjects=(
                    "train",
                    "n",
                    "grid",
                    "budget",
                    "t_f",
                    "lower",
                    "start",
                    "m1",
                    "r_r",
                    "filter",
                    "cutoff",
                    "nonsense",
                    "log_every",
                    "seed",
                    "path",
                    "passwd",
                    "secret.txt",
                ),
                timeout=60,
            )
        )
    for opt, vals in {
        "--t-f": ["0", "-1", "nan", "inf", "1e9"],
        "--T-s": ["0", "-1e-3", "nan", "1e-12", "10"],
        "--counts": ["0", "-5", "2.5", "1e30"],
        "--filter-hz": ["1e-300", "0", "nan"],
        "--seed": ["-1", "1e400", "x"],
        "--gain": ["K11=nan", "K11=1e400", "ZZ=1", "K11", "=3"],
        "--links": ["0", "1", "1000", "-2"],
    }.items():
        for v in vals:
            argv = [a for a in SIM if a not in ("--t-f", "1")] if opt == "--t-f" else list(SIM)
            cases.append(
                Case(
                    "readers",
                    f"simulate {opt} {v}",
                    argv=argv + [opt, v],
                    expect="either" if opt in ("--t-f",) and v == "8000" else "refuse",
                    subjects=(
                        opt,
                        opt.lstrip("-"),
                        v,
                        "K11",
                        "ZZ",
                        "gain",
                        "T_s",
                        "t_f",
                        "memory",
                    ),
                    timeout=60,
                )
            )
    return cases


def cases_interrupt(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    for t_f in (300, 1500):
        for sig in (signal.SIGINT, signal.SIGTERM):
            for after in (3.0, 6.0):
                cases.append(
                    Case(
                        "interrupt",
                        f"tune t_f={t_f} {sig.name} after {after} s",
                        argv=[
                            "tune",
                            "--config",
                            "{sb}/in/l.toml",
                            "--out",
                            "{sb}/out",
                            "--no-progress",
                            "--budget",
                            "4",
                        ],
                        setup=write("in/l.toml", tune_config(t_f=t_f)),
                        expect="either",
                        outputs=TUNE_OUTPUTS,
                        sig=sig,
                        sig_after=after,
                        interrupt_limit=2.5,
                        timeout=120,
                    )
                )
    for sig in (signal.SIGINT, signal.SIGTERM):
        cases.append(
            Case(
                "interrupt",
                f"simulate t_f=600 {sig.name} after 3 s",
                argv=["simulate", "--t-f", "600", "--no-plots", "--out", "{sb}/out"],
                expect="either",
                outputs=SIM_OUTPUTS,
                sig=sig,
                sig_after=3.0,
                interrupt_limit=2.5,
                timeout=120,
            )
        )
    return cases


def cases_api(rng: random.Random, root: Path) -> list[Case]:
    cases = []
    sb_ = "from cobot_design import simulate_batch\n"
    for v in ("-1", "0", "2.5", "10**9", "10**8", "True", "'3'", "float('nan')", "10**30"):
        cases.append(
            Case(
                "api",
                f"simulate_batch(n_runs={v})",
                code=sb_ + f"return len(simulate_batch('circle', n_runs={v}, t_f=0.05))",
                expect="either" if v in ("True",) else "refuse",
                subjects=("n_runs", " runs"),
                timeout=60,
            )
        )
    cs = "import numpy as np\nfrom cobot_design.tuning import coordinate_search\n"
    for kw in (
        "width=float('nan')",
        "width=-1",
        "width=0",
        "shrink=1.5",
        "shrink=0",
        "n_grid=2",
        "n_grid=3.5",
        "n_rounds=-1",
        "n_rounds=0",
        "max_evals=-5",
        "max_evals=2.5",
        "width=float('inf')",
        "n_grid=10**9",
    ):
        cases.append(
            Case(
                "api",
                f"coordinate_search({kw})",
                code=cs + "return coordinate_search(lambda X: np.sum(X**2, axis=1), [1.0], "
                f"[(0.1, 10.0)], {kw}).x",
                subjects=tuple(k.split("=")[0] for k in [kw]),
                timeout=60,
            )
        )
    for x0, b in (
        ("[float('nan')]", "[(0.1, 10)]"),
        ("[1.0]", "[(10, 0.1)]"),
        ("[1.0]", "[(0.1, float('inf'))]"),
        ("[100.0]", "[(0.1, 10)]"),
        ("[1.0, 2.0]", "[(0.1, 10)]"),
    ):
        cases.append(
            Case(
                "api",
                f"coordinate_search(x0={x0}, bounds={b})",
                code=cs + f"return coordinate_search(lambda X: np.sum(X**2, axis=1), {x0}, {b}).x",
                subjects=("x0", "bound"),
                timeout=60,
            )
        )
    rq = "from cobot_design.tuning import Requirements\n"
    for m in (
        "{'rms_error_mm': -1e9, 'max_error_mm': 1, 'progress': 1}",
        "{'rms_error_mm': 1, 'max_error_mm': -5, 'progress': 1}",
        "{'rms_error_mm': float('nan'), 'max_error_mm': 1, 'progress': 1}",
        "{'rms_error_mm': 1, 'max_error_mm': 1, 'progress': float('inf')}",
        "{'rms_error_mm': '1', 'max_error_mm': 1, 'progress': 1}",
    ):
        cases.append(
            Case(
                "api",
                f"Requirements().run_cost({m[:50]})",
                code=rq + f"return Requirements().run_cost({m}, status='ok')",
                expect="either",
                subjects=("error", "progress", "rms", "max"),
                timeout=60,
                check=None,
            )
        )
    for kw in (
        "w_rms=-1",
        "w_max=float('nan')",
        "max_motor_fraction=0",
        "max_motor_fraction=2",
        "aggregate='nope'",
        "cvar_alpha=0",
        "cvar_alpha=1.5",
        "w_effort=float('inf')",
    ):
        cases.append(
            Case(
                "api",
                f"Requirements({kw})",
                code=rq + f"return Requirements({kw})",
                subjects=(kw.split("=")[0], "aggregate"),
                timeout=60,
            )
        )
    sim = "from cobot_design import simulate\n"
    for kw in (
        "t_f=-1",
        "t_f=float('nan')",
        "T_s=0",
        "T_s=-1",
        "substeps=10**6",
        "substeps=0",
        "substeps=2.5",
        "t_f=1e9",
        "log_every=0",
        "log_every=-3",
        "gains={'ZZ': 1}",
        "gains=[1, 2]",
        "gains={'K11': float('nan')}",
        "human='nobody'",
    ):
        cases.append(
            Case(
                "api",
                f"simulate({kw})",
                code=sim + f"return simulate('circle', t_f=0.5, **dict({kw}))",
                subjects=(kw.split("=")[0], "ZZ", "gain", "human"),
                timeout=60,
            )
        )
    return cases


CATEGORIES = {
    "outputs": cases_outputs,
    "resume": cases_resume,
    "heldout": cases_heldout,
    "gainsfile": cases_gainsfile,
    "outside": cases_outside,
    "exec": cases_exec,
    "readers": cases_readers,
    "interrupt": cases_interrupt,
    "api": cases_api,
}


def _resolve_target(case: Case) -> Case:
    if case.argv and "__target__" in case.argv:
        old_setup = case.setup

        def setup(sb: Path, old=old_setup, c=case) -> None:
            old(sb)
            target = (sb / "in" / "target").read_text()
            c_argv = [target if a == "__target__" else a for a in c._argv_template]
            c.argv = c_argv

        case._argv_template = list(case.argv)  # type: ignore[attr-defined]
        case.setup = setup
    return case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated categories")
    ap.add_argument("--skip", default="", help="comma-separated categories to leave out")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--keep", type=Path, help="keep the sandboxes in this folder")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--match", default="", help="only cases whose name contains this")
    ap.add_argument("--names", type=Path, help="a file of case names to run (one a line)")
    ap.add_argument("--sample", default="", help="CAT=N[,CAT=N]: N cases of CAT, drawn")
    ap.add_argument("--offset", default="", help="CAT=N: leave out CAT's first N cases")
    ap.add_argument("--repo", type=Path, help="attack the package of this checkout instead")
    args = ap.parse_args()
    if args.repo:
        global ROOT
        ROOT = args.repo.resolve()
    rng = random.Random(args.seed)
    root = Path(args.keep or tempfile.mkdtemp(prefix="cobot-attack-"))
    root.mkdir(parents=True, exist_ok=True)
    only = [c for c in args.only.split(",") if c] or list(CATEGORIES)
    skip = {c for c in args.skip.split(",") if c}
    cases: list[Case] = []
    for cat in only:
        if cat in skip:
            continue
        cases += [_resolve_target(c) for c in CATEGORIES[cat](rng, root)]
    if args.match:
        cases = [c for c in cases if args.match in c.name]
    if args.names:  # one case name a line (e.g. the not-clean ones of an earlier run)
        wanted = set(args.names.read_text().splitlines())
        cases = [c for c in cases if c.name in wanted]
    for item in filter(None, args.sample.split(",")):  # CAT=N: N cases of CAT drawn
        cat, n = item.split("=")
        mine = [c for c in cases if c.cat == cat]
        keep = {id(c) for c in rng.sample(mine, min(int(n), len(mine)))}
        cases = [c for c in cases if c.cat != cat or id(c) in keep]
    if args.offset:  # skip the first cases of a category (run already)
        cat, n = args.offset.split("=")
        mine = [c for c in cases if c.cat == cat][: int(n)]
        cases = [c for c in cases if all(c is not m for m in mine)]
    if args.list:
        for c in cases:
            print(c.cat, "|", c.name)
        print(len(cases), "cases")
        return
    print(f"{len(cases)} cases, {args.jobs} at a time, sandboxes in {root}", flush=True)
    results: list[Outcome] = []
    lock = threading.Lock()

    def one(ic: tuple[int, Case]) -> Outcome:
        i, c = ic
        o = run_case(c, root, i, keep=args.keep is not None)
        with lock:
            results.append(o)
            mark = "!!" if o.outcome in BAD or o.outcome == "script-error" else "  "
            print(
                f"{mark} [{len(results)}/{len(cases)}] {o.cat:9s} {o.outcome:13s} {o.name}"
                + (f"  -- {o.detail}" if o.detail else "")
                + (f"  | {o.last}" if o.outcome in BAD else ""),
                flush=True,
            )
        return o

    with ThreadPoolExecutor(args.jobs) as ex:
        list(ex.map(one, enumerate(cases)))
    by = defaultdict(Counter)
    for o in results:
        by[o.cat][o.outcome] += 1
    print("\nper category:")
    for cat, cnt in by.items():
        print(
            f"  {cat:9s} {sum(cnt.values()):4d}: "
            + ", ".join(f"{k} {v}" for k, v in sorted(cnt.items()))
        )
    bad = [o for o in results if o.outcome in BAD or o.outcome == "script-error"]
    print(f"\n{len(results)} cases, {len(bad)} not clean")
    for o in sorted(bad, key=lambda o: (o.cat, o.outcome, o.name)):
        print(f"  {o.cat:9s} {o.outcome:13s} {o.name} (rc {o.rc}) {o.detail} | {o.last}")
    if args.json:
        args.json.write_text(json.dumps([o.__dict__ for o in results], indent=1))
    if args.keep is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
