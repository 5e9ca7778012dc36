"""The C driver's finiteness test: a sum of the entries that need it, then entry by entry."""

import casadi as ca
import numpy as np
import pytest

from cobot_design.simulation import Sensors, _compile, prepare
from cobot_design.simulation._compile import compile_loop, finiteness_entries
from tests.codegen._clib import needs_cc


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path / "cache"))


def _step(k: float) -> ca.Function:
    """(z, c, s) -> (z + c s, [z; k z; z0 < z1; z]): a repeat and a comparison in the log."""
    z, c, s = ca.SX.sym("z", 2), ca.SX.sym("c", 1), ca.SX.sym("s", 1)
    y = ca.vertcat(z, k * z, z[0] < z[1], z)
    return ca.Function(f"fin_step_{int(k * 10)}", [z, c, s], [z + c * s, y])


def test_repeats_and_comparisons_are_left_out_of_the_sum():
    assert finiteness_entries(_step(0.9)) == [0, 1, 2, 3]  # not the 0/1 nor the repeat of z


def test_the_ideal_loop_tests_neither_its_measured_copies_nor_its_limit_flags():
    sim = prepare("circle", "velocity-ratio", t_f=1.0, settings="ideal").sim
    left_out = set(range(sim.y.size)) - set(finiteness_entries(sim.step))
    names = {k for k, sl in sim.y.slices.items() if set(range(sl.start, sl.stop)) <= left_out}
    assert left_out and names == {"q_meas", "dq_meas", "sat_speed", "sat_accel"}
    encoder = prepare("circle", "velocity-ratio", t_f=1.0, sensors=Sensors.encoder(4096, 30))
    sl = encoder.sim.y["q_meas"]  # quantised: a value of its own, tested
    assert set(range(sl.start, sl.stop)) <= set(finiteness_entries(encoder.sim.step))


@needs_cc
def test_a_finite_log_whose_sum_overflows_runs_on():
    loop = compile_loop(_step(0.9), slice(0, 2))
    assert "#define COBOT_FIN_SUM (yk[0]) + (yk[1]) + (yk[2]) + (yk[3])" in _compile._source(
        _step(0.9), slice(0, 2)
    )
    z0 = np.array([1e308, 1.5e308])  # the log's sum is inf, each entry finite
    y = np.empty((4, loop.ny))
    _, done = loop.run(z0, np.zeros(1), np.ones((4, 1)), y, 4, np.inf)
    assert done == 4 and np.isfinite(y).all()


@needs_cc
@pytest.mark.parametrize("bad", [np.inf, -np.inf, np.nan])
def test_a_non_finite_entry_stops_the_run_where_the_sum_sees_it(bad):
    loop = compile_loop(_step(0.9), slice(0, 2))
    seq = np.zeros((6, 1))
    seq[3, 0] = bad  # z of sample 4 is non-finite: the log of sample 4 is
    y = np.empty((6, loop.ny))
    _, done = loop.run(np.array([0.5, 0.25]), np.ones(1), seq, y, 6, np.inf)
    assert done == 4
