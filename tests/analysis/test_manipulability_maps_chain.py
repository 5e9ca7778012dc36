"""Workspace maps of a three-link chain: the best posture over each point's self-motion.

Tolerances: the map's value is the maximum over the self-motion, checked against a
brute-force sampling of 40,002 postures per point (both branches, last-link angle over
the whole circle in steps of 3.1e-4 rad, the two-link IK of paths.ik): the map may not
fall below the sampled maximum beyond 1e-12 relative round-off (the map's 61-sample
start alone is ~1e-4 below it, so an unrefined or wrongly refined map fails), and its
value is the measure at a posture of the self-motion (forward kinematics to 1e-12 m),
so it cannot exceed the true maximum.
"""

import numpy as np
import pytest

from cobot_design import CobotParams
from cobot_design.analysis import OUTPUTS, WorkspaceMap, manipulability_measures, workspace_map
from cobot_design.analysis._measures import evaluate
from cobot_design.params import example_chain
from cobot_design.paths.ik import inverse_kinematics
from cobot_design.paths.ik_chain import chain_forward_kinematics, chain_workspace

from .test_manipulability import chain3


def holed_chain():
    """A chain whose first link is longer than the others together: r_in = 0.15 m."""
    from cobot_design.params import ChainParams, GearParams, LinkParams

    return ChainParams(
        links=(
            LinkParams(0.40, 0.2, 0.8, 0.01),
            LinkParams(0.15, 0.07, 0.3, 0.002),
            LinkParams(0.10, 0.05, 0.2, 0.001),
        ),
        gears=(GearParams(0.0305, 0.0075), GearParams(0.0305, 0.0075)),
        name="holed",
    )


def _lengths(p):
    return np.array([link.length for link in p.links])


def _brute_max(p, X, measure, n=20001):
    """Largest ``measure`` over ``n`` last-link angles on both branches (own IK)."""
    L1, L2, L3 = _lengths(p)
    psi = np.linspace(-np.pi, np.pi, n)
    W = X[None, :] - L3 * np.stack([np.cos(psi), np.sin(psi)], axis=1)
    best = -np.inf
    for elbow in (1, -1):
        q12, ok = inverse_kinematics(W, CobotParams(L1=L1, L2=L2), elbow)
        q = np.column_stack([q12[ok], psi[ok] - q12[ok].sum(axis=1)])
        best = max(best, float(evaluate(p, 1e-12, q)[measure].max()))
    return best


@pytest.fixture(scope="module")
def holed_map():
    return workspace_map(holed_chain(), resolution=41)


@pytest.mark.parametrize("measure", ["yoshikawa", "invcondition"])
def test_map_value_is_the_maximum_over_the_self_motion(measure):
    p = chain3()
    m = workspace_map(p, resolution=5, extent=(-0.5, 0.5, -0.3, 0.62), best_for=measure)
    XY = np.stack(np.meshgrid(m.x, m.y), axis=-1)
    assert m.best_for == measure and m.elbow == 0
    checked = 0
    for i, j in np.argwhere(m.reachable):
        brute = _brute_max(p, XY[i, j], measure)
        v = m.values[measure][i, j]
        assert v >= brute * (1.0 - 1e-12), (XY[i, j], v, brute)
        checked += 1
    assert checked >= 15
    fk = chain_forward_kinematics(m.q[m.reachable], _lengths(p))
    assert np.max(np.abs(fk - XY[m.reachable])) < 1e-12
    at_q = evaluate(p, m.eps, m.q[m.reachable])[measure]
    np.testing.assert_allclose(m.values[measure][m.reachable], at_q, rtol=1e-12)
    # the row y = 0.62 m is outside the reach 0.64 m only at |x| > 0.16 m
    assert m.reachable[-1].tolist() == [False, False, True, False, False]


def test_near_the_boundaries_of_an_annulus(holed_map):
    p = holed_chain()
    r_in, r_out = chain_workspace(p)
    assert (r_in, r_out) == pytest.approx((0.15, 0.65), abs=1e-15)
    for r, th in ((r_out * (1 - 1e-6), 0.3), (r_in * (1 + 1e-5), -2.0), (0.4, 1.0)):
        X = r * np.array([np.cos(th), np.sin(th)])
        m = workspace_map(p, resolution=2, extent=(X[0], X[0] + 1.0, X[1], X[1] + 1.0))
        assert m.reachable[0, 0] and not m.reachable[1, 1]
        brute = _brute_max(p, X, "yoshikawa", n=200001)
        assert m.values["yoshikawa"][0, 0] >= brute * (1 - 1e-12)
        q = m.q[0, 0]
        assert np.max(np.abs(chain_forward_kinematics(q, _lengths(p)) - X)) < 1e-12


def test_reachable_mask_is_the_annulus_and_postures_reach_their_points(holed_map):
    m = holed_map
    r_in, r_out = chain_workspace(m.params)
    XY = np.stack(np.meshgrid(m.x, m.y), axis=-1)
    r = np.hypot(XY[..., 0], XY[..., 1])
    inside = (r > r_in + 1e-9) & (r < r_out - 1e-9)
    outside = (r < r_in - 1e-9) | (r > r_out + 1e-9)
    assert inside.sum() > 500 and (r < r_in).sum() > 50  # the hole is on the grid
    assert np.all(m.reachable[inside]) and not np.any(m.reachable[outside])
    assert np.all(np.isnan(m.q[~m.reachable]))
    fk = chain_forward_kinematics(m.q[m.reachable], _lengths(m.params))
    assert np.max(np.abs(fk - XY[m.reachable])) < 1e-12
    point = manipulability_measures(m.q[m.reachable], m.params)
    for k in OUTPUTS:
        np.testing.assert_allclose(m.values[k][m.reachable], point[k], rtol=1e-12, atol=1e-300)
        assert np.all(np.isnan(m.values[k][~m.reachable]))


def test_two_link_map_is_unchanged():
    """N = 2: the closed-form inverse kinematics and the measures, bit for bit."""
    m = workspace_map(resolution=(23, 17), elbow=-1)
    XY = np.stack(np.meshgrid(m.x, m.y), axis=-1)
    q, ok = inverse_kinematics(XY, CobotParams(), -1)
    vals = evaluate(CobotParams(), m.eps, q[ok])
    assert np.array_equal(m.reachable, ok) and np.array_equal(m.q, q, equal_nan=True)
    for k in OUTPUTS:
        assert np.array_equal(m.values[k][ok], vals[k])
    assert m.best_for is None and m.self_motion_samples == 0
    assert "best_for" not in m.summary()


def test_save_load_and_bad_input(holed_map, tmp_path):
    holed_map.save(tmp_path / "w")
    back = WorkspaceMap.load(tmp_path / "w")
    assert back.best_for == "yoshikawa" and back.self_motion_samples == 61
    assert back.elbow == 0 and np.array_equal(back.q, holed_map.q, equal_nan=True)
    assert holed_map.summary()["best_for"] == "yoshikawa"
    with pytest.raises(ValueError, match="best_for must be one of"):
        workspace_map(chain3(), resolution=3, best_for="maxsingular")
    with pytest.raises(ValueError, match="self_motion must be an int >= 3"):
        workspace_map(chain3(), resolution=3, self_motion=2)
    with pytest.raises(ValueError, match="apply to chains of N = 3"):
        workspace_map(resolution=3, best_for="yoshikawa")
    with pytest.raises(ValueError, match="no reachable point"):
        workspace_map(holed_chain(), resolution=3, extent=(-0.1, 0.1, -0.1, 0.1))


@pytest.mark.parametrize("measure", ["yoshikawa", "invcondition", "minsingular", "dynamic"])
def test_default_sampling_agrees_with_four_times_finer(measure):
    """Near the base the best posture is nearly folded (q2 ~ pi, an arc's end)."""
    p = example_chain(3)
    kw = dict(resolution=13, extent=(-0.15, 0.15, -0.15, 0.15), best_for=measure)
    coarse, fine = workspace_map(p, **kw), workspace_map(p, self_motion=241, **kw)
    np.testing.assert_allclose(coarse.values[measure], fine.values[measure], rtol=1e-10)
