import json
import os

import pytest

from cobot_design.tuning.gains_file import check_gains, load_gains_file, save_gains_file

VR = {"K11": 1.25, "K12": 1.43, "K21": 0.003, "K22": 0.054}


def test_save_then_load_round_trips_and_keeps_extra_entries(tmp_path):
    path = save_gains_file(
        tmp_path / "sub" / "gains.json", "velocity-ratio", VR, cost=0.3, method="cma"
    )
    data = json.loads(path.read_text())
    assert data["cost"] == 0.3 and data["method"] == "cma"
    assert load_gains_file(path) == ("velocity-ratio", VR)
    assert not list(path.parent.glob(".*.tmp"))  # written atomically, no leftovers


def test_per_experiment_gains_are_used_where_given(tmp_path):
    circle = {"K11": 2.0}
    path = save_gains_file(
        tmp_path / "g.json", "velocity-ratio", VR, experiments={"circle": circle}
    )
    assert load_gains_file(path, "circle") == ("velocity-ratio", circle)
    assert load_gains_file(path, "ellipse") == ("velocity-ratio", VR)
    assert load_gains_file(path) == ("velocity-ratio", VR)


def test_only_per_experiment_gains_need_that_experiment(tmp_path):
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"controller": "cartesian", "experiments": {"circle": {"k_R": 9}}}))
    assert load_gains_file(path, "circle") == ("cartesian", {"k_R": 9.0})
    with pytest.raises(ValueError, match="no 'gains' nor experiments.ellipse"):
        load_gains_file(path, "ellipse")


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"gains": {"K11": 1}}', "'controller' must be a controller name"),
        ('{"controller": "nope", "gains": {}}', "unknown controller 'nope'"),
        (
            '{"controller": "velocity-ratio", "gains": {"K11": 1, "Kx": 2}}',
            r"unknown gain name\(s\) \['Kx'\] for controller 'velocity-ratio'",
        ),
        ('{"controller": "velocity-ratio", "gains": {"K11": "fast"}}', "gains.K11"),
        ('{"controller": "velocity-ratio", "gains": [1, 2, 3, 4]}', "table of gain values"),
        ('{"controller": "velocity-ratio", "gains": {"K11": NaN}}', "K11 must be finite"),
    ],
)
def test_bad_files_are_refused_naming_the_problem(tmp_path, content, match):
    path = tmp_path / "g.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=match):
        load_gains_file(path)


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="gains file .*none.json' does not exist"):
        load_gains_file(tmp_path / "none.json")


def test_gains_reader_has_limits(tmp_path):
    # a FIFO blocked forever, JSON nested 100k deep gave RecursionError, a 400-digit
    # gain OverflowError: each is now one line naming the file or the gain
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="fifo.json' is not a regular file"):
        load_gains_file(fifo)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="deep.json' is not valid JSON: nested too deeply"):
        load_gains_file(deep)
    huge = tmp_path / "huge.json"
    huge.write_text('{"controller": "velocity-ratio", "gains": {"K11": 1' + "0" * 400 + "}}")
    with pytest.raises(ValueError, match=r"K11 must be finite, got an integer of ~401 digits"):
        load_gains_file(huge)


def test_save_refuses_unknown_names_and_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match="'k_R'"):
        save_gains_file(tmp_path / "g.json", "velocity-ratio", {"k_R": 1.0})
    with pytest.raises(ValueError, match="experiments.circle"):
        save_gains_file(
            tmp_path / "g.json", "velocity-ratio", VR, experiments={"circle": {"bad": 1}}
        )
    assert not list(tmp_path.iterdir())


def test_check_gains_converts_to_float():
    assert check_gains("cartesian", {"k_R": 3}) == {"k_R": 3.0}


# -- the robot the gains were tuned for ---------------------------------------------------
from cobot_design.params import CobotParams, example_chain  # noqa: E402
from cobot_design.tuning.gains_file import (  # noqa: E402
    read_gains_file,
    robot_differences,
    robot_from_record,
    robot_hash,
    robot_record,
    tuning_provenance,
    tuning_robot,
)

CHAIN = {"K11": 0.1, "K13": 0.2, "K23": 0.004}


def test_robot_hash_depends_on_the_numbers_only():
    h = robot_hash(CobotParams())
    assert len(h) == 16 and int(h, 16) >= 0
    assert robot_hash(CobotParams().to_chain()) == h  # the same robot as a 2-link chain
    assert robot_hash(CobotParams(m1=0.67)) != h
    assert robot_hash(example_chain(3)) != robot_hash(example_chain(4))


@pytest.mark.parametrize(
    "robot", [CobotParams(), CobotParams(r_r=0.05, m1=5.0), example_chain(3), example_chain(2)]
)
def test_robot_records_round_trip(robot):
    rec = json.loads(json.dumps(robot_record(robot)))
    assert robot_from_record(rec) == robot
    assert rec["hash"] == robot_hash(robot) and rec["links"] == robot.n_links
    assert robot_differences(rec, robot) == []


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda r: r["params"].pop("m1"), "missing parameter 'm1'"),
        (lambda r: r["params"].update(zz=1.0), "zz"),
        (lambda r: r["params"].update(m1=-1.0), "m1 must be positive"),
        (lambda r: r.update(kind="arm"), "kind must be 'cobot' or 'chain'"),
        (lambda r: r.update(varied={"m1": [2.0, 1.0]}), r"varied.m1 must be \[lowest, highest\]"),
    ],
)
def test_bad_robot_records_are_refused_naming_the_field(edit, match):
    rec = robot_record(CobotParams())
    edit(rec)
    with pytest.raises(ValueError, match=match):
        robot_from_record(rec)


def test_differences_name_the_parameters_and_accept_the_varied_range():
    rec = robot_record(CobotParams(m1=0.7), varied={"m1": [0.6, 0.8]})
    assert robot_differences(rec, CobotParams(m1=0.62)) == []
    assert robot_differences(rec, CobotParams(m1=0.9)) == ["m1 = 0.9, tuned for 0.6 .. 0.8"]
    assert robot_differences(rec, CobotParams(m1=0.7, r_r=0.05)) == [
        "r_r = 0.05, tuned for 0.0305"
    ]
    assert robot_differences(rec, example_chain(3)) == ["3 links, tuned for 2"]


def test_tuning_robot_records_the_spread_and_the_tuned_parameters():
    from cobot_design.tuning import Scenario, ScenarioSet, TuningProblem, gain_variables

    base = Scenario("t", "circle", t_f=1.0, params={"m2": 0.5})
    train = ScenarioSet.grid(base, m1=[0.6, 0.8])
    held = ScenarioSet([Scenario("h", "ellipse", t_f=1.0, params={"m1": 0.7, "m2": 0.5})])
    problem = TuningProblem(
        "velocity-ratio", gain_variables(("K11",), [0.08], [(1e-3, 1.0)]), train, held
    )
    rec = tuning_robot(problem, {"r_r": 0.05})
    robot = robot_from_record(rec)
    assert robot == CobotParams(m1=0.7, m2=0.5, r_r=0.05)  # m1: the middle of its range
    assert rec["varied"] == {"m1": [0.6, 0.8]}
    prov = tuning_provenance(problem, {"train": {"cost": 1.0, "task_completed_rate": 0.5}})
    assert prov["scenarios"]["train"]["size"] == 2 and prov["scenarios"]["test"]["names"] == ["h"]
    assert prov["sensing"] == ["prototype"] and prov["figures"]["train"]["cost"] == 1.0
    chain = ScenarioSet([Scenario("c", "ellipse", links=3, t_f=1.0)])
    p3 = TuningProblem("velocity-ratio", gain_variables(("K13",), [0.08], [(1e-3, 1.0)]), chain)
    assert robot_from_record(tuning_robot(p3, {})) == example_chain(3)


def test_gains_of_a_chain_are_saved_and_read_with_their_layout(tmp_path):
    with pytest.raises(ValueError, match=r"\['K13', 'K23'\]"):  # the 2-link layout
        save_gains_file(tmp_path / "two.json", "velocity-ratio", CHAIN)
    rec = robot_record(example_chain(3))
    path = save_gains_file(tmp_path / "g.json", "velocity-ratio", CHAIN, 3, robot=rec)
    gf = read_gains_file(path)
    assert gf.n_links == 3 and gf.gains == CHAIN and gf.robot == example_chain(3)
    with pytest.raises(ValueError, match="robot.links = 3 but n_links = 2"):
        save_gains_file(tmp_path / "x.json", "velocity-ratio", {"K11": 1.0}, robot=rec)


def test_old_files_load_and_their_robot_is_table_1_with_their_params(tmp_path):
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"controller": "velocity-ratio", "gains": VR}))
    gf = read_gains_file(old)
    assert gf.robot is None and gf.n_links == 2 and gf.differences(CobotParams(m1=9.0)) == []
    old.write_text(
        json.dumps({"controller": "velocity-ratio", "gains": VR, "params": {"r_r": 0.05}})
    )
    gf = read_gains_file(old)
    assert gf.robot == CobotParams(r_r=0.05) and gf.params == {"r_r": 0.05}
    assert gf.differences(CobotParams()) == ["r_r = 0.0305, tuned for 0.05"]
    old.write_text(
        json.dumps({"controller": "velocity-ratio", "gains": VR, "params": {"r_s": 0.05}})
    )
    with pytest.raises(ValueError, match="r_s = 0.05 m must be smaller than r_r"):
        read_gains_file(old)
