# %% [markdown]
# # 03: Reproducing the paper's two experiments
#
# Every controller on the circle (Eq. 11, Table 2) and the ellipse (Eq. 12) with the
# `prototype` sensing preset (16384 counts/rev encoders, 30 Hz filtered backward-difference
# velocities, 1 kHz controller, 10 ms motor servo limited to 100 rad/s) and the `leader`
# human (300 N/m, 30 N s/m toward X_d(t)). Gains: retuned for the simulated plant
# (`cobot-design retune`), and the paper's printed gains for the paper's two controllers.
#
# Set `COBOT_FAST=1` for the shortened runs (12 s, no full robustness study) the test
# suite uses; without it, the full runs and the robustness study (about 2 minutes).

# %%
import os

import matplotlib.pyplot as plt

from cobot_design.experiments import reproduce
from cobot_design.experiments.figures import paper_figures
from cobot_design.experiments.reproduce import report_markdown

FAST = os.environ.get("COBOT_FAST") == "1"
rep = reproduce(
    fast=FAST,
    seeds=10,
    robustness=True,
    encoders=(2000,) if FAST else (16384, 4096, 2000),
    progress=print,
)
summary = rep.summary()

# %% [markdown]
# ## Figures of merit

# %%
cols = [
    "status",
    "task_completed",
    "rms_path_error_mm",
    "max_path_error_mm",
    "peak_motor_speed_rad_s",
    "min_abs_det_J",
]
for exp, runs in summary.items():
    print(f"\n{exp} ({rep.t_f[exp]:.0f} s)")
    print(f"{'controller':28s}" + "".join(f"{c[:18]:>20s}" for c in cols))
    for label, e in runs.items():
        print(
            f"{label:28s}"
            + "".join(
                f"{str(e[c]) if isinstance(e[c], (bool, str)) else f'{e[c]:.4g}':>20s}"
                for c in cols
            )
        )

# %% [markdown]
# ## The paper's figures (4-7: circle; 8-11: ellipse), controllers overlaid

# %%
for exp, runs in rep.results.items():
    sources = {s.label: s.gain_source for s in rep.specs[exp]}
    for stem, fig in paper_figures(exp, runs, reach=0.55, gain_sources=sources).items():
        if "all_paths" in stem:
            plt.close(fig)
            continue
        plt.show()

# %% [markdown]
# ## What reproduces
# The checks below are the thresholds for the velocity-ratio controller, and the
# documented findings about the classical controller (see README, "Reproduction").

# %%
c, e = summary["circle"], summary["ellipse"]
assert c["velocity-ratio"]["task_completed"] and c["velocity-ratio"]["rms_path_error_mm"] <= 5
assert e["velocity-ratio"]["task_completed"] and e["velocity-ratio"]["rms_path_error_mm"] <= 10
assert e["velocity-ratio"]["peak_motor_speed_rad_s"] <= 10  # limit: 100 rad/s
assert c["cartesian"]["task_completed"]
# Eqs. 2-3 as printed saturate the motor even on the circle: the paper's "both
# controllers showed very similar behavior" on the circle does not reproduce.
assert c["classical"]["status"] == "saturated"
# J^-1 at the stretched pose: the Cartesian baseline's motor speed peaks there
print(
    "ellipse peak motor speed, cartesian (J^-1):",
    e["cartesian"]["peak_motor_speed_rad_s"],
    "rad/s; velocity-ratio:",
    e["velocity-ratio"]["peak_motor_speed_rad_s"],
    "rad/s",
)

# %% [markdown]
# ## Robustness (encoder resolution x human x noise seeds)

# %%
for row in rep.robustness:
    enc = row["encoder_counts_per_rev"] or "ideal"
    print(
        f"{row['experiment']:8s} {row['controller']:26s} enc={enc!s:6s} "
        f"{row['human']:13s} {row['reference']:5s} task completed "
        f"{row['task_completed_rate']:4.0%} "
        f"RMS median {row['rms_path_error_mm_median']:7.2f} mm"
    )

# %% [markdown]
# ## The full report (Markdown)

# %%
print(report_markdown(rep)[:3000])
