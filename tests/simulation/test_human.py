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


def _inputs(**kw):
    import casadi as ca

    from cobot_design.simulation.human import HumanInputs

    base = {"X_h": [0.3, 0.1], "dX_h": [0.02, -0.01], "X": [0.25, 0.12], "dX": [0.01, 0.0]}
    base |= {"tangent": [0.6, 0.8], "noise": [0.0, 0.0]} | kw
    return HumanInputs(**{k: ca.DM(v) for k, v in base.items()})


def _force(h, inputs):
    return np.array(type(h).force(type(h).unpack(h.vector()), inputs)).ravel()


def test_leader_force_is_the_impedance_law_at_an_offset():
    # 300 N/m * (0.05, -0.02) m + 30 N s/m * (0.01, -0.01) m/s = (15.3, -6.3) N
    assert np.allclose(_force(get_human("leader"), _inputs()), [15.3, -6.3], atol=1e-12)
    # the pusher: -30 N s/m * (0.01, 0) m/s + 0.5 N * (0.6, 0.8) = (0.0, 0.4) N
    assert np.allclose(_force(get_human("pusher"), _inputs()), [0.0, 0.4], atol=1e-12)
    # bias and noise add: (15.3 + 0.5 + 0.1, -6.3 - 0.2) N
    f = _force(get_human("biased-leader"), _inputs(noise=[0.1, -0.2]))
    assert np.allclose(f, [15.9, -6.5], atol=1e-12)


def test_near_the_end_it_points_to_the_push_is_a_spring_on_the_end_point():
    # derivations/human_end_of_path.md, Eq. (1): g = min(1, max(-1, d / end_fade)), d the
    # distance still ahead (behind, for a backward push), negative past the end; a closed
    # path (None) has no end
    h = get_human("pusher", hand_damping=0.0)  # F = 0.5 N * g * (0.6, 0.8)
    full = np.array([0.3, 0.4])
    cases = [(1.0, 1.0), (5e-3, 1.0), (2.5e-3, 0.5), (0.0, 0.0), (-1e-3, -0.2), (-1.0, -1.0)]
    for ahead, g in cases:
        f = _force(h, _inputs(ahead=ahead, behind=0.0))
        assert np.allclose(f, g * full, atol=1e-15), (ahead, g)
    assert np.allclose(_force(h, _inputs()), full, atol=1e-15)
    back = h.with_(push_force=-0.5, end_fade=0.01)
    assert np.allclose(_force(back, _inputs(ahead=0.0, behind=2.5e-3)), -0.25 * full)
    assert np.allclose(_force(back, _inputs(ahead=2.5e-3, behind=1.0)), -full)
    with pytest.raises(ValueError, match="human end_fade must be positive"):
        Human(end_fade=0.0)


def _past_the_end(r, path):
    """Signed distance of each sample past the path's end along its end tangent, m."""
    from cobot_design.paths.generate import generated_curve

    c = generated_curve(path)
    end = np.asarray(c.P(c.s1)).ravel()
    T = np.asarray(c.dP(c.s1)).ravel() / np.linalg.norm(c.dP(c.s1))
    return (r.X - end) @ T, np.linalg.norm(r.X[-1] - end)


def test_a_pusher_holds_the_end_of_an_open_path():
    # it pushed the arm on past the end (20 mm past a generated segment's end by 1.6 s
    # with 1.5 N; metrics stop at the end, the figures showed the overshoot): now it
    # eases off over the last end_fade and the arm comes to rest at the end
    path = "generated:segment:12"
    r = simulate(path, human=get_human("pusher", push_force=1.5), reference="path", t_f=1.6)
    past, rest = _past_the_end(r, path)
    assert r.metrics["end_reached"] and r.metrics["end_reached_time_s"] < 1.2
    assert past.max() < 2e-4 and rest < 1e-3
    assert np.abs(r.F[-1]).max() < 0.05  # at rest: the push is off, the hand still


def test_a_lightly_damped_pusher_that_overshoots_is_pulled_back_to_the_end():
    # with 5 N s/m of hand damping the 0.5 N pusher arrives at 0.1 m/s and overshoots;
    # past the end the push turns back (Eq. (1), d < 0): 3.7 mm past, then at rest 1.7 mm
    # from the end (a push that only faded let it coast on, 5.8 mm; the unstopped push:
    # 66 mm). The forward-only path-indexed reference (Eq. S13 of
    # derivations/velocity_ratio_startup.md) does not follow the arm back, so the arm
    # stops where the motor-stopped gear blocks the pull back: 1.66 mm at 4 s (1.29 mm
    # before the forward start, Eq. S14; 0.34 mm with the signed reference, which followed
    # it back; 2.05 mm when the forward start still acted at the end and sent it on)
    path = "generated:segment:12"
    h = get_human("pusher", hand_damping=5.0)
    past, rest = _past_the_end(simulate(path, human=h, reference="path", t_f=1.5), path)
    assert 1e-3 < past.max() < 5e-3 and rest < 2e-3


def test_parameter_vector_is_named_and_in_graph_order():
    h = Human(stiffness=1.0, damping=2.0, hand_damping=3.0, push_force=4.0, bias=(5, 6))
    h = h.with_(end_fade=6.5, pace=7.0, noise_std=8.0)
    assert h.vector().tolist() == [1, 2, 3, 4, 5, 6, 6.5, 7, 8]
    p = Human.unpack(h.vector())
    assert p["stiffness"] == 1 and list(p["bias"]) == [5, 6] and p["pace"] == 7
    assert p["end_fade"] == 6.5 and p["noise_std"] == 8 and Human.n_params() == 9


def test_description_round_trips_and_bad_overrides_are_named():
    from cobot_design.simulation.human import human_from_description

    h = get_human("noisy-pusher", seed=4)
    assert human_from_description(h.describe()) == h
    legacy = {k: v for k, v in h.describe().items() if k != "law"}  # older metadata
    assert human_from_description(legacy) == h
    with pytest.raises(ValueError, match="unknown human law 'spline'"):
        human_from_description({"law": "spline"})
    with pytest.raises(ValueError, match="unknown parameter 'stifness' of human model 'leader'"):
        get_human("leader", stifness=1.0)
    with pytest.raises(ValueError, match="human bias must"):
        Human(bias=(1.0,))


def test_a_description_and_a_vector_are_fresh_copies_each_call():
    # both are made once per (frozen) instance: a caller changing one never changes the next
    h = get_human("leader")
    h.describe(), h.vector()  # the first call makes what the next ones copy
    d = h.describe()
    d["pace"], d["bias"] = 99.0, None
    assert h.describe() == {"law": h.law, **{k: getattr(h, k) for k in h.__dataclass_fields__}}
    v = h.vector()
    v[:] = -1.0
    assert h.vector().tolist() == Human().vector().tolist() != v.tolist()
    assert h.with_(pace=1.5).describe()["pace"] == 1.5 and h.describe()["pace"] == h.pace


def test_registered_model_of_a_new_law_runs_and_refuses_a_mismatched_loop(monkeypatch):
    from dataclasses import dataclass
    from typing import ClassVar

    from cobot_design.simulation import prepare
    from cobot_design.simulation.human import HumanModel, human_param, register_human

    @dataclass(frozen=True)
    class Pull(HumanModel):
        law: ClassVar[str] = "test-pull"
        name: str = "pull"
        stiffness: float = human_param(100.0, "nonnegative", "N/m")

        @classmethod
        def force(cls, p, inputs):
            return p["stiffness"] * (inputs.X_h - inputs.X) + inputs.noise

    monkeypatch.setitem(HUMANS, "pull", HUMANS.get("pull"))  # restored afterwards
    register_human(Pull(), overwrite=True)
    with pytest.raises(ValueError, match="'pull' is already registered"):
        register_human(Pull())
    with pytest.raises(ValueError, match="human stiffness must be non-negative"):
        Pull(stiffness=-1.0)
    r = simulate("circle", "hold-ratio", "pull", t_f=0.05)
    assert r.metadata["human"]["law"] == "test-pull"
    assert np.allclose(r.F[0], 100.0 * (r.X_d[0] - r.X[0]), atol=1e-12)
    prep = prepare("circle", "hold-ratio", t_f=0.05)  # the settings' leader: impedance law
    with pytest.raises(
        ValueError, match="follows the law .test-pull., but this loop was built for .impedance."
    ):
        prep.initial_vectors(human="pull")


@pytest.mark.parametrize("name", ["leader", "pusher", "biased-leader"])
def test_the_loop_applies_the_law_at_a_moving_state(name):
    # one step of the compiled graph from a state with joint speed: the logged force is
    # the law of Human.force at the aimed point (t = 0: the reference's point and speed)
    from cobot_design.paths.curves import from_experiment
    from cobot_design.simulation import prepare

    prep = prepare("circle", "hold-ratio", t_f=0.05, backend="vm")
    h = get_human(name)
    z0, c, seq = prep.initial_vectors(human=h, dq0=[0.05, -0.08])
    sim = prep.sim
    _, y = prep.step_function()(z0, c, seq[0])
    y = np.array(y).ravel()
    X, F = y[sim.y["X"]], y[sim.y["F"]]
    dX = prep.model.jacobian(prep.q0) @ np.array([0.05, -0.08])
    X_h, dX_h = seq[0, sim.seq["X_d"]], seq[0, sim.seq["dX_d"]]
    T = from_experiment("circle").dP(y[sim.y["s_h"]][0])
    want = (
        h.stiffness * (X_h - X)
        + h.damping * (dX_h - dX)
        - h.hand_damping * dX
        + h.push_force * T / np.linalg.norm(T)
        + np.array(h.bias)
    )
    assert np.allclose(F, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))
    assert np.abs(dX).max() > 1e-3  # the velocity terms are exercised


@pytest.mark.parametrize("name", sorted(HUMANS))
def test_every_registered_human_keeps_the_model_contract(name):
    # parametrised over the registry: a model registered later is covered unlisted
    from cobot_design.simulation.human import human_from_description

    h = HUMANS[name]
    law = type(h)
    assert h.name == name and law.law and h.vector().shape == (law.n_params(),)
    p = law.unpack(h.vector())
    assert set(p) == {f.name for f in law.law_params()} | {"pace", "noise_std"}
    F = _force(h, _inputs(noise=[0.3, -0.1]))
    assert F.shape == (2,) and np.all(np.isfinite(F))
    assert human_from_description(h.describe()) == h


def test_every_built_in_law_passes_the_registration_check():
    from cobot_design.simulation.human import HUMANS, register_human

    for name, model in HUMANS.items():
        assert register_human(model, overwrite=True) is model, name


def test_a_bad_human_model_is_refused_at_registration_in_one_line():
    # a force law of the wrong shape failed deep in CasADi ("dot: Dimension mismatch")
    # at the first simulate; an empty name and an unknown parameter kind were accepted
    from dataclasses import dataclass
    from typing import ClassVar

    import casadi as ca

    from cobot_design.simulation.human import HUMANS, HumanModel, human_param, register_human

    @dataclass(frozen=True)
    class Scalar(HumanModel):
        law: ClassVar[str] = "toy-scalar"
        name: str = "toy-scalar"

        @classmethod
        def force(cls, p, inputs):
            return ca.SX(5.0)

    @dataclass(frozen=True)
    class Broken(HumanModel):
        law: ClassVar[str] = "toy-broken"
        name: str = "toy-broken"

        @classmethod
        def force(cls, p, inputs):
            return p["missing"] * inputs.X

    before = dict(HUMANS)
    with pytest.raises(
        ValueError,
        match=r"^human model 'toy-scalar': force must return a "
        r"2-vector \(N\), got shape 1x1$",
    ):
        register_human(Scalar())
    with pytest.raises(
        ValueError,
        match=r"^human model 'toy-broken': its force law fails on "
        r"symbolic inputs \(KeyError: 'missing'\)$",
    ):
        register_human(Broken())
    with pytest.raises(ValueError, match=r"^human model name must be a non-empty string, got ''$"):
        register_human(Scalar(name=""))
    with pytest.raises(ValueError, match=r"^human_param kind must be one of .*, got 'weird'$"):
        human_param(1.0, "weird", "N")
    assert HUMANS == before
