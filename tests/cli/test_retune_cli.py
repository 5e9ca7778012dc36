"""``cobot-design retune --write FILE`` writes where the user says, never into the package."""

import json

import pytest

from cobot_design.cli import main
from cobot_design.experiments.gains import GAINS_FILE
from cobot_design.tuning.gains_file import load_gains_file
from tools.retune_shipped_gains import rounds_for


def test_write_stores_a_gains_file_and_leaves_the_package_alone(tmp_path, capsys):
    before = GAINS_FILE.read_bytes()
    out = tmp_path / "mine" / "cartesian.json"
    rc = main(
        [
            "retune",
            "--experiment",
            "circle",
            "--controller",
            "cartesian",
            "--rounds",
            "1",
            "--grid",
            "3",
            "--t-f",
            "0.3",
            "--write",
            str(out),
        ]
    )
    assert rc == 0
    assert GAINS_FILE.read_bytes() == before
    ctrl, gains = load_gains_file(out, "circle")
    assert ctrl == "cartesian" and set(gains) == {"k_R"}
    data = json.loads(out.read_text())
    assert data["method"] == "coordinate" and data["cost"]["circle"] <= data["cost0"]["circle"]
    assert load_gains_file(out) == (ctrl, gains)  # one experiment: also the plain gains


def test_write_needs_one_controller(tmp_path, capsys):
    rc = main(["retune", "--experiment", "circle", "--write", str(tmp_path / "g.json")])
    assert rc == 2
    assert "holds one controller's gains" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_shipped_table_tool_gives_every_controller_the_same_budget():
    assert rounds_for(120, 7, 4) == 3  # 1 + 3 * 8 * 4 = 97 <= 120
    assert rounds_for(120, 7, 1) == 14  # 1 + 14 * 8 = 113 <= 120
    with pytest.raises(ValueError, match="below one round"):
        rounds_for(20, 7, 4)


@pytest.mark.parametrize("value", ["1", "2"])
def test_a_grid_below_three_values_is_refused_naming_the_option(value, capsys):
    # it was refused as "n_grid must be >= 3", the Python argument's name, after
    # the parser had accepted it
    assert main(["retune", "--grid", value, "--t-f", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"argument --grid: must be at least 3, got {value}" in err
