"""``cobot-design tune``: robust tuning of a controller from a TOML configuration.

Each structure of the configuration (default: its controller alone) is searched on the
training set with an equal share of the budget; the candidates (each search's best, its
start, its last incumbents) are scored on the validation set and the best there is
written (:mod:`~cobot_design.tuning.selection`): never worse on validation than the
start design, which is written, with a one-line message, when no candidate beats it.
The test set is simulated after the choice, for the report only.

The run writes, into ``--out`` and atomically each: ``checkpoint.json`` after every
iteration (the resume state of :func:`~cobot_design.tuning.tune` of every structure,
with a digest of the configuration), then ``gains.json`` (a gains file for
``--gains-file``; its ``controller`` is the chosen structure), ``history.json``,
``validation.json`` (training, validation and test, per scenario and aggregated, for the
chosen, start, paper and shipped retuned gains; the selection with every candidate's
validation score; the budget split; the fragility of the chosen gains on the test set
under +-1 % and +-5 % of one gain at a time), ``convergence.png`` and
``sensitivity.png``. Ctrl-C leaves the last checkpoint and exits with 130; ``--resume``
continues from it (refused if the configuration changed).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._io import atomic_write, atomic_write_text, read_json_file
from ._checkpoint import load_key, sign, verify
from ._names import TUNING_METHODS
from ._output import OutputDir, output_lock
from ._tune_rows import reference_candidates, row_sources

if TYPE_CHECKING:  # the tuning package is imported by the command only, when it runs
    from ..tuning import Engine, TuningProblem, TuningResult
    from ..tuning.config import TuneConfig
    from ..tuning.cost_profile import CostProfiles
    from ..tuning.selection import Selection
    from ..tuning.validation import ValidationReport

#: Files a finished run leaves in ``--out``.
OUTPUTS = ("gains.json", "history.json", "validation.json", "convergence.png", "sensitivity.png")
CHECKPOINT = "checkpoint.json"
#: Largest checkpoint read by --resume, bytes (a long CMA-ES run writes a few MB).
MAX_CHECKPOINT_BYTES = 256 << 20
#: The checkpoint layout this version writes and reads (3: with its ``checksum``; 4: and
#: signed under a key outside ``--out``, :mod:`._checkpoint`).
CHECKPOINT_VERSION = 4


def _checksum(ck: dict[str, Any]) -> str:
    """SHA-256 of a checkpoint's JSON content, its ``checksum`` field left out.

    Computed over the content as read back (sorted keys, the float text JSON round-trips
    exactly), so an edit or a damaged copy that still parses is detected on --resume. It
    is not a signature: whoever can write the file can write a matching sum; the
    signature of :mod:`._checkpoint` is (its key is not in ``--out``).
    """
    body = {k: v for k, v in ck.items() if k != "checksum"}
    text = json.dumps(body, sort_keys=True, allow_nan=False, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``tune`` command to ``sub``."""
    p = sub.add_parser(
        "tune",
        help="robust tuning of controller gains over training scenarios, chosen on "
        "validation ones, reported on test ones",
        description=(
            "Tune a controller's design variables (gains, robot parameters) against "
            "requirements on simulated runs over a training scenario set, for each "
            "structure (controllers with the same gains), write the candidate best on a "
            "validation set (never worse there than the start), report it on a test set, "
            "and write gains.json, history.json, validation.json, convergence.png and "
            "sensitivity.png into --out. The TOML configuration names the controller, "
            "structures, variables and bounds, scenario sets and requirements; "
            "--print-example prints the shipped example for the paper's robot."
        ),
    )
    p.add_argument("--config", default=None, metavar="TOML", help="tuning configuration")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder")
    p.add_argument(
        "--method",
        default=None,
        choices=TUNING_METHODS,
        help="tuning method (default: the config's)",
    )
    p.add_argument(
        "--budget",
        type=int,
        default=None,
        metavar="N",
        help="simulated runs allowed (default: the config's)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="threads, threads:N, local:N (Dask LocalCluster of N processes), "
        "tcp://host:port or tls://host:port (with --tls-ca/--tls-cert/--tls-key); a "
        "scheduler runs its code in this process: name only one you trust (default: the "
        "config's)",
    )
    for flag, what in (
        ("--tls-ca", "CA certificate (PEM) the scheduler's certificate must be signed by"),
        ("--tls-cert", "this client's certificate (PEM)"),
        ("--tls-key", "this client's private key (PEM; default: in --tls-cert)"),
    ):
        p.add_argument(
            flag, default=None, metavar="FILE", help=f"TLS for a tls:// scheduler: {what}"
        )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue from --out/checkpoint.json (same configuration)",
    )
    p.add_argument(
        "--print-example", action="store_true", help="print the example configuration and exit"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def _check_out(out: Path, resume: bool) -> dict[str, Any] | None:
    """Check the output folder before any work; return the checkpoint when resuming."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"--out {out}: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out}: {probe} is not writable")
    ck = out / CHECKPOINT
    if resume:
        if not ck.is_file():
            raise ValueError(f"--resume: no checkpoint {ck}")
        try:  # a regular file of bounded size and depth
            data = read_json_file(ck, "checkpoint", MAX_CHECKPOINT_BYTES)
        except ValueError as exc:
            raise ValueError(f"--resume: {exc}") from None
        if not isinstance(data, dict) or not isinstance(data.get("states"), dict):
            raise ValueError(f"--resume: {ck} is not a tune checkpoint")
        if data.get("version") != CHECKPOINT_VERSION or "checksum" not in data:
            raise ValueError(
                f"--resume: {ck} was written by another version of cobot-design "
                f"(checkpoint version {data.get('version')!r}, this one reads "
                f"{CHECKPOINT_VERSION}); start afresh in another folder"
            )
        if data["checksum"] != _checksum(data):
            raise ValueError(
                f"--resume: {ck} does not match its checksum: it was edited or damaged "
                f"after it was written; start afresh in another folder"
            )
        try:  # the fields as they were written (a key outside --out: _checkpoint)
            verify(data, load_key(create=False), ck)
        except ValueError as exc:
            raise ValueError(f"--resume: {exc}") from None
        for s, state in data["states"].items():
            if not isinstance(state, dict):
                raise ValueError(
                    f"--resume: {ck}: states[{s!r}] must be an object, got {type(state).__name__}"
                )
        return data
    found = [f for f in (CHECKPOINT, *OUTPUTS) if (out / f).exists()]
    if found:
        raise ValueError(
            f"--out {out} already holds a tuning run ({', '.join(found)}); "
            f"use --resume to continue it or choose another folder"
        )
    return None


def _gains_file_entries(
    cfg: TuneConfig,
    problem: TuningProblem,
    gains: dict[str, float],
    params: dict[str, float],
    figures: dict[str, Any] | None,
) -> tuple[int, dict[str, Any]]:
    """The gains file's layout (links) and its robot and provenance entries."""
    from ..tuning.gains_file import tuning_provenance, tuning_robot

    entries: dict[str, Any] = {
        "robot": tuning_robot(problem, params),
        "provenance": tuning_provenance(problem, figures),
    }
    if params:
        entries["params"] = params
    return next(iter(problem.train.links)), entries


def _check_before_search(cfg: TuneConfig, problem: TuningProblem) -> None:
    """Refuse now what would make the outputs fail after the search, losing its result.

    The gains file of the start design is built and checked as it will be written
    (gain names of the layout, the robot, JSON numbers), and the reference candidates
    of the validation are looked up.
    """
    from ..tuning.gains_file import gains_file_data

    x0 = dict(zip(problem.names, problem.x0.tolist(), strict=True))
    gains = {d.name: x0[d.name] for d in problem.variables if d.kind == "gain"}
    gains.update(cfg.fixed_gains)
    params = {d.name: x0[d.name] for d in problem.variables if d.kind == "param"}
    n_links, entries = _gains_file_entries(cfg, problem, gains, params, None)
    try:
        gains_file_data(problem.controller, gains, n_links, **entries)
    except ValueError as exc:
        raise ValueError(f"{cfg.source}: the gains file could not be written: {exc}") from None
    reference_candidates(cfg)


def _bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    class Bar(tqdm):
        # no TMonitor: tqdm starts a daemon thread for every bar, disabled ones too,
        # still running while the interpreter finalizes (daemon threads at exit are
        # how CPython aborts with "PyThreadState_Get: ... finalizing"; the soak's -6)
        monitor_interval = 0

    return Bar(
        total=total,
        initial=initial,
        unit="sim",
        desc="tune",
        file=sys.stderr,
        disable=not enabled,
        dynamic_ncols=True,
        smoothing=0.1,
    )


def _save_png(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    try:
        return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))
    finally:
        plt.close(fig)


def _json(obj: Any) -> str:
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if hasattr(v, "tolist"):
            return clean(v.tolist())
        return v

    return json.dumps(clean(obj), indent=2, allow_nan=False) + "\n"


def run(args: argparse.Namespace) -> int:
    """Execute ``tune``."""
    from ..tuning.config import EXAMPLE_CONFIG

    if args.print_example:
        sys.stdout.write(EXAMPLE_CONFIG.read_text(encoding="utf-8"))
        return 0
    cfg, out, digest, states = _read_inputs(args)
    problems = cfg.problems()
    for problem in problems.values():  # what would fail after a search, refused first
        _check_before_search(cfg, problem)
    from ..tuning import get_engine, tune, validate

    # the folder is this run's until it ends: a second tune (or simulate) into it is
    # refused naming this one (two runs could both exit 0 with one's files)
    with output_lock(out, "tune"):
        OutputDir(out, "tune")  # its checks (a planted marker link) now, not after the run
        # unreachable scheduler: ValueError, no output
        engine = get_engine(cfg.scheduler, security=_security(args))
        try:
            return _run(args, cfg, problems, engine, out, digest, states, tune, validate)
        finally:
            engine.close()


def _security(args: argparse.Namespace) -> Any:
    """The ``distributed.security.Security`` of ``--tls-ca/--tls-cert/--tls-key``, or None.

    All three name PEM files (``--tls-key`` may be left out when the key is in the
    certificate file); encryption is required, so the client refuses a scheduler
    that does not speak TLS or whose certificate the CA did not sign.
    """
    files = {f"--tls-{k}": getattr(args, f"tls_{k}", None) for k in ("ca", "cert", "key")}
    if all(v is None for v in files.values()):
        return None
    for flag in ("--tls-ca", "--tls-cert"):
        if files[flag] is None:
            raise ValueError(f"{flag} FILE is required with the other TLS options")
    for flag, path in files.items():
        if path is not None and not Path(path).is_file():
            raise ValueError(f"{flag} {path!r}: not a file")
    from distributed.security import Security

    return Security(
        tls_ca_file=files["--tls-ca"],
        tls_client_cert=files["--tls-cert"],
        tls_client_key=files["--tls-key"],
        require_encryption=True,
    )


def _read_inputs(args: argparse.Namespace) -> tuple[TuneConfig, Path, str, dict[str, Any]]:
    """The configuration, the output folder, the configuration's digest, the resume states.

    Everything is checked before any work: the configuration (with the command-line
    overrides), the output folder and, with ``--resume``, that its checkpoint belongs to
    this configuration (its three scenario sets and structures included).
    """
    from ..tuning.config import load_config
    from ..tuning.method_registry import get_method

    if args.config is None or args.out is None:
        raise ValueError("--config TOML and --out DIR are required (or --print-example)")
    if args.out == "":  # Path("") is "." (the outputs went into the current folder)
        raise ValueError("--out must not be empty")
    cfg = load_config(args.config).with_overrides(args.method, args.budget, args.scheduler)
    budgets = cfg.structure_budgets()
    n_train = len(cfg.train)
    if len(budgets) > 1 and min(budgets.values()) < n_train:
        raise ValueError(
            f"budget {cfg.budget} split over {len(budgets)} structures leaves "
            f"{min(budgets.values())} runs to one, below one evaluation on the {n_train} "
            f"training scenarios; give at least {len(budgets) * n_train}"
        )
    out = Path(args.out)
    checkpoint = _check_out(out, args.resume)
    load_key()  # the checkpoint's key exists (or is created) before any work
    digest = cfg.digest()
    states: dict[str, Any] = {}
    if checkpoint is not None:
        if checkpoint.get("config_digest") != digest:
            raise ValueError(
                f"--resume: the configuration (or --method) differs from the one of "
                f"{out / CHECKPOINT} (method {checkpoint.get('method')!r}); start afresh "
                f"in another folder"
            )
        recorded = checkpoint.get("budget")
        if recorded != cfg.budget and get_method(cfg.method).plans_by_budget:
            raise ValueError(
                f"--resume: method {cfg.method!r} plans its search from its budget, and "
                f"{out / CHECKPOINT} was recorded with budget {recorded}, not "
                f"{cfg.budget}: resume with --budget {recorded}, or start afresh in "
                f"another folder"
            )
        states = checkpoint["states"]
    return cfg, out, digest, states


@dataclass(frozen=True)
class _Job:
    """What every step of one ``tune`` run needs: inputs, problems, engine, output folder."""

    args: argparse.Namespace
    cfg: TuneConfig
    problems: dict[str, TuningProblem]
    engine: Engine
    out: Path
    digest: str

    @property
    def checkpoint(self) -> Path:
        """The checkpoint file in ``--out``."""
        return self.out / CHECKPOINT

    @property
    def problem(self) -> TuningProblem:
        """The problem of the configuration's controller (the start design's structure)."""
        return self.problems[self.cfg.controller]


def _run(
    args: argparse.Namespace,
    cfg: TuneConfig,
    problems: dict[str, TuningProblem],
    engine: Engine,
    out: Path,
    digest: str,
    states: dict[str, Any],
    tune: Callable[..., TuningResult],
    validate: Callable[..., ValidationReport],
) -> int:
    """Search each structure, choose on validation, report on test; 130 when interrupted."""
    t0 = time.perf_counter()
    job = _Job(args, cfg, problems, engine, out, digest)
    budgets = cfg.structure_budgets()
    if len(budgets) > 1:
        print(
            f"budget {cfg.budget} runs split in equal shares over {len(budgets)} structures "
            f"(remainder to the first): " + ", ".join(f"{s} {b}" for s, b in budgets.items())
        )
    results = _search(job, states, tune, budgets)
    if results is None:
        return 130
    say = _say(args.no_progress)
    for s, res in results.items():
        say(
            f"{s}: {res.message}; best training objective {res.fun0:.4g} -> {res.fun:.4g} in "
            f"{res.n_simulations} runs ({res.wall_time_s:.1f} s)"
        )
    first = next(iter(problems.values()))
    say(
        "choosing on the validation set"
        if len(first.validation)
        else "choosing on the training set (no validation set)"
    )
    checked = _check(job, results, validate, say)
    if checked is None:
        return 130
    sel, report, frag, prof = checked
    val = report.to_dict()
    val["structures_of_candidates"] = {
        k: (sel.structure if k == "tuned" else cfg.controller) for k in val["candidates"]
    }
    val["selection"] = sel.to_dict()
    val["budget"] = {
        "total": cfg.budget,
        "per_structure": budgets,
        "rule": "equal shares, the remainder to the first structures",
        "n_simulations": {s: r.n_simulations for s, r in results.items()},
    }
    val["fragility"] = frag
    gains, params = _tuned_values(job, sel.x)
    files = _write_outputs(job, results, sel, val, prof, gains, params)
    print(report.table())
    print(sel.message)
    if sel.structure_message:
        print(sel.structure_message)
    print(_fragility_line(frag))
    test = val["sets"]["tuned"]["test"]
    g = " ".join(f"{k}={v:.5g}" for k, v in gains.items())
    chosen = sel.chosen_score
    print(
        f"{sel.structure} ({cfg.method}, {sel.label}): {g}; {sel.set_name} objective "
        f"{sel.start_score['objective']:.4g} (start) -> {chosen['objective']:.4g}; test cost "
        f"{test['aggregate']:.4g}, task completed {test['task_completed_rate']:.0%} "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    for f in files:
        print(f"wrote {f}")
    return 0


def _fragility_line(frag: dict[str, Any] | None) -> str:
    """One line: the worst test drop of the task-completed rate and cost rise per step."""
    if frag is None:
        return "fragility: no gains among the design variables"
    parts = [
        f"{step}: task completed {100 * w['d_task_completed_rate']:+.0f} points "
        f"({w['d_task_completed_rate_at']}), "
        f"cost {w['d_aggregate']:+.3g} ({w['d_aggregate_at']})"
        for step, w in frag["worst"].items()
    ]
    return (
        "fragility on the test set (one gain at a time, both signs; worst of each): "
        + "; ".join(parts)
    )


def _checkpointer(
    job: _Job, bar: Any, structure: str, states: dict[str, Any], replayed: int = 0
) -> Callable[[dict[str, Any]], None]:
    """The tuner's callback: advance the progress bar, write the checkpoint atomically.

    The checkpoint holds the resume state of every structure (``states``, filled in place
    by the tuner); its other fields describe the structure being searched. The first
    ``replayed`` iterations of a resumed search are the checkpoint's own: it is not
    rewritten until the search goes past them (a replay that stopped on a mismatch had
    cut the checkpoint down to the iterations replayed before it).
    """
    cfg = job.cfg

    def callback(info: dict[str, Any]) -> None:
        bar.update(info["n_simulations"] - bar.n)
        bar.set_postfix(evals=info["nfev"], best=f"{info['best_fun']:.4g}", refresh=False)
        if info["iteration"] <= replayed:
            return
        ck = {
            "version": CHECKPOINT_VERSION,
            "config": str(job.args.config),
            "config_digest": job.digest,
            "controller": cfg.controller,
            "structure": structure,
            "method": cfg.method,
            "seed": cfg.seed,
            "budget": cfg.budget,
            "names": list(job.problem.names),
            "iteration": info["iteration"],
            "nfev": info["nfev"],
            "n_simulations": info["n_simulations"],
            "best_fun": info["best_fun"],
            "best_x": info["best_x"],
            "elapsed_s": info["elapsed_s"],
            "states": states,
        }
        text = _json(ck)
        body = json.loads(text)  # the content as --resume reads it back
        body = sign(body, load_key())
        body["checksum"] = _checksum(body)
        atomic_write_text(job.checkpoint, _json(body))

    return callback


@contextlib.contextmanager
def _resume_warnings(checkpoint: Path) -> Iterator[None]:
    """Print each :class:`~cobot_design.tuning.ResumeStateWarning` as one stderr line.

    A recorded value that did not re-simulate to itself (an edited checkpoint) is
    replaced by the true one and said so, naming the checkpoint; other warnings pass on.
    """
    from ..tuning import ResumeStateWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ResumeStateWarning)
        try:
            yield
        finally:
            for w in caught:
                if issubclass(w.category, ResumeStateWarning):
                    line = f"cobot-design tune: warning: {checkpoint}: {w.message}"
                    print(line, file=sys.stderr)
                else:
                    warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _search(
    job: _Job,
    states: dict[str, Any],
    tune: Callable[..., TuningResult],
    budgets: dict[str, int],
) -> dict[str, TuningResult] | None:
    """Run the tuner on each structure's budget share; ``None`` when interrupted."""
    cfg = job.cfg
    results: dict[str, TuningResult] = {}
    for s, problem in job.problems.items():
        state = states.setdefault(s, {})
        recorded = state.get("iterations", [])
        replayed = len(recorded) if isinstance(recorded, list) else 0
        if replayed:
            print(
                f"resuming {s}: {replayed} recorded iterations are replayed without simulating",
                file=sys.stderr,
            )
        bar = _bar(budgets[s], 0, not job.args.no_progress)
        try:
            with _resume_warnings(job.checkpoint):
                results[s] = tune(
                    problem,
                    cfg.method,
                    budget=budgets[s],
                    engine=job.engine,
                    seed=cfg.seed,
                    callback=_checkpointer(job, bar, s, states, replayed),
                    state=state,
                )
        except RuntimeError as exc:  # e.g. the gradient method without a C compiler
            bar.leave = False  # the bar is cleared: the refusal is the one line left
            raise ValueError(f"method {cfg.method!r}: {exc}") from None
        except ValueError as exc:
            bar.leave = False
            if str(exc).startswith(("resume state", "the resume state")):  # name the file
                raise ValueError(f"--resume: {job.checkpoint} ({s!r}): {exc}") from None
            if len(job.problems) > 1:
                raise ValueError(f"structure {s!r} (budget {budgets[s]}): {exc}") from None
            raise
        except KeyboardInterrupt:
            bar.close()
            ck_path = job.checkpoint
            where = ck_path if ck_path.is_file() else "none (no iteration finished)"
            print(
                f"cobot-design tune: interrupted; checkpoint: {where}; continue with --resume",
                file=sys.stderr,
            )
            return None
        finally:
            bar.close()
    return results


def _check(
    job: _Job,
    results: dict[str, TuningResult],
    validate: Callable[..., ValidationReport],
    say: Callable[[str], None],
) -> tuple[Selection, ValidationReport, dict[str, Any] | None, CostProfiles] | None:
    """Choose on validation, then report (test once) and profile; ``None`` if interrupted.

    The choice (:func:`~cobot_design.tuning.selection.select`) sees the training and
    validation sets only; the test set is simulated after it, for the report: the chosen
    design, the start and the reference gains (:func:`validate`), and the chosen design's
    fragility (:func:`~cobot_design.tuning.validation.fragility`).
    """
    from ..tuning.cost_profile import cost_profiles
    from ..tuning.selection import search_candidates, select
    from ..tuning.validation import ValidationReport, fragility

    cfg = job.cfg
    try:
        sel = select(
            job.problems,
            {s: search_candidates(r) for s, r in results.items()},
            start_structure=cfg.controller,
            engine=job.engine,
        )
        say(f"{sel.message}; reporting on the test set")
        ref = reference_candidates(cfg)
        refs = {"start": job.problem.x0.tolist(), **{k: x for k, (x, _) in ref.items()}}
        if sel.structure == cfg.controller:
            report = validate(job.problem, {"tuned": sel.x.tolist(), **refs}, engine=job.engine)
        else:
            tuned = {"tuned": sel.x.tolist()}
            chosen = validate(job.problems[sel.structure], tuned, engine=job.engine)
            rest = validate(job.problem, refs, engine=job.engine)
            report = ValidationReport(
                names=chosen.names,
                candidates={**chosen.candidates, **rest.candidates},
                sets={**chosen.sets, **rest.sets},
                requirements=chosen.requirements,
            )
        report = replace(report, sources=row_sources(job, sel, ref))
        chosen_problem = job.problems[sel.structure]
        has_gains = any(v.kind == "gain" for v in chosen_problem.variables)
        frag = (
            fragility(chosen_problem, sel.x, chosen_problem.held_out, engine=job.engine)
            if has_gains
            else None
        )
        say("cost profiles around the chosen design")
        prof = cost_profiles(chosen_problem, sel.x, n_points=7, engine=job.engine)
    except KeyboardInterrupt:
        print(
            f"cobot-design tune: interrupted after the search; checkpoint: {job.checkpoint}; "
            f"--resume redoes the validation",
            file=sys.stderr,
        )
        return None
    return sel, report, frag, prof


def _tuned_values(job: _Job, x: Any) -> tuple[dict[str, float], dict[str, float]]:
    """The chosen gains by name (the fixed ones included) and robot parameters by name."""
    problem = job.problem
    gains_by_name = dict(zip(problem.names, [float(v) for v in x], strict=True))
    gains = {
        k: v
        for k, v in gains_by_name.items()
        if any(d.name == k and d.kind == "gain" for d in problem.variables)
    }
    gains.update(job.cfg.fixed_gains)
    params = {d.name: gains_by_name[d.name] for d in problem.variables if d.kind == "param"}
    return gains, params


def _write_outputs(
    job: _Job,
    results: dict[str, TuningResult],
    sel: Selection,
    val: dict[str, Any],
    prof: CostProfiles,
    gains: dict[str, float],
    params: dict[str, float],
) -> list[Path]:
    """Write :data:`OUTPUTS` into ``--out`` as one staged set, in that order; their paths.

    ``val`` (:meth:`ValidationReport.to_dict` with the selection and the fragility) gets
    the cost profiles as its ``sensitivity`` entry. The figures are drawn before any file
    is written, so a run that cannot draw them (an empty history) leaves the folder's
    outputs as they were.
    """
    import matplotlib.pyplot as plt

    from ..tuning.convergence import plot_convergence
    from ..tuning.cost_profile import plot_cost_profiles
    from ..tuning.gains_file import save_gains_file

    cfg, out = job.cfg, job.out
    res = results[sel.structure]
    kind = "AD gradient" if prof.gradient_kind == "ad" else "finite differences"
    figures = []
    histories = (
        {res.method: res.history}
        if len(results) == 1
        else {f"{r.method} {s}": r.history for s, r in results.items()}
    )
    try:
        figures.append(
            plot_convergence(histories, title=f"{cfg.controller}: convergence", wall_time=True)
        )
        figures.append(
            plot_cost_profiles(
                prof, title=f"{sel.structure}: objective around the chosen design ({kind})"
            )
        )
    except BaseException:
        for fig in figures:
            plt.close(fig)
        raise
    tuned = val["sets"]["tuned"]
    test = tuned["test"]
    extra: dict[str, Any] = {
        "cost": tuned["train"]["objective"],
        "cost0": val["sets"]["start"]["train"]["objective"],
        "selected": sel.label,
        "selected_on": sel.set_name,
        "start_beaten": sel.start_beaten,
        "selection_message": sel.message,
        "validation_objective": sel.chosen_score["objective"],
        "test_cost": test["aggregate"],
        "test_task_completed_rate": test["task_completed_rate"],
        "held_out_cost": test["aggregate"],  # the test set's old name
        "held_out_task_completed_rate": test["task_completed_rate"],
        "method": res.method,
        "nfev": sum(r.nfev for r in results.values()),
        "n_simulations": sum(r.n_simulations for r in results.values()),
        "config": str(job.args.config),
        "config_digest": job.digest,
        "description": cfg.description,
    }
    figures_by_set = {
        k: {"cost": s["aggregate"], "task_completed_rate": s["task_completed_rate"]}
        for k, s in val["sets"]["tuned"].items()
    }
    problem = job.problems[sel.structure]
    n_links, entries = _gains_file_entries(cfg, problem, gains, params, figures_by_set)
    extra.update(entries)
    if len(results) > 1:
        extra["structures"] = sel.structures
    history = {
        "method": res.method,
        "controller": sel.structure,
        "result": res.to_dict(),
        "structures": {s: r.to_dict() for s, r in results.items()},
        "problem": job.problems[sel.structure].to_dict(),
        "config_digest": job.digest,
    }
    val["sensitivity"] = prof.to_dict()
    # staged: the whole set moves in at the end with SIGINT/SIGTERM held, or the folder
    # keeps its previous outputs (an interrupt, a full disk); OutputDir's module notes
    with OutputDir(out, "tune") as staged:
        stage = staged.stage
        files = [save_gains_file(stage / "gains.json", sel.structure, gains, n_links, **extra)]
        files.append(atomic_write_text(stage / "history.json", _json(history)))
        files.append(atomic_write_text(stage / "validation.json", _json(val)))
        files.append(_save_png(figures[0], stage / "convergence.png"))
        files.append(_save_png(figures[1], stage / "sensitivity.png"))
    return [staged.final(f) for f in files]


def _say(quiet: bool):
    from ._progress import stderr_progress

    say = stderr_progress()
    return (lambda msg: None) if quiet else say
