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


def test_the_example_loads_with_disjoint_seeds_and_gives_a_problem():
    cfg = load_config(EXAMPLE_CONFIG)
    assert isinstance(cfg, TuneConfig) and cfg.controller == "velocity-ratio"
    assert [v.name for v in cfg.variables] == ["K11", "K12", "K21", "K22"]
    assert all(v.scale == "log" for v in cfg.variables)
    assert len(cfg.train) >= 6 and len(cfg.held_out) >= 6
    assert not (cfg.train.seeds & cfg.held_out.seeds)
    for s in (*cfg.train, *cfg.held_out):
        assert s.human in ("noisy-leader", "noisy-pusher")
        for k in ("m1", "m2", "b1", "b2"):
            assert k in s.params
    assert {s.resolution for s in cfg.train} == {16384, 4096, 2000}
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
        (lambda t: t.split("[held_out]")[0], "a held-out set is required"),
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


def test_missing_file_and_non_table(tmp_path):
    with pytest.raises(ValueError, match="cannot read config"):
        load_config(tmp_path / "none.toml")
    with pytest.raises(ValueError, match="must be a table"):
        parse_config([1, 2])  # type: ignore[arg-type]
