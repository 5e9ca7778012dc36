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
