"""The recommended law and its default gains come from the shipped defaults file."""

import json

import numpy as np

from cobot_design.control import DEFAULT_GAINS, RECOMMENDED_CONTROLLER
from cobot_design.control.defaults import DEFAULT_GAINS_FILE, DEFAULT_GAINS_PROVENANCE
from cobot_design.control.registry import get_controller


def test_the_recommended_law_runs_with_the_files_gains_when_none_are_given():
    c = get_controller(RECOMMENDED_CONTROLLER)
    data = json.loads(DEFAULT_GAINS_FILE.read_text("utf-8"))["controllers"]
    entry = data[RECOMMENDED_CONTROLLER]
    assert list(entry["gains"]) == list(c.gain_names)  # stored by name, in order
    np.testing.assert_array_equal(c.gains, list(entry["gains"].values()))
    np.testing.assert_array_equal(c.gains, DEFAULT_GAINS[RECOMMENDED_CONTROLLER])
    assert not c.use_omega and c.startup
    assert DEFAULT_GAINS_PROVENANCE[RECOMMENDED_CONTROLLER]  # where the numbers came from


def test_the_papers_laws_keep_the_papers_gains():
    from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO

    for name in ("velocity-ratio", "velocity-ratio-no-omega", "velocity-ratio-startup"):
        np.testing.assert_array_equal(
            get_controller(name).gains, PAPER_GAINS_VELOCITY_RATIO["circle"]
        )
