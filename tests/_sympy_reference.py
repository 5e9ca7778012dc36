"""SymPy references for the model functions, shared by the numeric and C-export tests.

Each reference is built from the :class:`~cobot_design.SymbolicModel` with
``sympy.lambdify`` (numpy), the parameters substituted as numbers; nothing goes through
CasADi. The constrained dynamics are referenced by solving the saddle-point system of
``derivations/paper_cobot.md`` ("Constrained equations of motion") with
``numpy.linalg.solve``: a different algorithm from the CasADi elimination it checks.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from cobot_design import derive

# sampling ranges of the inputs, by input name (SI units)
RANGES = {
    "q": (-np.pi, np.pi),
    "dq": (-3.0, 3.0),
    "w_s": (-50.0, 50.0),
    "dw_s": (-500.0, 500.0),
    "F": (-30.0, 30.0),
}


def random_inputs(f, rng, n_points):
    """Random values for every input of the (parameter-bound) casadi.Function ``f``.

    Returns a list, one array of shape (n_points, numel) per input.
    """
    out = []
    for i in range(f.n_in()):
        lo, hi = RANGES[f.name_in(i)]
        out.append(rng.uniform(lo, hi, size=(n_points, f.numel_in(i))))
    return out


def sympy_reference(params):
    """Map model function names to numpy callables of the bound inputs.

    Each callable returns a tuple of arrays shaped like the CasADi outputs
    (matrices 2-D, vectors 1-D, scalars 0-D).
    """
    model = derive(params)
    values = model.subs_params(params.symbol_values())
    n, g = model.n_links, model.n_links - 1
    q, dq = list(model.q), list(model.dq)

    def lam(args, expr):
        return sp.lambdify(args, sp.sympify(expr).subs(values), "numpy")

    Mf = lam(q, model.M)
    Cf = lam([*q, *dq], model.C)
    B = np.array(model.B.subs(values), dtype=float)
    Xf = lam(q, model.X)
    Jf = lam(q, model.J)
    A = np.array(model.A.subs(values), dtype=float).reshape(g, n)
    S = np.array(model.S.subs(values), dtype=float).reshape(g, g)
    Tf = lam([*q, *dq], model.kinetic_energy)
    w2f = lam(q, model.manipulability_sq)
    detf = lam(q, model.det_J) if model.det_J is not None else None

    def constrained_dynamics(q_, dq_, w_s_, dw_s_, F_):
        M = np.array(Mf(*q_), dtype=float)
        C = np.array(Cf(*q_, *dq_), dtype=float)
        J = np.array(Jf(*q_), dtype=float)
        h = J.T @ F_ - C @ dq_ - B @ dq_
        K = np.block([[M, -A.T], [A, np.zeros((g, g))]])
        sol = np.linalg.solve(K, np.concatenate([h, S @ dw_s_]))
        return sol[:n], sol[n:]

    refs = {
        "mass_matrix": lambda q_: (np.array(Mf(*q_), dtype=float),),
        "coriolis_matrix": lambda q_, dq_: (np.array(Cf(*q_, *dq_), dtype=float),),
        "friction_matrix": lambda: (B,),
        "forward_kinematics": lambda q_: (np.array(Xf(*q_), dtype=float).ravel(),),
        "jacobian": lambda q_: (np.array(Jf(*q_), dtype=float),),
        "manipulability_sq": lambda q_: (np.float64(w2f(*q_)),),
        "gear_matrix": lambda: (A, S),
        "kinetic_energy": lambda q_, dq_: (np.float64(Tf(*q_, *dq_)),),
        "constrained_dynamics": constrained_dynamics,
    }
    if detf is not None:
        refs["jacobian_det"] = lambda q_: (np.float64(detf(*q_)),)
    return refs
