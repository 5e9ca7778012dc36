r"""Parametric end-effector curves as CasADi Functions of a scalar parameter ``s``.

A :class:`Curve` is a planar path ``P(s)`` (m) for ``s`` in ``[s0, s1]``, with its first
and second derivatives obtained by automatic differentiation, so one definition serves
numpy evaluation, simulation graphs (the human model, the nearest-point search, the
path-indexed reference) and C export. For the paper's presets the parameter *is* time
(``s = t``, Eqs. (11) and (12) of [1]_); a time-indexed reference of any other curve runs
its parameter uniformly over the duration ``t_f``:
``s(t) = s0 + (s1 - s0) t / t_f``.

Curves come from

- :func:`parametric_curve`: any expression builder ``s -> (x, y)`` or CasADi Function;
- :func:`waypoint_spline`: a cubic spline through waypoints, parametrised by chord
  length (m), natural or periodic;
- :func:`from_experiment`: the paper's circle and ellipse
  (:mod:`cobot_design.paths.presets`);
- :func:`load_curve`: a CSV/text file of waypoints ``x, y`` (one per line, m).

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._io import read_text_file
from .._threads import CASADI_LOCK
from .._validate import positive, real, real_array
from ._derivatives import derivative_functions
from .presets import PaperExperiment, get_experiment
from .spline_table import CAPACITIES, SplineTable

__all__ = [
    "Curve",
    "parametric_curve",
    "waypoint_spline",
    "from_experiment",
    "load_curve",
    "check_waypoint_count",
    "check_extent",
    "CLOSURE_TOL",
    "MAX_PATH_FILE_BYTES",
    "MAX_WAYPOINTS",
]


@dataclass(frozen=True)
class Curve:
    """A planar parametric path ``P(s)`` with derivatives, as CasADi Functions.

    Attributes
    ----------
    name : str
        Label used in results and file names.
    s0, s1 : float
        Parameter range, ``s0 < s1``.
    closed : bool
        Whether ``P(s + (s1 - s0)) = P(s)`` (the path is a loop, evaluated periodically).
    t_f : float
        Default duration of a time-indexed traversal, s.
    functions : dict of str to casadi.Function
        ``P(s) -> X`` (m), ``dP(s) -> dX`` (m per unit of s), ``ddP(s) -> ddX``.
    q0 : numpy.ndarray or None
        A suggested initial pose (the paper's Tables 2 and 3 for the presets), rad.
    table : SplineTable or None
        For a piecewise-cubic path (a waypoint spline), its cells as data: the compiled
        simulation loop then reads them at run time instead of compiling them in
        (:mod:`~cobot_design.paths.spline_table`); ``None`` for a closed-form curve.
    """

    name: str
    s0: float
    s1: float
    closed: bool
    t_f: float
    functions: dict[str, ca.Function] = field(repr=False)
    q0: np.ndarray | None = field(default=None, repr=False)
    table: SplineTable | None = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s0, s1 = real("curve s0", self.s0), real("curve s1", self.s1)
        if not s0 < s1:
            raise ValueError(
                f"curve parameter range must satisfy s0 < s1, got s0={self.s0!r}, s1={self.s1!r}"
            )
        object.__setattr__(self, "s0", s0)
        object.__setattr__(self, "s1", s1)
        object.__setattr__(self, "t_f", positive("t_f", self.t_f))

    @property
    def rate(self) -> float:
        """Parameter speed ``ds/dt`` of the default time-indexed traversal."""
        return (self.s1 - self.s0) / self.t_f

    def s_of_t(self, t: float | np.ndarray) -> np.ndarray:
        """Parameter of the default time-indexed traversal, ``s0 + rate t``.

        Parameters
        ----------
        t : float or array_like
            Time(s), s, any shape.

        Returns
        -------
        numpy.ndarray
            Parameter(s), same shape as ``t`` (0-d for a scalar); not clipped to
            ``[s0, s1]``.
        """
        return self.s0 + self.rate * np.asarray(t, dtype=float)

    def _eval(self, key: str, s: float | np.ndarray) -> np.ndarray:
        arr = real_array("s", s)
        f = self.functions[key]
        if arr.ndim == 0:
            return np.array(f(float(arr))).ravel()
        with CASADI_LOCK:  # builds a mapped Function: CasADi construction, one thread
            fm = f.map(arr.size)
        out = np.array(fm(arr.reshape(1, -1)))
        return out.T.reshape(*arr.shape, 2)

    def P(self, s: float | np.ndarray) -> np.ndarray:
        """Point(s) ``P(s)`` of the curve.

        Parameters
        ----------
        s : float or array_like
            Curve parameter(s), any shape; must be finite.

        Returns
        -------
        numpy.ndarray
            Points, m: shape (2,) for a scalar ``s``, ``s.shape + (2,)`` otherwise.
        """
        return self._eval("P", s)

    def dP(self, s: float | np.ndarray) -> np.ndarray:
        """Tangent(s) ``dP/ds``.

        Parameters
        ----------
        s : float or array_like
            Curve parameter(s), any shape; must be finite.

        Returns
        -------
        numpy.ndarray
            Tangents, m per unit of ``s``: shape (2,) for a scalar ``s``,
            ``s.shape + (2,)`` otherwise.
        """
        return self._eval("dP", s)

    def ddP(self, s: float | np.ndarray) -> np.ndarray:
        """Second derivative(s) ``d^2P/ds^2``.

        Parameters
        ----------
        s : float or array_like
            Curve parameter(s), any shape; must be finite.

        Returns
        -------
        numpy.ndarray
            Second derivatives, m per unit of ``s`` squared: shape (2,) for a scalar
            ``s``, ``s.shape + (2,)`` otherwise.
        """
        return self._eval("ddP", s)

    def dense(self, n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
        """Sample ``n`` parameters uniformly over ``[s0, s1]`` (cached per ``n``).

        Parameters
        ----------
        n : int
            Number of samples, ends included.

        Returns
        -------
        s : numpy.ndarray, shape (n,)
            The parameters (read-only).
        P : numpy.ndarray, shape (n, 2)
            The points ``P(s)``, m (read-only).
        """
        if n not in self._cache:
            s = np.linspace(self.s0, self.s1, n)
            P = self.P(s)
            s.setflags(write=False)
            P.setflags(write=False)
            self._cache[n] = (s, P)
        return self._cache[n]

    @property
    def key(self) -> str:
        """16 hex digits of SHA-256 over the graph of ``P`` and the range (cached).

        Two curves with the same key give the same compiled step (the simulation's
        structure key and its path caches use it).
        """
        if "key" not in self._cache:
            h = hashlib.sha256(self.functions["P"].serialize().encode())
            h.update(repr((self.s0, self.s1, self.closed, self.t_f)).encode())
            self._cache["key"] = h.hexdigest()[:16]
        return self._cache["key"]

    def ends(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The two ends and the speed of the parameter at the last (cached).

        Returns
        -------
        start, end : numpy.ndarray, shape (2,)
            ``P(s0)`` and ``P(s1)``, m.
        speed_end : float
            ``|dP/ds(s1)|``, m per unit of ``s``.
        """
        if "ends" not in self._cache:
            self._cache["ends"] = (
                self.P(self.s0),
                self.P(self.s1),
                float(np.linalg.norm(self.dP(self.s1))),
            )
        return self._cache["ends"]

    def length(self, n: int = 4001) -> float:
        """Arc length of the curve over ``[s0, s1]``.

        Parameters
        ----------
        n : int
            Number of samples of ``|dP/ds|`` for the trapezoidal rule.

        Returns
        -------
        float
            Arc length, m.
        """
        s = np.linspace(self.s0, self.s1, n)
        speed = np.linalg.norm(self.dP(s), axis=-1)
        # the trapezoidal rule as numpy's trapezoid writes it (numpy < 2 has only trapz)
        return float((np.diff(s) * (speed[1:] + speed[:-1]) / 2.0).sum())

    def nearest(self, X: np.ndarray, n: int = 2001) -> float:
        """Parameter of the point of the curve nearest to ``X`` (dense search + Newton).

        Parameters
        ----------
        X : array_like, shape (2,)
            End-effector point, m.
        n : int
            Number of samples for the initial dense search (see :meth:`dense`).

        Returns
        -------
        float
            Parameter ``s`` in ``[s0, s1]`` after four Newton steps on
            ``|X - P(s)|^2 / 2`` (stopped where ``dP/ds = 0`` and the step is undefined,
            e.g. at an ease-in end ``P = P(s0) + a (s - s0)^2``). On a closed curve the
            seam ``P(s1) = P(s0)`` is the start of the lap: a point there (within half a
            dense step before it) maps to ``s0``, not to ``s1`` (where a run's progress
            would already be 100 %).
        """
        X = np.asarray(X, dtype=float).reshape(2)
        s, P = self.dense(n)
        if self.closed:  # the last sample repeats the first: rounding chose it at the seam
            s, P = s[:-1], P[:-1]
        i = int(np.argmin(np.sum((P - X) ** 2, axis=1)))
        si = float(s[i])
        for _ in range(4):  # Newton on g(s) = |X - P(s)|^2 / 2
            d = X - self.P(si)
            dP, ddP = self.dP(si), self.ddP(si)
            g1 = -d @ dP
            g2 = max(dP @ dP - d @ ddP, 0.5 * (dP @ dP))
            if not g2 > 0.0:  # dP = 0 (an ease-in end): no step defined, keep the estimate
                break  # (derivations/nearest_point_zero_speed.md, section 1)
            si = float(np.clip(si - g1 / g2, self.s0, self.s1))
        return si


def _safe_name(name: str) -> str:
    out = "".join(c if c.isalnum() else "_" for c in name)
    return out if out and out[0].isalpha() else "c_" + out


def parametric_curve(
    expression: Callable[[ca.SX], object] | ca.Function,
    s0: float,
    s1: float,
    *,
    t_f: float | None = None,
    closed: bool = False,
    name: str = "curve",
    q0: np.ndarray | None = None,
) -> Curve:
    """Build a :class:`Curve` from an expression of the parameter.

    Parameters
    ----------
    expression : callable or casadi.Function
        ``s -> (x, y)`` written with CasADi operations (``ca.cos`` etc.), or a Function
        of one scalar input with a 2-vector output; m.
    s0, s1 : float
        Parameter range.
    t_f : float, optional
        Duration of the default time-indexed traversal, s; ``s1 - s0`` by default (the
        parameter is then time).
    closed : bool
        Whether the curve is a loop of period ``s1 - s0``; its ends must then meet
        (:func:`check_extent`).
    name : str
        Label.
    q0 : array_like, optional
        Suggested initial pose, rad.

    Returns
    -------
    Curve

    Raises
    ------
    ValueError
        A curve of zero length, or ``closed`` with ends apart (:func:`check_extent`).

    Examples
    --------
    >>> import casadi as ca
    >>> c = parametric_curve(lambda s: ca.vertcat(0.4 + 0.05 * ca.cos(s), 0.05 * ca.sin(s)),
    ...                      0.0, 2 * ca.pi, t_f=10.0, closed=True, name="small_circle")
    >>> c.P(0.0).round(3)
    array([0.45, 0.  ])
    """
    s = ca.SX.sym("s")
    value: Any = expression(s)  # a user callable: checked below
    if not isinstance(expression, ca.Function) and isinstance(value, (tuple, list)):
        value = ca.vertcat(*value)
    P = ca.reshape(ca.SX(value), -1, 1)
    if P.shape != (2, 1):
        raise ValueError(f"curve expression must give a 2-vector (x, y), got shape {P.shape}")
    s0, s1 = float(s0), float(s1)
    curve = Curve(
        name=name,
        s0=s0,
        s1=s1,
        closed=bool(closed),
        t_f=float(t_f) if t_f is not None else s1 - s0,
        functions=derivative_functions(_safe_name(name), P, s),
        q0=None if q0 is None else np.asarray(q0, dtype=float),
    )
    check_extent(curve)
    return curve


def check_extent(curve: Curve) -> None:
    """Refuse a curve of zero length, and a ``closed`` one whose ends do not meet.

    Both are read from the samples of :meth:`Curve.dense` (cached; the nearest-point
    search reuses them). The ends of a closed curve must meet within
    ``CLOSURE_TOL = 1e-9`` times the curve's size (the largest distance of a sample
    from ``P(s0)``), far above the rounding of a closed-form loop (the paper's circle:
    8.3e-17 m of 0.16 m). A waypoint spline needs no check: it closes itself through
    its first point.

    Parameters
    ----------
    curve : Curve
        The curve to check.

    Raises
    ------
    ValueError
        Naming the curve: ``P(s)`` constant over the dense samples (zero length), or
        ``closed`` with ``|P(s1) - P(s0)|`` (given in mm) beyond the tolerance.
    """
    _, pts = curve.dense()
    size = float(np.max(np.linalg.norm(pts - pts[0], axis=1)))
    if not size > 0.0:
        raise ValueError(
            f"curve {curve.name!r} has zero length: P(s) = {pts[0].tolist()} m over "
            f"s in [{curve.s0!r}, {curve.s1!r}]"
        )
    gap = float(np.linalg.norm(pts[-1] - pts[0]))
    if curve.closed and gap > CLOSURE_TOL * size:
        raise ValueError(
            f"curve {curve.name!r} is closed=True but its ends do not meet: "
            f"|P(s1) - P(s0)| = {1e3 * gap:.6g} mm (tolerance {CLOSURE_TOL:g} of its "
            f"size, {1e3 * size:.6g} mm); pass closed=False for an open path"
        )


#: Largest gap between the ends of a ``closed`` curve, relative to its size.
CLOSURE_TOL = 1e-9


def from_experiment(experiment: PaperExperiment | str) -> Curve:
    """The path of one of the paper's experiments as a :class:`Curve` (``s = t``).

    The circle (Eq. 11) is a closed loop over ``t in [0, 30] s``; the ellipse (Eq. 12)
    is an open half-ellipse over ``t in [0, 20] s``. The suggested initial pose ``q0``
    is the paper's (Tables 2 and 3).

    Parameters
    ----------
    experiment : PaperExperiment or str
        The experiment, or its name (``"circle"`` or ``"ellipse"``).

    Returns
    -------
    Curve
        Parameter ``s`` equal to time, s, over ``[0, t_f]``; points in m.
    """
    if isinstance(experiment, str):
        experiment = get_experiment(experiment)
    f = experiment.functions["P"]
    return parametric_curve(
        f,
        0.0,
        experiment.t_f,
        t_f=experiment.t_f,
        closed=experiment.closed,
        name=experiment.name,
        q0=experiment.q0,
    )


def waypoint_spline(
    points: np.ndarray,
    *,
    t_f: float,
    closed: bool = False,
    name: str = "spline",
) -> Curve:
    r"""A cubic spline through waypoints, parametrised by chord length (m).

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Waypoints, m (``n >= 2``; for ``closed=True`` the first point is not repeated
        at the end, or if it is, the duplicate is dropped).
    t_f : float
        Duration of the default time-indexed traversal, s.
    closed : bool
        Periodic spline (C2 through the first point) or natural spline (zero curvature
        at the ends).
    name : str
        Label.

    Returns
    -------
    Curve
        ``s`` runs over the cumulative chord length ``[0, sum |p_{i+1} - p_i|]``.

    Notes
    -----
    On segment ``i``, ``P(s) = c_3 (s - s_i)^3 + c_2 (s - s_i)^2 + c_1 (s - s_i) + c_0``
    with SciPy's ``CubicSpline`` coefficients, kept as a :class:`SplineTable` (data,
    :attr:`Curve.table`): the curve's Functions read it through a table lookup whose
    graph does not depend on the number of waypoints, and the simulation loop takes it
    as a runtime input, so one compiled loop serves every waypoint file.
    """
    from scipy.interpolate import CubicSpline

    pts = real_array("points", points, (None, 2), unit="m")
    if pts.shape[0] < 2:
        raise ValueError(f"points must have shape (n >= 2, 2), got {pts.shape}")
    if closed:
        if np.allclose(pts[0], pts[-1]):
            pts = pts[:-1]
        if pts.shape[0] < 3:
            raise ValueError("a closed spline needs at least 3 distinct waypoints")
        pts = np.vstack([pts, pts[:1]])
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if np.any(chord <= 0):
        i = int(np.argmin(chord))
        raise ValueError(f"waypoints {i} and {i + 1} coincide at {pts[i].tolist()}")
    knots = np.concatenate([[0.0], np.cumsum(chord)])
    spline = CubicSpline(knots, pts, bc_type="periodic" if closed else "natural")
    table = SplineTable(knots, spline.c, closed=bool(closed))  # c: (4, n_seg, 2)
    functions = table.functions(_safe_name(name))
    return Curve(
        name=name,
        s0=0.0,
        s1=float(knots[-1]),
        closed=bool(closed),
        t_f=float(t_f),
        functions=functions,
        table=table,
    )


#: A number in a waypoint file: optional sign, digits with an optional decimal point,
#: optional exponent (``0.3``, ``-.5``, ``3e-2``). Stricter than ``float``, which also
#: takes ``nan``, ``inf``, ``1_0`` and surrounding spaces.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
#: A header field: a name, optionally with a unit in brackets (``x``, ``y_m``, ``x[m]``).
_LABEL = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\[[A-Za-z0-9_/^.]*\]|\([A-Za-z0-9_/^.]*\))?")
#: Letters typed for digits: a "label" that is a number once O/o read as 0 and l/I as 1
#: (``O.1``, ``1O``) is a mistyped number, not a header.
_TYPO = str.maketrans("OoIl", "0011")
#: Largest waypoint file read, bytes.
MAX_PATH_FILE_BYTES = 16 << 20
#: Most waypoints a file may hold: an open spline through them has one segment fewer,
#: and the largest spline table holds ``CAPACITIES[-1]`` = 4096 segments (a closed one
#: repeats its first point last). Checked on the text before any line is parsed: a
#: file of 10^6 rows took 13 s and 547 MB in ``manipulability`` before this cap.
MAX_WAYPOINTS = CAPACITIES[-1] + 1


def check_waypoint_count(path: str | os.PathLike[str], text: str) -> None:
    """Refuse a waypoint file's text of more than :data:`MAX_WAYPOINTS` data lines.

    Data lines are those that are not blank once a ``#`` comment is removed; one more is
    allowed for a header line. The check reads no number, so it costs a scan of the
    text, not the parse of a million rows.

    Parameters
    ----------
    path : path-like
        The file, for the message.
    text : str
        Its content.

    Raises
    ------
    ValueError
        One line naming the file, its count of data lines and the limit.
    """
    if text.count("\n") <= MAX_WAYPOINTS:  # at most MAX_WAYPOINTS + 1 lines
        return
    n = sum(1 for line in text.splitlines() if line.split("#", 1)[0].strip())
    if n > MAX_WAYPOINTS + 1:  # + 1: a header line
        raise ValueError(
            f"{path}: {n} lines of x,y points, more than {MAX_WAYPOINTS}, the most a "
            f"path file may hold (a spline of at most {CAPACITIES[-1]} segments)"
        )


def _is_label(field: str) -> bool:
    return bool(_LABEL.fullmatch(field)) and not _NUMBER.fullmatch(field.translate(_TYPO))


# What an error may quote of a line: a waypoint line with a typo, never the content of an
# unrelated file named by mistake (path = "/etc/passwd" echoed its first line).
_LOOKS_NUMERIC = re.compile(r"[\w+\-.]{1,12}")  # one short token: a typo shown as typed
_LOOKS_WAYPOINT = re.compile(r"[0-9eE+\-.OoIl,;\s]{1,60}")


def _excerpt(line: str) -> str:
    if _LOOKS_WAYPOINT.fullmatch(line):
        return f": {line!r}"
    return " (the line does not read as x, y numbers: is this a waypoint file?)"


def load_curve(
    path: str | os.PathLike[str], *, t_f: float = 20.0, closed: bool | None = None
) -> Curve:
    r"""Load waypoints ``x, y`` (m, one pair per line, ``#`` comments) as a spline.

    The file format, exactly:

    - UTF-8 text, a regular file of at most 16 MiB and :data:`MAX_WAYPOINTS` (4097)
      lines of data (one more for the header);
    - ``#`` starts a comment to the end of the line; blank lines are skipped;
    - fields are separated by commas and/or whitespace; every data line has exactly two
      numbers ``x y`` (m), written as ``[+-]digits[.digits][e[+-]digits]`` (no
      ``nan``, ``inf`` or ``1_0``);
    - the first line that is not blank or a comment may instead be a header: it is one
      only if it has two fields, *neither* is a number and *both* look like labels, a
      name with an optional unit in brackets (``x,y``, ``x, y``, ``x_m y_m``,
      ``x[m],y[m]``); a field that reads as a number once the letters O and l are read
      as 0 and 1 (``O.1``) is a mistyped number, not a label.

    Anything else is an error naming the file, the line and the offending field, so
    ``0.3,O.1`` as the first line is refused, not dropped as a header.

    Parameters
    ----------
    path : path-like
        Text or CSV file (comma or whitespace separated).
    t_f : float
        Duration of the traversal, s.
    closed : bool, optional
        Loop or open path; by default closed when the last waypoint equals the first.

    Returns
    -------
    Curve

    Raises
    ------
    ValueError
        Missing or not a regular file, too large or too many lines, not UTF-8, a
        malformed line (see above), fewer than two waypoints, or coinciding waypoints.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "bad.csv"
    >>> _ = f.write_text("0.3,O.1\n0.4,0.1\n0.5,0.0\n")
    >>> load_curve(f)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ...bad.csv:1: field 2 'O.1' is not a number (a mistyped 0?)...
    """
    path = Path(path)
    text = read_text_file(path, "path file", MAX_PATH_FILE_BYTES)
    check_waypoint_count(path, text)
    rows = []
    seen_data = False
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        first = not seen_data
        seen_data = True
        if first and len(parts) == 2 and all(_is_label(v) for v in parts):
            continue  # the header
        if len(parts) != 2:
            raise ValueError(
                f"{path}:{n}: expected 2 columns x, y, got {len(parts)}{_excerpt(line)}"
            )
        for k, v in enumerate(parts, start=1):
            if not _NUMBER.fullmatch(v):
                hint = " (a mistyped 0?)" if _NUMBER.fullmatch(v.translate(_TYPO)) else ""
                shown = f" {v!r}" if _LOOKS_NUMERIC.fullmatch(v) else ""
                raise ValueError(
                    f"{path}:{n}: field {k}{shown} is not a number{hint}{_excerpt(line)}"
                )
        rows.append([float(v) for v in parts])
    if len(rows) < 2:
        raise ValueError(f"{path}: needs at least 2 waypoints, got {len(rows)}")
    pts = np.array(rows, dtype=float).reshape(-1, 2)
    bad = ~np.isfinite(pts).all(axis=1)  # digits beyond the float range: 1e999
    if bad.any():
        raise ValueError(
            f"{path}: waypoint {int(np.argmax(bad)) + 1} is not finite: "
            f"{pts[int(np.argmax(bad))].tolist()}"
        )
    if closed is None:
        # from 3 points (A, B, A: too short, refused by waypoint_spline); 2 equal points
        # are coinciding waypoints
        closed = pts.shape[0] >= 3 and bool(np.allclose(pts[0], pts[-1]))
    try:
        return waypoint_spline(pts, t_f=t_f, closed=closed, name=path.stem)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
