import json

import numpy as np
import pytest

from cobot_design.experiments import RETUNED_GAINS, make_controller, tuning_cost
from cobot_design.experiments.gains import GAIN_BOUNDS, GAINS_FILE
from cobot_design.experiments.setup import CONTROLLER_NAMES, EXPERIMENTS


def test_retuned_gains_cover_every_controller_and_fit_their_bounds():
    data = json.loads(GAINS_FILE.read_text())
    for exp in EXPERIMENTS:
        for name in CONTROLLER_NAMES:
            gains = RETUNED_GAINS[exp][name]
            ctrl = make_controller(name)
            vec = ctrl.gain_vector(gains)  # right length, finite
            lo, hi = np.array(GAIN_BOUNDS[name]).T
            assert np.all((vec >= lo) & (vec <= hi)), (exp, name, vec)
            entry = data["gains"][exp][name]
            if entry.get("cost") is not None:
                assert entry["cost"] <= entry["cost0"]


def test_tuning_cost():
    good = {
        "rms_path_error_mm": 1.0,
        "max_path_error_mm": 2.0,
        "progress": 1.0,
        "peak_motor_speed_rad_s": 50.0,
    }
    assert tuning_cost(good, "ok") == pytest.approx(1.0 + 0.2 + 0.0 + 5.0)
    assert tuning_cost(good, "diverged") == np.inf
    assert tuning_cost({**good, "progress": 0.5}, "ok") == pytest.approx(56.2)
    assert tuning_cost({**good, "peak_motor_speed_rad_s": 1e4}, "saturated") == pytest.approx(11.2)
