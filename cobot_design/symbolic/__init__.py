"""Symbolic (SymPy) layer: derivation of the cobot's equations and their report."""

from .derive import SymbolicModel, derive

__all__ = ["SymbolicModel", "derive"]
