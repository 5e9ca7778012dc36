"""The stability grid as one batch equals a straightforward per-point computation.

Every grid point has its own gains (a 3 x 3 grid of K12 x K22), so a batch that mixed
points up (states, constants, trajectories or Jacobians of another row) would give
another point's growth rate; the grid's growth rates differ from each other by far more
than the tolerance. Tolerance ``rtol = 1e-10``: the batch evaluates the same CasADi
Functions as the reference (which steps and linearises one point and one sample at a
time), so only round-off of the QR products may differ. The reference runs in CasADi's
virtual machine; the maps run there too and, with the compiled loop, through the
compiled Jacobians and trajectories (``analysis._compiled``: the same arithmetic in C;
on this machine the maps are bitwise equal).
"""

import numpy as np
import pytest

from cobot_design.analysis import _batched
from cobot_design.analysis import _linearise as L
from cobot_design.analysis.linear import continuous_poles, damping_ratio
from cobot_design.analysis.linear_maps import stability_map

SHORT = {"t_f": 0.4, "backend": "vm"}
GAINS = (1000.0, 100.0, 0.001, 0.001)
X, Y = [10.0, 300.0, 1000.0], [1e-3, 3e-2, 0.3]
T, WINDOW = 0.2, 0.03


def _reference(loop, c, k, n_win):
    """Frozen growth, damping and window exponent of one point, one sample at a time."""
    sim, seq, T_s = loop.sim, loop.prep.seq_ref, loop.prep.T_s
    z = loop.states([k], c=c)[0]
    c_lin = c.copy()
    c_lin[sim.c["resolution"]] = 0.0

    def jac(z, j):
        A, _ = loop.jac(z, c_lin, seq[j])
        C = loop.out_jac(z, c_lin, z[sim.z["s_h"]][0])
        return np.asarray(A), np.asarray(C)

    A, C = jac(z, k)
    keep, V, _, _ = L.reduce_structure(loop, A[None], C[None])
    ev = L.eigenvalues_of((V.T @ A[keep][:, keep] @ V)[None])[0]
    growth = np.log(np.abs(ev).max()) / T_s
    zeta = damping_ratio(continuous_poles(ev[0], T_s))
    Q, total = np.eye(V.shape[1]), np.zeros(V.shape[1])
    for j in range(k, k + n_win):
        A, _ = jac(z, j)
        Q, R = np.linalg.qr(V.T @ A[keep][:, keep] @ V @ Q)
        with np.errstate(divide="ignore"):  # a dead-beat (filter delay) direction: -inf
            total += np.log(np.abs(np.diag(R)))
        z = np.asarray(sim.step(z, c, seq[j])[0]).ravel()
    return growth, zeta, total.max() / (n_win * T_s)


@pytest.fixture(scope="module")
def reference():
    loop = L.prepare_loop("circle", "velocity-ratio", GAINS, None, ("force",), ("X",), SHORT)
    gn = loop.prep.controller.gain_names
    k = int(round(T / loop.prep.T_s))
    n_win = int(round(WINDOW / loop.prep.T_s))
    out = np.zeros((3, len(Y), len(X)))
    for i, y in enumerate(Y):
        for j, x in enumerate(X):
            c = loop.c.copy()
            g = np.array(GAINS)
            g[gn.index("K12")], g[gn.index("K22")] = x, y
            c[loop.sim.c["gains"]] = g
            out[:, i, j] = _reference(loop, c, k, n_win)
    return out


@pytest.mark.parametrize(
    "workers, block, backend", [(1, None, "vm"), (2, 5, "vm"), (2, None, "compiled")]
)
def test_grid_batch_equals_per_point(reference, workers, block, backend, monkeypatch):
    # block 5: the Jacobians go in padded blocks of 5 points, the trajectories one by
    # one, the window rows in groups of 2 (60 Jacobians) and QR stacks of 4
    monkeypatch.setattr(L, "NATIVE_WORK", 0)  # compile even this small grid
    if block is not None:
        monkeypatch.setattr(_batched, "BLOCK", block)
        monkeypatch.setattr(L, "WINDOW_JACOBIANS", 60)
        monkeypatch.setattr(L, "QR_JACOBIANS", 120)
    growth_ref, zeta_ref, window_ref = reference
    kw = dict(names=("K12", "K22"), x_values=X, y_values=Y, t=T, gains=GAINS, workers=workers)
    kw.update(SHORT, backend=backend)
    fr = stability_map("circle", "velocity-ratio", metric="frozen", **kw)
    wi = stability_map("circle", "velocity-ratio", metric="window", window=WINDOW, **kw)
    assert fr.reached.all() and wi.reached.all()
    # the points differ: a mix-up would show far above the tolerance
    assert np.ptp(window_ref) > 10.0 and np.ptp(growth_ref) > 10.0
    np.testing.assert_allclose(fr.growth_rate, growth_ref, rtol=1e-10)
    np.testing.assert_allclose(fr.damping, zeta_ref, rtol=1e-10)
    np.testing.assert_allclose(wi.damping, zeta_ref, rtol=1e-10)
    np.testing.assert_allclose(wi.growth_rate, window_ref, rtol=1e-10)


def test_frozen_operating_point_compiled_equals_vm(monkeypatch):
    monkeypatch.setattr(L, "NATIVE_WORK", 0)
    # one trajectory (the base gains') shared by every row, its Jacobians per row's gains
    kw = dict(names=("K12", "K22"), x_values=X, y_values=Y, t=T, gains=GAINS, window=WINDOW)
    kw.update(operating_point="frozen", t_f=SHORT["t_f"])
    vm = stability_map("circle", "velocity-ratio", backend="vm", **kw)
    cc = stability_map("circle", "velocity-ratio", backend="compiled", workers=2, **kw)
    assert np.ptp(vm.growth_rate) > 1.0
    np.testing.assert_allclose(cc.growth_rate, vm.growth_rate, rtol=1e-10)
    np.testing.assert_allclose(cc.damping, vm.damping, rtol=1e-10)


def test_one_worker_starts_no_thread(monkeypatch):
    # workers=1 (documented: the threads of the runs and the Jacobians) runs the
    # per-gain runs, the compiled Jacobians and trajectories on the calling thread
    from cobot_design.analysis import _compiled
    from cobot_design.analysis import linear_maps as M

    def refuse(*args, **kwargs):
        raise AssertionError("a thread pool was started with workers=1")

    monkeypatch.setattr(M, "ThreadPoolExecutor", refuse)
    monkeypatch.setattr(_compiled, "ThreadPoolExecutor", refuse)
    monkeypatch.setattr(L, "NATIVE_WORK", 0)
    kw = dict(names=("K12", "K22"), x_values=X, y_values=Y, t=T, gains=GAINS, window=WINDOW)
    m = stability_map("circle", "velocity-ratio", workers=1, t_f=SHORT["t_f"], **kw)
    assert m.reached.all()


def test_a_nan_growth_rate_is_not_stable():
    """A window whose trajectory goes non-finite gives NaN growth: that is not stable."""
    from cobot_design import CobotParams

    light = CobotParams(m1=1e-3, m2=1e-3, I1=1e-7, I2=1e-7)  # valid, and it diverges
    m = stability_map(
        "circle", "velocity-ratio", params=light, t=0.0, x_values=[0.1], y_values=[0.01]
    )
    assert np.isnan(m.growth_rate).all() and m.reached.all()
    assert m.unstable.all() and not m.stable.any()


def test_stability_map_refuses_a_bad_worker_count():
    with pytest.raises(ValueError, match=r"workers must be a positive integer, got 0"):
        stability_map(
            "circle", "velocity-ratio", t=0.0, x_values=[0.1], y_values=[0.01], workers=0, t_f=0.1
        )
