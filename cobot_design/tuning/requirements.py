r"""Requirements on simulated runs: the cost of one run, its constraint, the aggregate.

The cost of a run, in mm-equivalent (metrics of
:func:`~cobot_design.simulation.result.compute_metrics`), continuous in every metric
(derivations/smooth_run_cost.md, section 9):

.. math::

    c = w_\mathrm{rms}\, e_\mathrm{rms} + w_\mathrm{max}\, e_\mathrm{max}
        + w_\mathrm{uncovered}\, u + w_\mathrm{incomplete}\, I(e_\mathrm{max}, u)
        + w_\mathrm{effort}\, \frac{\omega_\mathrm{rms}}{\omega_\mathrm{limit}},
    \qquad
    I = 1 - (1 - r_e)(1 - r_u),\quad
    r_e = \mathrm{clip}\Bigl(\frac{e_\mathrm{max} - b + \delta_e}{\delta_e}, 0, 1\Bigr),\quad
    r_u = \mathrm{clip}\Bigl(\frac{u - u_0}{\delta_u}, 0, 1\Bigr)

with the RMS and maximum path errors ``e`` in mm (each capped at ``error_cap_mm``), the
uncovered fraction of the path ``u = 1 - p`` (``p`` the measured progress, in [0, 1],
also for a run that reached the end), the RMS motor speed ``omega_rms``, the task's
path-error bound ``b = task_max_path_error_mm`` (20 mm), the ramp widths
``delta_e = incomplete_error_width_mm`` (5 mm) and ``delta_u = incomplete_progress_width``
(0.05 of the path) and the dead band ``u_0 = incomplete_progress_tol`` (0.025: the end
counts as reached within 5 mm of it, 1.0 % of the paper's circle and 2.2 % of its half
ellipse). The incompletion penalty ``I`` rises linearly from 0 (path error ``delta_e``
within the bound, path covered up to ``u_0``) to 1 (path error at the bound or beyond, or
``delta_u`` of path uncovered beyond the dead band): every run that fails the error bound
pays the whole ``w_incomplete``, as before, and a run that completed the task pays for a
margin under
``delta_e``. The cost has no jump at the 20 mm bound nor when the end is reached, is
monotone in each error and in ``u``, and is Lipschitz (slope at most
``w_max + w_incomplete / delta_e`` per mm of maximum error). It used to charge
``w_incomplete [task not completed]`` and to set ``p = 1`` once the end was reached:
steps of 20 mm-equivalent at the bound that made the search's optimum a knife edge
(rounding tuned gains to 3 significant digits moved the unseen tasks' task-completed rate
83 % -> 92 %).

The REPORTED figures stay thresholded: a run *completes the task* when it reached the
path's end and its path error stayed within ``task_max_path_error_mm`` (the
reproduction's rule, :data:`cobot_design.simulation.vocabulary.TASK_MAX_PATH_ERROR_MM`;
the function is :func:`cobot_design.simulation.result.task_completed`), and the
``task_completed_rate`` of validation counts those runs (the words:
:mod:`cobot_design.simulation.vocabulary`; the old key names ``w_completion`` and
``completion_max_path_error_mm`` are read with a warning).

The constraint of a run is ``g = peak |w_s| / limit - max_motor_fraction`` (``<= 0``
feasible). Methods that handle constraints use it directly; the others (CMA-ES, the
coordinate search) minimise the penalised cost ``c + constraint_penalty * max(0, g)``
(:meth:`Requirements.penalised`), a finite, documented penalty: with the defaults a run
whose motor reaches its limit (``g = 0.05``) pays 5 mm-equivalent.

A run that diverged costs ``divergence_penalty + w_uncovered u`` (``u`` up to the
divergence) and has ``g = 1``; any metric that is not finite is replaced by its cap, so
every cost is finite.

The aggregate over scenarios (:meth:`Requirements.aggregate_costs`) is by default the
conditional value at risk, the mean of the ``ceil(cvar_alpha n)`` largest costs
(``cvar_alpha = 1`` is the mean, ``1/n`` the worst case); ``"mean"`` and ``"worst"`` are
the alternatives.

Common random numbers: the cost of a design depends only on its gains and the
scenarios, and every scenario carries its own noise seed (:class:`Scenario`), so every
candidate of a search, of the validation and of the test is run on the same scenarios
with the same noise; differences between candidates are not sampling noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

import numpy as np

from .._validate import nonnegative, real, unknown_keys
from ..simulation.result import task_completed
from ..simulation.vocabulary import TASK_MAX_PATH_ERROR_MM, read_renamed
from .scenarios import MOTOR_SPEED_LIMIT

__all__ = ["Requirements", "task_completed"]


def _metrics_status(result_or_metrics: Any, status: str | None) -> tuple[Mapping, str]:
    if isinstance(result_or_metrics, Mapping):
        m = result_or_metrics
    else:  # a SimulationResult
        m = result_or_metrics.metrics
        status = result_or_metrics.status if status is None else status
    if status is None:
        status = m.get("status", "ok")
    return m, str(status)


def _num(m: Mapping, key: str, default: float) -> float:
    try:
        v = float(m[key])
    except (KeyError, TypeError, ValueError):
        return default
    return v if math.isfinite(v) else default


def _nonnegative(m: Mapping, key: str, default: float) -> float:
    """A metric that cannot be negative (an error, a speed): refused if it is."""
    v = _num(m, key, default)
    if v < 0:  # a forged or broken result: -1e9 mm of error gave a cost of -1.1e9
        raise ValueError(f"metric {key} must be >= 0, got {v!r}")
    return v


@dataclass(frozen=True)
class Requirements:
    """Weights, constraint and aggregate of the tuning cost (module notes).

    Parameters
    ----------
    w_rms : float
        Weight of the RMS path error, per mm.
    w_max : float
        Weight of the maximum path error, per mm.
    w_uncovered : float
        Penalty per unit of path not covered (mm-equivalent for the whole path; old
        name ``w_completion``).
    w_incomplete : float
        Largest penalty of a task not completed (mm-equivalent), reached
        ``incomplete_error_width_mm`` beyond the task's bound or
        ``incomplete_progress_width`` beyond the dead band of the uncovered path (module
        notes).
    w_effort : float
        Weight of the RMS motor speed relative to the limit.
    max_motor_fraction : float
        Constraint: peak ``|w_s|`` over the limit must not exceed this, in (0, 1].
    constraint_penalty : float
        Penalty per unit of constraint violation for methods without constraints.
    aggregate : {"cvar", "mean", "worst"}
        Aggregate over scenarios (default the CVaR).
    cvar_alpha : float
        Fraction of the worst runs averaged by ``"cvar"``, in (0, 1].
    divergence_penalty : float
        Cost of a diverged run on top of its uncovered path, mm-equivalent.
    task_max_path_error_mm : float
        Path error bound of the task (``task_completed``), mm (where the incompletion
        ramp ends; old name ``completion_max_path_error_mm``).
    incomplete_error_width_mm : float
        Width of the incompletion ramp in the maximum path error, mm (> 0): it rises
        from ``task_max_path_error_mm - incomplete_error_width_mm`` to the bound.
    incomplete_progress_tol : float
        Dead band of the uncovered fraction of the path before the ramp starts, in [0, 1).
    incomplete_progress_width : float
        Width of the incompletion ramp in the uncovered fraction, in (0, 1].
    motor_limit : float
        Motor speed limit, rad/s (the scenarios').
    error_cap_mm : float
        Cap of each path-error term, mm (keeps a run that left the path finite).

    Examples
    --------
    >>> r = Requirements()
    >>> r.run_cost({"status": "diverged", "progress": 0.5}) == 1000.0 + 50.0
    True
    >>> r.aggregate_costs([1.0, 2.0, 6.0])  # CVaR of the worst 20 %: the worst of 3
    6.0
    """

    w_rms: float = 1.0
    w_max: float = 0.1
    w_uncovered: float = 100.0
    w_incomplete: float = 20.0
    w_effort: float = 1.0
    max_motor_fraction: float = 0.95
    constraint_penalty: float = 100.0
    aggregate: Literal["mean", "worst", "cvar"] = "cvar"
    cvar_alpha: float = 0.2
    divergence_penalty: float = 1000.0
    task_max_path_error_mm: float = TASK_MAX_PATH_ERROR_MM
    incomplete_error_width_mm: float = 5.0
    incomplete_progress_tol: float = 0.025
    incomplete_progress_width: float = 0.05
    motor_limit: float = MOTOR_SPEED_LIMIT
    error_cap_mm: float = 1000.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for f in fields(self):
            if f.name == "aggregate":
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool):
                raise ValueError(f"requirements {f.name} must be a real number, got {v!r}")
            set_(self, f.name, nonnegative(f"requirements {f.name}", v))
        for k in ("max_motor_fraction", "cvar_alpha", "incomplete_progress_width"):
            v = getattr(self, k)
            if not 0 < v <= 1:
                raise ValueError(f"requirements {k} must lie in (0, 1], got {v!r}")
        if not self.incomplete_progress_tol < 1:
            raise ValueError(
                f"requirements incomplete_progress_tol must lie in [0, 1), got "
                f"{self.incomplete_progress_tol!r}"
            )
        for k in (
            "motor_limit",
            "error_cap_mm",
            "task_max_path_error_mm",
            "incomplete_error_width_mm",
        ):
            if getattr(self, k) <= 0:
                raise ValueError(f"requirements {k} must be positive, got {getattr(self, k)!r}")
        if self.aggregate not in ("mean", "worst", "cvar"):
            raise ValueError(
                f"requirements aggregate must be 'mean', 'worst' or 'cvar', got {self.aggregate!r}"
            )

    # -- one run ----------------------------------------------------------------------
    def task_completed(self, result_or_metrics: Any, status: str | None = None) -> bool:
        """Whether the run completed the task, ``task_completed`` (module notes).

        :func:`cobot_design.simulation.result.task_completed` with this bound
        (``task_max_path_error_mm``): the test of the command line and the
        reproduction.

        Parameters
        ----------
        result_or_metrics : SimulationResult or mapping
            A result or its metrics.
        status : str, optional
            The run's status (default: the result's, or ``metrics["status"]``).

        Returns
        -------
        bool
        """
        m, status = _metrics_status(result_or_metrics, status)
        return task_completed(m, status, self.task_max_path_error_mm)

    def run_cost(self, result_or_metrics: Any, status: str | None = None) -> float:
        """Cost of one run, mm-equivalent, always finite (module notes; no constraint).

        Parameters
        ----------
        result_or_metrics : SimulationResult or mapping
            A result or its metrics.
        status : str, optional
            The run's status (default: the result's, or ``metrics["status"]``).

        Returns
        -------
        float
        """
        m, status = _metrics_status(result_or_metrics, status)
        uncovered = 1.0 - float(np.clip(_num(m, "progress", 0.0), 0.0, 1.0))
        if status == "diverged":
            return float(self.divergence_penalty + self.w_uncovered * uncovered)
        cap = self.error_cap_mm
        rms = min(_nonnegative(m, "rms_path_error_mm", cap), cap)
        mx = min(_nonnegative(m, "max_path_error_mm", cap), cap)
        effort = _nonnegative(m, "rms_motor_speed_rad_s", self.motor_limit) / self.motor_limit
        c = (
            self.w_rms * rms
            + self.w_max * mx
            + self.w_uncovered * uncovered
            + self.w_incomplete * self.incompletion(mx, uncovered)
            + self.w_effort * min(effort, 1.0)
        )
        return float(c)

    def incompletion(self, max_error_mm: float, uncovered: float) -> float:
        """The incompletion penalty ``I`` in [0, 1] (module notes), continuous and monotone.

        Parameters
        ----------
        max_error_mm : float
            Maximum path error, mm.
        uncovered : float
            Uncovered fraction of the path, ``1 - progress``.

        Returns
        -------
        float
            0 a ramp width within the bound and within the dead band; 1 at the bound or
            beyond, or a ramp width beyond the dead band.
        """
        width = self.incomplete_error_width_mm
        r_e = (max_error_mm - self.task_max_path_error_mm + width) / width
        r_u = (uncovered - self.incomplete_progress_tol) / self.incomplete_progress_width
        r_e, r_u = min(max(r_e, 0.0), 1.0), min(max(r_u, 0.0), 1.0)
        return float(1.0 - (1.0 - r_e) * (1.0 - r_u))

    def constraint(self, result_or_metrics: Any, status: str | None = None) -> float:
        """``peak |w_s| / limit - max_motor_fraction`` (``<= 0`` feasible; 1 if diverged).

        Parameters
        ----------
        result_or_metrics : SimulationResult or mapping
            A result or its metrics.
        status : str, optional
            The run's status.

        Returns
        -------
        float
            Finite.
        """
        m, status = _metrics_status(result_or_metrics, status)
        if status == "diverged":
            return 1.0
        peak = _num(m, "peak_motor_speed_rad_s", math.inf)
        frac = min(peak / self.motor_limit, 2.0) if math.isfinite(peak) else 2.0
        return float(frac - self.max_motor_fraction)

    def penalised(self, cost: Any, constraint: Any) -> np.ndarray:
        """``cost + constraint_penalty * max(0, constraint)``, elementwise.

        Parameters
        ----------
        cost, constraint : array_like
            Run costs and constraints of the same shape.

        Returns
        -------
        numpy.ndarray
        """
        c = np.asarray(cost, dtype=float)
        g = np.asarray(constraint, dtype=float)
        return c + self.constraint_penalty * np.maximum(g, 0.0)

    # -- over scenarios ---------------------------------------------------------------
    def aggregate_costs(self, costs: Any) -> Any:
        """Aggregate run costs over scenarios (the last axis): mean, worst or CVaR.

        Parameters
        ----------
        costs : array_like, (n,) or (k, n)
            Finite run costs.

        Returns
        -------
        float or numpy.ndarray (k,)
        """
        c = np.asarray(costs, dtype=float)
        if c.shape[-1] == 0:
            raise ValueError("cannot aggregate costs over zero scenarios")
        if self.aggregate == "mean":
            out = c.mean(axis=-1)
        elif self.aggregate == "worst":
            out = c.max(axis=-1)
        else:
            m = max(1, math.ceil(self.cvar_alpha * c.shape[-1] - 1e-9))
            out = np.sort(c, axis=-1)[..., -m:].mean(axis=-1)
        return float(out) if np.ndim(out) == 0 else out

    def aggregate_constraints(self, constraints: Any) -> Any:
        """The worst constraint over scenarios (the last axis).

        Parameters
        ----------
        constraints : array_like, (n,) or (k, n)

        Returns
        -------
        float or numpy.ndarray (k,)
        """
        out = np.asarray(constraints, dtype=float).max(axis=-1)
        return float(out) if np.ndim(out) == 0 else out

    # -- plain data -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every field by name (JSON/TOML-safe).

        Returns
        -------
        dict
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Requirements:
        """Build from a mapping of field values (unknown keys are errors, naming them).

        Parameters
        ----------
        data : mapping

        Returns
        -------
        Requirements
        """
        data = read_renamed(data, "requirements")
        allowed = [f.name for f in fields(cls)]
        unknown = unknown_keys(data, allowed)
        if unknown:
            raise ValueError(f"unknown requirements key(s) {unknown}; allowed: {allowed}")
        values: dict[str, Any] = {
            k: (v if k == "aggregate" else real(f"requirements {k}", v)) for k, v in data.items()
        }
        return cls(**values)
