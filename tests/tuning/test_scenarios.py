import json
import pickle
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from cobot_design.simulation.vocabulary import TASK_MAX_PATH_ERROR_MM
from cobot_design.tuning.scenarios import (
    MOTOR_ACCEL_LIMIT,
    MOTOR_SPEED_LIMIT,
    PATH_INDEXED_SLACK,
    T_S,
    Scenario,
    ScenarioSet,
)


def test_defaults_and_simulate_kwargs():
    s = Scenario("s", "circle")
    kw = s.simulate_kwargs()
    assert set(kw) == {"path", "human", "params", "sensors", "motor", "T_s", "reference", "t_f"}
    assert kw["t_f"] == 30.0 and kw["sensors"].counts_per_rev == 16384
    assert kw["human"].name == "leader" and kw["params"].m1 == 0.66
    p = Scenario(
        "p",
        "ellipse",
        human="pusher",
        reference="path",
        seed=4,
        human_params={"push_force": 0.7},
        params={"m1": 0.7},
        sensing="ideal",
    )
    kw = p.simulate_kwargs()
    assert kw["t_f"] == pytest.approx(20.0 * PATH_INDEXED_SLACK)
    assert kw["human"].push_force == 0.7 and kw["human"].seed == 4
    assert kw["params"].m1 == 0.7 and kw["params"].m2 == 0.452
    assert kw["sensors"].counts_per_rev is None


def test_sensing_matches_the_experiments_presets():
    import importlib

    from cobot_design.experiments.setup import sensing_preset
    from cobot_design.tuning import Requirements

    reproduce = importlib.import_module("cobot_design.experiments.reproduce")

    for name in ("prototype", "ideal"):
        ours = Scenario("s", "circle", sensing=name).simulate_kwargs()
        theirs = sensing_preset(name)
        assert ours["sensors"] == theirs["sensors"]
        assert ours["motor"].describe() == theirs["motor"].describe()
        for m in ("A", "B", "C"):
            assert np.array_equal(getattr(ours["motor"], m), getattr(theirs["motor"], m))
        assert ours["T_s"] == theirs["T_s"] == T_S
    assert theirs["motor"].speed_limit == MOTOR_SPEED_LIMIT
    assert theirs["motor"].accel_limit == MOTOR_ACCEL_LIMIT
    explicit = Scenario("s", "circle", sensing={"counts_per_rev": 4096, "cutoff_hz": 30.0})
    assert explicit.sensors() == sensing_preset("prototype", 4096)["sensors"]
    assert PATH_INDEXED_SLACK == reproduce.PATH_INDEXED_SLACK
    assert Requirements().task_max_path_error_mm == TASK_MAX_PATH_ERROR_MM


def test_dict_round_trip_json_toml_pickle():
    s = Scenario(
        "x",
        "ellipse",
        human="noisy-pusher",
        human_params={"noise_std": 0.5},
        seed=3,
        sensing={"counts_per_rev": 2000, "cutoff_hz": 20.0},
        reference="path",
        t_f=2.0,
        params={"b1": 2e-3},
    )
    d = s.to_dict()
    assert Scenario.from_dict(json.loads(json.dumps(d))) == s
    toml = "\n".join(f"{k} = {json.dumps(v)}" for k, v in d.items() if not isinstance(v, dict))
    toml += "".join(
        f"\n[{k}]\n" + "\n".join(f"{a} = {json.dumps(b)}" for a, b in v.items())
        for k, v in d.items()
        if isinstance(v, dict)
    )
    assert Scenario.from_dict(tomllib.loads(toml)) == s
    assert pickle.loads(pickle.dumps(s)) == s
    assert hash(s) == hash(Scenario.from_dict(d))
    assert Scenario.from_dict({"name": "n", "path": "circle"}).seed is None


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"name": "a", "path": "circle", "colour": 1, "spin": 2}, r"\['colour', 'spin'\]"),
        ({"name": "a"}, "'path'"),
        ({"name": "a", "path": "square"}, "'square'"),
        ({"name": "a", "path": "circle", "human": "robot"}, "'robot'"),
        ({"name": "a", "path": "circle", "human_params": {"stiff": 1.0}}, "'stiff'"),
        ({"name": "a", "path": "circle", "human_params": {"stiffness": -1.0}}, "stiffness"),
        ({"name": "a", "path": "circle", "params": {"m3": 1.0}}, "'m3'"),
        ({"name": "a", "path": "circle", "params": {"m1": -1.0}}, "m1"),
        ({"name": "a", "path": "circle", "sensing": "fancy"}, "'fancy'"),
        (
            {"name": "a", "path": "circle", "sensing": {"counts_per_rev": 0, "cutoff_hz": 30}},
            "counts_per_rev",
        ),
        ({"name": "a", "path": "circle", "sensing": {"counts_per_rev": 10, "cut": 30}}, "'cut'"),
        ({"name": "a", "path": "circle", "reference": "space"}, "reference"),
        ({"name": "a", "path": "circle", "t_f": 0.0}, "t_f"),
        ({"name": "a", "path": "circle", "seed": 1.5}, "seed"),
        # float() of it overflowed: OverflowError, exit 1 from tune
        ({"name": "a", "path": "circle", "seed": 10**400}, r"seed must be at most 2\*\*63 - 1"),
        ({"name": "", "path": "circle"}, "name"),
    ],
)
def test_bad_scenarios_name_the_field(data, match):
    with pytest.raises(ValueError, match=match):
        Scenario.from_dict(data)


def test_grid_is_the_cartesian_product():
    base = Scenario("g", "circle", human="noisy-leader")
    s = ScenarioSet.grid(
        base, path=["circle", "ellipse"], resolution=[16384, 2000], seed=range(3), m1=[0.6, 0.72]
    )
    assert len(s) == 2 * 2 * 3 * 2
    combos = {(x.path, x.resolution, x.seed, x.params["m1"]) for x in s}
    assert len(combos) == 24
    assert s[0].name == "g[path=circle,resolution=16384,seed=0,m1=0.6]"
    assert all(x.sensing["cutoff_hz"] == 30.0 for x in s)
    op = ScenarioSet.grid(
        base,
        operator=[
            {"human": "leader", "reference": "time"},
            {"human": "pusher", "reference": "path"},
        ],
    )
    assert [(x.human, x.reference) for x in op] == [("leader", "time"), ("pusher", "path")]
    with pytest.raises(ValueError, match="'colour'"):
        ScenarioSet.grid(base, colour=[1, 2])
    with pytest.raises(ValueError, match="'seed' is empty"):
        ScenarioSet.grid(base, seed=[])


def test_sample_is_reproducible_and_within_ranges():
    base = Scenario("r", "circle", human="noisy-leader")
    ranges = {
        "seed": (0, 999),
        "resolution": [16384, 4096, 2000],
        "m1": ("rel", 0.1),
        "b2": {"rel": 0.1},
        "stiffness": {"uniform": [200.0, 400.0]},
        "path": {"choice": ["circle", "ellipse"]},
    }
    a = ScenarioSet.sample(base, ranges, n=40, seed=7)
    assert a == ScenarioSet.sample(base, ranges, n=40, seed=7)
    assert a != ScenarioSet.sample(base, ranges, n=40, seed=8)
    m1 = np.array([x.params["m1"] for x in a])
    assert np.all(np.abs(m1 / 0.66 - 1) <= 0.1) and np.std(m1) > 0.01
    b2 = np.array([x.params["b2"] for x in a])
    assert np.all(np.abs(b2 / 1e-3 - 1) <= 0.1)
    assert {x.resolution for x in a} == {16384, 4096, 2000}
    assert {x.path for x in a} == {"circle", "ellipse"}
    assert all(200 <= x.human_params["stiffness"] <= 400 for x in a)
    assert all(isinstance(x.seed, int) and 0 <= x.seed <= 999 for x in a)
    for bad, match in [
        ({"m9": ("rel", 0.1)}, "'m9'"),
        ({"m1": ("rel", 1.5)}, "m1"),
        ({"seed": (5, 1)}, "lo <= hi"),
        ({"m1": {"normal": 1}}, "uniform"),
    ]:
        with pytest.raises(ValueError, match=match):
            ScenarioSet.sample(base, bad, n=2, seed=0)


def test_split_never_shares_a_seed():
    base = Scenario("s", "circle", human="noisy-leader")
    full = ScenarioSet.grid(base, seed=range(10), path=["circle", "ellipse"])
    train, held = full.split(0.3, seed=1)
    assert len(train) + len(held) == len(full)
    assert not (train.seeds & held.seeds)
    assert 6 <= len(held) <= 8
    assert (train, held) == full.split(0.3, seed=1)
    assert full.split(0.3, seed=2) != (train, held)
    sampled = ScenarioSet.sample(base, {"seed": (0, 5), "m1": ("rel", 0.1)}, n=30, seed=0)
    tr, ho = sampled.split(0.25, seed=0)
    assert not (tr.seeds & ho.seeds) and len(tr) and len(ho)
    with pytest.raises(ValueError, match="2 distinct noise seeds"):
        ScenarioSet.grid(base, path=["circle", "ellipse"]).split(0.5, seed=0)
    with pytest.raises(ValueError, match="held_out_fraction"):
        full.split(1.0, seed=0)


def test_set_list_round_trip_and_unique_names():
    s = ScenarioSet.grid(Scenario("g", "circle"), seed=[1, 2])
    assert ScenarioSet.from_list(json.loads(json.dumps(s.to_list()))) == s
    with pytest.raises(ValueError, match="unique"):
        ScenarioSet([s[0], s[0]])
    assert len(s + ScenarioSet.grid(Scenario("h", "ellipse"), seed=[3])) == 3


# -- generated paths, human draws, splits by path and human, coinciding runs -----------
def test_a_scenario_names_a_generated_path():
    from cobot_design.paths.generate import generated_path, traversal_duration
    from cobot_design.simulation.human import HUMANS

    s = Scenario("g", "generated:arc:3:margin=0.005", human="pusher", reference="path")
    assert s.path == "generated:arc:3"  # canonical: the default option left out
    assert s.duration == traversal_duration(generated_path("generated:arc:3"), HUMANS["pusher"])
    assert Scenario("g", "generated:arc:3").duration < s.duration  # the pusher is slower
    assert Scenario("g", "generated:arc:3", t_f=2.0).duration == 2.0
    assert Scenario.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    assert pickle.loads(pickle.dumps(s)) == s
    assert s.simulate_kwargs()["path"] == "generated:arc:3"
    with pytest.raises(ValueError, match=r"scenario 'g'.*'generated:arc:x'"):
        Scenario("g", "generated:arc:x")
    # a path drawn for the 3-link chain's workspace (down to r = 0) is refused on the
    # 2-link robot (r >= 0.09 m); the 2-link one fits the chain
    with pytest.raises(ValueError, match="links=2"):
        Scenario("g", "generated:inner:1:links=3")
    Scenario("g", "generated:inner:1", links=3)
    # a 2-link robot of shorter links: the spec's links are right, the robot is not
    # the one paths are drawn for (the message said "give the spec links=2")
    with pytest.raises(ValueError, match="drawn for that robot only") as info:
        Scenario("g", "generated:loop:3", params={"L2": 0.2})
    assert "Table 1's 2-link robot" in str(info.value) and "links=" not in str(info.value)


def test_sample_draws_generated_paths_and_every_human():
    from cobot_design.simulation.human import HUMANS

    base = Scenario("r", "circle", human="leader")
    ranges = {
        "path": {"generate": {"families": ["loop", "segment"], "seed": [10, 20]}},
        "human": "all",
        "push_force": {"rel": 0.2},
        "seed": (0, 9),
    }
    a = ScenarioSet.sample(base, ranges, n=40, seed=3)
    assert a == ScenarioSet.sample(base, ranges, n=40, seed=3)
    fams = {s.path.split(":")[1] for s in a}
    seeds = {int(s.path.split(":")[2]) for s in a}
    assert fams == {"loop", "segment"} and seeds <= set(range(10, 21)) and len(seeds) > 5
    assert {s.human for s in a} == set(HUMANS) - {"none"}
    for s in a:  # the relative push scales the drawn model's own push
        push = s.make_human().push_force
        if s.human in ("pusher", "noisy-pusher"):
            assert 0.4 <= push <= 0.6
        else:
            assert push == 0.0
    chain = ScenarioSet.sample(
        Scenario("c", "circle", links=3), {"path": {"generate": {"seed": [0, 5]}}}, n=5, seed=0
    )
    assert all(s.path.endswith(":links=3") for s in chain)
    opts = {"generate": {"families": ["arc"], "seed": [0, 3], "margin": 0.01, "scale": 0.5}}
    assert all(
        s.path.endswith(":margin=0.01:scale=0.5")
        for s in ScenarioSet.sample(base, {"path": opts}, n=3, seed=0)
    )
    for bad, match in [
        ({"generate": {"families": ["loop"]}}, "needs 'seed'"),
        ({"generate": {"families": ["blob"], "seed": [0, 1]}}, "unknown family 'blob'"),
        ({"generate": {"seed": [0, 1], "size": 2}}, "unknown key 'size'"),
        ({"generate": {"seed": [3, 1]}}, "lo <= hi"),
        ({"generate": {"seed": [0, 1], "margin": -1.0}}, "margin must be >= 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            ScenarioSet.sample(base, {"path": bad}, n=2, seed=0)


def test_split_holds_out_whole_paths_and_human_models():
    base = Scenario("s", "circle", human="noisy-leader", t_f=1.0)
    paths = ["circle", "ellipse", "generated:arc:1", "generated:loop:2"]
    humans = ["noisy-leader", "noisy-pusher", "leader"]
    full = ScenarioSet.grid(base, path=paths, human=humans, seed=[0, 1])
    train, held = full.split(0.25, seed=0, by="path")
    assert len(train) + len(held) == len(full)
    assert not ({s.path for s in train} & {s.path for s in held})
    train, held = full.split(0.3, seed=1, by="human")
    assert not ({s.human for s in train} & {s.human for s in held})
    train, held = full.split(0.4, seed=2, by=["path", "human"])
    assert len(train) and len(held) and len(train) + len(held) < len(full)
    for axis in ("path", "human"):
        assert not ({getattr(s, axis) for s in train} & {getattr(s, axis) for s in held})
    assert full.split(0.3, seed=1) == full.split(0.3, seed=1, by="seed")  # the old split
    with pytest.raises(ValueError, match="'colour' is unknown"):
        full.split(0.3, seed=0, by="colour")
    with pytest.raises(ValueError, match="2 distinct paths"):
        ScenarioSet.grid(base, seed=[0, 1]).split(0.5, seed=0, by="path")


def test_a_held_out_run_that_repeats_a_training_run_is_refused():
    from cobot_design.tuning import DesignVariable, TuningProblem
    from cobot_design.tuning.scenarios import check_held_out, coinciding

    def problem(train, held):
        var = (DesignVariable("K11", 1e-3, 20.0, 0.0752),)
        return TuningProblem("velocity-ratio", var, ScenarioSet(train), ScenarioSet(held))

    leader = Scenario("a", "generated:arc:1", human="leader", seed=1)
    # the noise-free leader: other seeds, or none, are the same run
    for other in (replace(leader, name="b", seed=2), replace(leader, name="b", seed=None)):
        with pytest.raises(ValueError, match=r"test scenario 'b' coincides with training "):
            problem([leader], [other])
    noisy = Scenario("n", "circle", human="noisy-leader", seed=3)
    with pytest.raises(ValueError, match=r"share noise seed\(s\) \[3\].*'m'.*'n'"):
        problem([noisy], [replace(noisy, name="m")])
    # the same seed on another path, another human or another noise seed is new
    problem([noisy], [replace(noisy, name="m", path="ellipse")])
    problem([noisy], [replace(noisy, name="m", human="noisy-pusher")])
    problem([noisy], [replace(noisy, name="m", seed=4)])
    problem([leader], [replace(leader, name="b", path="generated:arc:2")])
    pairs = coinciding([leader, noisy], [replace(noisy, name="m"), replace(leader, name="b")])
    assert [(h.name, t.name) for h, t in pairs] == [("m", "n"), ("b", "a")]
    check_held_out([leader], [noisy])
    # other encoders, masses, durations or reference modes on a path and operator seen in
    # training are not held out (the first reading of the rule accepted these)
    for changed in (
        {"sensing": {"counts_per_rev": 2000, "cutoff_hz": 30.0}},
        {"params": {"m1": 0.7}},
        {"t_f": 12.0},
        {"reference": "path"},
    ):
        with pytest.raises(ValueError, match=r"coincides with training"):
            problem([leader], [replace(leader, name="b", **changed)])


def test_generated_paths_and_path_splits_from_toml():
    from cobot_design.tuning.config import parse_config

    text = """
controller = "velocity-ratio"
[variables.K11]
lower = 1e-3
upper = 20.0
start = 0.0752
[train]
base = { t_f = 1.0, human = "noisy-leader" }
n = 8
seed = 4
[train.ranges]
seed = { uniform = [0, 3] }
human = "all"
[train.ranges.path.generate]
families = ["segment", "stretch", "tangent"]
seed = [0, 999]
[split]
held_out_fraction = 0.25
by = ["path"]
"""
    cfg = parse_config(tomllib.loads(text))
    assert all(s.path.startswith("generated:") for s in (*cfg.train, *cfg.held_out))
    assert not ({s.path for s in cfg.train} & {s.path for s in cfg.held_out})
    again = ScenarioSet.from_list(tomllib.loads(_toml_list(cfg.train.to_list()))["s"])
    assert again == cfg.train
    # the default split by seed of noise-free leaders on one path (generated:segment:5) is
    # refused at loading: every held-out run repeats a training one
    bad = text.replace('human = "all"', 'human = ["leader"]').replace('by = ["path"]', "")
    bad = bad.replace('"stretch", "tangent"]\nseed = [0, 999]', "]\nseed = [5, 5]")
    assert 'families = ["segment", ]\nseed = [5, 5]' in bad
    with pytest.raises(ValueError, match="coincides with training scenario"):
        parse_config(tomllib.loads(bad))


def _toml_list(items):
    """The scenarios as a TOML array of tables (the writer the configs are read from)."""
    lines = []
    for d in items:
        lines.append("[[s]]")
        for k, v in d.items():
            lines.append(f"{k} = {json.dumps(v) if not isinstance(v, dict) else _inline(v)}")
    return "\n".join(lines)


def _inline(d):
    return "{" + ", ".join(f"{k} = {json.dumps(v)}" for k, v in d.items()) + "}"


def test_a_generated_scenario_runs_as_a_worker_task():
    from cobot_design.tuning.problem import run_scenario

    for s in (
        Scenario("g2", "generated:loop:4", human="noisy-pusher", seed=3, reference="path"),
        Scenario("g3", "generated:inner:2:links=3", links=3),
    ):
        s = replace(s, t_f=1.0)
        gains = [[0.07, 0.08, 0.005, 0.005]] if s.links == 2 else [[0.08] * 3 + [0.005] * 3]
        task = {"scenario": s.to_dict(), "controller": "velocity-ratio", "gains": gains}
        (m,) = run_scenario({**task, "log_every": 100})
        assert m["status"] == "ok" and m["max_path_error_mm"] < 20.0, (s.name, m)


def test_a_generated_path_that_cannot_be_drawn_fails_at_construction():
    with pytest.raises(ValueError, match=r"scenario 'g': generated-path spec .*too thin"):
        Scenario("g", "generated:arc:1:margin=0.25")


def test_sensing_presets_are_the_settings_registry_and_resolution_is_read_with_a_warning():
    from cobot_design.simulation.settings import PRESETS, SENSING_PRESETS, register_sensing

    assert (
        Scenario("p", "circle", sensing="prototype").sensors()
        is PRESETS["prototype"].sensing.sensors()
    )
    with pytest.warns(FutureWarning, match="'resolution' is now 'counts_per_rev'"):
        old = Scenario("o", "circle", sensing={"resolution": 4096, "cutoff_hz": 30.0})
    assert old.sensing == {"counts_per_rev": 4096, "cutoff_hz": 30.0} and old.resolution == 4096
    with pytest.raises(ValueError, match="both 'resolution' and 'counts_per_rev'"):
        Scenario("o", "circle", sensing={"resolution": 1, "counts_per_rev": 2, "cutoff_hz": 3})
    from cobot_design.simulation.settings import SensingSettings

    coarse = SensingSettings(counts_per_rev=1024, velocity="difference", cutoff_hz=10.0)
    try:
        register_sensing("coarse", coarse)
        s = Scenario("c", "circle", sensing="coarse")
        assert s.resolution == 1024 and s.run_settings().sensing == coarse
        assert s.with_("resolution", 512).sensing == {"counts_per_rev": 512, "cutoff_hz": 10.0}
        with pytest.raises(ValueError, match="'coarse' is already registered"):
            register_sensing("coarse", coarse)
    finally:
        SENSING_PRESETS.pop("coarse", None)


@pytest.mark.parametrize(
    "path, human, reference",
    [
        ("circle", "leader", "time"),
        ("circle", "pusher", "path"),
        ("ellipse", "noisy-pusher", "path"),
        ("generated:segment:7", "pusher", "time"),
        ("generated:arc:3", "slow-leader", "path"),
    ],
)
def test_a_run_without_t_f_lasts_as_long_as_the_scenario(path, human, reference):
    # issue 23: simulate ran a generated path for its nominal time (a pusher barely
    # finished) and a path-indexed circle for 30 s, while the tuner gave both 25 % slack
    from cobot_design.simulation import get_human, prepare, preset

    s = Scenario("s", path, human=human, reference=reference)
    prep = prepare(path, settings=preset("prototype", human=get_human(human)), reference=reference)
    assert prep.settings["t_f"] == pytest.approx(s.duration, rel=1e-12)
