r"""Linearisation of the sampled closed loop about a nominal run, as python-control models.

The closed loop of :mod:`cobot_design.simulation.loop` is one CasADi Function per
sample, ``step(z, c, seq) -> (z_next, y)``: sensing, controller, zero-order hold, motor
and the plant of Eq. (1) of [1]_ integrated over ``T_s``, with the human in the loop.
Its Jacobians give the discrete-time linear model of the loop about a trajectory,

.. math::

    \delta z_{k+1} = A_k\,\delta z_k + B_k\,\delta u_k, \qquad
    \delta y_k = C_k\,\delta z_k + D_k\,\delta u_k,

    A_k = \partial z_{k+1}/\partial z_k, \quad B_k = \partial z_{k+1}/\partial u_k, \quad
    C_k = \partial y_k/\partial z_k,

evaluated exactly (CasADi's algorithmic differentiation of the very step the simulator
runs, RK4 stages included) and returned as ``control.StateSpace(A, B, C, D, T_s)``.

Operating point
    The loop is time-varying: the human moves the cobot along the path, so there is no
    equilibrium. The operating point at sample ``k`` is the state ``z_k`` of a nominal
    simulated run (same path, controller, gains, human, sensors and motor) at
    ``t_k = k T_s``; the eigenvalues of ``A_k`` are *frozen-time* eigenvalues, which
    describe the loop over times where it varies slowly compared with its own modes (the
    paper's circle takes 30 s; the loop's fast modes are 10-100 1/s). They are neither
    necessary nor sufficient for the stability of the time-varying loop; the tests and
    the README compare them with simulation.
Inputs (``inputs``)
    ``"force"``: an additive perturbation of the human force on the end effector, N
    (x, y), held over the sample (the ``noise`` entry of the step: it enters the plant
    through ``J^T F``, Eq. (1)); ``"q_d"``: a perturbation of the desired joint angles,
    rad (time-indexed reference only).
Outputs (``outputs``)
    ``"X"``: end-effector position, m (x, y); ``"e_n"``: the signed normal path error
    ``n_k . (X - P(s_k))``, m, with ``s_k`` and the unit normal ``n_k`` (the tangent
    turned by +90 degrees) of the nominal run's nearest path point held fixed, which is
    the smooth first-order version of the distance to the path (the distance itself,
    ``|X - P|``, has no derivative on the path); ``"w_s"``: motor speed, rad/s. The
    outputs are read at the start of the sample, so ``D = 0``.

Non-smooth pieces
    *Encoder quantisation* has derivative zero almost everywhere: differentiated as is
    it would cut the feedback. The Jacobians are therefore taken with ideal angles
    (resolution 0) about the operating point of the quantised nominal run; quantisation
    is left out of the linear model as additive measurement noise of variance
    :math:`\Delta^2/12` per joint (:math:`\Delta = 2\pi/\mathrm{counts}`).
    *Saturation* (motor speed clip, acceleration limit) is linearised in its inactive
    region; a point where it is active is flagged (``saturated``) because the
    linear model there has no feedback through the saturated channel. *Kinks* (the
    ``|.|`` and ``max`` of Omega, Eq. (9)) get CasADi's one-sided derivative.

Structural modes
    Two kinds of eigenvalues carry no information on stability and are masked from the
    reduced model ``(A_r, B_r, C_r, D_r)`` (and listed in ``structural``):

    - *unread states*: states no other state nor output depends on (the energy
      integrals ``E``, ``s_r`` for a time-indexed reference, the held command when the
      law does not read it, the previous angles with ideal velocities, ``s_h`` when the
      human does not push along the tangent); their column of ``A_k`` is
      ``A_k[i, i] e_i``, so their eigenvalue ``A_k[i, i]`` (1 for integrals, 0 for
      copies) splits off exactly;
    - *the gear invariant*: ``g = A \dot q - S w_s`` (Eq. (1): the constraint's
      residual, ``S w_s = S C_m x_m``) is conserved exactly by the integrator
      (:mod:`cobot_design.simulation.loop`), so ``G A_k = G`` with ``G = dg/dz``: an
      eigenvalue exactly 1 with left eigenvector ``G^T``. The reduced model is the
      restriction to the invariant subspace ``ker G`` (the constraint-consistent
      perturbations), ``A_r = V^T A V`` with ``V`` an orthonormal basis of ``ker G``.

    The carried curve points (``P_h``, ``P_r``: see
    :attr:`cobot_design.simulation.loop.Simulator.carried`) are functions of the
    progresses, not states: the Jacobians differentiate through them (``A`` holds
    ``d/ds`` of what the step reads from them), and they are left out of the reduced
    model without being listed.

    The physical marginal mode of a passive mechanism with nobody holding it (e.g. the
    position along the path with the ``"none"`` human) is *not* masked: it is an
    eigenvalue near 1 of the reduced model.

Frozen-time eigenvalues and the time-varying loop
    Along the paper's circle with its gains, the frozen-time spectral radius ranges
    over 0.99836-1.00833 (growth rates -1.6 to +8.3 1/s) although the run converges:
    two slow "steering" modes vary with the path as fast as they evolve, and Omega
    (Eq. (9)) switches the corrected joint. Finite-time Lyapunov exponents over a
    window (the reduced Jacobians along the run multiplied with QR
    re-orthonormalisation, :func:`window_exponents`) describe the time-varying loop;
    :mod:`cobot_design.analysis.linear_maps` uses them for the gain maps.

Eigenvalues ``z`` are reported with the equivalent continuous poles
``s = ln(z) / T_s`` (1/s), damping ratios ``zeta = -Re(s) / |s|`` and the spectral
radius ``rho = max |z|``; a point is stable when ``rho < 1 - tol``.

References
----------
.. [1] "Free Kinematic Singularity Controller for a Planetary Gear Based Cobot".
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._pairs import check_arrays
from .._validate import positive
from ..control.base import Controller
from ..control.defaults import RECOMMENDED_CONTROLLER
from ..paths.curves import Curve
from ..simulation.human import Human
from ._linearise import (
    INPUTS,
    OUTPUTS_LINEAR,
    Input,
    Output,
    finite_times,
    layout_state_names,
    linearise_batch,
    loop_metadata,
    plain_data,
    prepare_loop,
    sample_indices,
    saturated_at,
    window_exponents,
)
from ._measures import frozen
from ._results_io import SavedResult

if TYPE_CHECKING:  # python-control (and scipy.signal) load when a model is built:
    import control  # about 3.5 s of import that every manipulability run paid

__all__ = [
    "INPUTS",
    "OUTPUTS_LINEAR",
    "STABILITY_TOL",
    "LinearisedLoop",
    "linearise_loop",
    "continuous_poles",
    "damping_ratio",
]

#: A point is stable when its spectral radius is below ``1 - STABILITY_TOL``.
STABILITY_TOL = 1e-6


# -- small helpers ----------------------------------------------------------------------
def continuous_poles(z: np.ndarray, T_s: float) -> np.ndarray:
    r"""Equivalent continuous poles ``s = ln(z) / T_s``, 1/s (principal branch).

    A zero eigenvalue (a pure delay) maps to ``-inf``.

    Parameters
    ----------
    z : numpy.ndarray
        Discrete-time eigenvalues.
    T_s : float
        Sample period, s.

    Returns
    -------
    numpy.ndarray
        Complex continuous poles, 1/s, of the shape of ``z``.

    Examples
    --------
    >>> continuous_poles(np.array([np.exp(-0.01), 0.0]), 1e-3).real.round(6).tolist()
    [-10.0, -inf]
    """
    z = np.asarray(z, dtype=complex)
    zero = z == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(np.where(zero, 1.0, z)) / T_s
    return np.where(zero, -np.inf + 0j, s)


def damping_ratio(s: np.ndarray) -> np.ndarray:
    r"""Damping ratio ``zeta = -Re(s) / |s|`` of continuous poles (1 at ``-inf``, 0 at 0).

    Parameters
    ----------
    s : numpy.ndarray
        Continuous poles, 1/s.

    Returns
    -------
    numpy.ndarray
        Damping ratios, of the shape of ``s``.

    Examples
    --------
    >>> damping_ratio(np.array([-2.0, 1j, -1 + 1j])).round(4).tolist()
    [1.0, -0.0, 0.7071]
    """
    s = np.asarray(s, dtype=complex)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = -s.real / np.abs(s)
    zeta = np.where(np.isinf(s.real) & (s.real < 0), 1.0, zeta)
    return np.where(np.abs(s) == 0, 0.0, zeta)


# -- result ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LinearisedLoop(SavedResult):
    r"""The sampled closed loop linearised at points of a nominal run.

    Attributes
    ----------
    t : numpy.ndarray, (n,)
        Times of the operating points, s (on the sample grid).
    k : numpy.ndarray of int, (n,)
        Their sample indices.
    T_s : float
        Sample period, s.
    A, B, C, D : numpy.ndarray, (n, nz, nz), (n, nz, nu), (n, ny, nz), (n, ny, nu)
        The full Jacobians in the simulator's state ``z`` (names in ``state_names``).
    keep : numpy.ndarray of int
        States kept after removing the unread ones.
    V : numpy.ndarray, (len(keep), nr)
        Orthonormal basis of the constraint-consistent subspace ``ker G``.
    A_r, B_r, C_r, D_r : numpy.ndarray
        The reduced model, ``A_r = V^T A[keep, keep] V`` etc. (module notes).
    eigenvalues : numpy.ndarray of complex, (n, nr)
        Eigenvalues of ``A_r``, sorted by decreasing modulus.
    structural : tuple of dict
        The masked modes: state, eigenvalue, reason.
    saturated : numpy.ndarray of bool, (n,)
        The motor's speed or acceleration limit is active at the point.
    X : numpy.ndarray, (n, 2)
        End-effector position at the points, m.
    exponents : numpy.ndarray, (n, nr)
        Finite-time Lyapunov exponents over ``[t, t + window]`` from each point, 1/s,
        decreasing (NaN when no window was asked for; module notes).
    state_names, input_names, output_names : tuple of str
    metadata : dict
        What produced it (path, controller, gains, human, sensors, motor, settings).
    """

    t: np.ndarray
    k: np.ndarray
    T_s: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    keep: np.ndarray
    V: np.ndarray
    A_r: np.ndarray
    B_r: np.ndarray
    C_r: np.ndarray
    D_r: np.ndarray
    eigenvalues: np.ndarray
    structural: tuple
    saturated: np.ndarray
    X: np.ndarray
    exponents: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple
    metadata: dict = field(default_factory=dict)

    @property
    def spectral_radius(self) -> np.ndarray:
        """``max |z|`` of the reduced model at each point."""
        return np.abs(self.eigenvalues).max(axis=1)

    @property
    def continuous_poles(self) -> np.ndarray:
        """Equivalent continuous poles ``ln(z) / T_s``, 1/s, (n, nr)."""
        return continuous_poles(self.eigenvalues, self.T_s)

    @property
    def damping(self) -> np.ndarray:
        """Damping ratios of :attr:`continuous_poles`, (n, nr)."""
        return damping_ratio(self.continuous_poles)

    @property
    def growth_rate(self) -> np.ndarray:
        """Largest ``Re(s) = ln(rho) / T_s`` at each point, 1/s (> 0: a growing mode)."""
        with np.errstate(divide="ignore"):
            return np.log(self.spectral_radius) / self.T_s

    @property
    def stable(self) -> np.ndarray:
        """``rho < 1 - STABILITY_TOL`` at each point (frozen-time)."""
        return self.spectral_radius < 1 - STABILITY_TOL

    def statespace(self, i: int = 0, *, reduced: bool = True) -> control.StateSpace:
        """The linear model at point ``i`` as ``control.StateSpace`` with ``dt = T_s``.

        Parameters
        ----------
        i : int
            Index of the operating point.
        reduced : bool
            The reduced model (structural modes masked) or the full one in ``z``.

        Returns
        -------
        control.StateSpace
            Discrete-time model with the loop's input, output and state names.
        """
        n = self.t.size
        if not isinstance(i, (int, np.integer)) or not -n <= i < n:
            raise ValueError(f"point index must be an integer in [0, {n}), got {i!r}")
        if reduced:
            m = (self.A_r[i], self.B_r[i], self.C_r[i], self.D_r[i])
            states = [f"x{j}" for j in range(self.A_r.shape[1])]
        else:
            m = (self.A[i], self.B[i], self.C[i], self.D[i])
            states = list(self.state_names)
        import control

        return control.ss(
            *m,
            self.T_s,
            inputs=list(self.input_names),
            outputs=list(self.output_names),
            states=states,
        )

    def summary(self) -> dict[str, Any]:
        """Plain numbers: spectral radius range, worst point, slowest damping.

        Returns
        -------
        dict of str to Any
            JSON-able numbers.
        """
        rho = self.spectral_radius
        i = int(np.argmax(rho))
        s = self.continuous_poles
        return {
            "points": int(self.t.size),
            "rho_max": float(rho.max()),
            "rho_min": float(rho.min()),
            "t_rho_max": float(self.t[i]),
            "growth_rate_max_1_s": float(self.growth_rate.max()),
            "stable_fraction": float(np.mean(self.stable)),
            "dominant_poles_at_worst_1_s": [complex(v) for v in s[i][:2]],
            "structural": list(self.structural),
            "saturated_points": int(self.saturated.sum()),
            "window_exponent_max_1_s": (
                float(np.nanmax(self.exponents[:, 0]))
                if np.isfinite(self.exponents).any()
                else None
            ),
            "window_exponent_min_1_s": (
                float(np.nanmin(self.exponents[:, 0]))
                if np.isfinite(self.exponents).any()
                else None
            ),
        }

    def _files(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        arrays = {
            k: getattr(self, k)
            for k in (
                "t",
                "k",
                "A",
                "B",
                "C",
                "D",
                "keep",
                "V",
                "A_r",
                "B_r",
                "C_r",
                "D_r",
                "eigenvalues",
                "saturated",
                "X",
                "exponents",
            )
        }
        meta = {
            "T_s": self.T_s,
            "structural": list(self.structural),
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
            "output_names": list(self.output_names),
            "metadata": self.metadata,
        }
        return meta, arrays

    @classmethod
    def _from_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> LinearisedLoop:
        return cls(
            **{k: frozen(v) for k, v in arr.items()},
            T_s=float(meta["T_s"]),
            structural=tuple(meta["structural"]),
            state_names=tuple(meta["state_names"]),
            input_names=tuple(meta["input_names"]),
            output_names=tuple(meta["output_names"]),
            metadata=meta["metadata"],
        )

    @classmethod
    def _check_files(cls, meta: dict[str, Any], arr: dict[str, np.ndarray]) -> None:
        positive("T_s", meta["T_s"])
        dims = {
            "nz": len(meta["state_names"]),
            "nu": len(meta["input_names"]),
            "ny": len(meta["output_names"]),
        }
        shapes = {
            "t": ("n",),
            "k": ("n",),
            "A": ("n", "nz", "nz"),
            "B": ("n", "nz", "nu"),
            "C": ("n", "ny", "nz"),
            "D": ("n", "ny", "nu"),
            "keep": ("nk",),
            "V": ("nk", "nr"),
            "A_r": ("n", "nr", "nr"),
            "B_r": ("n", "nr", "nu"),
            "C_r": ("n", "ny", "nr"),
            "eigenvalues": ("n", "nr"),
            "saturated": ("n",),
            "X": ("n", 2),
        }
        # the times, sample indices and the models at them are what the analysis is of
        check_arrays(
            arr,
            shapes,
            dims=dims,
            finite=("t", "k", "keep", "A", "B", "C"),
            bools=("saturated",),
            complex_ok=("eigenvalues",),
        )


def linearise_loop(
    path: str | os.PathLike[str] | Curve = "circle",
    controller: str | Controller = RECOMMENDED_CONTROLLER,
    *,
    gains: dict[str, float] | Sequence[float] | None = None,
    human: str | Human | None = None,
    times: Sequence[float] | np.ndarray | None = None,
    n_points: int = 61,
    inputs: Sequence[Input] = ("force",),
    outputs: Sequence[Output] = ("X", "e_n", "w_s"),
    window: float | None = None,
    **settings: Any,
) -> LinearisedLoop:
    r"""Linearise the sampled closed loop at points of a nominal run (module notes).

    Parameters
    ----------
    path, controller
        As in :func:`cobot_design.simulate` (a preset name, a file or a Curve; a
        registered controller name or an instance).
    gains : dict or sequence, optional
        Controller gains (the controller's defaults otherwise).
    human : str or Human, optional
        The human in the loop (default the settings', the ``"leader"`` impedance,
        300 N/m, 30 N s/m).
    times : sequence of float, optional
        Times of the operating points, s, within ``[0, t_f - T_s]`` (rounded to the
        sample grid). Default: ``n_points`` evenly spaced over the run (over
        ``[0, t_f - window]`` when a ``window`` is asked for, so that every window fits).
    n_points : int
        Number of points when ``times`` is not given.
    inputs : sequence of {"force", "q_d"}
        Input channels (module notes).
    outputs : sequence of {"X", "e_n", "w_s"}
        Output channels (module notes).
    window : float, optional
        Also compute the finite-time Lyapunov exponents over ``[t, t + window]`` (s)
        from every point (``t + window`` must lie within the run).
    **settings
        The run: ``settings`` (a :class:`~cobot_design.simulation.settings.RunSettings`
        or a preset name), ``params`` and single overrides (``t_f``, ``T_s``, ``motor``,
        ``sensors``, ``reference``, ...), as in :func:`cobot_design.simulate`.

    Returns
    -------
    LinearisedLoop

    Raises
    ------
    ValueError
        A time outside the run, an unknown input or output, an unknown controller or
        human, bad gains (naming the gain) or settings; a nominal run that diverges
        before a requested time (no operating point there).

    Examples
    --------
    >>> lin = linearise_loop("circle", "velocity-ratio", times=[1.0], t_f=2.0)
    >>> sys = lin.statespace(0)
    >>> sys.dt, sys.ninputs, sys.noutputs
    (0.001, 2, 4)
    """
    if times is None:
        if isinstance(n_points, bool) or not float(n_points).is_integer() or n_points < 1:
            raise ValueError(f"n_points must be a positive integer, got {n_points!r}")
    if window is not None:
        window = positive("window", window)
    loop = prepare_loop(path, controller, gains, human, inputs, outputs, settings)
    prep = loop.prep
    n_win = 0 if window is None else max(1, int(round(window / prep.T_s)))
    if times is None:
        t_last = (prep.n_samples - 2 - n_win) * prep.T_s
        if t_last < 0:
            raise ValueError(
                f"window = {window!r} s is longer than the run (t_f = {prep.settings['t_f']:g} s)"
            )
        times = np.linspace(0.0, t_last, int(n_points))
    times = finite_times("times", times)
    ks = sample_indices(prep, times)
    if window is not None and np.any(ks + n_win > prep.n_samples):
        late = float(ks[np.argmax(ks + n_win > prep.n_samples)] * prep.T_s)
        latest = (prep.n_samples - n_win) * prep.T_s
        raise ValueError(
            f"times: the window of {window!r} s from t = {late:g} s runs past "
            f"the end of the run (t_f = {prep.settings['t_f']:g} s); the latest "
            f"time with a window is {latest:g} s"
        )
    Z = loop.states(ks)
    if not np.all(np.isfinite(Z)):
        bad = int(ks[np.flatnonzero(~np.all(np.isfinite(Z), axis=1))[0]])
        raise ValueError(
            f"the nominal run is not finite at t = {bad * prep.T_s:g} s: no operating point there"
        )
    # the simulator's divergence test (joint speed above max_joint_speed): past it the
    # state grows without bound and the step's Jacobians overflow (eigvals refused them)
    dq_max = np.max(np.abs(Z[:, prep.sim.z["dq"]]), axis=1)
    limit = float(prep.settings["max_joint_speed"])
    if np.any(dq_max > limit):
        j = int(np.flatnonzero(dq_max > limit)[np.argmin(ks[dq_max > limit])])
        raise ValueError(
            f"the nominal run diverges before t = {ks[j] * prep.T_s:g} s: joint speed "
            f"{dq_max[j]:.3g} rad/s there, above max_joint_speed = {limit:g} rad/s "
            f"(simulate reports it diverged); no operating point there"
        )
    Cc = np.repeat(loop.c_lin[None, :], len(ks), axis=0)
    res = linearise_batch(loop, Z, Cc, ks)
    sat = saturated_at(loop, Z, ks, np.repeat(loop.c[None, :], len(ks), axis=0))
    X = np.stack([prep.model.forward_kinematics(z[prep.sim.z["q"]]) for z in Z])
    exps = np.full(res["eigenvalues"].shape, np.nan)
    if window is not None:
        for i, k in enumerate(ks):
            exps[i] = window_exponents(loop, Z[i : i + 1], loop.c[None, :], int(k), n_win)[0][0]
    meta = loop_metadata(loop)
    meta["window"] = window
    if res["note"]:
        meta["note"] = res["note"]
    return LinearisedLoop(
        t=frozen(ks * prep.T_s),
        k=frozen(ks),
        T_s=prep.T_s,
        **{
            k: frozen(res[k])
            for k in ("A", "B", "C", "D", "keep", "V", "A_r", "B_r", "C_r", "D_r", "eigenvalues")
        },
        structural=tuple(plain_data(res["structural"])),
        saturated=frozen(sat),
        X=frozen(X),
        exponents=frozen(exps),
        state_names=tuple(layout_state_names(prep.sim.z)),
        input_names=tuple(loop.input_names),
        output_names=tuple(loop.output_names),
        metadata=plain_data(meta),
    )
