r"""CasADi Functions of the cobot model, generated from the SymPy derivation.

Every function takes the parameter vector ``p`` as its last input (ordered as
:func:`parameter_names`), so the same graph serves fixed parameters (bound later by
the numeric model) and sensitivities with respect to parameters. Inputs and outputs are
named, as in CasADi's examples: ``M = f(q=q, p=p)["M"]``.

The constrained dynamics solve the index-reduced form of Eq. (1) of [1]_ (see
``derivations/paper_cobot.md``, "Constrained equations of motion"):

.. math::

    \begin{bmatrix} M & -A^T \\ A & 0 \end{bmatrix}
    \begin{bmatrix} \ddot q \\ \lambda \end{bmatrix} =
    \begin{bmatrix} J^T F - C \dot q - B \dot q \\ S \dot\omega_s \end{bmatrix}

by eliminating ``ddq``: ``(A M^-1 A^T) lambda = S dw_s - A M^-1 h``,
``ddq = M^-1 (h + A^T lambda)`` with ``h = J^T F - C dq - B dq``.

Trigonometry of joint-angle sums (the absolute link angles ``q1 + q2 + ...`` of the
derivation) is evaluated by angle addition from the sines and cosines of the joint
angles, each computed once:

.. math::

    \sin(\alpha + q_j) = \sin\alpha \cos q_j + \cos\alpha \sin q_j, \qquad
    \cos(\alpha + q_j) = \cos\alpha \cos q_j - \sin\alpha \sin q_j,

so the N = 2 model costs two sine-cosine pairs instead of three (the simulator calls it
at every RK4 stage). The SymPy expressions keep their readable form; the two
evaluations agree to a few units in the last place.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import casadi as ca

if TYPE_CHECKING:  # SymPy and the derivation load only where the model is derived
    import numpy as np
    import sympy as sp

    from ..symbolic.derive import SymbolicModel

__all__ = [
    "ModelFunctions",
    "bind_parameters",
    "build_model_functions",
    "model_functions_for",
    "parameter_names",
]


def parameter_names(model: SymbolicModel) -> list[str]:
    """Order of the entries of the parameter vector ``p``.

    Parameters
    ----------
    model : SymbolicModel
        The derivation.

    Returns
    -------
    list of str
        Parameter symbol names, in the order of ``p``.
    """
    return list(model.params)


@dataclass(frozen=True)
class ModelFunctions:
    """The model's CasADi Functions, each with the parameter vector ``p`` as input.

    Attributes
    ----------
    n_links, n_gears : int
        N and N - 1.
    param_names : list of str
        Order of ``p``.
    functions : dict of str to casadi.Function
        ``mass_matrix(q, p) -> M``, ``coriolis_matrix(q, dq, p) -> C``,
        ``friction_matrix(p) -> B``, ``forward_kinematics(q, p) -> X``,
        ``jacobian(q, p) -> J``, ``jacobian_det(q, p) -> det_J`` (N = 2; for N > 2
        ``manipulability_sq(q, p) -> w2``), ``gear_matrix(p) -> (A, S)``,
        ``kinetic_energy(q, dq, p) -> T``,
        ``constrained_dynamics(q, dq, w_s, dw_s, F, p) -> (ddq, lambda)``.
    """

    n_links: int
    n_gears: int
    param_names: list[str]
    functions: dict[str, ca.Function]

    def __getitem__(self, name: str) -> ca.Function:
        return self.functions[name]


def _joint_trig(
    exprs: Sequence[sp.Basic], q_syms: Sequence[sp.Symbol], q: ca.SX
) -> tuple[dict[sp.Basic, sp.Symbol], dict[sp.Symbol, ca.SX]]:
    """Placeholders for ``sin``/``cos`` of unit sums of joint angles, by angle addition.

    Returns the SymPy replacement (``sin(q1 + q2) -> _sin_0_1``...) and the CasADi
    value of every placeholder, built from ``sin q_j, cos q_j`` (one node each) and the
    shorter sums: ``(i, ..., k, j)`` from ``(i, ..., k)`` and ``j``.
    """
    import sympy as sp

    index = {s: i for i, s in enumerate(q_syms)}
    pairs: dict[tuple[int, ...], tuple[ca.SX, ca.SX]] = {}

    def pair(key: tuple[int, ...]) -> tuple[ca.SX, ca.SX]:
        if key not in pairs:
            if len(key) == 1:
                pairs[key] = (ca.sin(q[key[0]]), ca.cos(q[key[0]]))
            else:
                (s_a, c_a), (s_j, c_j) = pair(key[:-1]), pair(key[-1:])
                pairs[key] = (s_a * c_j + c_a * s_j, c_a * c_j - s_a * s_j)
        return pairs[key]

    replace: dict[sp.Basic, sp.Symbol] = {}
    values: dict[sp.Symbol, ca.SX] = {}
    for expr in exprs:
        for atom in expr.atoms(sp.sin, sp.cos):
            terms = sp.Add.make_args(atom.args[0])
            if atom in replace or not all(t in index for t in terms):
                continue
            key = tuple(sorted(index[t] for t in terms))
            if len(set(key)) != len(key):
                continue
            sym = sp.Dummy(f"{atom.func.__name__}_{'_'.join(map(str, key))}")
            replace[atom] = sym
            values[sym] = pair(key)[0 if atom.func is sp.sin else 1]
    return replace, values


def build_model_functions(model: SymbolicModel) -> ModelFunctions:
    """Translate a :class:`~cobot_design.SymbolicModel` into CasADi Functions.

    Parameters
    ----------
    model : SymbolicModel
        Output of :func:`~cobot_design.derive`.

    Returns
    -------
    ModelFunctions
    """
    from .sympy_to_casadi import sympy_to_casadi

    n, g = model.n_links, model.n_links - 1
    names = parameter_names(model)
    q = ca.SX.sym("q", n)
    dq = ca.SX.sym("dq", n)
    w_s = ca.SX.sym("w_s", g)
    dw_s = ca.SX.sym("dw_s", g)
    F = ca.SX.sym("F", 2)
    p = ca.SX.sym("p", len(names))

    mapping = {model.params[name]: p[i] for i, name in enumerate(names)}
    mapping.update({s: q[i] for i, s in enumerate(model.q)})
    mapping.update({s: dq[i] for i, s in enumerate(model.dq)})
    if g:
        mapping.update({s: w_s[i] for i, s in enumerate(model.w_s)})

    exprs = [model.M, model.C, model.X, model.J, model.kinetic_energy, model.manipulability_sq]
    if model.det_J is not None:
        exprs.append(model.det_J)
    trig, trig_values = _joint_trig(exprs, list(model.q), q)
    mapping.update(trig_values)

    def tr(expr):
        return sympy_to_casadi(expr.xreplace(trig), mapping)

    M = tr(model.M)
    C = tr(model.C)
    B = tr(model.B)
    X = tr(model.X)
    J = tr(model.J)
    A = tr(model.A) if g else ca.SX(0, n)
    S = tr(model.S) if g else ca.SX(0, 0)
    T = tr(model.kinetic_energy)

    # Index-reduced constrained dynamics (module docstring; derivations/ "Constrained
    # equations of motion"): A is constant, so A ddq = S dw_s keeps A dq = S w_s.
    # One elimination of M serves both right-hand sides [h, A^T] (for N = 2 this saves
    # building det M twice: 99 -> 92 instructions).
    h = J.T @ F - C @ dq - B @ dq
    if g:
        X_sol = ca.solve(M, ca.horzcat(h, A.T))
        Minv_h, Minv_At = X_sol[:, 0], X_sol[:, 1:]
        lam = ca.solve(A @ Minv_At, S @ dw_s - A @ Minv_h)
        ddq = Minv_h + Minv_At @ lam
    else:
        lam = ca.SX(0, 1)
        ddq = ca.solve(M, h)

    fns = {
        "mass_matrix": ca.Function("mass_matrix", [q, p], [M], ["q", "p"], ["M"]),
        "coriolis_matrix": ca.Function(
            "coriolis_matrix", [q, dq, p], [C], ["q", "dq", "p"], ["C"]
        ),
        "friction_matrix": ca.Function("friction_matrix", [p], [B], ["p"], ["B"]),
        "forward_kinematics": ca.Function("forward_kinematics", [q, p], [X], ["q", "p"], ["X"]),
        "jacobian": ca.Function("jacobian", [q, p], [J], ["q", "p"], ["J"]),
        "gear_matrix": ca.Function("gear_matrix", [p], [A, S], ["p"], ["A", "S"]),
        "kinetic_energy": ca.Function("kinetic_energy", [q, dq, p], [T], ["q", "dq", "p"], ["T"]),
        "constrained_dynamics": ca.Function(
            "constrained_dynamics",
            [q, dq, w_s, dw_s, F, p],
            [ddq, lam],
            ["q", "dq", "w_s", "dw_s", "F", "p"],
            ["ddq", "lambda"],
        ),
    }
    if model.det_J is not None:
        fns["jacobian_det"] = ca.Function(
            "jacobian_det", [q, p], [tr(model.det_J)], ["q", "p"], ["det_J"]
        )
    fns["manipulability_sq"] = ca.Function(
        "manipulability_sq", [q, p], [tr(model.manipulability_sq)], ["q", "p"], ["w2"]
    )
    return ModelFunctions(n_links=n, n_gears=g, param_names=names, functions=fns)


def bind_parameters(f: ca.Function, p: Sequence[float] | np.ndarray) -> ca.Function:
    """Return ``f`` with its last input, the parameter vector ``p``, fixed to numbers.

    The result has the same name, the other inputs (same names and shapes) and the same
    outputs; an SX Function stays SX, so the constants fold into the expression graph
    and into exported C code.

    Parameters
    ----------
    f : casadi.Function
        A model Function whose last input is ``p`` (see :class:`ModelFunctions`).
    p : sequence of float
        Parameter values, ordered as :func:`parameter_names`.

    Returns
    -------
    casadi.Function

    Raises
    ------
    ValueError
        If ``f``'s last input is not ``p`` or ``p`` has the wrong length.
    """
    if f.n_in() == 0 or f.name_in(f.n_in() - 1) != "p":
        raise ValueError(f"function {f.name()!r} has no parameter input 'p' to bind")
    n_p = f.numel_in(f.n_in() - 1)
    values = ca.DM([float(v) for v in p])
    if values.numel() != n_p:
        raise ValueError(f"p must have {n_p} entries for {f.name()!r}, got {values.numel()}")
    sym = ca.SX if f.is_a("SXFunction") else ca.MX
    ins = [sym.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in() - 1)]
    # casadi's stubs type Function.call/Function() for one symbol kind, not list[SX | MX]
    outs = f.call([*ins, values])  # type: ignore[list-item]
    return ca.Function(f.name(), ins, outs, f.name_in()[:-1], f.name_out())  # type: ignore[arg-type]


def _derive_and_build(n_links: int) -> ModelFunctions:
    from ..symbolic.derive import derive

    return build_model_functions(derive(n_links))


@lru_cache(maxsize=8)
def model_functions_for(n_links: int) -> ModelFunctions:
    """Derive the N-link model and build its Functions (cached per N, and on disk).

    A process that finds the Functions in the on-disk cache (the compiled-loop cache
    folder, keyed by N, the versions and the derivation's sources; see
    :mod:`cobot_design.codegen._function_cache`) neither imports SymPy nor derives.

    Parameters
    ----------
    n_links : int
        Number of links N (2 is the paper's robot).

    Returns
    -------
    ModelFunctions

    Warns
    -----
    RuntimeWarning
        A cached file was refused (planted or corrupt) and the model derived again.
    """
    from ._function_cache import cached_model_functions

    return cached_model_functions(n_links, lambda: _derive_and_build(n_links))
