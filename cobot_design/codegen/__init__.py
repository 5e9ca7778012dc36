"""Code generation: SymPy -> CasADi expressions and Functions, and C export."""

from .sympy_to_casadi import UnsupportedSymPyError, sympy_to_casadi

__all__ = ["UnsupportedSymPyError", "sympy_to_casadi"]
