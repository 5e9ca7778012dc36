"""Workspace and joint-space maps, path profiles, save/load and bad input.

Tolerances: map values equal pointwise evaluation to rtol 1e-12 (the same Function,
mapped); the ellipse's stretched point is singular to 1e-12 of the circle's minimum.
"""

import dataclasses

import numpy as np
import pytest

from cobot_design import CobotParams
from cobot_design.analysis import (
    MEASURES,
    OUTPUTS,
    JointSpaceMap,
    ManipulabilityProfile,
    WorkspaceMap,
    joint_space_map,
    manipulability_measures,
    path_profile,
    trajectory_profile,
    workspace_map,
)
from cobot_design.params import example_chain
from cobot_design.paths import get_experiment

from .test_manipulability import chain3

P = CobotParams()
R_OUT, R_IN = P.L1 + P.L2, abs(P.L1 - P.L2)


@pytest.fixture(scope="module")
def wmap():
    return workspace_map(resolution=(61, 51))


@pytest.fixture(scope="module")
def ellipse_profile():
    return path_profile(get_experiment("ellipse"))


def test_workspace_map_masks_unreachable_points(wmap):
    XX, YY = np.meshgrid(wmap.x, wmap.y)
    r = np.hypot(XX, YY)
    inside = (r > R_IN + 1e-9) & (r < R_OUT - 1e-9)
    outside = (r < R_IN - 1e-9) | (r > R_OUT + 1e-9)
    assert np.all(wmap.reachable[inside]) and not np.any(wmap.reachable[outside])
    for k in OUTPUTS:
        assert wmap.values[k].shape == (51, 61)
        assert np.all(np.isnan(wmap.values[k][~wmap.reachable]))
        assert np.all(np.isfinite(wmap.values[k][wmap.reachable]))
    m = wmap.masked("yoshikawa")
    assert np.array_equal(m.mask, ~wmap.reachable)
    assert np.all(np.isnan(wmap.q[~wmap.reachable]))
    assert [lc.label for lc in wmap.singular_loci] == ["q2 = 0", "q2 = pi"]


def test_workspace_map_equals_pointwise_and_both_elbows_agree(wmap):
    q = wmap.q[wmap.reachable]
    point = manipulability_measures(q)
    for k in OUTPUTS:
        np.testing.assert_allclose(wmap.values[k][wmap.reachable], point[k], rtol=1e-12)
    assert np.all(q[:, 1] >= 0.0)
    other = workspace_map(resolution=(61, 51), elbow=-1)
    assert np.all(other.q[other.reachable][:, 1] <= 0.0)
    for k in MEASURES:
        np.testing.assert_allclose(other.values[k], wmap.values[k], rtol=1e-9, equal_nan=True)
    s = wmap.summary()
    assert s["reachable_points"] == int(wmap.reachable.sum())
    assert 0 < s["measures"]["invcondition"]["max"] <= 1.0


def test_workspace_map_bad_input():
    with pytest.raises(ValueError, match="no reachable point"):
        workspace_map(resolution=5, extent=(-0.05, 0.05, -0.05, 0.05))  # inside the hole
    with pytest.raises(ValueError, match="no reachable point"):
        workspace_map(resolution=5, extent=(1.0, 2.0, 1.0, 2.0))
    with pytest.raises(ValueError, match="xmin < xmax"):
        workspace_map(extent=(0.2, 0.1, 0.0, 1.0))
    with pytest.raises(ValueError, match="finite"):
        workspace_map(extent=(0.0, np.inf, 0.0, 1.0))
    with pytest.raises(ValueError, match=">= 2 points"):
        workspace_map(resolution=1)
    with pytest.raises(ValueError, match="N = 2"):
        workspace_map(example_chain(4))  # chains of N = 3: tests/analysis/..._chain.py


def test_joint_space_map_two_and_three_links():
    jm = joint_space_map(resolution=(9, 13))
    assert jm.values["yoshikawa"].shape == (13, 9)
    w = jm.values["yoshikawa"]
    np.testing.assert_allclose(w, np.tile(w[:, :1], (1, 9)), rtol=1e-12)  # q1 plays no role
    np.testing.assert_allclose(w[:, 0], P.L1 * P.L2 * np.abs(np.sin(jm.b)), rtol=1e-12, atol=1e-17)
    assert w[6, 0] == 0.0  # q2 = 0 is on the grid
    j3 = joint_space_map(chain3(), joints=(1, 2), resolution=7, q_fixed=[0.5, 0.0, 0.0])
    q = np.array([[0.5, a, b] for b in j3.b for a in j3.a])
    np.testing.assert_allclose(
        j3.values["dynamic"].ravel(), manipulability_measures(q, chain3())["dynamic"], rtol=1e-12
    )
    with pytest.raises(ValueError, match="two different indices"):
        joint_space_map(joints=(1, 1))
    with pytest.raises(ValueError, match="min < max"):
        joint_space_map(ranges=((0.0, 0.0), (-1.0, 1.0)))


def test_ellipse_rightmost_point_is_singular(ellipse_profile):
    circle = path_profile(get_experiment("circle"))
    for k in MEASURES:
        mn = ellipse_profile.minimum(k)
        assert mn.index == 500 and mn.t == 10.0
        np.testing.assert_allclose(mn.X, (R_OUT, 0.0), atol=1e-15)
        assert mn.value < 1e-12 * circle.minimum(k).value
    assert ellipse_profile.minimum().value == 0.0
    # the circle keeps away from both singular loci
    assert circle.minimum("invcondition").value > 0.1
    # joint angles continuous and next to the paper's initial poses (Tables 2, 3)
    assert np.max(np.abs(np.diff(ellipse_profile.q, axis=0))) < 0.05
    assert np.all(np.abs(ellipse_profile.q[0] - get_experiment("ellipse").q0) < np.pi)
    np.testing.assert_allclose(circle.q[0], get_experiment("circle").q0, atol=1e-3)
    s = ellipse_profile.summary()
    assert s["minima"]["yoshikawa"]["X_m"] == [R_OUT, 0.0]


def test_ellipse_w_falls_linearly_in_time_to_the_stretched_pose(ellipse_profile):
    # near t = 10 s, R_OUT - |X| ~ (t - 10)^2 and w ~ sqrt(R_OUT - |X|): a V in time
    t, w = ellipse_profile.t, ellipse_profile.values["yoshikawa"]
    sel = (np.abs(t - 10.0) > 0.05) & (np.abs(t - 10.0) < 0.3)
    slope = w[sel] / np.abs(t[sel] - 10.0)
    assert np.ptp(slope) / np.mean(slope) < 0.05


def test_path_profile_from_points_and_objects():
    X = get_experiment("circle").X_d(np.linspace(0.0, 30.0, 31))
    prof = path_profile(X)
    assert prof.t is None and prof.source == "points" and prof.q.shape == (31, 2)
    np.testing.assert_allclose(prof.s[-1], 2 * np.pi * 0.08, rtol=2e-3)

    class Line:  # any object with a vectorised X_d(t) and no t_f
        def X_d(self, t):
            return np.stack([0.3 + 0.01 * t, 0.1 + 0 * t], axis=-1)

    line = path_profile(Line(), t=np.linspace(0, 1, 5))
    assert line.source == "Line" and line.t.size == 5
    with pytest.raises(ValueError, match="no duration t_f"):
        path_profile(Line())


def test_path_profile_names_the_first_point_outside_the_workspace():
    X = np.array([[0.3, 0.0], [0.4, 0.0], [0.56, 0.0], [0.6, 0.0]])
    with pytest.raises(ValueError, match=r"path point 2 .*\(0.56, 0\) m.*outside the workspace"):
        path_profile(X)
    with pytest.raises(ValueError, match=r"path point 1 .*\(0.01, 0\)"):
        path_profile([[0.3, 0.0], [0.01, 0.0]])
    with pytest.raises(ValueError, match="path point 1 = \\[nan, 0.0\\] m is not finite"):
        path_profile([[0.3, 0.0], [np.nan, 0.0]])
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        path_profile(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        path_profile([0.3, 0.0], t=[0.0])
    with pytest.raises(ValueError, match="one time per point"):
        path_profile([[0.3, 0.0], [0.31, 0.0]], t=[0.0])
    with pytest.raises(ValueError, match="X_d"):
        path_profile(42)
    with pytest.raises(ValueError, match="N = 3 link chain needs a preset or a Curve"):
        path_profile([[0.3, 0.0]], chain3())  # points: nothing to resolve the redundancy on


def test_trajectory_profile_array_object_and_three_links(ellipse_profile):
    tp = trajectory_profile(ellipse_profile.q, t=ellipse_profile.t)
    np.testing.assert_allclose(tp.X, ellipse_profile.X, atol=1e-12)
    for k in MEASURES:
        np.testing.assert_allclose(tp.values[k], ellipse_profile.values[k], rtol=1e-9, atol=1e-15)
    assert tp.elbow is None

    @dataclasses.dataclass
    class FakeSimulationResult:
        t: np.ndarray
        q: np.ndarray

    res = FakeSimulationResult(t=np.linspace(0, 1, 4), q=np.array([[0.1, 1.0]] * 4))
    tp2 = trajectory_profile(res)
    np.testing.assert_array_equal(tp2.t, res.t)
    q3 = np.column_stack([np.linspace(0, 1, 6), np.linspace(1, 0, 6), np.zeros(6)])
    tp3 = trajectory_profile(q3, chain3())
    assert tp3.minimum().index == 5  # all links collinear at the end
    with pytest.raises(ValueError, match="one time per point"):
        trajectory_profile(q3, chain3(), t=[0.0, 1.0])
    with pytest.raises(ValueError, match=r"q\[2\]"):
        trajectory_profile([[0, 1], [0, 1], [np.inf, 0]])


def test_save_load_round_trip(tmp_path, wmap, ellipse_profile):
    jm = joint_space_map(chain3(), joints=(1, 2), resolution=5)
    cases = ((wmap, WorkspaceMap), (jm, JointSpaceMap), (ellipse_profile, ManipulabilityProfile))
    for obj, cls in cases:
        npz = obj.save(tmp_path / cls.__name__)
        assert npz.suffix == ".npz" and npz.with_suffix(".json").is_file()
        back = cls.load(npz)
        assert back.params == obj.params
        for k in OUTPUTS:
            np.testing.assert_array_equal(back.values[k], obj.values[k])
        assert [lc.label for lc in getattr(back, "singular_loci", ())] == [
            lc.label for lc in getattr(obj, "singular_loci", ())
        ]
    back = ManipulabilityProfile.load(tmp_path / "ManipulabilityProfile.json")
    assert back.minimum() == ellipse_profile.minimum()
    np.testing.assert_array_equal(back.t, ellipse_profile.t)
    back = WorkspaceMap.load(tmp_path / "WorkspaceMap")
    np.testing.assert_array_equal(back.reachable, wmap.reachable)
    np.testing.assert_array_equal(back.singular_loci[0].X, wmap.singular_loci[0].X)
    with pytest.raises(ValueError, match="expected a 'WorkspaceMap'"):
        WorkspaceMap.load(tmp_path / "JointSpaceMap")
    with pytest.raises(ValueError, match="no such file"):
        WorkspaceMap.load(tmp_path / "missing")


def test_results_are_frozen(wmap):
    with pytest.raises(dataclasses.FrozenInstanceError):
        wmap.elbow = -1
    with pytest.raises(ValueError, match="read-only"):
        wmap.values["yoshikawa"][0, 0] = 1.0


def test_load_refuses_a_result_that_is_not_one_intact_save(wmap, tmp_path):
    """Issue 9 item 3: shapes, dtypes and values are checked against the metadata."""
    import json

    from cobot_design import _pairs

    wmap.save(tmp_path / "w")
    js = tmp_path / "w.json"
    good = js.read_text()

    def edit(change):
        meta = json.loads(good)
        change(meta)
        meta["checksum"] = _pairs._checksum(meta)
        js.write_text(json.dumps(meta))

    cases = [
        (lambda m: m.update(elbow=2), "elbow must be 1 or -1, got 2"),
        (
            lambda m: m.update(params_toml=m["params_toml"].replace("[cobot]", "[robot]")),
            "unknown field 'robot'",
        ),
        (lambda m: m.update(outputs=["yoshikawa", "nope"]), "array 'value_nope' is missing"),
        (lambda m: m.update(eps="1e-9"), "eps must be a real number"),
        (lambda m: m.pop("eps"), r"malformed WorkspaceMap \(KeyError"),
    ]
    for change, match in cases:
        edit(change)
        with pytest.raises(ValueError, match=match) as info:
            WorkspaceMap.load(tmp_path / "w")
        assert str(js) in str(info.value)
    js.write_text(good)
    assert WorkspaceMap.load(tmp_path / "w").elbow == wmap.elbow


def test_maps_beyond_the_size_limit_are_refused_before_allocating():
    from cobot_design.analysis import joint_space_map, workspace_map

    with pytest.raises(ValueError, match=r"resolution 100000 asks for 1e\+10 grid points"):
        workspace_map(resolution=100000)
    with pytest.raises(ValueError, match="more than the limit"):
        joint_space_map(resolution=(5000, 5000))


@pytest.mark.parametrize("n", [3, 4])
def test_path_profile_of_a_chain_follows_its_redundancy_resolved_reference(n):
    from cobot_design import numeric_model
    from cobot_design.params import example_chain

    p = example_chain(n)
    prof = path_profile(get_experiment("ellipse"), p, n_points=201)
    assert prof.q.shape == (201, n) and prof.elbow == 1
    m = numeric_model(p)
    err = max(
        np.linalg.norm(m.forward_kinematics(q) - x) for q, x in zip(prof.q, prof.X, strict=True)
    )
    assert err < 1e-9
    w = prof.values["yoshikawa"]
    assert w[100] < 1e-6  # t = 10 s: the ellipse's rightmost point stretches the arm
    assert np.all(np.delete(w, 100) > 1e-6)
    best = path_profile(get_experiment("ellipse"), p, n_points=201, redundancy="manipulability")
    assert best.values["yoshikawa"].mean() >= w.mean() - 1e-12


def test_path_profile_of_a_chain_refuses_points_and_n2_refuses_redundancy():
    from cobot_design.params import example_chain

    with pytest.raises(ValueError, match="needs a preset or a Curve"):
        path_profile(np.array([[0.4, 0.0], [0.45, 0.01]]), example_chain(3))
    with pytest.raises(ValueError, match="redundancy applies to chains of N > 2"):
        path_profile(get_experiment("circle"), CobotParams(), redundancy="nominal")
