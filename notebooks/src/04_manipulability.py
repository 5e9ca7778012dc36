# %% [markdown]
# # 04: Manipulability and singularities of the paper's cobot
#
# Where is the 2-link cobot of the paper (Table 1) badly conditioned, and how do the
# paper's two paths (the circle of Eq. 11 and the ellipse of Eq. 12) pass by the
# singularities? Every measure is built from the Jacobian $J(q)$ and the mass matrix
# $M(q)$ derived symbolically (notebook 01), as CasADi expressions:
#
# - Yoshikawa's manipulability $w = \sqrt{\det(J J^T)} = \sigma_1\sigma_2$, which for
#   $N = 2$ is $|\det J| = L_1 L_2 |\sin q_2|$ (Yoshikawa, IJRR 4(2), 1985)
# - the inverse condition number $\sigma_2/\sigma_1$ (Salisbury and Craig, IJRR 1(1), 1982)
# - the minimum singular value $\sigma_2$ (Klein and Blaho, IJRR 6(2), 1987)
# - Yoshikawa's dynamic manipulability
#   $w_d = \sqrt{\det(J M^{-1} M^{-T} J^T)}$ (J. Robotic Systems 2(1), 1985), the size of
#   the ellipse of end-effector accelerations $\ddot X = J M^{-1}\tau$ for unit joint
#   torques, about zero velocity.
#
# The singular values come in closed form from the $2\times2$ matrix $J J^T$, so the same
# code serves any planar chain ($2\times N$ Jacobian). Units are SI, angles in rad.
# `COBOT_FAST=1` (set by the tests) uses coarse grids.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import cobot_design as cd
from cobot_design import analysis as an
from cobot_design.paths import get_experiment

FAST = os.environ.get("COBOT_FAST") == "1"
RES = 60 if FAST else 400
params = cd.CobotParams()
circle, ellipse = get_experiment("circle"), get_experiment("ellipse")

# %% [markdown]
# ## The singular configurations, from the derivation
# `derive()` solves $\det J = 0$ symbolically; mapped through the forward kinematics,
# $q_2 = 0$ (arm stretched) is the outer circle $|X| = L_1 + L_2$ and $q_2 = \pi$ (arm
# folded) the inner circle $|X| = |L_1 - L_2|$.

# %%
model = cd.derive()
print("det J =", model.det_J, "  singular:", model.singular_configurations)
for locus in an.singular_loci(params):
    r = np.hypot(*locus.X.T)
    print(f"{locus.label:8s} -> |X| = {r.min():.4f} .. {r.max():.4f} m")
print("L1 + L2 =", params.L1 + params.L2, " |L1 - L2| =", round(abs(params.L1 - params.L2), 4))

# %% [markdown]
# ## Workspace maps with the paper's paths
# A grid over the plane, inverse kinematics on the paper's elbow branch (+1, the branch
# of Tables 2 and 3), unreachable points blank; all measures come from one vectorised
# CasADi call. The circle (white) keeps well inside; the ellipse (black) touches the outer
# singular circle at its rightmost point (the `X` marks the minimum of $w$ along each path).

# %%
wmap = an.workspace_map(params, resolution=RES)
prof_c = an.path_profile(circle, params)
prof_e = an.path_profile(ellipse, params)
print(
    f"{RES} x {RES} map in {wmap.compute_time:.3f} s, {int(wmap.reachable.sum())} reachable points"
)
fig = plt.figure(figsize=(11, 9), layout="constrained")
an.plot_workspace_maps(wmap, paths=[prof_c, prof_e], fig=fig)
plt.show()

# %% [markdown]
# Where is each measure largest? On a planar arm they depend on $|X|$ (that is, on $q_2$)
# only.

# %%
radius = np.hypot(*np.meshgrid(wmap.x, wmap.y))
for k in an.MEASURES:
    v = np.where(wmap.reachable, wmap.values[k], -np.inf)
    i = np.unravel_index(np.argmax(v), v.shape)
    print(f"{k:13s} max {v[i]:8.4g} {an.MEASURE_UNITS[k]:9s} at |X| = {radius[i]:.3f} m")

# %% [markdown]
# The measures disagree about where the arm is best: $w$ peaks at $q_2 = \pm\pi/2$
# ($|X| = \sqrt{L_1^2 + L_2^2} = 0.39$ m), and so does $w_d = w / \det M$ (for two links
# $\det M$ depends on $\cos^2 q_2$ only and is smallest there); the inverse condition
# number and $\sigma_{min}$ peak further in, near $|X| \approx 0.23$ m, where the velocity
# ellipse is almost a circle. All vanish on both singular circles.

# %% [markdown]
# ## Along the paths: minimum and where it occurs

# %%
rows = []
for prof in (prof_c, prof_e):
    for k in an.MEASURES:
        m = prof.minimum(k)
        rows.append((prof.source, k, m.value, an.MEASURE_UNITS[k], m.t, m.X))
for src, k, v, unit, t, X in rows:
    print(
        f"{src:8s} {k:13s} min {v:10.4g} {unit:9s} at t = {t:6.2f} s, "
        f"X = ({X[0]:.4f}, {X[1]:.4f}) m"
    )

# %%
an.plot_profile(prof_e, fig=plt.figure(figsize=(8, 7), layout="constrained"))
plt.show()

# %% [markdown]
# ## The ellipse's approach to the stretched pose
# Eq. (12) puts the rightmost point of the ellipse at $(0.55, 0)$ m $= L_1 + L_2$: the arm
# is fully stretched at $t = t_f/2 = 10$ s and every measure is exactly zero there. The
# velocity ellipses $\{J\dot q : \|\dot q\| \le 1\}$ collapse to a segment: the only
# direction the end effector can still move is along $y$, tangent to the outer circle,
# which is also the path's direction there. So the desired end-effector velocity stays in
# the range of $J$, but $J^{-1}$ (Eq. 3 of the classical controller) does not exist.

# %%
fig, ax = plt.subplots(figsize=(6, 5), layout="constrained")
an.plot_manipulability_ellipses(prof_e, ax=ax, n_ellipses=17, loci=wmap.singular_loci)
plt.show()

# %% [markdown]
# Near the stretched pose the distance to the boundary is $\delta = L_1 + L_2 - |X|$ and
# $w \approx L_1 L_2 \sqrt{2 (L_1 + L_2)\delta / (L_1 L_2)} \propto \sqrt{\delta}$; along
# Eq. (12), $\delta \propto (t - 10)^2$, so $w$ falls linearly in time to zero (a V, not
# a smooth minimum). Fitting the profile gives the exponent:

# %%
r = np.hypot(*prof_e.X.T)
delta = params.L1 + params.L2 - r
w = prof_e.values["yoshikawa"]
sel = (delta > 1e-9) & (delta < 1e-3)
slope = np.polyfit(np.log(delta[sel]), np.log(w[sel]), 1)[0]
print(f"w ~ delta^{slope:.3f} near the stretched pose (expected 1/2)")
fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.5), layout="constrained")
a1.loglog(delta[sel], w[sel], ".", ms=3)
a1.set_xlabel("distance to the outer singular circle δ [m]")
a1.set_ylabel("w [m²]")
a2.plot(prof_e.t, w)
a2.set_xlim(8, 12)
a2.set_xlabel("t [s]")
a2.set_ylabel("w [m²]")
plt.show()

# %% [markdown]
# The joint-space reference through that point depends on the branch (docs/design-notes.md, section
# 4, item 5). Keeping the elbow (+1 throughout) makes $q_2$ bounce off zero: the desired
# joint velocities jump at $t = 10$ s. Flipping the branch there (+1 then -1) gives a
# smooth reference. Both stay bounded, at about 0.13 rad/s, because the path's tangent
# is the one direction $J$ still spans.

# %%
t = prof_e.t
keep = prof_e.q
half = t <= 10.0
second = an.path_profile(ellipse, params, t=t[~half], elbow=-1).q
second = second + 2 * np.pi * np.round((keep[half][-1] - second[0]) / (2 * np.pi))
flip = np.vstack([keep[half], second])
for name, q in (("elbow kept", keep), ("elbow flipped", flip)):
    dq = np.gradient(q, t, axis=0)
    i = np.searchsorted(t, 10.0)
    peak = np.abs(dq).max(axis=0).round(4)
    print(
        f"{name:13s}: dq/dt just before/after t = 10 s: {dq[i - 2].round(4)} / "
        f"{dq[i + 2].round(4)} rad/s, max |dq/dt| = {peak}"
    )

# %% [markdown]
# ## Joint space
# On a planar arm the measures depend on $q_2$ alone (horizontal stripes); the singular
# lines $q_2 = 0, \pm\pi$ come from the derivation. The circle keeps $q_2$ near
# $\pm\pi/2$ (mod $2\pi$, Table 2 writes $q_2 = -4.54$ rad); the ellipse reaches $q_2 = 0$.

# %%
jmap = an.joint_space_map(params, resolution=61 if FAST else 181)
fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
an.plot_joint_space_map(jmap, "invcondition", ax=ax, trajectories=[prof_c, prof_e])
plt.show()

# %% [markdown]
# ## Beyond the paper: a 3-link chain
# The same measures for a planar 3-link chain with two differential gears; over
# $(q_2, q_3)$ the singular configurations are the four points where all links are
# collinear.

# %%
chain = cd.ChainParams(
    links=(
        cd.LinkParams(0.30, 0.15, 0.8, 0.010),
        cd.LinkParams(0.22, 0.10, 0.5, 0.004),
        cd.LinkParams(0.12, 0.06, 0.2, 0.001),
    ),
    gears=(cd.GearParams(0.0305, 0.0075), cd.GearParams(0.0305, 0.0075)),
    name="chain3",
)
jm3 = an.joint_space_map(chain, joints=(1, 2), resolution=61 if FAST else 181)
fig, axes = plt.subplots(1, 2, figsize=(11, 4.3), layout="constrained")
an.plot_joint_space_map(jm3, "yoshikawa", ax=axes[0])
an.plot_joint_space_map(jm3, "dynamic", ax=axes[1])
plt.show()

# %% [markdown]
# ## Linear analysis of the closed loop: along the circle
# `linearise_loop` linearises the *sampled* closed loop (plant of Eq. 1, first-order
# 10 ms motor, the velocity-ratio controller of Eq. 10 with the paper's circle gains,
# zero-order hold at $T_s = 1$ ms, the 300 N/m leader human) with CasADi Jacobians of the
# simulator's own step, about the states of a nominal run. Each point is a discrete
# `control.StateSpace` from the human-force perturbation (N) to $X$, the signed normal path
# error and $\omega_s$. Structural modes are masked, not called marginal: the energy
# integrals and other unread states, and the gear invariant $A\dot q - S\omega_s$, which
# the integrator conserves exactly (eigenvalue 1).

# %%
N_PTS = 13 if FAST else 121
lin = an.linearise_loop(
    "circle", "velocity-ratio", times=np.linspace(0.0, 28.9, N_PTS), window=1.0
)
print(lin.statespace(N_PTS // 2))
print("masked:", [(m["state"], m["eigenvalue"]) for m in lin.structural])
s = lin.continuous_poles
print(
    f"spectral radius {lin.spectral_radius.min():.5f} .. {lin.spectral_radius.max():.5f}; "
    f"median poles {np.round(np.median(s.real[1:], axis=0), 2)} 1/s"
)
print(
    f"largest 1 s finite-time exponent {lin.exponents[:, 0].min():.2f} .. "
    f"{lin.exponents[:, 0].max():.2f} 1/s"
)

# %%
fig = plt.figure(figsize=(11, 3.8), layout="constrained")
an.plot_path_stability(lin, fig=fig)
an.plot_eigenvalues(lin, plane="s", zoom=15, ax=plt.subplots(figsize=(5, 4))[1])
plt.show()

# %% [markdown]
# Four modes remain: the human's damping on the free direction of the gear (about
# $-80$ 1/s), the human's spring (about $-11$ 1/s), and two slow "steering" modes
# (transverse error and heading) whose frozen-time rates wander across zero along the
# path (up to $+8$ 1/s at $t \approx 17$ s with the paper's gains), although the run
# converges. The motor pole $-1/\tau$ does not appear: the law is incremental
# (docs/design-notes.md 4.1), its command is the gear's own speed plus a correction, so the motor's
# tracking error *is* the gear invariant and the motor speed integrates the correction
# (the steering modes). Frozen-time eigenvalues decide the fast modes; the slow ones vary
# with the path as fast as they evolve, so the finite-time Lyapunov exponents over 1 s
# (dashed) describe the time-varying loop better: they stay within a few 1/s of zero,
# and the stability map below uses them.

# %% [markdown]
# ## Stability map of the velocity-ratio gains (K11, K21)
# At $t = 15$ s on the circle (joint 1 is the corrected joint there, $\Omega_1 \approx 1$),
# every gain pair gets its own nominal run and the largest growth rate of the linearised
# loop over the next 0.5 s; crosses mark growth faster than 5 1/s, the star the paper's
# gains. The map is batched: one CasADi `map` call for the Jacobians of each block of the
# grid.

# %%
GRID = 3 if FAST else 11
smap = an.stability_map(
    "circle",
    "velocity-ratio",
    names=("K11", "K21"),
    x_values=np.geomspace(1e-2, 1e3, GRID),
    y_values=np.geomspace(1e-3, 1e2, GRID),
    t=15.0,
    window=0.3 if FAST else 0.5,
)
print(smap.summary()["first_unstable_x_per_y"])
an.plot_stability_map(smap, mark=(0.0752, 0.0050), ax=plt.subplots(figsize=(6, 4.6))[1])
plt.show()

# %% [markdown]
# Check against simulation (30 s circle): a pair the map calls unstable saturates the
# motor at 100 rad/s and leaves the path; the paper's gains stay on it.

# %%
from cobot_design.simulation import simulate  # noqa: E402

for label, g in (
    ("paper", (0.0752, 0.0862, 0.005, 0.005)),
    ("K11 = 1000, K21 = 1e-3", (1000.0, 0.0862, 0.001, 0.005)),
):
    r = simulate("circle", "velocity-ratio", "leader", gains=g)
    print(
        f"{label:24s} {r.status:10s} max path error {r.metrics['max_path_error_mm']:6.1f} mm, "
        f"peak |w_s| {np.abs(r.w_s).max():6.1f} rad/s"
    )

# %% [markdown]
# ## Effect of the sample period and of the motor time constant
# The same point, the paper's gains: each $T_s$ (and each first-order motor $\tau$) gets
# its own run. With these small gains the correction is slow and the loop hardly notices
# either: the growth rates stay within a few tenths of 1/s from 0.2 to 20 ms.

# %%
sw_T = an.timing_sweep(
    "circle",
    "velocity-ratio",
    parameter="T_s",
    values=[1e-3, 5e-3] if FAST else [2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2],
    t=15.0,
    window=0.2 if FAST else 0.5,
)
sw_m = an.timing_sweep(
    "circle",
    "velocity-ratio",
    parameter="motor_tau",
    values=[1e-2, 3e-2] if FAST else [1e-3, 3e-3, 1e-2, 3e-2, 0.1],
    t=15.0,
    window=0.2 if FAST else 0.5,
)
fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
an.plot_timing_sweep(sw_T, ax=axes[0])
an.plot_timing_sweep(sw_m, ax=axes[1])
plt.show()
