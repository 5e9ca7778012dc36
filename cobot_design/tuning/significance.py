r"""Whether a candidate's lower objective is more than the luck of the scenarios drawn.

A validation set of a few dozen scenarios scores every candidate on the same scenarios
and noise seeds (common random numbers), so two candidates differ by their gains only;
but the scenarios are a sample of the tasks the gains will meet, and an aggregate such as
the CVaR of the worst quarter rests on a handful of them. A lower objective on that
sample can be luck: the shipped example's search found a design 7 % lower than the start
on its 30 validation scenarios (13.42 against 14.44), better than the start on only 10 of
them, and worse than the start on the test set and on unseen tasks.

:func:`improvement_p_value` estimates, by a paired bootstrap over the scenarios
(derivations/selection_significance.md), the probability of seeing the candidate's
advantage when it has none: resample the scenario indices with replacement, ``B``
times, the same resamples for both designs (the pairing), and count the resamples in
which the candidate's aggregate is *not* lower than the reference's,

.. math::

    \hat p = \frac{1}{B} \sum_{b=1}^{B}
        \mathbb{1}\left[ A(c^{(1)}_{I_b}) \ge A(c^{(0)}_{I_b}) \right],

with ``A`` the aggregate of the penalised run costs (the objective of
:class:`~cobot_design.tuning.problem.Evaluation`), ``c^(1)`` the candidate's and
``c^(0)`` the reference's run costs, ``I_b`` the ``b``-th resample. A small ``p``
says the advantage holds whichever scenarios of this kind were drawn.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["DEFAULT_ALPHA", "DEFAULT_N_BOOT", "improvement_p_value"]

#: Significance level of the one-sided test a candidate must pass to replace the start
#: (before the correction for the number of candidates, :mod:`.selection`).
DEFAULT_ALPHA = 0.05
#: Bootstrap resamples (the Monte Carlo error of ``p`` is at most ``0.5 / sqrt(B)``, 0.011).
DEFAULT_N_BOOT = 2000


def improvement_p_value(
    costs: Any,
    reference_costs: Any,
    aggregate: Callable[[np.ndarray], Any],
    *,
    n_boot: int = DEFAULT_N_BOOT,
    seed: int = 0,
) -> float:
    """Paired-bootstrap estimate that ``costs`` is no better than ``reference_costs``.

    Parameters
    ----------
    costs, reference_costs : array_like, (n,)
        Penalised run costs of the candidate and of the reference design on the same
        ``n`` scenarios (same noise seeds), finite.
    aggregate : callable
        Aggregate over the last axis, ``(B, n) -> (B,)``
        (:meth:`~cobot_design.tuning.requirements.Requirements.aggregate_costs`).
    n_boot : int
        Resamples ``B``, >= 1.
    seed : int
        Seed of the resampling: the same seed gives the same resamples for every
        candidate compared with one reference.

    Returns
    -------
    float
        ``p`` in [0, 1] (module notes): the fraction of resamples in which the
        candidate's aggregate is not lower than the reference's.

    Raises
    ------
    ValueError
        Shapes that differ or are empty, non-finite costs, or ``n_boot`` < 1.
    """
    c = np.asarray(costs, dtype=float)
    r = np.asarray(reference_costs, dtype=float)
    if c.ndim != 1 or c.shape != r.shape or c.size == 0:
        raise ValueError(
            f"costs and reference_costs must be 1-D of one non-zero length, got shapes "
            f"{c.shape} and {r.shape}"
        )
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r))):
        raise ValueError("costs and reference_costs must be finite")
    if isinstance(n_boot, bool) or not isinstance(n_boot, (int, np.integer)) or n_boot < 1:
        raise ValueError(f"n_boot must be an integer >= 1, got {n_boot!r}")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, c.size, size=(int(n_boot), c.size))
    a = np.asarray(aggregate(c[idx]), dtype=float)
    a0 = np.asarray(aggregate(r[idx]), dtype=float)
    return float(np.mean(a >= a0))
