"""The initial pose of a run (``start``) and the reference branch it must agree with."""

import numpy as np
import pytest

import cobot_design as cd


def test_auto_start_keeps_the_requested_elbow_branch_on_the_circle():
    # Table 2's pose lies on the elbow +1 branch: with elbow=-1 the reference is on the
    # other branch, so "auto" must start on the path's IK there (it used to start in
    # Table 2's pose, 0.23 m RMS off the path and the task not completed)
    r = cd.simulate("circle", elbow=-1, t_f=1.0)
    assert r.metadata["start_used"] == "path"
    assert np.sin(r.q[0, 1]) < 0
    assert r.metadata["start_mismatch_m"] < 1e-9
    assert r.metrics["rms_path_error_mm"] < 1.0
    same = cd.simulate("circle", elbow=-1, start="path", t_f=1.0)
    assert np.array_equal(r.q[0], same.q[0])


def test_auto_start_uses_the_paper_pose_on_its_own_branch():
    r = cd.simulate("circle", elbow=1, t_f=0.1)
    assert r.metadata["start_used"] == "paper"
    assert np.array_equal(r.q[0], [-1.2675, -4.5396])  # Table 2


def test_paper_start_refuses_a_contradicting_elbow():
    with pytest.raises(ValueError, match=r"start='paper' contradicts elbow=-1.*'circle'"):
        cd.simulate("circle", elbow=-1, start="paper", t_f=0.1)


def test_an_open_path_not_longer_than_end_tol_is_refused():
    # a 4 mm spline with end_tol 5 mm reported "task completed" at t = 0, nothing moving
    from cobot_design.paths.curves import waypoint_spline

    short = waypoint_spline(np.array([[0.4, 0.1], [0.404, 0.1]]), t_f=5, name="short")
    with pytest.raises(ValueError, match=r"path 'short' is 4 mm long, .* end_tol = 5 mm"):
        cd.simulate(short, "hold-ratio", "none", t_f=0.1)
    r = cd.simulate(short, "hold-ratio", "none", t_f=0.1, end_tol=0.001)  # shorter tol: runs
    assert not r.task_completed()
