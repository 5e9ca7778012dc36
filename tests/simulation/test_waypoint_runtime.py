"""One compiled loop serves every waypoint file (issue: waypoints compiled into C).

A waypoint spline's cells are runtime inputs of the loop (a spline table), and so are a
path-indexed reference's joint tables, so neither the loop's C source nor its build
grows with the number of waypoints, and a loop built for one file runs another exactly
as a loop built for that file alone.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cobot_design.paths.curves import waypoint_spline
from cobot_design.simulation import clear_cache, prepare, simulate


def _arc(n: int, lift: float = 0.0):
    th = np.linspace(-0.5, 2.5, n)
    pts = np.c_[0.3 + 0.1 * np.cos(th), -0.1 + lift + 0.1 * np.sin(th)]
    return waypoint_spline(pts, t_f=2.0, name=f"arc{n}")


def _same(a, b) -> None:
    assert a.status == b.status
    for field in ("q", "dq", "w_s", "X", "X_d", "path_error", "progress"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


@pytest.mark.parametrize("reference", ["time", "path"])
def test_second_waypoint_file_runs_as_if_alone(reference):
    a, b = _arc(20), _arc(50, lift=0.02)  # same table capacity (64 cells)
    clear_cache()
    b_alone = simulate(b, "velocity-ratio", "leader", t_f=1.0, reference=reference)
    clear_cache()
    sim_a = prepare(a, "velocity-ratio", t_f=1.0, reference=reference).sim
    simulate(a, "velocity-ratio", "leader", t_f=1.0, reference=reference)
    assert prepare(b, "velocity-ratio", t_f=1.0, reference=reference).sim is sim_a
    _same(simulate(b, "velocity-ratio", "leader", t_f=1.0, reference=reference), b_alone)


def test_c_source_does_not_grow_with_the_number_of_waypoints():
    def source(curve) -> str:
        g = ca.CodeGenerator("step.c", {"with_header": False})
        g.add(prepare(curve, "velocity-ratio", t_f=0.1, backend="vm").sim.step)
        return g.dump()

    small, large = source(_arc(10)), source(_arc(3000))
    assert source(_arc(60)) == small  # same capacity: the very same loop
    assert len(large) < 1.5 * len(small)  # 64 vs 4096 cells: only sizes in the code differ
    assert "3000" not in large and len(large) < 100_000
