# %% [markdown]
# # 02: Sampled-data simulation of the human-cobot system
#
# The paper's controllers are incremental (docs/design-notes.md 4.1): only a sampled
# controller with a zero-order hold and a motor with its own dynamics make them
# meaningful. Here the
# circle of Eq. (11) is simulated with the "hold ratio" controller (the motor keeps its
# speed, so the gear ratio is fixed) and a human who pulls the end effector toward the
# reference point with a 300 N/m, 30 N s/m impedance. Units are SI, angles in rad.
#
# Set `COBOT_FAST=1` for a short run (the test suite does).

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import cobot_design as cd
from cobot_design.simulation import Sensors, plotting

FAST = os.environ.get("COBOT_FAST") == "1"
t_f = 5.0 if FAST else 30.0

result = cd.simulate("circle", "hold-ratio", "leader", t_f=t_f)
print(result.summary())
print(f"compiled run: {1e3 * result.metadata['wall_time_s']:.1f} ms for {t_f:g} s simulated")

# %% [markdown]
# ## End-effector path
# With the sun gear held at zero speed the two joints keep the fixed ratio
# $\dot q_2 / \dot q_1 = (r_r + r_s) / r_r$: the cobot is a one-degree-of-freedom
# mechanism and cannot follow the circle, however the human pulls.

# %%
fig, ax = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
plotting.plot_path(result, ax[0])
plotting.plot_joints(result, ax[1])
p = cd.CobotParams()
moving = np.abs(result.dq[:, 0]) > 1e-3
ratio = result.dq[moving, 1] / result.dq[moving, 0]
print(
    f"dq2/dq1 = {ratio.mean():.12f} (spread {np.ptp(ratio):.1e}), "
    f"expected (r_r + r_s) / r_r = {(p.r_r + p.r_s) / p.r_r:.12f}"
)

# %% [markdown]
# ## Motor speed and gear-constraint residual
# The residual $|A\dot q - S\omega_s|$ of Eq. (1) stays at round-off over the whole run:
# the motor speed is part of the integrated state and the constraint is linear in it,
# which an explicit Runge-Kutta method preserves exactly.

# %%
fig, ax = plt.subplots(1, 2, figsize=(11, 3.5), layout="constrained")
plotting.plot_motor(result, ax[0])
plotting.plot_residual(result, ax[1])
print(f"max gear residual {result.metrics['max_gear_residual']:.1e} m/s")

# %% [markdown]
# ## A controller that steers
# For contrast, a toy incremental joint-space law (`proportional-ratio`, not from the
# paper: the gear speed plus a correction toward the joint reference scaled by the joint
# speed) with prototype-like encoders (16384 counts/rev, velocities by backward
# difference through a 30 Hz filter). The paper's controllers plug in the same way.

# %%
steer = cd.simulate(
    "circle", "proportional-ratio", "leader", t_f=t_f, sensors=Sensors.encoder(16384, 30.0)
)
print(steer.summary())
fig, ax = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
plotting.plot_path(steer, ax[0])
plotting.plot_motor(steer, ax[1])
plt.show()

# %% [markdown]
# ## Watching a run
# The recommended law (the notebook's default controller: Eq. 10 without Omega, with the
# start-up term) on a straight segment generated inside the workspace, pushed by a human
# on the path-indexed reference: the links, the path, the end effector's trail and the
# human's force, beside the motor speed. `cobot-design simulate --animate` writes the
# same as a GIF.

# %%
import base64
import tempfile
from pathlib import Path

from IPython.display import HTML

from cobot_design.simulation import save_animation

pushed = cd.simulate(
    "generated:segment:12", human="pusher", reference="path", settings="prototype"
)
print(pushed.summary().splitlines()[0])
gif = save_animation(
    pushed,
    Path(tempfile.mkdtemp()) / "pushed.gif",
    fps=6,
    speed=pushed.t[-1] / (3.0 if FAST else 8.0),
)
# the GIF inline (a tenth the size of the frames as JavaScript HTML)
HTML(f'<img src="data:image/gif;base64,{base64.b64encode(gif.read_bytes()).decode()}">')
