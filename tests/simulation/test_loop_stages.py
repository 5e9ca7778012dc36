"""The step's stages: the in-loop nearest-point (progress) tracking."""

import casadi as ca
import pytest

import cobot_design as cd
from cobot_design.paths.curves import parametric_curve


@pytest.mark.parametrize("reference", ["time", "path"])
def test_progress_leaves_an_ease_in_start_where_the_speed_is_zero(reference):
    # P = (0.4 + 0.1 s^2, 0): dP/ds = 0 at s0 is a stationary point of the distance the
    # Newton step could not leave (g1 = g2 = 0): progress stayed 0 % while the arm moved
    # along, a 100 mm "path error" and the task not completed
    c = parametric_curve(lambda s: ca.vertcat(0.4 + 0.1 * s**2, 0 * s), 0, 1, t_f=2, name="ease")
    r = cd.simulate(c, t_f=3, reference=reference)
    assert r.metrics["progress"] > 0.9
    assert r.task_completed()
    assert r.metrics["max_path_error_mm"] < 20.0
