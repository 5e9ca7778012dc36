"""A batched coordinate search for controller gains.

Gains are retuned for a simulated plant by minimising a cost over simulated runs
(path error, penalties for divergence or saturation). Such costs are non-smooth (a run
that diverges costs ``inf``) and each evaluation is a whole simulation, so the search
evaluates a grid of values per coordinate in one batched call (the simulator runs
batches far faster than one run at a time) and narrows the grid each round. It is a
derivative-free pattern search: simple, robust to ``inf``, deterministic.

Positive ranges are searched on a log scale, ranges that contain or are below zero on a
linear scale.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .._validate import positive, positive_int, real

__all__ = ["SearchResult", "coordinate_search", "MAX_GRID"]


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`coordinate_search` (SciPy's ``OptimizeResult`` vocabulary).

    Attributes
    ----------
    x : numpy.ndarray
        Best gains found.
    fun : float
        Cost at ``x``.
    x0 : numpy.ndarray
        Starting gains; ``fun0`` their cost.
    fun0 : float
    names : tuple of str
        Gain names.
    nit : int
        Rounds done (begun).
    nfev : int
        Cost evaluations (single gain vectors) used.
    success : bool
        Whether a finite cost was found.
    message : str
    history : list of tuple
        ``(round, coordinate name, best value, best cost)`` after each coordinate sweep.
    """

    x: np.ndarray
    fun: float
    x0: np.ndarray
    fun0: float
    names: tuple[str, ...]
    nit: int
    nfev: int
    success: bool
    message: str
    history: list[tuple[int, str, float, float]] = field(default_factory=list)


def _grid(lo: float, hi: float, centre: float, width: float, n: int) -> np.ndarray:
    """Return n values around ``centre`` within [lo, hi]; log-spaced if the range is positive."""
    if lo > 0:
        c = np.log(centre)
        vals = np.exp(np.linspace(c - width, c + width, n))
    else:
        half = width * (hi - lo) / 2
        vals = np.linspace(centre - half, centre + half, n)
    # the centre is always a candidate, exactly once: a grid point meant to be the centre
    # (odd n) comes out of exp(log(centre)) a rounding off it (0.49999999999999994 for 0.5
    # with numpy 2), and would otherwise be simulated beside the centre itself
    vals[np.isclose(vals, centre, rtol=1e-12, atol=0.0)] = centre
    return np.unique(np.clip(np.r_[vals, centre], lo, hi))


#: Largest grid per coordinate and sweep of :func:`coordinate_search`.
MAX_GRID = 10_000


def coordinate_search(
    cost: Callable[[np.ndarray], np.ndarray],
    x0: Sequence[float],
    bounds: Sequence[tuple[float, float]],
    *,
    names: Sequence[str] | None = None,
    n_rounds: int = 3,
    n_grid: int = 7,
    width: float = 1.5,
    shrink: float = 0.5,
    max_evals: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> SearchResult:
    """Minimise ``cost`` by batched coordinate sweeps that narrow each round.

    Parameters
    ----------
    cost : callable
        ``cost(X) -> c`` with ``X`` of shape (m, n) (m gain vectors) returning m costs;
        ``inf`` or ``nan`` marks a failed run (treated as ``inf``).
    x0 : sequence of float
        Starting gains (must lie within ``bounds``).
    bounds : sequence of (low, high)
        Search range per gain. A range with ``low > 0`` is searched in log space.
    names : sequence of str, optional
        Gain names, for the history and messages.
    n_rounds : int
        Sweeps over all coordinates.
    n_grid : int
        Grid values per coordinate per sweep (>= 3).
    width : float
        Initial half-width: in natural-log units for log ranges (1.5 is a factor of
        e^1.5 = 4.5 each way), or as a fraction of the range for linear ones.
    shrink : float
        Factor applied to ``width`` after each round, in (0, 1).
    max_evals : int, optional
        Cost evaluations allowed, the start included. Given, the search goes on after
        ``n_rounds`` with further narrowing rounds until they are spent, the last sweep's
        grid thinned (evenly) to the evaluations left; ``n_rounds`` rounds are cut short
        if they do not fit. The current value of a coordinate is never re-evaluated (its
        cost is the best so far).
    progress : callable, optional
        Called with a one-line status after each coordinate sweep.

    Returns
    -------
    SearchResult

    Raises
    ------
    ValueError
        For inconsistent sizes, bounds, non-finite ``x0`` or settings out of range.
    """
    x, bounds, names, width, cap = _check_search(
        x0, bounds, names, n_rounds, n_grid, width, shrink, max_evals
    )
    n = x.size

    def evaluate(X: np.ndarray) -> np.ndarray:
        c = np.asarray(cost(X), dtype=float).reshape(-1)
        if c.size != X.shape[0]:
            raise ValueError(f"cost returned {c.size} values for {X.shape[0]} gain vectors")
        return np.where(np.isfinite(c), c, np.inf)

    fun0 = float(evaluate(x[None, :])[0])
    best, nfev = fun0, 1
    history: list[tuple[int, str, float, float]] = []
    w = float(width)
    rnd = 0
    while True:
        if cap is None and rnd == n_rounds:
            break
        if cap is not None and nfev >= cap:
            break
        rnd += 1
        swept = 0
        for i in range(n):
            lo, hi = bounds[i]
            centre = x[i] if (lo <= 0 or x[i] > 0) else lo
            vals = _grid(lo, hi, centre, w, n_grid)
            vals = vals[vals != x[i]]  # the current point's cost is known: best
            if cap is not None and vals.size > cap - nfev:
                keep = np.unique(np.round(np.linspace(0, vals.size - 1, cap - nfev)))
                vals = vals[keep.astype(int)]
            if vals.size == 0:  # the grid collapsed onto the current value
                continue
            swept += vals.size
            X = np.tile(x, (vals.size, 1))
            X[:, i] = vals
            c = evaluate(X)
            nfev += vals.size
            j = int(np.argmin(c))
            if c[j] < best:
                best, x = float(c[j]), X[j].copy()
            history.append((rnd, names[i], float(x[i]), best))
            if progress is not None:
                total = n_rounds if cap is None else "..."
                progress(f"round {rnd}/{total} {names[i]} = {x[i]:.4g}: cost {best:.4g}")
        w *= shrink
        if swept == 0:  # every grid collapsed: nothing left to try
            break
    success = bool(np.isfinite(best))
    message = (
        f"cost {fun0:.4g} -> {best:.4g} in {nfev} evaluations"
        if success
        else "no gain vector gave a finite cost"
    )
    return SearchResult(
        x=x,
        fun=best,
        x0=np.asarray(x0, dtype=float),
        fun0=fun0,
        names=names,
        nit=rnd,
        nfev=nfev,
        success=success,
        message=message,
        history=history,
    )


def _check_search(
    x0: Sequence[float],
    bounds: Sequence[tuple[float, float]],
    names: Sequence[str] | None,
    n_rounds: int,
    n_grid: int,
    width: float,
    shrink: float,
    max_evals: int | None,
) -> tuple[np.ndarray, list[tuple[float, float]], tuple[str, ...], float, int | None]:
    """Validate :func:`coordinate_search`'s inputs; the start, bounds, names, width, cap."""
    x = np.asarray(x0, dtype=float).copy()
    n = x.size
    bounds = [(float(lo), float(hi)) for lo, hi in bounds]
    names = tuple(names) if names is not None else tuple(f"x{i}" for i in range(n))
    if len(bounds) != n or len(names) != n:
        raise ValueError(f"x0 has {n} gains but bounds has {len(bounds)}, names {len(names)}")
    for name, v, (lo, hi) in zip(names, x, bounds, strict=True):
        real(f"x0[{name}]", v)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"bounds for {name} must be finite with low < high, got {(lo, hi)}")
        if not lo <= v <= hi:
            raise ValueError(f"x0[{name}] = {v!r} lies outside its bounds {(lo, hi)}")
    n_grid = positive_int("n_grid", n_grid)  # 3.5 was a TypeError naming nothing
    n_rounds = positive_int("n_rounds", n_rounds)
    if not 3 <= n_grid <= MAX_GRID:  # 10**9 was built, then swept: no end in sight
        raise ValueError(f"n_grid must be >= 3 and <= {MAX_GRID}, got {n_grid}")
    width = positive("width", width)  # NaN and negative widths 'succeeded' on nothing
    if not 0 < shrink < 1:
        raise ValueError(f"shrink must lie in (0, 1), got {shrink}")
    if n_rounds < 1:
        raise ValueError(f"n_rounds must be >= 1, got {n_rounds}")
    if max_evals is not None and (
        isinstance(max_evals, bool) or not float(max_evals).is_integer() or max_evals < 1
    ):
        raise ValueError(f"max_evals must be a positive integer, got {max_evals!r}")
    cap = int(max_evals) if max_evals is not None else None
    return x, bounds, names, width, cap
