import numpy as np
import pytest

from cobot_design.simulation import HUMANS, Human, get_human, simulate


def test_presets_and_overrides():
    assert get_human("leader").stiffness == 300.0 and get_human("leader").damping == 30.0
    assert get_human("pusher").push_force > 0 and get_human("pusher").stiffness == 0
    assert get_human("leader", seed=3).seed == 3
    assert set(HUMANS) >= {"leader", "pusher", "none"}


def test_unknown_human_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown human model 'robot'; choose one of"):
        get_human("robot")
    with pytest.raises(ValueError, match="pace must be positive"):
        Human(pace=0.0)
    with pytest.raises(ValueError, match="stiffness must be non-negative"):
        Human(stiffness=-1.0)


def test_noise_is_reproducible_by_seed():
    h = Human(noise_std=2.0, seed=7)
    assert np.array_equal(h.noise(100), h.noise(100))
    assert not np.array_equal(h.noise(100), h.with_(seed=8).noise(100))
    assert np.std(h.noise(20000)) == pytest.approx(2.0, rel=0.03)


def test_no_force_model_pushes_nothing():
    r = simulate("circle", "hold-ratio", "none", t_f=0.5)
    assert np.all(r.F == 0.0)


def test_leader_force_at_start_is_the_impedance_law():
    # at rest on the path's start, the aimed point starts moving: F = D dX_d(0)
    r = simulate("circle", "hold-ratio", "leader", t_f=0.01)
    X_err = r.X_d[0] - r.X[0]
    expected = 300.0 * X_err + 30.0 * r.dX_d[0]
    assert np.allclose(r.F[0], expected, atol=1e-12)


def test_pusher_pushes_along_the_tangent_at_the_nearest_point():
    h = get_human("pusher", hand_damping=0.0, push_force=0.8)
    r = simulate("circle", "hold-ratio", h, t_f=0.01)
    from cobot_design.paths.curves import from_experiment

    c = from_experiment("circle")
    T = c.dP(r.progress[0])
    assert np.allclose(r.F[0], 0.8 * T / np.linalg.norm(T), atol=1e-9)


def test_noise_enters_the_force_and_slow_pace_lags():
    quiet = simulate("circle", "hold-ratio", "leader", t_f=1.0)
    noisy = simulate("circle", "hold-ratio", "noisy-leader", t_f=1.0)
    h = get_human("noisy-leader")
    n = h.noise(quiet.t.size)
    # with the same state the force differs exactly by the noise at sample 0
    assert np.allclose(noisy.F[0] - quiet.F[0], n[0], atol=1e-12)
    slow = simulate("circle", "proportional-ratio", "slow-leader", t_f=10.0)
    fast = simulate("circle", "proportional-ratio", "leader", t_f=10.0)
    assert slow.progress[-1] < fast.progress[-1]


@pytest.mark.parametrize("seed", [-5, -1, "abc", 1.5, True, float("nan")])
def test_bad_seed_is_refused_naming_the_field(seed):
    # a negative seed was accepted and failed later in numpy without naming the field
    # ("expected non-negative integer"); a string failed in float() ("could not convert")
    with pytest.raises(ValueError, match=r"human seed must be a non-negative integer, got"):
        Human(noise_std=1.0, seed=seed)
