r"""Piecewise-cubic paths as data: a table the compiled loop reads at run time.

A waypoint spline (:func:`~cobot_design.paths.curves.waypoint_spline`) is stored as a
table of cells, cell ``i`` holding its start ``s_i`` and the cubic coefficients of both
coordinates,

.. math:: P(s) = c_{3} (s - s_i)^3 + c_{2} (s - s_i)^2 + c_{1} (s - s_i) + c_{0},
          \qquad s_i \le s < s_{i+1},

with its derivatives ``dP = (3 c_3 u + 2 c_2) u + c_1`` and ``ddP = 6 c_3 u + 2 c_2``
(``u = s - s_i``). The expression graph is the same for every table of a given
*capacity* (the number of cells it can hold; tables are padded to the next capacity of
:data:`CAPACITIES`): the cell is found by two CasADi linear interpolants whose grids
and values are inputs (``parametric``), the first mapping ``s`` to its fractional cell
index over the knots (binary search), the second reading the cell's row at that integer
index (an exact, computed lookup). So one compiled simulation loop serves every
waypoint file of a capacity, and neither its C source nor its compile time grows with
the number of waypoints.

Units: m for the points; ``s`` is the path parameter (chord length, m, for waypoint
splines).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

__all__ = ["SplineTable", "CAPACITIES"]

#: Table capacities (cells); a spline of ``n`` cells uses the smallest that holds it.
CAPACITIES = (64, 512, 4096)

_ROW = 9  # s_i, then (c3, c2, c1, c0) for x and for y


def _interpolants(capacity: int) -> tuple[ca.Function, ca.Function]:
    locate = ca.interpolant(
        f"spline_locate_{capacity}", "linear", [capacity + 1], 1, {"lookup_mode": ["binary"]}
    )
    row = ca.interpolant(
        f"spline_row_{capacity}", "linear", [capacity], _ROW, {"lookup_mode": ["exact"]}
    )
    return locate, row


@dataclass(frozen=True)
class SplineTable:
    """Cells of a piecewise-cubic planar path, padded to a fixed capacity.

    Parameters
    ----------
    knots : numpy.ndarray, (n + 1,)
        Strictly increasing cell boundaries ``s_0 < ... < s_n``.
    coefficients : numpy.ndarray, (4, n, 2)
        Cubic coefficients per cell and coordinate, highest power first (SciPy's
        ``CubicSpline.c`` layout), in powers of ``s - s_i``.
    closed : bool
        Periodic path: ``s`` is wrapped into ``[s_0, s_n)``.

    Attributes
    ----------
    capacity : int
        Cells the padded table holds (see :data:`CAPACITIES`).
    data : numpy.ndarray
        The flat runtime vector (:meth:`data_size` entries) that :meth:`evaluate` reads.

    Raises
    ------
    ValueError
        Knots not strictly increasing, shapes that disagree, non-finite entries, or more
        cells than the largest capacity.
    """

    knots: np.ndarray
    coefficients: np.ndarray
    closed: bool
    capacity: int = field(init=False)
    data: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        knots = np.asarray(self.knots, dtype=float).ravel()
        c = np.asarray(self.coefficients, dtype=float)
        n = knots.size - 1
        if n < 1 or c.shape != (4, n, 2):
            raise ValueError(
                f"a spline table needs n + 1 knots and (4, n, 2) coefficients, "
                f"got {knots.size} knots and {c.shape}"
            )
        if not (np.isfinite(knots).all() and np.isfinite(c).all()):
            raise ValueError("spline table entries must be finite")
        if not np.all(np.diff(knots) > 0):
            raise ValueError("spline knots must be strictly increasing")
        fits = [k for k in CAPACITIES if k >= n]
        if not fits:
            raise ValueError(
                f"a path of {n} segments exceeds the largest spline table "
                f"({CAPACITIES[-1]} segments)"
            )
        cap = fits[0]
        # pad: knots continue past s_n with unit steps, rows repeat the last cell (never
        # selected: s is clamped or wrapped into [s_0, s_n] before the lookup)
        pad = knots[-1] + np.arange(1, cap - n + 1, dtype=float)
        k_full = np.concatenate([knots, pad])
        rows = np.empty((cap, _ROW))
        rows[:n, 0] = knots[:-1]
        rows[:n, 1:5] = c[:, :, 0].T
        rows[:n, 5:9] = c[:, :, 1].T
        rows[n:] = rows[n - 1]
        data = np.concatenate(
            [
                k_full,
                np.arange(cap + 1, dtype=float),
                np.arange(cap, dtype=float),
                rows.ravel(),
                [knots[0], knots[-1], float(n)],
            ]
        )
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "capacity", cap)
        object.__setattr__(self, "data", data)

    @staticmethod
    def data_size(capacity: int) -> int:
        """Length of :attr:`data` for a table of ``capacity`` cells.

        Parameters
        ----------
        capacity : int
            One of :data:`CAPACITIES`.

        Returns
        -------
        int
            ``(capacity + 1)`` knots, ``capacity + 1`` cell indices, ``capacity`` row
            indices, ``9 capacity`` row entries, and ``(s_0, s_n, n)``.
        """
        return (capacity + 1) * 2 + capacity * (1 + _ROW) + 3

    @staticmethod
    def evaluate(
        s: ca.SX | ca.MX, data: ca.SX | ca.MX | ca.DM, capacity: int, closed: bool
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``P(s)``, ``dP/ds`` and ``d2P/ds2`` read from a table given as data.

        Parameters
        ----------
        s : casadi.SX or casadi.MX
            Path parameter (scalar).
        data : casadi.SX, casadi.MX or casadi.DM
            A table's :attr:`data` (a symbol for a runtime input, or numbers).
        capacity : int
            The table's capacity (fixes the graph).
        closed : bool
            Wrap ``s`` periodically (else it is clamped to ``[s_0, s_n]``).

        Returns
        -------
        P, dP, ddP : casadi.SX or casadi.MX, (2, 1)
            Point (m), first and second derivative with respect to ``s``.
        """
        cap = capacity
        locate, row = _interpolants(cap)
        o = 0
        knots = data[o : o + cap + 1]
        o += cap + 1
        index = data[o : o + cap + 1]
        o += cap + 1
        row_grid = data[o : o + cap]
        o += cap
        rows = data[o : o + _ROW * cap]
        o += _ROW * cap
        # casadi's stubs type Function.__call__ one symbol kind at a time, not SX | MX | DM
        return _cubic(
            s,
            data[o],
            data[o + 1],
            data[o + 2],
            closed,
            lambda u: locate(u, knots, index),  # type: ignore[arg-type]
            lambda i: row(i, row_grid, rows),  # type: ignore[arg-type]
        )

    def functions(self, name: str) -> dict[str, ca.Function]:
        """``P``, ``dP`` and ``ddP`` of this table as ``casadi.Function`` of ``s``.

        The table is held inside two interpolants (not as graph constants), so the
        Functions stay small and fast to evaluate for any number of cells; they give the
        same numbers as :meth:`evaluate` on :attr:`data`.

        Parameters
        ----------
        name : str
            Prefix of the Function names (a C identifier).

        Returns
        -------
        dict of str to casadi.Function
            ``{"P": s -> X, "dP": s -> dX, "ddP": s -> ddX}``.
        """
        cap, n = self.capacity, self.knots.size - 1
        o = 2 * (cap + 1) + cap
        k_full = self.data[: cap + 1].tolist()
        locate = ca.interpolant(
            f"{name}_locate",
            "linear",
            [k_full],
            np.arange(cap + 1, dtype=float).tolist(),
            {"lookup_mode": ["binary"]},
        )
        row = ca.interpolant(
            f"{name}_row",
            "linear",
            [np.arange(cap, dtype=float).tolist()],
            self.data[o : o + _ROW * cap].tolist(),
            {"lookup_mode": ["exact"]},
        )
        s = ca.SX.sym("s")
        P, dP, ddP = _cubic(
            s, float(self.knots[0]), float(self.knots[-1]), float(n), self.closed, locate, row
        )
        return {
            "P": ca.Function(f"{name}_P", [s], [P], ["s"], ["X"]),
            "dP": ca.Function(f"{name}_dP", [s], [dP], ["s"], ["dX"]),
            "ddP": ca.Function(f"{name}_ddP", [s], [ddP], ["s"], ["ddX"]),
        }


def _cubic(s, s_first, s_last, n_cells, closed, locate, row):
    """The cell's cubic at ``s``: wrap or clamp, locate the cell, read its row."""
    if closed:
        period = s_last - s_first
        u = s - s_first
        u = s_first + u - ca.floor(u / period) * period
    else:
        u = ca.fmin(ca.fmax(s, s_first), s_last)
    i = ca.floor(locate(u))
    i = ca.fmin(ca.fmax(i, 0), n_cells - 1)
    r = row(i)
    ds = u - r[0]
    out = []
    for c in (r[1:5], r[5:9]):  # x, y: Horner form of the cubic and its derivatives
        out.append(
            (
                ((c[0] * ds + c[1]) * ds + c[2]) * ds + c[3],
                (3 * c[0] * ds + 2 * c[1]) * ds + c[2],
                6 * c[0] * ds + 2 * c[1],
            )
        )
    (px, dpx, ddpx), (py, dpy, ddpy) = out
    return ca.vertcat(px, py), ca.vertcat(dpx, dpy), ca.vertcat(ddpx, ddpy)
