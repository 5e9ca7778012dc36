"""python-control, imported on first use (it costs about 0.9 s: scipy.signal, matplotlib).

The default simulation needs none of it: the first-order servo ``1 / (T s + 1)`` is
realised directly (:mod:`.motor`), and so is the default (prototype) first-order velocity
filter given by its cut-off (:mod:`.sensors`); the ideal sensors have no filter. A user's LTI
object (a servo or a velocity filter) implies python-control is already imported, so
:func:`is_lti` answers without importing it.
"""

from __future__ import annotations

import sys
from types import ModuleType
from typing import Any

__all__ = ["python_control", "is_lti"]


def python_control() -> ModuleType:
    """The ``control`` module, imported now if it was not yet.

    Returns
    -------
    types.ModuleType
        python-control.
    """
    import control as ct

    return ct


def is_lti(value: Any) -> bool:
    """Whether ``value`` is a python-control LTI object (never imports python-control).

    Parameters
    ----------
    value : object
        Anything (a servo, a filter, a number).

    Returns
    -------
    bool
        ``False`` whenever python-control is not imported: then nothing is one.
    """
    ct = sys.modules.get("control")
    return ct is not None and isinstance(value, ct.LTI)
