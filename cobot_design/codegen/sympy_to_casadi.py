"""Translate SymPy expressions and matrices into CasADi SX or MX expressions.

The translation walks the SymPy expression graph once, memoising every sub-expression,
so a sub-expression shared in SymPy (SymPy hash-conses identical sub-trees) becomes one
shared CasADi node: no exponential blow-up, and CasADi's own common-subexpression
handling sees the sharing.

Supported: numbers (integers, rationals, floats, ``pi``, ``E``), ``Add``, ``Mul``,
``Pow`` (``sqrt`` for one half), ``sin cos tan asin acos atan atan2 sinh cosh tanh
asinh acosh atanh exp log``, ``Abs``, ``sign``, ``Min``, ``Max``, ``floor``,
``ceiling``, ``Piecewise``, relations (``< <= > >= == !=``) and ``And/Or/Not``. Anything
else raises :class:`UnsupportedSymPyError` naming the function.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import sympy as sp
from sympy.functions.elementary.piecewise import ExprCondPair

__all__ = ["UnsupportedSymPyError", "sympy_to_casadi"]


class UnsupportedSymPyError(ValueError):
    """A SymPy construct the translator does not know."""


_UNARY: dict[type, Any] = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.atan: ca.atan,
    sp.sinh: ca.sinh,
    sp.cosh: ca.cosh,
    sp.tanh: ca.tanh,
    sp.asinh: ca.asinh,
    sp.acosh: ca.acosh,
    sp.atanh: ca.atanh,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
    sp.floor: ca.floor,
    sp.ceiling: ca.ceil,
}

_RELATIONS: dict[type, Any] = {
    sp.StrictLessThan: lambda a, b: a < b,
    sp.LessThan: lambda a, b: a <= b,
    sp.StrictGreaterThan: lambda a, b: a > b,
    sp.GreaterThan: lambda a, b: a >= b,
    sp.Equality: lambda a, b: a == b,
    sp.Unequality: lambda a, b: a != b,
}


def _reduce(fn: Any, items: list[Any]) -> Any:
    out = items[0]
    for item in items[1:]:
        out = fn(out, item)
    return out


class _Translator:
    def __init__(self, mapping: Mapping[sp.Symbol, Any], kind: type) -> None:
        self.kind = kind
        self.memo: dict[sp.Basic, Any] = {}
        for sym, value in mapping.items():
            if not isinstance(sym, sp.Symbol):
                raise ValueError(f"mapping keys must be SymPy symbols, got {sym!r}")
            self.memo[sym] = value

    def __call__(self, expr: sp.Basic) -> Any:
        # iterative post-order walk: deep expressions must not hit Python's recursion limit
        stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
        memo = self.memo
        while stack:
            node, ready = stack.pop()
            if node in memo:
                continue
            if ready or not node.args or node.is_Number:
                memo[node] = self._node(node)
                continue
            stack.append((node, True))
            for arg in node.args:
                if arg not in memo:
                    stack.append((arg, False))
        return memo[expr]

    def _node(self, e: sp.Basic) -> Any:
        args = [self.memo[a] for a in e.args] if e.args and not e.is_Number else []
        if isinstance(e, ExprCondPair):
            return None  # consumed by its Piecewise
        if e.is_Symbol:
            raise ValueError(f"symbol {e} has no CasADi value in the mapping")
        if e.is_Number or e.is_NumberSymbol or e is sp.I:
            if not e.is_real:
                raise UnsupportedSymPyError(f"non-real number {e} is not supported")
            return float(e)
        if e is sp.true:
            return 1.0
        if e is sp.false:
            return 0.0
        if isinstance(e, sp.Add):
            return _reduce(lambda a, b: a + b, args)
        if isinstance(e, sp.Mul):
            return _reduce(lambda a, b: a * b, args)
        if isinstance(e, sp.Pow):
            base, expo = e.args
            if expo == sp.S.Half:
                return ca.sqrt(args[0])
            if expo == -sp.S.Half:
                return 1.0 / ca.sqrt(args[0])
            if expo.is_Integer:
                k = int(expo)
                if k == -1:
                    return 1.0 / args[0]
                if k == 2:
                    return args[0] * args[0]
                return ca.power(args[0], float(k))
            return ca.power(args[0], args[1])
        if isinstance(e, sp.atan2):
            return ca.atan2(args[0], args[1])
        if isinstance(e, sp.Min):
            return _reduce(ca.fmin, args)
        if isinstance(e, sp.Max):
            return _reduce(ca.fmax, args)
        if isinstance(e, sp.Piecewise):
            return self._piecewise(e)
        for cls, rel in _RELATIONS.items():
            if isinstance(e, cls):
                return rel(args[0], args[1])
        if isinstance(e, sp.And):
            return _reduce(ca.logic_and, args)
        if isinstance(e, sp.Or):
            return _reduce(ca.logic_or, args)
        if isinstance(e, sp.Not):
            return ca.logic_not(args[0])
        func = getattr(e, "func", None)
        if func in _UNARY and len(args) == 1:
            return _UNARY[func](args[0])
        name = getattr(func, "__name__", type(e).__name__)
        raise UnsupportedSymPyError(
            f"SymPy function {name!r} (in {e}) has no CasADi translation; supported: "
            "arithmetic, powers, trig and inverse trig, hyperbolic, exp, log, sqrt, Abs, "
            "sign, Min, Max, floor, ceiling, Piecewise, relations, And/Or/Not"
        )

    def _piecewise(self, e: sp.Piecewise) -> Any:
        pieces = [(self.memo[expr], cond) for expr, cond in e.args]
        value, cond = pieces[-1]
        if cond is not sp.true:
            # SymPy leaves the value undefined outside every condition: make it NaN
            out = ca.if_else(self.memo[cond], value, float("nan"))
        else:
            out = value
        for value, cond in reversed(pieces[:-1]):
            out = ca.if_else(self.memo[cond], value, out)
        return out


def sympy_to_casadi(
    expr: sp.Basic | sp.MatrixBase,
    mapping: Mapping[sp.Symbol, Any],
    *,
    kind: type = ca.SX,
) -> Any:
    """Translate a SymPy expression or matrix into CasADi.

    Parameters
    ----------
    expr : sympy.Basic or sympy.MatrixBase
        Expression or matrix to translate.
    mapping : mapping of sympy.Symbol to CasADi scalar expression
        The CasADi value of every free symbol of ``expr`` (``SX``/``MX`` scalars,
        elements of a symbolic vector, or numbers).
    kind : {casadi.SX, casadi.MX}
        Matrix type of the result.

    Returns
    -------
    casadi.SX or casadi.MX
        A scalar (1 x 1) or a matrix of the same shape as ``expr``.

    Raises
    ------
    UnsupportedSymPyError
        For a SymPy function with no translation, naming it.
    ValueError
        For a free symbol missing from ``mapping``.

    Examples
    --------
    >>> import casadi as ca, sympy as sp
    >>> x = sp.Symbol("x")
    >>> X = ca.SX.sym("x")
    >>> sympy_to_casadi(sp.sin(x) ** 2 + sp.sqrt(x), {x: X})
    SX((sqrt(x)+sq(sin(x))))
    """
    if kind not in (ca.SX, ca.MX):
        raise ValueError(f"kind must be casadi.SX or casadi.MX, got {kind!r}")
    tr = _Translator(mapping, kind)
    if isinstance(expr, sp.MatrixBase):
        rows, cols = expr.shape
        out = kind.zeros(rows, cols)
        for i in range(rows):
            for j in range(cols):
                value = tr(sp.sympify(expr[i, j]))
                if not (isinstance(value, float) and value == 0.0):
                    out[i, j] = value
        return out
    value = tr(sp.sympify(expr))
    return kind(value) if isinstance(value, (int, float)) else value
