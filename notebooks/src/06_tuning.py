# %% [markdown]
# # 06: Robust tuning of the controller gains
#
# The toolbox's design step: choose a controller's gains by optimisation over simulated
# runs of the paper's robot, on a *set* of scenarios rather than one run, and judge the
# result on scenarios it was not tuned on.
#
# - **Scenarios** (`cobot_design.tuning.Scenario`, `ScenarioSet`): the circle (Eq. 11)
#   and the ellipse (Eq. 12), driven by a leader (pulls toward the time-indexed reference)
#   and a pusher (its own pace, path-indexed reference), both with noisy force; encoders
#   of 16384, 4096 and 2000 counts/rev; masses `m1`, `m2` and joint friction `b1`, `b2`
#   within +-10% of Table 1; noise seeds 0-499 for training and 500-999 held out.
# - **Requirements** (`Requirements`): per run, RMS and max path error, progress, task
#   completion, motor effort, and the peak motor speed as a constraint; aggregated over
#   the scenarios by CVaR (the mean of the worst quarter).
# - **Methods** (`tune`): CMA-ES and the coordinate search on the same budget of
#   simulations.
#
# Set `COBOT_FAST=1` (the test suite does) for 2 s runs on two scenarios per set and a
# tiny budget: the numbers are then meaningless, only the code path is exercised. The
# full notebook takes several minutes on a 2-core machine.

# %%
import os
import time

import matplotlib.pyplot as plt

from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO
from cobot_design.experiments import RETUNED_GAINS
from cobot_design.experiments.gains import GAIN_BOUNDS
from cobot_design.tuning import (
    Requirements,
    Scenario,
    ScenarioSet,
    TuningProblem,
    gain_variables,
    get_engine,
    tune,
    validate,
)
from cobot_design.tuning.convergence import plot_convergence

FAST = os.environ.get("COBOT_FAST") == "1"
PATHS = ["circle"] if FAST else ["circle", "ellipse"]
T_F = 2.0 if FAST else None  # None: the path's full duration (x 1.25 for the pusher)
RESOLUTIONS = [16384, 2000] if FAST else [16384, 4096, 2000]
OPERATORS = [
    {"human": "noisy-leader", "reference": "time"},
    {"human": "noisy-pusher", "reference": "path"},
]
ROBOT = {"m1": ("rel", 0.1), "m2": ("rel", 0.1), "b1": ("rel", 0.1), "b2": ("rel", 0.1)}


def scenario_set(name, seeds, n, draw_seed):
    """The grid path x encoder x operator, and n random draws around each point."""
    grid = ScenarioSet.grid(
        Scenario(name, "circle", t_f=T_F), path=PATHS, resolution=RESOLUTIONS, operator=OPERATORS
    )
    if FAST:
        grid = grid[:2]  # the leader and the pusher, 16384 counts/rev
    out = ScenarioSet()
    for k, point in enumerate(grid):
        out = out + ScenarioSet.sample(point, {"seed": seeds, **ROBOT}, n, draw_seed + k)
    return out


train = scenario_set("train", (0, 499), 1 if FAST else 2, draw_seed=1)
held_out = scenario_set("held", (500, 999), 1, draw_seed=2)
print(
    f"{len(train)} training and {len(held_out)} held-out scenarios; shared noise seeds: "
    f"{sorted(train.seeds & held_out.seeds)}"
)
for s in train[:3]:
    print(s.name, s.seed, {k: round(v, 4) for k, v in s.params.items()})
assert not train.seeds & held_out.seeds

# %% [markdown]
# ## The problem and two methods on the same budget
#
# Design variables: the four gains of Eq. 10, `K1 = diag(K11, K12)` (1/s) and
# `K2 = diag(K21, K22)`, log-scaled within the bounds of the shipped retune, starting
# from the paper's circle gains (Sect. 3.1.1). The budget counts simulated runs.

# %%
requirements = Requirements(aggregate="cvar", cvar_alpha=0.25)
# design vectors per method: CMA-ES (population 8) 1 + 8 generations, the coordinate
# search 1 + 2 rounds of 4 gains x 8 values (one round in fast mode)
PER_SCENARIO = 33 if FAST else 65
BUDGET = PER_SCENARIO * len(train)
engine = get_engine("threads")


def problem_for(controller, start):
    variables = gain_variables(
        {
            "velocity-ratio": ("K11", "K12", "K21", "K22"),
            "velocity-ratio-no-omega": ("K11", "K12", "K21", "K22"),
            "cartesian": ("k_R",),
        }[controller],
        start,
        GAIN_BOUNDS[controller],
    )
    return TuningProblem(controller, variables, train, held_out, requirements)


vr = problem_for("velocity-ratio", PAPER_GAINS_VELOCITY_RATIO["circle"])
results = {}
for method in ("cma", "coordinate"):
    t0 = time.perf_counter()
    results[method] = tune(vr, method, budget=BUDGET, engine=engine, seed=0)
    r = results[method]
    print(
        f"{method:10s} {r.n_simulations:5d} runs, {time.perf_counter() - t0:6.1f} s: "
        f"objective {r.fun0:.4g} -> {r.fun:.4g}; "
        + " ".join(f"{k}={v:.4g}" for k, v in zip(r.names, r.x, strict=True))
    )

# %% [markdown]
# ## Convergence
# Best training objective against the number of simulated runs and the wall time.

# %%
fig = plot_convergence(
    {m: r.history for m, r in results.items()},
    title="velocity-ratio, robust training set",
    wall_time=True,
)
plt.show()

# %% [markdown]
# ## Held-out validation
#
# The tuned gains against the paper's gains and the gains shipped with the toolbox
# (`retuned_gains.json`: tuned in-sample on one leader run per path), on the same
# held-out runs. Where the set holds both paths, the paper's and the retuned gains of
# each path are candidates (`paper:circle`, `paper:ellipse`, ...).


# %%
def references(controller):
    out = {}
    for exp in PATHS:
        tag = f":{exp}" if len(PATHS) > 1 else ""
        if controller.startswith("velocity-ratio"):
            out[f"paper{tag}"] = list(PAPER_GAINS_VELOCITY_RATIO[exp])
        out[f"retuned{tag}"] = list(RETUNED_GAINS[exp][controller])
    return out


report = validate(
    vr,
    {f"tuned ({m})": r.x for m, r in results.items()} | references("velocity-ratio"),
    engine=engine,
)
print(report.table())


# %%
def plot_held_out(report, title):
    labels = list(report.sets)
    costs = [[row["cost"] for row in report.sets[k]["test"]["scenarios"]] for k in labels]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4), layout="constrained")
    ax1.boxplot(costs, showmeans=True)
    ax1.set_xticks(range(1, len(labels) + 1), labels, rotation=20)
    ax1.set_yscale("log")
    ax1.set_ylabel("held-out run cost (mm-equivalent)")
    ax1.set_title(title)
    rate = [report.sets[k]["test"]["task_completed_rate"] for k in labels]
    agg = [report.sets[k]["test"]["aggregate"] for k in labels]
    ax2.bar(labels, rate)
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("held-out task completion")
    ax2.tick_params(axis="x", rotation=20)
    for i, a in enumerate(agg):
        ax2.text(i, 0.02, f"CVaR {a:.3g}", ha="center", color="w")
    return fig


plot_held_out(report, "velocity-ratio")
plt.show()

# %% [markdown]
# ## The law without Omega and the Cartesian baseline
#
# The same training set, requirements, method (CMA-ES) and budget per design vector for
# `velocity-ratio-no-omega` (Omega = I, four gains) and the Cartesian baseline
# (`cartesian`, one gain `k_R`), each validated against its own retuned gains.

# %%
others = {}
for controller, start in (
    ("velocity-ratio-no-omega", PAPER_GAINS_VELOCITY_RATIO["circle"]),
    ("cartesian", [20.0]),
):
    prob = problem_for(controller, start)
    t0 = time.perf_counter()
    res = tune(prob, "cma", budget=BUDGET, engine=engine, seed=0)
    rep = validate(prob, {"tuned (cma)": res.x} | references(controller), engine=engine)
    others[controller] = (res, rep)
    print(
        f"\n{controller}: {res.n_simulations} runs, {time.perf_counter() - t0:.1f} s, "
        + " ".join(f"{k}={v:.4g}" for k, v in zip(res.names, res.x, strict=True))
    )
    print(rep.table())
    plot_held_out(rep, controller)
    plt.show()

# %% [markdown]
# ## Summary: held-out cost and completion per law

# %%
rows = [("velocity-ratio", k, v["test"]) for k, v in report.sets.items()]
for controller, (_, rep) in others.items():
    rows += [(controller, k, v["test"]) for k, v in rep.sets.items()]
print(f"{'law':26s} {'gains':20s} {'held-out CVaR':>14s} {'mean':>9s} {'completed':>10s}")
for law, label, s in rows:
    print(
        f"{law:26s} {label:20s} {s['aggregate']:14.4g} {s['mean_cost']:9.4g} "
        f"{s['task_completed_rate']:10.0%}"
    )
best = min(rows, key=lambda r: r[2]["aggregate"])
print(
    f"\nlowest held-out CVaR: {best[0]} with {best[1]} gains "
    f"({best[2]['aggregate']:.4g}, {best[2]['task_completed_rate']:.0%} completed)"
)
engine.close()
