"""The linearisation's compiled batch and trajectory drivers (``analysis._compiled``).

Compared with the same CasADi Functions called point by point in the virtual machine,
to ``rtol = 1e-12``: the C is the same arithmetic (bitwise equal with the default
``-O2`` here; ``$COBOT_DESIGN_CFLAGS`` such as ``-march=native`` may contract
multiply-adds, a round-off change). Distinct rows and uneven splits over threads check
that every point reads and writes its own rows.
"""

import numpy as np
import pytest

from cobot_design.analysis import _linearise as L

SHORT = {"t_f": 0.3}


@pytest.fixture(scope="module")
def loop():
    lp = L.prepare_loop("circle", "velocity-ratio", None, None, ("force",), ("X",), SHORT)
    if lp.native(L.NATIVE_WORK) is None:
        pytest.skip("no C compiler: the virtual machine is used")
    return lp


def _rows(loop, n, seed=0):
    rng = np.random.default_rng(seed)
    z = loop.states([100])[0]
    Z = z + 1e-3 * rng.normal(size=(n, z.size))
    C = np.repeat(loop.c_lin[None], n, axis=0)
    C[:, loop.sim.c["gains"]] *= rng.uniform(0.5, 2.0, (n, len(loop.gains)))
    return Z, C


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_batch_equals_point_by_point(loop, workers):
    Z, C = _rows(loop, 7)
    S = loop.prep.seq_ref[100:107]
    A, B = loop.native(0).evaluate(loop.jac.name(), [Z, C, S], workers)
    for i in range(7):
        a, b = loop.jac(Z[i], C[i], S[i])
        np.testing.assert_allclose(A[i], np.asarray(a.nonzeros()), rtol=1e-12, atol=0)
        np.testing.assert_allclose(B[i], np.asarray(b.nonzeros()), rtol=1e-12, atol=0)


@pytest.mark.parametrize("workers", [1, 2])
def test_trajectories_equal_the_step_sample_by_sample(loop, workers):
    Z, C = _rows(loop, 3, seed=1)
    seq = loop.prep.seq_ref[100:112]
    zs = loop.native(0).trajectories(Z, C, seq, workers)
    assert zs.shape == (3, 13, Z.shape[1])
    for i in range(3):
        z = Z[i]
        np.testing.assert_array_equal(zs[i, 0], z)
        for j in range(12):
            z = np.asarray(loop.sim.step(z, C[i], seq[j])[0]).ravel()
            np.testing.assert_allclose(zs[i, j + 1], z, rtol=1e-12, atol=1e-15)


def test_bad_shapes(loop):
    nz, nseq, native = loop.sim.z.size, loop.sim.seq.size, loop.native(0)
    with pytest.raises(ValueError, match="input 1 of loop_jacobian"):
        native.evaluate(loop.jac.name(), [np.zeros((2, nz)), np.zeros((2, 3)), np.zeros(2)], 1)
    with pytest.raises(ValueError, match="z0, c, seq"):
        native.trajectories(np.zeros((2, nz)), np.zeros((2, 5)), np.zeros((3, nseq)))
