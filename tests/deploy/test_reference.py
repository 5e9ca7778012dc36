"""The board's time-indexed reference equals the simulator's table (JointPath.time_indexed)."""

import numpy as np
import pytest

from cobot_design.deploy.reference import (
    PROJECTION_MAX_ITER,
    PROJECTION_TOL,
    time_reference_function,
)
from cobot_design.params import example_chain
from cobot_design.paths import ik_chain
from cobot_design.paths.curves import from_experiment, waypoint_spline
from cobot_design.paths.ik_chain import chain_joint_path
from cobot_design.paths.reference import joint_path


def _waypoints(closed):
    th = np.linspace(0.0, 2 * np.pi, 11)[:-1]
    pts = np.c_[0.36 + 0.09 * np.cos(th), -0.15 + 0.07 * np.sin(2 * th) + 0.05 * np.sin(th)]
    return waypoint_spline(pts, t_f=5.0, closed=closed, name="wp")


def _errors(jp, times, **kw):
    f, k = time_reference_function(jp, **kw)
    ref = jp.time_indexed(times)
    out = {}
    for i, key in enumerate(("q_d", "dq_d", "X_d", "dX_d")):
        mine = np.array([np.array(f(t, k)[i]).ravel() for t in times])
        out[key] = np.max(np.abs(mine - ref[key]), axis=1)
    return out


def _times(curve):
    """Samples over more than the traversal (past an open curve's end) and at its start."""
    rng = np.random.default_rng(3)
    return np.r_[0.0, 1e-3, rng.uniform(0.0, 1.3 * curve.t_f, 150), curve.t_f]


@pytest.mark.parametrize("name", ["circle", "ellipse", "spline-closed", "spline-open"])
def test_two_link_reference_equals_the_table_to_round_off(name):
    curve = _waypoints(name == "spline-closed") if name.startswith("spline") else None
    curve = from_experiment(name) if curve is None else curve
    jp = joint_path(curve)
    e = _errors(jp, _times(curve))
    assert e["q_d"].max() <= 1e-13 and e["X_d"].max() <= 1e-15 and e["dX_d"].max() <= 1e-15
    # the same closed-form dq_d (derivations/ik_rate.md): round-off only (the central
    # difference, h = 1e-6 of the span, amplified that of q_d to 5e-11 rad/s)
    assert e["dq_d"].max() <= 1e-12


def test_two_link_reference_flips_the_branch_at_the_boundary_touch():
    """The ellipse touches the outer boundary at t = 10 s: q2 passes through 0 (flip)."""
    jp = joint_path(from_experiment("ellipse"))
    assert jp.boundary_s.size == 1
    t = 10.0 + np.linspace(-0.01, 0.01, 41)
    e = _errors(jp, t)
    assert e["q_d"].max() <= 1e-13 and e["dq_d"].max() <= 1e-9


@pytest.fixture(scope="module")
def chain_ellipse():
    return chain_joint_path(from_experiment("ellipse"), example_chain(3))


def test_chain_reference_is_the_simulators_projection(chain_ellipse):
    jp = chain_ellipse
    t = np.r_[_times(jp.curve), 10.0 + np.linspace(-0.01, 0.01, 41)]  # and at the touch
    e = _errors(jp, t)
    assert e["q_d"].max() <= 1e-11 and e["X_d"].max() <= 1e-15
    far = np.abs(t - 10.0) > 0.02
    assert e["dq_d"][far].max() <= 1e-9
    # at the stretched arm the projection is ill-conditioned: its round-off differences
    # (~3e-12 rad), divided by the difference's 2 h = 4e-5, reach ~3e-7 rad/s
    assert e["dq_d"].max() <= 1e-6


def test_chain_table_is_exact_away_from_the_touch_only(chain_ellipse):
    jp = chain_ellipse
    t = np.r_[np.linspace(1.0, 9.0, 41), 10.0 + np.linspace(-0.005, 0.005, 11)]
    e = _errors(jp, t, chain_ik="table")
    far = np.abs(t - 10.0) > 0.02
    assert e["q_d"][far].max() <= 1e-11 and e["dq_d"][far].max() <= 1e-8
    assert e["q_d"].max() > 1e-7  # the Hermite cubic cannot follow the kink of q_d


def test_projection_constants_are_the_chain_ik_s():
    assert PROJECTION_TOL == ik_chain._PROJ_TOL
    assert PROJECTION_MAX_ITER == ik_chain._PROJ_ITER


def test_unknown_chain_ik_is_refused(chain_ellipse):
    with pytest.raises(ValueError, match="chain_ik must be 'exact' or 'table', got 'fast'"):
        time_reference_function(chain_ellipse, chain_ik="fast")
