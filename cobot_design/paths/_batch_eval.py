r"""A curve's ``P(s)`` and ``dP/ds`` at many parameters at once, in numpy.

A time-indexed reference of a long run needs the curve at millions of parameters
(:meth:`~cobot_design.paths.reference.JointPath.time_indexed`). Evaluating the curve's
CasADi Functions through ``Function.map`` costs about 100 ns per point and per
Function (CasADi's per-element call, whatever the expression), and building the map
for each block of samples as much again. Here the same Functions are evaluated over a
whole vector in numpy, from their own graphs, never from a second copy of the
equations:

- a closed-form curve (an ``SXFunction`` of the parameter, e.g. the paper's presets,
  Eqs. (11) and (12) of [1]_): the Function ``s -> [P; dP/ds]`` (their shared terms
  once) has its instruction list replayed with one numpy operation per instruction over
  the whole vector (:func:`sx_numpy`), the same IEEE operations in the same order as
  CasADi's virtual machine;
- a waypoint spline: its :class:`~cobot_design.paths.spline_table.SplineTable` read as
  the compiled loop reads it (cell located by the knots, Horner form of the cubic and
  of its derivative, :mod:`cobot_design.paths.spline_table`);
- anything else (an instruction :func:`sx_numpy` does not know, an ``MXFunction``):
  ``Function.map`` of a fixed block size, built once per Function holding
  :data:`~cobot_design._threads.CASADI_LOCK` and cached, the tail of the vector padded.

``tests/paths/test_batch_eval.py`` compares each route with the Functions' own
evaluation. Units: those of the curve (m, m per unit of ``s``).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import casadi as ca
import numpy as np

from .._threads import CASADI_LOCK
from ..codegen._sx_numpy import NumpyEvaluator
from .curves import Curve
from .spline_table import SplineTable

__all__ = ["curve_evaluator", "sx_numpy", "spline_numpy", "mapped_numpy", "MAP_BLOCK"]

#: Points per call of the cached mapped Function of the fallback route.
MAP_BLOCK = 4096


def sx_numpy(f: ca.Function) -> Callable[[np.ndarray], np.ndarray] | None:
    """``f`` of one scalar input over a vector by its own instruction list, or ``None``.

    Parameters
    ----------
    f : casadi.Function
        One scalar input, one dense column output.

    Returns
    -------
    callable or None
        ``g(s)``, ``s`` (n,) to ``(n, n_out)``, replaying ``f`` with one numpy operation
        per instruction (:class:`~cobot_design.codegen._sx_numpy.NumpyEvaluator`);
        ``None`` when ``f`` is not an SX Function or holds an operation without a numpy
        counterpart there (a call of another Function, e.g. an interpolant).
    """
    try:
        ev = NumpyEvaluator(f)
    except NotImplementedError:
        return None

    def g(s: np.ndarray) -> np.ndarray:
        return ev(np.asarray(s, dtype=float).reshape(1, -1))[0].T

    return g


def spline_numpy(table: SplineTable) -> Callable[[np.ndarray], np.ndarray]:
    """``P`` and ``dP/ds`` of a spline table over a vector, as the compiled loop reads them.

    The parameter is wrapped (closed) or clamped (open) into ``[s_0, s_n]``, the cell is
    the last knot at or below it (clamped to the ``n`` cells), and the cubic and its
    derivative are the Horner forms of :mod:`cobot_design.paths.spline_table`.

    Parameters
    ----------
    table : SplineTable

    Returns
    -------
    callable
        ``s`` (n,) to ``(n, 4)``: the point ``P`` (m) then the tangent ``dP/ds`` (m per
        unit of ``s``).
    """
    knots = table.knots
    c = table.coefficients  # (4, n, 2), highest power first
    s_first, s_last, n_cells = float(knots[0]), float(knots[-1]), knots.size - 1

    def PdP(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float).ravel()
        if table.closed:
            period = s_last - s_first
            u = s - s_first
            u = s_first + u - np.floor(u / period) * period
        else:
            u = np.fmin(np.fmax(s, s_first), s_last)
        i = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, n_cells - 1)
        ds = (u - knots[i])[:, None]
        c3, c2, c1, c0 = c[0, i], c[1, i], c[2, i], c[3, i]
        out = np.empty((s.size, 4))
        out[:, :2] = ((c3 * ds + c2) * ds + c1) * ds + c0
        out[:, 2:] = (3 * c3 * ds + 2 * c2) * ds + c1
        return out

    return PdP


def mapped_numpy(f: ca.Function, block: int = MAP_BLOCK) -> Callable[[np.ndarray], np.ndarray]:
    """``f`` of one scalar input over a vector through one cached ``Function.map``.

    Parameters
    ----------
    f : casadi.Function
        One scalar input, one output.
    block : int
        Points per call of the mapped Function (built once, here).

    Returns
    -------
    callable
        ``g(s)``, ``s`` (n,) to ``(n, n_out)`` (the output densified, column-major).
    """
    with CASADI_LOCK:  # builds a mapped Function: CasADi construction, one thread
        fm = f.map(block)
    n_out = f.numel_out(0)

    def g(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float).ravel()
        out = np.empty((s.size, n_out))
        for lo in range(0, s.size, block):
            part = s[lo : lo + block]
            arg = np.zeros((1, block))
            arg[0, : part.size] = part
            arg[0, part.size :] = part[-1]
            out[lo : lo + part.size] = fm(arg).full().T[: part.size].reshape(part.size, n_out)
        return out

    return g


_CACHE: OrderedDict[str, Callable[[np.ndarray], np.ndarray]] = OrderedDict()
_CACHE_SIZE = 32


def _joint_function(curve: Curve) -> ca.Function:
    """``s -> [P(s); dP/ds(s)]`` (4, 1) from the curve's own Functions, shared terms once."""
    s = ca.SX.sym("s")
    out = ca.vertcat(curve.functions["P"](s), curve.functions["dP"](s))
    if hasattr(ca, "cse"):  # the sin/cos of a preset's P and dP evaluated once
        out = ca.cse(out)
    return ca.Function(f"{curve.functions['P'].name()}_PdP", [s], [ca.densify(out)])


def curve_evaluator(curve: Curve) -> Callable[[np.ndarray], np.ndarray]:
    """Vector evaluator of ``curve``'s point and tangent (cached by the curve's key).

    Parameters
    ----------
    curve : Curve

    Returns
    -------
    callable
        ``g(s)``, parameters (n,) to ``(n, 4)``: ``P(s)`` (m) in columns 0-1 and
        ``dP/ds`` (m per unit of ``s``) in columns 2-3, by the route of the module
        notes.
    """
    key = curve.key
    with CASADI_LOCK:  # builds graphs; threads of a batch share one evaluator
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
        if curve.table is not None:
            ev = spline_numpy(curve.table)
        else:
            f = _joint_function(curve)
            ev = sx_numpy(f) or mapped_numpy(f)
        _CACHE[key] = ev
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
        return ev
