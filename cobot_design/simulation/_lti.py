"""python-control, imported on first use (it costs about 0.9 s: scipy.signal, matplotlib).

The default simulation needs none of it: the first-order servo ``1 / (T s + 1)`` is
realised directly (:mod:`.motor`), and so is the default (prototype) first-order velocity
filter given by its cut-off (:mod:`.sensors`); the ideal sensors have no filter. A user's LTI
object (a servo or a velocity filter) implies python-control is already imported, so
:func:`is_lti` answers without importing it; :func:`stable_strictly_proper` checks one (the
servo's and the filter's requirements are the same: a continuous, SISO, strictly proper,
stable system).
"""

from __future__ import annotations

import sys
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import control

__all__ = ["python_control", "is_lti", "stable_strictly_proper"]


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


def stable_strictly_proper(name: str, system: Any, why: str = "") -> control.StateSpace:
    """The state space of a continuous-time, SISO, strictly proper, stable LTI object.

    Parameters
    ----------
    name : str
        What ``system`` is, for the messages (``"servo"``, ``"velocity filter"``).
    system : control.TransferFunction or control.StateSpace
        The system to check (:func:`is_lti` of it is true).
    why : str
        Why it must be strictly proper, appended to that message (e.g. ``" (the speed
        cannot jump)"``).

    Returns
    -------
    control.StateSpace
        ``control.ss(system)``: at least one state, ``D = 0``, every pole in the open
        left half-plane.

    Raises
    ------
    ValueError
        Naming ``name`` and the offending property: discrete time, not SISO, improper
        (more zeros than poles), a static gain or ``D != 0``, a pole with a real part
        ``>= 0``.
    """
    ct = python_control()
    if not isinstance(system, (ct.TransferFunction, ct.StateSpace)):
        raise ValueError(
            f"{name} must be a transfer function or state space, got {type(system).__name__}"
        )
    if not system.isctime():
        raise ValueError(f"{name} must be continuous-time, got dt={system.dt!r}")
    if system.ninputs != 1 or system.noutputs != 1:
        raise ValueError(
            f"{name} must be SISO, got {system.ninputs} inputs, {system.noutputs} outputs"
        )
    if isinstance(system, ct.TransferFunction):  # control.ss refuses it deep inside
        coefficients = (system.num[0][0], system.den[0][0])
        num, den = (np.trim_zeros(np.ravel(c).astype(float), "f") for c in coefficients)
        if num.size > den.size:
            raise ValueError(
                f"{name} must be proper (no more zeros than poles), got numerator "
                f"{num.tolist()} over denominator {den.tolist()}"
            )
    ss = ct.ss(system)
    A, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (ss.A, ss.D))
    if A.size == 0:
        raise ValueError(f"{name} must be strictly proper{why}, got the static gain {D.item()!r}")
    if np.any(np.abs(D) > 0):
        raise ValueError(f"{name} must be strictly proper{why}, got D = {D}")
    poles = np.linalg.eigvals(A)
    if not np.all(poles.real < 0):  # a NaN pole too
        raise ValueError(f"{name} must be stable, poles {poles}")
    return ss
