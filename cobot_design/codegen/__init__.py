"""Code generation: SymPy -> CasADi expressions and Functions, and C export."""

from .c_export import CExport, CFunctionInfo, export_c, model_function_names
from .sympy_to_casadi import UnsupportedSymPyError, sympy_to_casadi

__all__ = [
    "CExport",
    "CFunctionInfo",
    "UnsupportedSymPyError",
    "export_c",
    "model_function_names",
    "sympy_to_casadi",
]
