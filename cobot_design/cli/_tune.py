"""``cobot-design tune``: robust tuning of a controller from a TOML configuration.

The run writes, into ``--out`` and atomically each: ``checkpoint.json`` after every
iteration (the resume state of :func:`~cobot_design.tuning.tune` with a digest of the
configuration), then ``gains.json`` (a gains file for ``--gains-file``),
``history.json``, ``validation.json`` (training and held-out, per scenario and
aggregated, for the tuned, start, paper and shipped retuned gains), ``convergence.png``
and ``sensitivity.png``. Ctrl-C leaves the last checkpoint and exits with 130;
``--resume`` continues from it (refused if the configuration changed).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._io import atomic_write, atomic_write_text

if TYPE_CHECKING:  # the tuning package is imported by the command only, when it runs
    from ..tuning import Engine, TuningProblem, TuningResult
    from ..tuning.config import TuneConfig
    from ..tuning.cost_profile import CostProfiles
    from ..tuning.validation import ValidationReport

#: Files a finished run leaves in ``--out``.
OUTPUTS = ("gains.json", "history.json", "validation.json", "convergence.png", "sensitivity.png")
CHECKPOINT = "checkpoint.json"


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``tune`` command to ``sub``."""
    p = sub.add_parser(
        "tune",
        help="robust tuning of controller gains over training scenarios, validated on "
        "held-out ones",
        description=(
            "Tune a controller's design variables (gains, robot parameters) against "
            "requirements on simulated runs over a training scenario set, validate on a "
            "held-out set, and write gains.json, history.json, validation.json, "
            "convergence.png and sensitivity.png into --out. The TOML configuration "
            "names the controller, variables and bounds, scenario sets and requirements; "
            "--print-example prints the shipped example for the paper's robot."
        ),
    )
    p.add_argument("--config", default=None, metavar="TOML", help="tuning configuration")
    p.add_argument("--out", default=None, metavar="DIR", help="output folder")
    p.add_argument(
        "--method",
        default=None,
        choices=["racing", "gradient", "cma", "coordinate"],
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
        help="threads, threads:N, local:N (Dask LocalCluster of N processes) or "
        "tcp://host:port (default: the config's)",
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
        try:
            data = json.loads(ck.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"--resume: cannot read checkpoint {ck}: {exc}") from None
        if not isinstance(data, dict) or not isinstance(data.get("state"), dict):
            raise ValueError(f"--resume: {ck} is not a tune checkpoint")
        return data
    found = [f for f in (CHECKPOINT, *OUTPUTS) if (out / f).exists()]
    if found:
        raise ValueError(
            f"--out {out} already holds a tuning run ({', '.join(found)}); "
            f"use --resume to continue it or choose another folder"
        )
    return None


def _reference_candidates(cfg: Any) -> dict[str, list[float]]:
    """The paper's and the shipped retuned gains as design vectors, where they exist."""
    from ..control import PAPER_GAINS_CLASSICAL, PAPER_GAINS_VELOCITY_RATIO
    from ..control.registry import get_controller
    from ..experiments.gains import RETUNED_GAINS

    names = get_controller(cfg.controller).gain_names
    paths = sorted({s.path for s in (*cfg.train, *cfg.held_out)} & {"circle", "ellipse"})
    paper_table = None
    if cfg.controller.startswith("velocity-ratio"):  # Eq. 10 and its variants
        paper_table = PAPER_GAINS_VELOCITY_RATIO
    elif cfg.controller == "classical":
        paper_table = PAPER_GAINS_CLASSICAL
    out: dict[str, list[float]] = {}
    for source in ("paper", "retuned"):
        for exp in paths:
            vec: Iterable[float] | None
            if source == "retuned":
                vec = RETUNED_GAINS.get(exp, {}).get(cfg.controller)
            else:
                vec = None if paper_table is None else paper_table.get(exp)
            if vec is None:
                continue
            by_name = dict(zip(names, [float(v) for v in vec], strict=True))
            x = [by_name[v.name] if v.kind == "gain" else v.start for v in cfg.variables]
            out[f"{source}:{exp}" if len(paths) > 1 else source] = x
    return out


def _bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(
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
    cfg, out, digest, state = _read_inputs(args)
    problem = cfg.to_problem()
    from ..tuning import get_engine, tune, validate

    engine = get_engine(cfg.scheduler)  # an unreachable scheduler: ValueError, nothing written
    try:
        return _run(args, cfg, problem, engine, out, digest, state, tune, validate)
    finally:
        engine.close()


def _read_inputs(args: argparse.Namespace) -> tuple[TuneConfig, Path, str, dict[str, Any]]:
    """The configuration, the output folder, the configuration's digest, the resume state.

    Everything is checked before any work: the configuration (with the command-line
    overrides), the output folder and, with ``--resume``, that its checkpoint belongs to
    this configuration.
    """
    from ..tuning.config import load_config

    if args.config is None or args.out is None:
        raise ValueError("--config TOML and --out DIR are required (or --print-example)")
    cfg = load_config(args.config).with_overrides(args.method, args.budget, args.scheduler)
    out = Path(args.out)
    checkpoint = _check_out(out, args.resume)
    digest = cfg.digest()
    state: dict[str, Any] = {}
    if checkpoint is not None:
        if checkpoint.get("config_digest") != digest:
            raise ValueError(
                f"--resume: the configuration (or --method) differs from the one of "
                f"{out / CHECKPOINT} (method {checkpoint.get('method')!r}); start afresh "
                f"in another folder"
            )
        state = checkpoint["state"]
    return cfg, out, digest, state


@dataclass(frozen=True)
class _Job:
    """What every step of one ``tune`` run needs: inputs, problem, engine, output folder."""

    args: argparse.Namespace
    cfg: TuneConfig
    problem: TuningProblem
    engine: Engine
    out: Path
    digest: str

    @property
    def checkpoint(self) -> Path:
        """The checkpoint file in ``--out``."""
        return self.out / CHECKPOINT


def _run(
    args: argparse.Namespace,
    cfg: TuneConfig,
    problem: TuningProblem,
    engine: Engine,
    out: Path,
    digest: str,
    state: dict[str, Any],
    tune: Callable[..., TuningResult],
    validate: Callable[..., ValidationReport],
) -> int:
    """Search, validate, write the outputs; 130 when interrupted (module notes)."""
    t0 = time.perf_counter()
    job = _Job(args, cfg, problem, engine, out, digest)
    res = _search(job, state, tune)
    if res is None:
        return 130
    say = _say(args.no_progress)
    say(
        f"{res.message}; best objective {res.fun0:.4g} -> {res.fun:.4g} in "
        f"{res.n_simulations} runs ({res.wall_time_s:.1f} s); validating"
    )
    checked = _check(job, res, validate, say)
    if checked is None:
        return 130
    report, prof = checked
    val = report.to_dict()
    held = val["sets"]["tuned"]["held_out"]
    gains, params = _tuned_values(job, res)
    files = _write_outputs(job, res, val, prof, gains, params)
    print(report.table())
    g = " ".join(f"{k}={v:.5g}" for k, v in gains.items())
    print(
        f"{cfg.controller} ({res.method}): {g}; training objective {res.fun0:.4g} -> "
        f"{res.fun:.4g}; held-out cost {held['aggregate']:.4g}, task completed "
        f"{held['completion_rate']:.0%} ({time.perf_counter() - t0:.1f} s)"
    )
    for f in files:
        print(f"wrote {f}")
    return 0


def _checkpointer(job: _Job, bar: Any) -> Callable[[dict[str, Any]], None]:
    """The tuner's callback: advance the progress bar, write the checkpoint atomically."""
    cfg = job.cfg

    def callback(info: dict[str, Any]) -> None:
        bar.update(info["n_simulations"] - bar.n)
        bar.set_postfix(evals=info["nfev"], best=f"{info['best_fun']:.4g}", refresh=False)
        ck = {
            "version": 1,
            "config": str(job.args.config),
            "config_digest": job.digest,
            "controller": cfg.controller,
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
            "state": info["state"],
        }
        atomic_write_text(job.checkpoint, _json(ck))

    return callback


def _search(
    job: _Job, state: dict[str, Any], tune: Callable[..., TuningResult]
) -> TuningResult | None:
    """Run the tuner with a progress bar and checkpoints; ``None`` when interrupted."""
    cfg = job.cfg
    replayed = len(state.get("iterations", []))
    if replayed:
        print(
            f"resuming: {replayed} recorded iterations are replayed without simulating",
            file=sys.stderr,
        )
    bar = _bar(cfg.budget, 0, not job.args.no_progress)
    try:
        return tune(
            job.problem,
            cfg.method,
            budget=cfg.budget,
            engine=job.engine,
            seed=cfg.seed,
            callback=_checkpointer(job, bar),
            state=state,
        )
    except RuntimeError as exc:  # e.g. the gradient method without a C compiler
        raise ValueError(f"method {cfg.method!r}: {exc}") from None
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


def _check(
    job: _Job,
    res: TuningResult,
    validate: Callable[..., ValidationReport],
    say: Callable[[str], None],
) -> tuple[ValidationReport, CostProfiles] | None:
    """Validate the tuned and reference designs, profile the cost; ``None`` if interrupted."""
    from ..tuning.cost_profile import cost_profiles

    try:
        candidates = {
            "tuned": res.x.tolist(),
            "start": res.x0.tolist(),
            **_reference_candidates(job.cfg),
        }
        report = validate(job.problem, candidates, engine=job.engine)
        say("validation done; cost profiles around the tuned design")
        prof = cost_profiles(job.problem, res.x, n_points=7, engine=job.engine)
    except KeyboardInterrupt:
        print(
            f"cobot-design tune: interrupted after the search; checkpoint: {job.checkpoint}; "
            f"--resume redoes the validation",
            file=sys.stderr,
        )
        return None
    return report, prof


def _tuned_values(job: _Job, res: TuningResult) -> tuple[dict[str, float], dict[str, float]]:
    """The tuned gains by name (the fixed ones included) and robot parameters by name."""
    problem = job.problem
    gains_by_name = dict(zip(problem.names, res.x.tolist(), strict=True))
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
    res: TuningResult,
    val: dict[str, Any],
    prof: CostProfiles,
    gains: dict[str, float],
    params: dict[str, float],
) -> list[Path]:
    """Write :data:`OUTPUTS` into ``--out``, atomically each, in that order; their paths.

    ``val`` (:meth:`ValidationReport.to_dict`) gets the cost profiles as its
    ``sensitivity`` entry. The figures are drawn before any file is written, so a run
    that cannot draw them (an empty history) leaves the folder's outputs as they were.
    """
    import matplotlib.pyplot as plt

    from ..tuning.convergence import plot_convergence
    from ..tuning.cost_profile import plot_cost_profiles
    from ..tuning.gains_file import save_gains_file

    cfg, out = job.cfg, job.out
    kind = "AD gradient" if prof.gradient_kind == "ad" else "finite differences"
    figures = []
    try:
        figures.append(
            plot_convergence(
                {res.method: res.history}, title=f"{cfg.controller}: convergence", wall_time=True
            )
        )
        figures.append(
            plot_cost_profiles(
                prof, title=f"{cfg.controller}: objective around the tuned design ({kind})"
            )
        )
    except BaseException:
        for fig in figures:
            plt.close(fig)
        raise
    held = val["sets"]["tuned"]["held_out"]
    extra: dict[str, Any] = {
        "cost": res.fun,
        "cost0": res.fun0,
        "held_out_cost": held["aggregate"],
        "held_out_completion_rate": held["completion_rate"],
        "method": res.method,
        "nfev": res.nfev,
        "n_simulations": res.n_simulations,
        "config": str(job.args.config),
        "config_digest": job.digest,
        "description": cfg.description,
    }
    if params:
        extra["params"] = params
    files = [save_gains_file(out / "gains.json", cfg.controller, gains, **extra)]
    history = {
        "method": res.method,
        "controller": cfg.controller,
        "result": res.to_dict(),
        "problem": job.problem.to_dict(),
        "config_digest": job.digest,
    }
    files.append(atomic_write_text(out / "history.json", _json(history)))
    val["sensitivity"] = prof.to_dict()
    files.append(atomic_write_text(out / "validation.json", _json(val)))
    files.append(_save_png(figures[0], out / "convergence.png"))
    files.append(_save_png(figures[1], out / "sensitivity.png"))
    return files


def _say(quiet: bool):
    from ._progress import stderr_progress

    say = stderr_progress()
    return (lambda msg: None) if quiet else say
