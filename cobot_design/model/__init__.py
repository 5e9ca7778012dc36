"""Numeric model layer: CasADi Functions bound to parameters, numpy in and out."""

from .numeric import NumericModel, numeric_model

__all__ = ["NumericModel", "numeric_model"]
