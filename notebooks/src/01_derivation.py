# %% [markdown]
# # 01: Deriving the paper's cobot symbolically
#
# The 2-link planar cobot of the paper (Table 1), whose joints are coupled by a
# differential gear train (Eq. 1). Everything below is derived by
# `cobot_design.derive()` with SymPy; parameters stay symbols. Units are SI, angles in rad.

# %%
import numpy as np
import sympy as sp

import cobot_design as cd

model = cd.derive()
print(f"derived in {model.derivation_time:.2f} s")
model.params

# %% [markdown]
# ## Kinetic energy and mass matrix
# The plane is horizontal, so the Lagrangian is the kinetic energy $T$, and
# $M = \partial^2 T / \partial \dot q^2$.

# %%
model.kinetic_energy

# %%
model.M

# %% [markdown]
# ## Coriolis matrix (Christoffel symbols)

# %%
model.C

# %% [markdown]
# ## Jacobian, its determinant and the singular configurations

# %%
model.J

# %%
model.det_J, model.singular_configurations

# %% [markdown]
# ## The gear constraint (Eq. 1) in Pfaffian form $A\dot q = S\omega_s$ and the
# constrained equations of motion $M\ddot q + C\dot q + B\dot q = A^T\lambda + J^T F$

# %%
model.A, model.S, model.gear_residual

# %%
model.eom

# %% [markdown]
# ## A numeric check
# Evaluate $M$ at Table 1's values and a random pose and compare with the textbook
# closed form of the 2-link arm (inertias about the centres of mass), and check that
# Table 2's initial pose puts the end effector at the circle's start point (0.30, -0.20) m.

# %%
p = cd.CobotParams()
subs = model.subs_params(p.symbol_values())
rng = np.random.default_rng(0)
q = rng.uniform(-np.pi, np.pi, 2)
M_num = np.array(model.M.subs(subs).subs(dict(zip(model.q, q, strict=True))), dtype=float)
c2 = np.cos(q[1])
M_ref = np.array(
    [
        [
            p.m1 * p.d1**2 + p.I1 + p.m2 * (p.L1**2 + p.d2**2 + 2 * p.L1 * p.d2 * c2) + p.I2,
            p.m2 * (p.d2**2 + p.L1 * p.d2 * c2) + p.I2,
        ],
        [p.m2 * (p.d2**2 + p.L1 * p.d2 * c2) + p.I2, p.m2 * p.d2**2 + p.I2],
    ]
)
print("max |M - M_ref| =", np.abs(M_num - M_ref).max())
assert np.allclose(M_num, M_ref, rtol=0, atol=1e-12)

X0 = np.array(model.X.subs(subs).subs({model.q[0]: -1.2675, model.q[1]: -4.5396}), dtype=float)
print("X(Table 2) =", X0.ravel(), "m")
assert np.allclose(X0.ravel(), [0.30, -0.20], atol=1e-4)

# %% [markdown]
# ## LaTeX for a paper or a report

# %%
print(sp.latex(model.M))
