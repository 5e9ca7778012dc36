"""Code generation: SymPy -> CasADi expressions and Functions, and C export.

The public names are imported on first use (PEP 562), so the numeric layers that need
only :mod:`~cobot_design.codegen.model_functions` (whose Functions may come from the
on-disk cache) do not import SymPy.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

#: Public name -> the module that defines it.
_LAZY = {
    "CExport": "c_export",
    "CFunctionInfo": "c_export",
    "export_c": "c_export",
    "model_function_names": "c_export",
    "UnsupportedSymPyError": "sympy_to_casadi",
    "sympy_to_casadi": "sympy_to_casadi",
}

if TYPE_CHECKING:  # for type checkers and editors: the eager imports
    from .c_export import CExport, CFunctionInfo, export_c, model_function_names
    from .sympy_to_casadi import UnsupportedSymPyError, sympy_to_casadi


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


class _Package(types.ModuleType):
    """The package's module type: the function ``sympy_to_casadi`` keeps its name.

    Importing the module of the same name would otherwise bind the module to it.
    """

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "sympy_to_casadi" and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


__all__ = [
    "CExport",
    "CFunctionInfo",
    "UnsupportedSymPyError",
    "export_c",
    "model_function_names",
    "sympy_to_casadi",
]
