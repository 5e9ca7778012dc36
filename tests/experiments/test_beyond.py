"""The study beyond the paper's paths: the draw, the table and the verdicts (issue 21)."""

import json

import pytest

from cobot_design.experiments.beyond import (
    ENCODERS,
    BeyondStudy,
    beyond_laws,
    unseen_tasks,
    write_beyond,
)
from cobot_design.paths.generate import FAMILIES


def test_the_draw_is_seeded_varied_and_off_the_shipped_seeds():
    a, b = unseen_tasks(60, 5), unseen_tasks(60, 5)
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
    assert [s.path for s in unseen_tasks(60, 6)] != [s.path for s in a]
    big = unseen_tasks(240, 20261224)
    assert {s.path.split(":")[1] for s in big} == set(FAMILIES)
    assert all(int(s.path.split(":")[2]) >= 100000 for s in big)  # example draws < 30000
    assert {s.sensing["counts_per_rev"] for s in big} == set(ENCODERS)
    humans = {s.human for s in big}
    assert {"noisy-leader", "noisy-pusher"} <= humans
    assert {s.reference for s in big if s.human == "noisy-leader"} == {"time", "path"}
    seg = unseen_tasks(30, 7, segments_only=True)
    assert all(s.path.startswith("generated:segment:") for s in seg)
    assert all(s.human in ("pusher", "noisy-pusher") and s.reference == "path" for s in seg)
    with pytest.raises(ValueError, match="n must be a positive integer, got 0"):
        unseen_tasks(0, 1)


def _row(done: int, n: int, stalled: int, near: int, sat: int) -> dict:
    return {
        "task_completed_rate": done / n,
        "n_task_completed": done,
        "n": n,
        "median_rms_mm_task_completed": 1.0,
        "median_max_mm_task_completed": 3.0,
        "stalled": stalled,
        "median_peak_motor_rad_s": 2.0,
        "near_singular": near,
        "near_singular_median_peak_motor_rad_s": 2.0 if near else None,
        "near_singular_saturated": sat,
        "failed": [],
    }


def test_verdicts_state_the_measured_numbers_and_name_a_missed_target(tmp_path):
    rows = {}
    for label, (ctrl, gains) in beyond_laws().items():
        jac = label.startswith(("cartesian", "classical"))
        rows[label] = {
            "controller": ctrl,
            "gains": gains,
            "unseen": _row(6 if jac else 9, 10, 0 if jac else 1, 2, 2 if jac else 0),
            "pushed_segments": _row(4, 5, 0, 0, 0),
        }
    study = BeyondStudy(10, 5, 3, rows, 1.0)
    v = study.verdicts()
    assert "completes 90.0 % of the unseen tasks, the Cartesian J^-1 baseline 60.0 %" in v[0]
    assert v[0].endswith("at least as many.")
    assert "without Omega hit the speed limit in 0 of 4 near-singular runs" in v[1]
    assert "with Omega in 0 of 4" in v[1] and "classical) in 6 of 6" in v[1]
    assert v[2] == (
        "No stall at the start: 1 of 10 unseen tasks stall with the recommended "
        "configuration (not met)."
    )
    files = write_beyond(study, tmp_path)
    assert json.loads(files["json"].read_text())["rows"].keys() == rows.keys()
    table = files["report"].read_text()
    assert table.count("\n| ") == len(rows) + 1  # header, separator's line is "|---"
    assert files["figure"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_gains_replace_the_shipped_ones_of_the_named_law_only():
    """Before, the study took no gains: a tuned recommended law could not be scored."""
    shipped = beyond_laws()
    laws = beyond_laws({"velocity-ratio-no-omega-startup": {"K11": 2.5}})
    assert list(laws) == [
        k.replace("no-omega-startup, default gains", "no-omega-startup, gains file")
        for k in shipped
    ]
    ctrl, gains = laws["velocity-ratio-no-omega-startup, gains file"]
    assert ctrl == "velocity-ratio-no-omega-startup"
    assert gains == {**shipped["velocity-ratio-no-omega-startup, default gains"][1], "K11": 2.5}
    with pytest.raises(ValueError, match="'velocity-ratio-as-printed' is not compared beyond"):
        beyond_laws({"velocity-ratio-as-printed": {"K11": 1.0}})
    with pytest.raises(ValueError, match=r"unknown gain names \['Kx'\]"):
        beyond_laws({"cartesian": {"Kx": 1.0}})
