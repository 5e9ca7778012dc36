import os
import textwrap

import pytest

from cobot_design.tuning.config import EXAMPLE_CONFIG, TuneConfig, load_config, parse_config

BASE = """
controller = "velocity-ratio"
budget = 10
[variables.K11]
lower = 1e-3
upper = 20.0
start = 0.0752
[train]
base = { path = "circle", t_f = 1.0, human = "noisy-leader", seed = 1 }
[held_out]
base = { path = "circle", t_f = 1.0, human = "noisy-leader", seed = 2 }
"""


def _write(tmp_path, text, name="tune.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_the_example_is_path_diverse_and_holds_out_paths_and_humans():
    from cobot_design.control import RECOMMENDED_CONTROLLER
    from cobot_design.paths.generate import FAMILIES

    cfg = load_config(EXAMPLE_CONFIG)
    assert isinstance(cfg, TuneConfig) and cfg.controller == RECOMMENDED_CONTROLLER
    assert set(cfg.structure_names) == {RECOMMENDED_CONTROLLER, "velocity-ratio-startup"}
    assert [v.name for v in cfg.variables] == ["K11", "K12", "K21", "K22"]
    assert all(v.scale == "log" for v in cfg.variables)
    sets = {"train": cfg.train, "validation": cfg.validation, "test": cfg.test}
    assert [len(x) for x in sets.values()] == [36, 30, 18]
    for name, S in sets.items():
        assert all(s.path.startswith("generated:") for s in S), name
        assert {s.resolution for s in S} == {16384, 4096, 2000}, name
        assert all(k in s.params for s in S for k in ("m1", "m2", "b1", "b2")), name
    # held out by path and by human model: no held-out path or model is trained on
    paths = {k: {s.path for s in S} for k, S in sets.items()}
    humans = {k: {s.human for s in S} for k, S in sets.items()}
    assert not (paths["train"] & paths["validation"] or paths["train"] & paths["test"])
    assert not (paths["validation"] & paths["test"])
    assert not (humans["train"] & humans["validation"] or humans["train"] & humans["test"])
    assert {p.split(":")[1] for p in paths["train"]} <= set(FAMILIES)
    # pushers and leaders in every set
    for S in sets.values():
        assert {s.reference for s in S} == {"time", "path"} or {s.reference for s in S} == {"path"}
        assert any("pusher" in s.human for s in S) and any("leader" in s.human for s in S)
    problem = cfg.to_problem()
    assert problem.names == ("K11", "K12", "K21", "K22")


def test_a_small_config_and_its_digest(tmp_path):
    cfg = load_config(_write(tmp_path, BASE))
    assert len(cfg.train) == 1 and cfg.train[0].name == "train"
    assert cfg.method == "racing" and cfg.budget == 10 and cfg.scheduler == "threads"
    d = cfg.digest()
    assert cfg.with_overrides(budget=99).digest() == d  # a resume may get more budget
    assert cfg.with_overrides(method="coordinate").digest() != d
    changed = load_config(_write(tmp_path, BASE.replace("start = 0.0752", "start = 0.08")))
    assert changed.digest() != d


def test_grid_ranges_and_explicit_scenarios_combine(tmp_path):
    old = '[held_out]\nbase = { path = "circle", t_f = 1.0, human = "noisy-leader", seed = 2 }'
    text = BASE.replace(
        old,
        """
[held_out]
n = 2
seed = 5
base = { path = "circle", t_f = 1.0, human = "noisy-leader" }
grid = { resolution = [4096, 2000] }
ranges = { seed = { uniform = [100, 199] }, m1 = { rel = 0.1 } }
scenarios = [{ name = "extra", path = "ellipse", t_f = 1.0, seed = 300 }]
""",
    )
    cfg = load_config(_write(tmp_path, text))
    names = [s.name for s in cfg.held_out]
    assert len(names) == 5 and names[-1] == "extra"
    assert sorted({s.resolution for s in cfg.held_out[:4]}) == [2000, 4096]
    assert all(100 <= s.seed <= 199 for s in cfg.held_out[:4])
    assert all(0.594 <= s.params["m1"] <= 0.726 for s in cfg.held_out[:4])  # 0.66 +- 10%
    assert load_config(_write(tmp_path, text, "again.toml")).held_out == cfg.held_out


def test_split_gives_seed_disjoint_sets(tmp_path):
    text = (
        BASE.split("[held_out]")[0].replace(
            'base = { path = "circle", t_f = 1.0, human = "noisy-leader", seed = 1 }',
            'base = { path = "circle", t_f = 1.0, human = "noisy-leader" }\n'
            "grid = { seed = [0, 1, 2, 3] }",
        )
        + "[split]\nheld_out_fraction = 0.25\nseed = 3\n"
    )
    cfg = load_config(_write(tmp_path, text))
    assert len(cfg.train) == 3 and len(cfg.held_out) == 1
    assert not (cfg.train.seeds & cfg.held_out.seeds)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: "budgett = 3\n" + t, r"tune.toml: unknown key\(s\) \['budgett'\]"),
        (
            lambda t: t.replace("start = 0.0752", "start = 0.0752\nstep = 1"),
            r"\[variables\]\.K11: unknown key\(s\) \['step'\]",
        ),
        (
            lambda t: t.replace("start = 0.0752", "start = 50.0"),
            r"K11.*start 50.0 lies outside its bounds",
        ),
        (lambda t: t.replace("start = 0.0752\n", ""), r"\[variables\]\.K11: 'start' is required"),
        (lambda t: t.replace("[variables.K11]", "[variables.Kx]"), "'Kx': not a gain"),
        (
            lambda t: t.replace("seed = 1 }", "seed = 1, humn = 'x' }"),
            r"\[train\]\.base: unknown scenario key\(s\) \['humn'\]",
        ),
        (
            lambda t: t.replace("seed = 1 }", "seed = 1 }\nscenarios = []"),
            r"\[train\]: 'scenarios' must be a non-empty array",
        ),
        (
            lambda t: t.replace("seed = 1 }", "seed = 1 }\ngrid = { resolution = [] }"),
            r"\[train\]: grid axis 'resolution' is empty",
        ),
        (
            lambda t: t.replace(
                "seed = 1 }", "seed = 1 }\nn = 0\nranges = { m1 = { rel = 0.1 } }"
            ),
            r"\[train\]\.n must be an integer >= 1",
        ),
        (
            lambda t: t.replace("seed = 1 }", "seed = 1 }\nranges = { m1 = { rel = 0.1 } }"),
            "'ranges' and 'n' go together",
        ),
        (lambda t: t.replace("seed = 2 }", "seed = 1 }"), r"share noise seed\(s\) \[1\]"),
        (lambda t: t.split("[held_out]")[0], r"a test set is required: \[test\] \(old name"),
        (
            lambda t: t.replace("[held_out]", "[validation]"),
            r"a test set is required: \[test\]",
        ),
        (
            lambda t: t + "[test]\nbase = { path = 'circle', seed = 5 }\n",
            r"give \[test\] or \[held_out\] \(its old name\), not both",
        ),
        (
            lambda t: (
                t + "[validation]\nbase = { path = 'circle', t_f = 1.0, human = 'noisy-leader', "
                "seed = 2 }\n"
            ),
            r"validation and test scenarios share noise seed\(s\) \[2\] on the same path",
        ),
        (
            lambda t: "structures = ['velocity-ratio-no-omega']\n" + t,
            "must include the controller 'velocity-ratio'",
        ),
        (
            lambda t: "structures = ['velocity-ratio', 'velocity-ratio']\n" + t,
            "distinct controller names",
        ),
        (
            lambda t: "structures = ['velocity-ratio', 'classical']\n" + t,
            r"structures: 'classical': .*'K11'",
        ),
        (
            lambda t: t + "[split]\nheld_out_fraction = 0.5\n",
            r"\[held_out\] or \[split\], not both",
        ),
        (lambda t: t + "[requirements]\naggregate = 'median'\n", "aggregate must be"),
        (
            lambda t: t + "[requirements]\nw_rsm = 1\n",
            r"unknown requirements key\(s\) \['w_rsm'\]",
        ),
        (
            lambda t: t.replace('controller = "velocity-ratio"', 'controller = "nope"'),
            "unknown controller 'nope'",
        ),
        (lambda t: t.replace("budget = 10", "budget = 0"), "budget must be an integer >= 1"),
        (lambda t: "method = 'newton'\n" + t, "method must be one of"),
        (lambda t: "scheduler = 'mpi://x'\n" + t, "scheduler must be"),
        # reached the random generator: OverflowError (exit 1)
        (lambda t: "seed = " + "1" * 400 + "\n" + t, r"seed must be at most 2\*\*63 - 1"),
        (lambda t: t.replace("[train]\n", "[train]\nbase = 3\n", 1), "not valid TOML"),
    ],
)
def test_bad_configs_are_refused_naming_the_problem(tmp_path, edit, match):
    text = edit(textwrap.dedent(BASE))
    with pytest.raises(ValueError, match=match):
        load_config(_write(tmp_path, text))


def test_overrides_are_checked(tmp_path):
    cfg = load_config(_write(tmp_path, BASE))
    with pytest.raises(ValueError, match="--method must be one of"):
        cfg.with_overrides(method="newton")
    with pytest.raises(ValueError, match="--budget must be an integer >= 1"):
        cfg.with_overrides(budget=0)
    assert cfg.with_overrides(scheduler="local:2").scheduler == "local:2"


@pytest.mark.parametrize(
    "spec, match",
    [
        ("local:99999", r"scheduler = 'local:99999': the number of workers must be 1 to 256"),
        ("threads:0", r"scheduler = 'threads:0': the number of workers must be 1 to 256"),
        ("threads:-1", r"scheduler must be .* got 'threads:-1'"),
        ("threads:1e9", r"scheduler must be .* got 'threads:1e9'"),
        ("tcp://", r"scheduler must be .* got 'tcp://'"),
    ],
)
def test_a_scheduler_spec_is_checked_whole_naming_the_key(tmp_path, spec, match):
    # local:99999 started worker processes until the machine stalled (benchmarks/
    # attack_inputs.py); threads:0 was refused by the engine, naming no key
    with pytest.raises(ValueError, match=match):
        load_config(_write(tmp_path, f"scheduler = {spec!r}\n" + textwrap.dedent(BASE)))
    cfg = load_config(_write(tmp_path, BASE))
    with pytest.raises(ValueError, match="--" + match):
        cfg.with_overrides(scheduler=spec)


def test_missing_file_and_non_table(tmp_path):
    with pytest.raises(ValueError, match="tuning config .*none.toml' does not exist"):
        load_config(tmp_path / "none.toml")
    with pytest.raises(ValueError, match="must be a table"):
        parse_config([1, 2])  # type: ignore[arg-type]


def test_config_reader_has_limits(tmp_path):
    # a FIFO blocked forever, /dev/zero read until memory ran out, deep TOML gave a
    # RecursionError: each is now one line naming the file
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="fifo.toml' is not a regular file"):
        load_config(fifo)
    with pytest.raises(ValueError, match="'/dev/zero' is not a regular file"):
        load_config("/dev/zero")
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")  # under the 1 MiB cap
    with pytest.raises(ValueError, match="deep.toml': not valid TOML: nested too deeply"):
        load_config(deep)
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * (2 << 20))
    with pytest.raises(ValueError, match="big.toml' is larger than"):
        load_config(big)


def test_validation_test_and_structures_keys(tmp_path):
    text = (
        "structures = ['velocity-ratio', 'velocity-ratio-no-omega']\n"
        + BASE.replace("[held_out]", "[test]")
        + "[validation]\nbase = { path = 'circle', t_f = 1.0, human = 'noisy-pusher', seed = 3 }\n"
    )
    cfg = load_config(_write(tmp_path, text))
    assert [s.seed for s in cfg.validation] == [3] and [s.seed for s in cfg.test] == [2]
    assert cfg.structure_names == ("velocity-ratio", "velocity-ratio-no-omega")
    assert cfg.with_overrides(budget=11).structure_budgets() == {
        "velocity-ratio": 6,
        "velocity-ratio-no-omega": 5,
    }
    problems = cfg.problems()
    assert [p.controller for p in problems.values()] == list(cfg.structure_names)
    assert all(p.validation == cfg.validation for p in problems.values())
    # the old name of the test set reads; the sets and the structures are digested
    old = load_config(_write(tmp_path, text.replace("[test]", "[held_out]"), "old.toml"))
    assert [s.seed for s in old.held_out] == [2] and old.test is old.held_out
    one = load_config(_write(tmp_path, text.split("\n", 1)[1], "one.toml"))
    assert one.structure_names == ("velocity-ratio",) and one.digest() != cfg.digest()
    other_val = load_config(_write(tmp_path, text.replace("seed = 3", "seed = 4"), "v.toml"))
    assert other_val.digest() != cfg.digest()


def test_split_into_three_seed_disjoint_sets(tmp_path):
    text = (
        BASE.split("[held_out]")[0].replace(
            'base = { path = "circle", t_f = 1.0, human = "noisy-leader", seed = 1 }',
            'base = { path = "circle", t_f = 1.0, human = "noisy-leader" }\n'
            "grid = { seed = [0, 1, 2, 3, 4, 5, 6, 7] }",
        )
        + "[split]\ntest_fraction = 0.25\nvalidation_fraction = 0.33\nseed = 3\n"
    )
    cfg = load_config(_write(tmp_path, text))
    assert (len(cfg.train), len(cfg.validation), len(cfg.test)) == (4, 2, 2)
    sets = (cfg.train.seeds, cfg.validation.seeds, cfg.test.seeds)
    assert not (sets[0] & sets[1] or sets[0] & sets[2] or sets[1] & sets[2])


OWN = """
controller = "velocity-ratio"
budget = 10
robot = "robot/arm.toml"
[variables.K11]
lower = 1e-3
upper = 20.0
start = 0.0752
[base]
path = "paths/p.csv"
sensing = { counts_per_rev = 4096, cutoff_hz = 30.0 }
t_f = 1.0
[train]
n = 3
seed = 1
[train.base]
human = "noisy-leader"
[train.ranges]
seed = { uniform = [0, 99] }
m1 = { rel = 0.1 }
[test]
base = { human = "pusher", reference = "path" }
"""


def _own_robot_folder(tmp_path):
    (tmp_path / "cfg" / "robot").mkdir(parents=True)
    (tmp_path / "cfg" / "paths").mkdir()
    (tmp_path / "cfg" / "robot" / "arm.toml").write_text(
        "[cobot]\nL1 = 0.35\nL2 = 0.25\nm1 = 2.0\n"
    )
    (tmp_path / "cfg" / "paths" / "p.csv").write_text("0.30,0.10\n0.35,0.15\n0.40,0.12\n")
    return _write(tmp_path / "cfg", OWN)


def test_own_robot_file_shared_base_and_paths_beside_the_config(tmp_path, monkeypatch):
    config = _own_robot_folder(tmp_path)
    monkeypatch.chdir(tmp_path)  # another folder: the files are found beside the config
    cfg = load_config(config)
    for s in (*cfg.train, *cfg.test):
        assert s.path == str(tmp_path / "cfg" / "paths" / "p.csv")
        assert s.sensing == {"counts_per_rev": 4096, "cutoff_hz": 30.0} and s.t_f == 1.0
        assert s.params["L1"] == 0.35 and s.params["L2"] == 0.25
    # relative ranges are relative to the user's robot (m1 = 2.0), not to Table 1's
    assert all(1.8 <= s.params["m1"] <= 2.2 for s in cfg.train)
    assert cfg.test[0].params["m1"] == 2.0 and cfg.test[0].human == "pusher"


def test_an_edited_waypoint_file_is_another_problem_for_resume(tmp_path):
    config = _own_robot_folder(tmp_path)
    before = load_config(config).digest()
    assert load_config(config).digest() == before
    (tmp_path / "cfg" / "paths" / "p.csv").write_text("0.30,0.10\n0.36,0.15\n0.40,0.12\n")
    assert load_config(config).digest() != before  # the name alone was digested


def test_bad_robot_files_and_remote_schedulers_are_refused(tmp_path):
    config = _own_robot_folder(tmp_path)
    text = config.read_text()
    with pytest.raises(ValueError, match=r"robot: parameter file .*nope.toml' does not exist"):
        load_config(
            _write(tmp_path / "cfg", text.replace("robot/arm.toml", "nope.toml"), "a.toml")
        )
    link = "[[chain.links]]\nlength = 0.3\ncom = 0.1\nmass = 1.0\ninertia = 0.01\n"
    gear = "[[chain.gears]]\nring_radius = 0.03\nsun_radius = 0.0075\n"
    (tmp_path / "cfg" / "chain.toml").write_text("[chain]\n" + link * 3 + gear * 2)
    bad = _write(tmp_path / "cfg", text.replace("robot/arm.toml", "chain.toml"), "b.toml")
    with pytest.raises(ValueError, match="is a chain of 3 links"):
        load_config(bad)
    remote = _write(tmp_path / "cfg", 'scheduler = "tcp://127.0.0.1:8786"\n' + text, "c.toml")
    with pytest.raises(ValueError, match="cannot name a remote scheduler"):
        load_config(remote)
    # the command line (an override) may name one
    cfg = load_config(config).with_overrides(scheduler="tcp://127.0.0.1:8786")
    assert cfg.scheduler == "tcp://127.0.0.1:8786"


def test_the_own_robot_walkthrough_of_the_docs_loads(tmp_path):
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[2] / "docs" / "tuning.md").read_text("utf-8")
    section = page.split("## Your own robot and your own path", 1)[1]
    text = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    folder = tmp_path / "my_tuning"
    folder.mkdir()
    (folder / "arm.toml").write_text("[cobot]\nL1 = 0.34\nL2 = 0.24\nm1 = 1.2\n")
    (folder / "weld_seam.csv").write_text("0.30,0.10\n0.35,0.16\n0.42,0.12\n")
    cfg = load_config(_write(folder, text))
    assert (len(cfg.train), len(cfg.validation), len(cfg.test)) == (24, 6, 6)
    for s in (*cfg.train, *cfg.validation, *cfg.test):
        assert s.path == str(folder / "weld_seam.csv") and s.params["L1"] == 0.34
    assert all(1.08 <= s.params["m1"] <= 1.32 for s in cfg.train)
    assert cfg.structure_names == ("velocity-ratio-no-omega-startup", "velocity-ratio-startup")


def test_a_huge_scenario_set_is_refused_before_it_is_built(tmp_path):
    huge = BASE.replace(
        "seed = 1 }", "seed = 1 }\nn = 1000000000\nranges = { m1 = { rel = 0.1 } }"
    )
    with pytest.raises(ValueError, match=r"\[train\]: 1000000000 scenarios .* more than 20000"):
        load_config(_write(tmp_path, huge))
    grid = BASE.replace(
        "seed = 1 }",
        "seed = 1 }\ngrid = { m1 = "
        + str([0.6 + i * 1e-4 for i in range(1000)])
        + ", m2 = "
        + str([0.4 + i * 1e-4 for i in range(1000)])
        + " }",
    )
    with pytest.raises(ValueError, match=r"1000000 scenarios"):
        load_config(_write(tmp_path, grid, "grid.toml"))


def test_old_requirement_names_are_read_with_a_warning_naming_old_and_new(tmp_path):
    # issue 23: "completion" named the task, the end and the path coverage; one word each now
    from cobot_design.simulation.vocabulary import RenamedWarning

    old = BASE + "[requirements]\ncompletion_max_path_error_mm = 15.0\nw_completion = 50.0\n"
    with pytest.warns(RenamedWarning) as seen:
        cfg = load_config(_write(tmp_path, old))
    assert [str(w.message) for w in seen] == [
        "tune.toml [requirements]: 'completion_max_path_error_mm' is the old name of "
        "'task_max_path_error_mm'; read as 'task_max_path_error_mm' (rename it)",
        "tune.toml [requirements]: 'w_completion' is the old name of 'w_uncovered'; read as "
        "'w_uncovered' (rename it)",
    ]
    assert cfg.requirements.task_max_path_error_mm == 15.0
    assert cfg.requirements.w_uncovered == 50.0
    both = BASE + "[requirements]\nw_completion = 50.0\nw_uncovered = 40.0\n"
    with pytest.raises(ValueError, match=r"^tune.toml \[requirements\]: 'w_completion' is the"):
        load_config(_write(tmp_path, both))


def test_a_registered_path_is_named_in_a_config_and_its_curve_is_in_the_digest(tmp_path):
    import casadi as ca

    from cobot_design.paths import PATHS, parametric_curve, register_path

    def arc(r):
        return lambda: parametric_curve(
            lambda s: ca.vertcat(0.40 + r * ca.cos(s), -0.10 + r * ca.sin(s)), 0.0, 1.5, t_f=5.0
        )

    register_path("cfg-arc", arc(0.06))
    try:
        text = BASE.replace('path = "circle"', 'path = "cfg-arc"')
        cfg = load_config(_write(tmp_path, text))  # a name beside the file, not a file
        assert {s.path for s in (*cfg.train, *cfg.held_out)} == {"cfg-arc"}
        d = cfg.digest()
        assert load_config(_write(tmp_path, text)).digest() == d
        register_path("cfg-arc", arc(0.05), overwrite=True)  # another curve, same name
        assert load_config(_write(tmp_path, text)).digest() != d
    finally:
        del PATHS["cfg-arc"]
