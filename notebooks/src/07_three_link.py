# %% [markdown]
# # 07: A three-link cobot through the whole pipeline
#
# The paper's cobot has two links and one differential gear: at a given motor speed it is
# a one-degree-of-freedom mechanism that the human pushes along. A three-link arm with a
# differential gear between each pair of neighbouring joints has **two gears, two
# motors** and three joints: still one free direction in joint space (steered by the two
# motor speeds), and one degree of **redundancy** in the posture that reaches a point.
#
# **The robot** (`cobot_design.params.example_chain(3)`): built like the paper's arm so
# the two are comparable:
#
# - the same reach, L1 + L2 + L3 = 0.55 m = the paper's L1 + L2, so the paper's ellipse
#   (Eq. 12) lies in its workspace unscaled and its rightmost point (0.55, 0) m
#   **stretches** the arm, as it stretches the paper's (the stretched pose is singular:
#   det J J^T = 0);
# - link lengths shrinking outwards by the paper's ratio L2 / L1 = 0.23 / 0.32:
#   0.246, 0.177, 0.127 m;
# - 2 kg per metre of link, centre of mass at mid-link, inertia 0.2 m L^2 (Table 1's
#   values per metre), the paper's gear (r_r = 30.5 mm, r_s = 7.5 mm) in both gears.
#
# **The steps**: the joint reference with an explicit redundancy resolution
# (`cobot_design.paths.ik_chain`), manipulability along the path, simulation of the
# two-link and three-link cobots with the same loop, a small tuning of the three-link
# velocity-ratio gains, and C export of its controller.
#
# Set `COBOT_FAST=1` (the test suite does) for a tiny tuning budget: the tuned numbers
# are then not meaningful.

# %%
import os
import tempfile

import matplotlib.pyplot as plt
import numpy as np

import cobot_design as cd
from cobot_design.analysis import path_profile
from cobot_design.control.registry import get_controller
from cobot_design.deploy import export_controller_c
from cobot_design.experiments import RETUNED_GAINS
from cobot_design.experiments.gains import GAIN_BOUNDS
from cobot_design.params import CobotParams, example_chain
from cobot_design.paths import get_experiment
from cobot_design.paths.curves import from_experiment
from cobot_design.paths.ik_chain import chain_joint_path
from cobot_design.simulation import simulate_batch
from cobot_design.tuning.search import coordinate_search

FAST = os.environ.get("COBOT_FAST") == "1"
p2, p3 = CobotParams(), example_chain(3)
print([round(link.length, 4) for link in p3.links], "m; reach", sum(lk.length for lk in p3.links))

# %% [markdown]
# ## Joint references: the redundancy resolved along the whole path
#
# `chain_joint_path` solves one small optimisation over 201 nodes of the path
# (IPOPT): the path is reached exactly at every node, the posture changes smoothly, and
# the redundancy is resolved either toward a **nominal posture** (the start shape) or
# toward the **highest manipulability**. Between nodes the posture is a spline projected
# back onto the path, so forward kinematics reproduces the path to round-off.

# %%
ellipse = from_experiment("ellipse")
refs = {
    red: chain_joint_path(ellipse, p3, redundancy=red) for red in ("nominal", "manipulability")
}
s = np.linspace(ellipse.s0, ellipse.s1, 2001)
model3 = cd.numeric_model(p3)
for red, jp in refs.items():
    q = jp.q(s)
    err = max(
        np.linalg.norm(model3.forward_kinematics(qk) - xk)
        for qk, xk in zip(q[::50], ellipse.P(s[::50]), strict=True)
    )
    print(f"{red:15s} FK error {err:.1e} m; stretched at s = {jp.boundary_s}")

fig, axs = plt.subplots(1, 3, figsize=(14, 4), layout="constrained")
for ax, (red, jp) in zip(axs[:2], refs.items(), strict=True):
    for sk in np.linspace(ellipse.s0, ellipse.s1, 9):
        phi = np.cumsum(jp.q(sk))
        L = np.array([lk.length for lk in p3.links])
        pts = np.vstack([[0, 0], np.cumsum(L[:, None] * np.c_[np.cos(phi), np.sin(phi)], 0)])
        ax.plot(pts[:, 0], pts[:, 1], "-o", ms=3, lw=1)
    ax.plot(*ellipse.P(s).T, "k--", lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"posture along the ellipse: {red}")
for red, jp in refs.items():
    axs[2].plot(s, jp.q(s), label=[f"{red} q{i}" for i in (1, 2, 3)])
axs[2].set_xlabel("t (s)")
axs[2].set_ylabel("q_d (rad)")
axs[2].legend(fontsize=7)
plt.show()

# %% [markdown]
# ## Manipulability along the path: two links against three
#
# The Yoshikawa measure w = sqrt(det J J^T) (m^2; |det J| for two links) along the
# ellipse. Both arms are stretched at t = 10 s (w = 0 there); everywhere else the third
# link raises w. On this path the two resolutions give nearly the same w (the start
# shape is already close to the best one), but they pass the stretched pose differently
# (figure above): the manipulability resolution flips the bend (q_2, q_3 change sign with
# a non-zero slope: a smooth reference), the nominal one comes back bent the same way (a
# kink in q_d at t = 10 s), like N = 2's `through_boundary="flip"` and `"keep"`.

# %%
exp = get_experiment("ellipse")
profiles = {
    "2-link": path_profile(exp, p2, n_points=401),
    "3-link nominal": path_profile(exp, p3, n_points=401),
    "3-link manipulability": path_profile(exp, p3, n_points=401, redundancy="manipulability"),
}
fig, ax = plt.subplots(figsize=(7, 3.5), layout="constrained")
for name, prof in profiles.items():
    w = prof.values["yoshikawa"]
    ax.plot(prof.t, w, label=name)
    print(
        f"{name:22s} mean w {w.mean():.4f} m^2, min away from t = 10 s "
        f"{np.min(w[np.abs(prof.t - 10) > 1]):.4f} m^2"
    )
ax.set_xlabel("t (s)")
ax.set_ylabel("w (m^2)")
ax.legend()
plt.show()

# %% [markdown]
# ## Tuning the three-link velocity-ratio gains
#
# The velocity-ratio law (Eq. 10) has one K1 and one K2 per joint: six gains for three
# links. A coordinate search (`cobot_design.tuning.search.coordinate_search`, the
# search ranges of the two-link gains) minimises the RMS path error of the leader on the
# ellipse, plus 100 for a run that does not complete the task.


# %%
def cost(X):
    runs = simulate_batch("ellipse", "velocity-ratio", "leader", gains=list(X), params=p3)
    return np.array(
        [
            np.inf
            if r.status == "diverged"
            else r.metrics["rms_path_error_mm"] + (0 if r.task_completed() else 100)
            for r in runs
        ]
    )


vr3 = get_controller("velocity-ratio", n_links=3)
lo_hi = GAIN_BOUNDS["velocity-ratio"]
search = coordinate_search(
    cost,
    vr3.gains,
    [lo_hi[0]] * 3 + [lo_hi[2]] * 3,
    names=vr3.gain_names,
    n_rounds=1 if FAST else 2,
    n_grid=3 if FAST else 5,
)
gains3 = search.x
print(
    f"{search.nfev} runs: cost {search.fun0:.3f} -> {search.fun:.3f};",
    dict(zip(vr3.gain_names, gains3.round(4), strict=True)),
)

# %% [markdown]
# ## The two cobots on the paper's ellipse
#
# The same sampled-data loop (1 kHz controller, zero-order hold, a servo per motor, the
# leader human) for both robots; the two-link velocity-ratio controller uses the
# toolbox's retuned ellipse gains.

# %%
cases = [
    ("2-link", p2, "velocity-ratio", RETUNED_GAINS["ellipse"]["velocity-ratio"]),
    ("3-link", p3, "velocity-ratio", gains3),
    ("2-link", p2, "cartesian", None),
    ("3-link", p3, "cartesian", None),
    ("2-link", p2, "cartesian-dls", None),
    ("3-link", p3, "cartesian-dls", None),
]
results = {}
for robot, params, ctrl, gains in cases:
    r = cd.simulate("ellipse", ctrl, "leader", params=params, gains=gains)
    results[robot, ctrl] = r
    m = r.metrics
    print(
        f"{robot} {ctrl:15s} {r.status:10s} RMS error {m['rms_path_error_mm']:7.3f} mm, "
        f"max {m['max_path_error_mm']:7.3f} mm, progress {m['progress']:.3f}, peak motor "
        f"{m['peak_motor_speed_rad_s']:.2f} rad/s, gear residual "
        f"{m['max_gear_residual']:.1e}"
    )

fig, axs = plt.subplots(1, 2, figsize=(12, 4), layout="constrained")
for (robot, ctrl), r in results.items():
    if ctrl == "velocity-ratio":
        axs[0].plot(r.X[:, 0], r.X[:, 1], label=robot)
        axs[1].plot(r.t, r.path_error * 1e3, label=robot)
axs[0].plot(*ellipse.P(s).T, "k--", lw=1, label="path")
axs[0].set_aspect("equal")
axs[0].set_xlabel("x (m)")
axs[0].set_ylabel("y (m)")
axs[0].legend()
axs[0].set_title("velocity-ratio: end effector")
axs[1].set_xlabel("t (s)")
axs[1].set_ylabel("path error (mm)")
axs[1].legend()
plt.show()

# %% [markdown]
# ## C for the robot's board
#
# The three-link controller exports like the two-link one: q, dq (3 each) and the two
# motor speeds in, two motor commands out.

# %%
out = export_controller_c("velocity-ratio", tempfile.mkdtemp(), model=model3, gains=gains3)
print([(f.name, f.inputs[0], f.outputs[0]) for f in out.functions][:1])
