"""The tuning methods against well-kept optimisation libraries, at equal simulation budgets.

Usage: ``python benchmarks/bench_tuning_methods.py [--fast] [--problem circle|paths|example]
[--budgets 300 1000 3000] [--seeds 5] [--first-seed 0] [--methods ...] [--t-f T]
[--scheduler threads:1] [--json FILE] [--table-only]`` (from the repository root, with
``PYTHONPATH=.`` so that the checkout's package is the one imported; ``pip install -e
".[bench]"`` for the libraries).

Each method minimises the training objective of one tuning problem with a budget of
simulated runs. Every run a method simulates goes through a counting engine, so the
table's simulations are counted, not claimed; the design each method returns is scored
again on the full training set (and on the held-out set), outside its budget. All
methods search the unit cube of the design variables
(:func:`cobot_design.tuning.variables.to_unit`) and get the start design as their first
candidate, as the project's methods do:

- the project's ``racing`` (the default), ``cma``, ``coordinate`` (deterministic: one
  seed) and ``gradient`` (``--methods`` to include it: it needs a C compiler and is slow
  per simulation);
- ``ngopt``: nevergrad's NGOpt (``budget // n`` evaluations, one at a time);
- ``ngopt-nomm``: the optimizer NGOpt chooses, with a metamodel wrapper replaced by the
  optimizer it wraps (at 250 evaluations in 4 variables NGOpt wraps ``CmaFmin2`` in a
  quadratic metamodel, which fails inside nevergrad 1.0.12 with numpy 2; where NGOpt
  chooses no metamodel, as at <= 83 evaluations (COBYLA), the two rows are one method);
- ``tpe``: optuna's TPE sampler (``budget // n`` trials);
- ``de``: scipy's ``differential_evolution`` (vectorised, Latin-hypercube start, no
  polishing, tolerances 0; population ``max(2, S // 8d) d`` and as many generations as
  ``S = budget // n`` evaluations allow);
- ``random``: uniform samples of the unit cube.

A library method evaluates every candidate on the whole training set (``n`` runs); it
returns the best candidate it evaluated (not an unevaluated recommendation).

Problems (``--problem``): ``circle``, the circle problem that was the shipped example
(``benchmarks/circle_tune.toml``: 12 training scenarios on the circle, noisy leader and
pusher, three encoders, masses and friction +-10%, CVaR of the worst quarter);
``paths``, a stand-in with two paths: the circle and the ellipse, each with a noisy
leader, a noisy pusher and a biased leader (held out: a slow leader on the path-indexed
reference instead of the noise-free biased one), 4096 counts/rev, two draws of the noise
seed, masses and friction +-10% (12 training, 12 held-out scenarios), the circle
problem's requirements; ``example``, the shipped path-diverse example
(``cobot_design/tuning/example_tune.toml``: generated paths, 36 training scenarios, its
test set as the held-out one, the recommended law).

``--t-f T`` shortens every scenario to ``T`` s; such runs cannot reach the path's end,
so the completion terms of the cost are set to zero (path error, effort and the motor
constraint remain). ``--fast``: ``--t-f 4``, budgets 300, 2 seeds (a quick look, not a
measurement). ``--json FILE`` is written after every run and, when it exists, its runs
are not repeated (an interrupted benchmark continues).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import math
import os
import sys
import time
import tomllib
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from cobot_design._io import atomic_write_text
from cobot_design.tuning import ScenarioSet, ThreadEngine, TuningProblem, get_engine, tune
from cobot_design.tuning.config import EXAMPLE_CONFIG, load_config, parse_config
from cobot_design.tuning.variables import from_unit, to_unit

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine_record  # noqa: E402

PROJECT = ("racing", "cma", "coordinate", "gradient")
LIBRARIES = ("ngopt", "ngopt-nomm", "tpe", "de", "random")
DEFAULT_METHODS = ("racing", "cma", "coordinate", "ngopt", "ngopt-nomm", "tpe", "de", "random")


class CountingEngine:
    """An engine that counts the runs it simulates (gain vectors x scenarios)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.workers = getattr(inner, "workers", 1)
        self.runs = 0

    def map(self, fn: Callable[[Any], Any], items: Any) -> list[Any]:
        self.runs += sum(len(t["gains"]) for t in items)
        return self.inner.map(fn, items)

    def close(self) -> None:  # the benchmark closes the inner engine itself
        pass


# -- problems ---------------------------------------------------------------------------
#: The circle problem (the shipped example before it became path-diverse).
CIRCLE_CONFIG = Path(__file__).with_name("circle_tune.toml")


def _paths_problem() -> TuningProblem:
    """The two-path stand-in (module notes)."""
    data = tomllib.loads(CIRCLE_CONFIG.read_text(encoding="utf-8"))
    noisy = [
        {"human": "noisy-leader", "reference": "time"},
        {"human": "noisy-pusher", "reference": "path"},
    ]
    # the noise-free third operator differs between the sets: a noise-free human on the
    # same path is the same run whatever its seed (the held-out check refuses it)
    third = {
        "train": {"human": "biased-leader", "reference": "time"},
        "held_out": {"human": "slow-leader", "reference": "path"},
    }
    for key, seeds in (("train", [0, 499]), ("held_out", [500, 999])):
        data[key]["base"] = {"path": "circle"}
        data[key]["grid"] = {
            "path": ["circle", "ellipse"],
            "operator": [*noisy, third[key]],
            "resolution": [4096],
        }
        data[key]["ranges"]["seed"] = {"uniform": seeds}
    return parse_config(data, "paths").to_problem()


def make_problem(name: str, t_f: float | None) -> TuningProblem:
    """The benchmark's problem (module notes), its runs shortened to ``t_f`` s if given."""
    if name == "circle":
        problem = load_config(CIRCLE_CONFIG).to_problem()
    elif name == "paths":
        problem = _paths_problem()
    elif name == "example":
        problem = load_config(EXAMPLE_CONFIG).to_problem()
    else:
        raise ValueError(f"--problem must be 'circle', 'paths' or 'example', got {name!r}")
    if t_f is None:
        return problem

    def short(s: ScenarioSet) -> ScenarioSet:
        return ScenarioSet([dataclasses.replace(x, t_f=t_f) for x in s])

    req = dataclasses.replace(problem.requirements, w_uncovered=0.0, w_incomplete=0.0)
    return dataclasses.replace(
        problem, train=short(problem.train), held_out=short(problem.held_out), requirements=req
    )


# -- library methods --------------------------------------------------------------------
class _Budgeted:
    """The objective on the unit cube for a library: full training set, budget, best."""

    def __init__(self, problem: TuningProblem, budget: int, engine: CountingEngine) -> None:
        self.problem = problem
        self.n = len(problem.train)
        self.evals = budget // self.n
        self.engine = engine
        self.nfev = 0
        self.best_fun = math.inf
        self.best_u: np.ndarray | None = None

    @property
    def left(self) -> int:
        return self.evals - self.nfev

    def __call__(self, U: Any) -> np.ndarray:
        U = np.clip(np.array(U, dtype=float, ndmin=2), 0.0, 1.0)
        if U.shape[0] > self.left:
            raise _Spent
        f = self.problem.evaluate(
            from_unit(self.problem.variables, U), engine=self.engine
        ).objective
        self.nfev += U.shape[0]
        j = int(np.argmin(f))
        if f[j] < self.best_fun:
            self.best_fun, self.best_u = float(f[j]), U[j].copy()
        return f


class _Spent(Exception):
    """The budget does not allow the evaluation asked for."""


def _u0(problem: TuningProblem) -> np.ndarray:
    return np.clip(to_unit(problem.variables, problem.x0), 0.0, 1.0)


def _ngopt(obj: _Budgeted, seed: int, metamodel: bool = True) -> None:
    import nevergrad as ng

    # sigma: a quarter of the range (nevergrad warns that its default, 1, is too wide
    # for bounds 1 apart)
    param = ng.p.Array(init=_u0(obj.problem)).set_bounds(0.0, 1.0).set_mutation(sigma=0.25)
    param.random_state = np.random.RandomState(seed)
    opt = ng.optimizers.NGOpt(parametrization=param, budget=obj.evals, num_workers=1)
    if not metamodel:
        # NGOpt's own choice for this budget and dimension, with a metamodel wrapper
        # (which fails inside nevergrad 1.0.12 with numpy 2) replaced by the
        # optimizer it wraps
        cls = opt._select_optimizer_cls()
        inner = getattr(cls, "_config", {}).get("multivariate_optimizer")
        if inner is not None:
            opt = inner(parametrization=param, budget=obj.evals, num_workers=1)
    obj(_u0(obj.problem))  # the start first, as every method
    while obj.left > 0:
        cand = opt.ask()
        opt.tell(cand, float(obj(cand.value)[0]))


def _tpe(obj: _Budgeted, seed: int) -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    names = [f"u{i}" for i in range(len(obj.problem.variables))]
    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=seed))
    study.enqueue_trial(dict(zip(names, _u0(obj.problem).tolist(), strict=True)))

    def f(trial: Any) -> float:
        return float(obj([trial.suggest_float(k, 0.0, 1.0) for k in names])[0])

    study.optimize(f, n_trials=obj.evals)


def _de(obj: _Budgeted, seed: int) -> None:
    from scipy.optimize import differential_evolution

    d = len(obj.problem.variables)
    popsize = max(2, obj.evals // (8 * d))
    maxiter = obj.evals // (popsize * d) - 1
    if maxiter < 0:
        obj(_u0(obj.problem))
        return

    def f(U: np.ndarray) -> np.ndarray:
        return obj(U.T)

    # scipy >= 1.15 takes a Generator as rng; older releases a seed
    rng = {"rng": np.random.default_rng(seed)}
    if "rng" not in inspect.signature(differential_evolution).parameters:
        rng = {"seed": seed}

    try:
        differential_evolution(
            f,
            [(0.0, 1.0)] * d,
            popsize=popsize,
            maxiter=maxiter,
            init="latinhypercube",
            x0=_u0(obj.problem),
            polish=False,
            tol=0.0,
            atol=0.0,
            vectorized=True,
            updating="deferred",
            **rng,
        )
    except _Spent:
        pass


def _random(obj: _Budgeted, seed: int) -> None:
    rng = np.random.default_rng(seed)
    obj(_u0(obj.problem))
    d = len(obj.problem.variables)
    while obj.left > 0:
        obj(rng.random((min(32, obj.left), d)))


def _ngopt_nomm(obj: _Budgeted, seed: int) -> None:
    _ngopt(obj, seed, metamodel=False)


_LIBRARY_RUNNERS = {
    "ngopt": _ngopt,
    "ngopt-nomm": _ngopt_nomm,
    "tpe": _tpe,
    "de": _de,
    "random": _random,
}


def run_one(
    problem: TuningProblem, method: str, budget: int, seed: int, inner: Any
) -> tuple[np.ndarray, int, int]:
    """One method's run: ``(design found, runs simulated (counted), design vectors)``."""
    eng = CountingEngine(inner)
    if method in PROJECT:
        res = tune(problem, method, budget=budget, engine=eng, seed=seed)
        if res.n_simulations != eng.runs:
            raise RuntimeError(f"{method}: claims {res.n_simulations} runs, {eng.runs} counted")
        return res.x, eng.runs, res.nfev
    obj = _Budgeted(problem, budget, eng)
    _LIBRARY_RUNNERS[method](obj, seed)
    assert obj.best_u is not None
    return from_unit(problem.variables, obj.best_u), eng.runs, obj.nfev


# -- the table --------------------------------------------------------------------------
def summary(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per problem, budget and method: the seeds' mean, min, max of the scores."""
    keys = sorted({(r["problem"], r["budget"], r["method"]) for r in runs}, key=str)
    out = []
    for prob, budget, method in keys:
        rs = [
            r for r in runs if (r["problem"], r["budget"], r["method"]) == (prob, budget, method)
        ]
        f = np.array([r["train_objective"] for r in rs])
        h = np.array([r["held_out_objective"] for r in rs])
        out.append(
            {
                "problem": prob,
                "budget": budget,
                "method": method,
                "seeds": len(rs),
                "n_simulations_mean": float(np.mean([r["n_simulations"] for r in rs])),
                "nfev_mean": float(np.mean([r["nfev"] for r in rs])),
                "train_mean": float(f.mean()),
                "train_min": float(f.min()),
                "train_max": float(f.max()),
                "held_out_mean": float(h.mean()),
                "wall_s_mean": float(np.mean([r["wall_s"] for r in rs])),
            }
        )
    return out


def print_table(rows: list[dict[str, Any]]) -> None:
    print(
        "| problem | budget | method | seeds | runs used | candidates | training objective "
        "mean [min, max] | held-out mean | wall s |"
    )
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['problem']} | {r['budget']} | {r['method']} | {r['seeds']} | "
            f"{r['n_simulations_mean']:.0f} | {r['nfev_mean']:.0f} | {r['train_mean']:.3g} "
            f"[{r['train_min']:.3g}, {r['train_max']:.3g}] | {r['held_out_mean']:.3g} | "
            f"{r['wall_s_mean']:.1f} |"
        )
    print()
    for prob in sorted({r["problem"] for r in rows}):
        for budget in sorted({r["budget"] for r in rows if r["problem"] == prob}):
            at = {r["method"]: r for r in rows if (r["problem"], r["budget"]) == (prob, budget)}
            libs = [at[m] for m in LIBRARIES if m in at]
            if "racing" not in at or not libs:
                continue
            best = min(libs, key=lambda r: r["train_mean"])
            ratio = at["racing"]["train_mean"] / best["train_mean"]
            print(
                f"{prob}, {budget} runs: racing {at['racing']['train_mean']:.4g}, best library "
                f"{best['method']} {best['train_mean']:.4g} (racing / best = {ratio:.4f})"
            )


def docs_table(rows: list[dict[str, Any]], failed: list[dict[str, Any]]) -> None:
    """The docs' table: per method, for each budget, mean [min, max] / held-out (seeds)."""
    budgets = sorted({r["budget"] for r in rows} | {f["budget"] for f in failed})
    methods = [m for m in PROJECT + LIBRARIES if any(r["method"] == m for r in rows)]
    print("| method | " + " | ".join(f"{b} runs" for b in budgets) + " |")
    print("|---|" + "---:|" * len(budgets))
    for m in methods:
        cells = []
        for b in budgets:
            at = [r for r in rows if (r["method"], r["budget"]) == (m, b)]
            bad = [f for f in failed if (f["method"], f["budget"]) == (m, b)]
            if at:
                r = at[0]
                cells.append(
                    f"{r['train_mean']:.3g} [{r['train_min']:.3g}, {r['train_max']:.3g}] / "
                    f"{r['held_out_mean']:.3g} ({r['seeds']})"
                )
            elif bad:
                cells.append(f"failed ({len(bad)} seeds)")
            else:
                cells.append("-")
        print(f"| {m} | " + " | ".join(cells) + " |")


def _save(path: str | None, doc: dict[str, Any]) -> None:
    """Write the runs, the failures and the table to ``path`` (if given)."""
    if path:
        doc.update(machine_record("bench_tuning_methods"))
        doc["table"] = summary(doc["runs"])
        atomic_write_text(path, json.dumps(doc, indent=1) + "\n")


def main() -> int:
    """Run the benchmark, print the table, write the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fast", action="store_true", help="a quick look (module notes)")
    ap.add_argument("--problem", default="circle", choices=["circle", "paths", "example"])
    ap.add_argument("--budgets", nargs="+", type=int, default=None)
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default 5)")
    ap.add_argument(
        "--first-seed", type=int, default=0, help="seeds K..K+N-1 (to share seeds out)"
    )
    ap.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS))
    ap.add_argument("--t-f", type=float, default=None, help="shorten every run to T s")
    ap.add_argument("--scheduler", default="threads:1", help="engine spec (get_engine)")
    ap.add_argument("--json", metavar="FILE", help="write the runs and the table as JSON")
    ap.add_argument(
        "--table-only", action="store_true", help="print the tables of --json FILE, run nothing"
    )
    args = ap.parse_args()
    if args.table_only:
        if not args.json or not Path(args.json).is_file():
            ap.error("--table-only needs --json FILE of an earlier run")
        doc = json.loads(Path(args.json).read_text(encoding="utf-8"))
        print_table(summary(doc["runs"]))
        print()
        docs_table(summary(doc["runs"]), doc.get("failed", []))
        return 0
    # the libraries' advice (nevergrad's bounds/sigma, COBYLA's RHOEND) is not the table's
    warnings.filterwarnings("ignore", category=UserWarning)
    warnings.filterwarnings("ignore", module="nevergrad")
    unknown = sorted(set(args.methods) - set(PROJECT) - set(LIBRARIES))
    if unknown:
        ap.error(f"unknown method(s) {unknown}; choose from {list(PROJECT + LIBRARIES)}")
    t_f = args.t_f if args.t_f is not None else (4.0 if args.fast else None)
    budgets = args.budgets or ([300] if args.fast else [300, 1000, 3000])
    n_seeds = args.seeds or (2 if args.fast else 5)
    problem = make_problem(args.problem, t_f)
    label = args.problem + ("" if t_f is None else f" (t_f {t_f:g} s)")
    print(
        f"{label}: {len(problem.train)} training / {len(problem.held_out)} held-out "
        f"scenarios, {len(problem.variables)} variables, budgets {budgets}, {n_seeds} seeds, "
        f"engine {args.scheduler}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}",
        flush=True,
    )
    doc: dict[str, Any] = {"runs": []}
    if args.json and Path(args.json).is_file():
        doc = json.loads(Path(args.json).read_text(encoding="utf-8"))
    done = {
        (r["problem"], r["method"], r["budget"], r["seed"])
        for r in doc["runs"] + doc.get("failed", [])
    }
    inner = get_engine(args.scheduler) if args.scheduler != "threads:1" else ThreadEngine(1)
    try:
        start = problem.evaluate(problem.x0, engine=inner).objective[0]
        print(f"start: training objective {start:.4g}", flush=True)
        # seed-major: a benchmark stopped early has every method at the seeds it did
        todo = [
            (budget, seed, method)
            for budget in budgets
            for seed in range(args.first_seed, args.first_seed + n_seeds)
            for method in args.methods
            if (label, method, budget, seed) not in done
            and not (method == "coordinate" and seed > 0)  # deterministic: one seed
        ]
        skip: set[tuple[int, str]] = set()
        for budget, seed, method in todo:
            if (budget, method) in skip:
                continue
            t0 = time.perf_counter()
            try:
                x, n_sims, nfev = run_one(problem, method, budget, seed, inner)
            except (RuntimeError, ValueError) as exc:
                # the gradient method without a compiler, a budget below one
                # coordinate round
                print(f"{method} budget {budget}: not run ({exc})", flush=True)
                skip.add((budget, method))
                continue
            except Exception as exc:  # a library's own failure: recorded, not scored
                if method in PROJECT:
                    raise
                msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
                print(f"{method:>10} budget {budget:>5} seed {seed}: failed ({msg})", flush=True)
                fail = {"problem": label, "method": method, "budget": budget, "seed": seed}
                doc.setdefault("failed", []).append({**fail, "error": msg})
                _save(args.json, doc)  # a failure after the last success is kept too
                continue
            wall = time.perf_counter() - t0
            if n_sims > budget:
                raise RuntimeError(f"{method} used {n_sims} runs of {budget}")
            train = problem.evaluate(x, engine=inner).objective[0]
            held = problem.evaluate(x, problem.held_out, engine=inner).objective[0]
            run = {
                "problem": label,
                "method": method,
                "budget": budget,
                "seed": seed,
                "n_simulations": n_sims,
                "nfev": nfev,
                "train_objective": float(train),
                "held_out_objective": float(held),
                "wall_s": wall,
                "x": np.asarray(x).tolist(),
            }
            doc["runs"].append(run)
            print(
                f"{method:>10} budget {budget:>5} seed {seed}: {n_sims:>5} runs, "
                f"{nfev:>4} candidates, training {train:.4g}, held-out {held:.4g}, "
                f"{wall:.1f} s",
                flush=True,
            )
            _save(args.json, doc)
    finally:
        inner.close()
    print()
    print_table(summary(doc["runs"]))
    print()
    docs_table(summary(doc["runs"]), doc.get("failed", []))
    for f in doc.get("failed", []):
        print(
            f"failed: {f['problem']} {f['method']} budget {f['budget']} seed {f['seed']}: "
            f"{f['error']}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
