"""The derivatives of a planar path expression as CasADi Functions, shared by the paths.

One helper for the paper's presets (:mod:`.presets`, parameter ``t``) and every
:class:`~cobot_design.paths.curves.Curve` (:mod:`.curves`, parameter ``s``): the path
``P``, its first and second derivatives by automatic differentiation (``ca.jacobian``),
under the keys ``"P"``, ``"dP"``, ``"ddP"`` and outputs ``X``, ``dX``, ``ddX``.
Package-private: the public paths are :class:`~cobot_design.paths.curves.Curve` and
:class:`~cobot_design.paths.presets.PaperExperiment`.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["DERIVATIVE_KEYS", "derivative_functions"]

#: The keys of :func:`derivative_functions`: the path and its two derivatives.
DERIVATIVE_KEYS = ("P", "dP", "ddP")


def derivative_functions(name: str, P: ca.SX, s: ca.SX) -> dict[str, ca.Function]:
    """``P(s)``, ``dP/ds`` and ``d^2P/ds^2`` as Functions named ``<name>_P`` etc.

    Parameters
    ----------
    name : str
        Prefix of the Function names (a C identifier).
    P : casadi.SX
        The path, a 2-vector expression of ``s`` (m).
    s : casadi.SX
        The scalar parameter symbol (its name is the Functions' input name).

    Returns
    -------
    dict of str to casadi.Function
        ``{"P": s -> X, "dP": s -> dX, "ddP": s -> ddX}``.
    """
    dP = ca.jacobian(P, s)
    ddP = ca.jacobian(dP, s)
    arg = [s.name()]
    return {
        "P": ca.Function(f"{name}_P", [s], [P], arg, ["X"]),
        "dP": ca.Function(f"{name}_dP", [s], [dP], arg, ["dX"]),
        "ddP": ca.Function(f"{name}_ddP", [s], [ddP], arg, ["ddX"]),
    }
