"""What an engine's workers return is checked before it enters a cost."""

import re

import numpy as np
import pytest

from cobot_design.tuning import (
    Requirements,
    Scenario,
    ScenarioSet,
    ThreadEngine,
    TuningProblem,
    gain_variables,
)
from cobot_design.tuning.worker_results import (
    check_batch,
    check_gradient_result,
    check_run_metrics,
)

NAMES = ("K11", "K21")
BOUNDS = [(1e-3, 20.0), (1e-4, 2.0)]
START = [0.0752, 0.005]


@pytest.fixture(scope="module")
def problem():
    train = ScenarioSet.grid(Scenario("t", "circle", human="noisy-leader", t_f=0.5), seed=[0, 1])
    return TuningProblem(
        "velocity-ratio",
        gain_variables(NAMES, START, BOUNDS),
        train,
        requirements=Requirements(w_uncovered=0.0, w_incomplete=0.0),
    )


@pytest.fixture(scope="module")
def honest(problem):
    """The metrics a worker really returns for the start (one run per scenario)."""
    return problem.evaluate(problem.x0[None, :], engine=ThreadEngine(1)).metrics[0]


class Rogue:
    """An engine whose workers answer with ``forge(honest answer)``."""

    def __init__(self, forge):
        self.forge = forge
        self.inner = ThreadEngine(1)

    def map(self, fn, items):
        return self.forge(self.inner.map(fn, items))

    def close(self):
        pass

    def __repr__(self):
        return "Rogue()"


class Evil:
    def __float__(self):  # a result that runs code when a cost converts it
        raise AssertionError("code ran")


def _edit(key, value):
    def forge(pieces):
        pieces[1][0] = {**pieces[1][0], key: value}
        return pieces

    return forge


@pytest.mark.parametrize(
    ("forge", "message"),
    [
        (_edit("rms_path_error_mm", -1e9), "rms_path_error_mm must be >= 0, got -1000000000.0"),
        (_edit("progress", -0.5), "progress must be >= 0"),
        (_edit("speed_saturated_fraction", 1.5), r"speed_saturated_fraction must lie in \[0, 1\]"),
        (_edit("status", "great"), "status must be one of"),
        (_edit("max_path_error_mm", Evil()), "holds an object of type Evil"),
        (_edit("rms_motor_speed_rad_s", "0.1"), "rms_motor_speed_rad_s must be a number"),
        (_edit("max_path_error_mm", float("nan")), "non-finite"),
        (_edit("end_reached", 1), "end_reached must be a boolean"),
        (lambda p: p[:1], "returned 1 results for 2 tasks"),
        (lambda p: [p[0], p[1] * 2], "2 runs for the 1 asked"),
        (lambda p: [p[0], [42]], "is 42, not a dict of metrics"),
        (lambda p: "all good", "returned 'all good' results"),
    ],
)
def test_a_rogue_result_is_refused_naming_the_scenario(problem, forge, message):
    """A rogue worker fabricated cost 0.22 / completion 100 % into gains.json."""
    with pytest.raises(ValueError, match=message) as info:
        problem.evaluate(problem.x0[None, :], engine=Rogue(forge))
    text = str(info.value)
    assert "\n" not in text
    if "tasks" not in text:  # the forged run is the second scenario's
        assert "scenario 't[seed=1]'" in text and "from Rogue()" in text, text


def test_honest_results_pass_and_name_the_scenario_when_not(problem, honest):
    for m in honest:
        assert check_run_metrics(m, "x") is m
    tasks = problem.tasks(problem.x0[None, :], problem.train)
    assert check_batch([[m] for m in honest], tasks) is not None
    bad = [[honest[0]], [{**honest[1], "max_path_error_mm": -1.0}]]
    name = tasks[1]["scenario"]["name"]
    with pytest.raises(ValueError, match=re.escape(f"scenario '{name}', design 1 from 'E'")):
        check_batch(bad, tasks, "E")


def test_gradient_answers_are_checked():
    good = {
        "n": 5,
        "n_done": 5,
        "progress": np.float64(1.0),
        "cost": 2.0,
        "constraint": -0.1,
        "dcost": [0.1, 0.2],
        "dconstraint": [0.0, 0.0],
    }
    assert check_gradient_result(good, 2, "s") is good
    assert check_gradient_result({**good, "n_done": 3, "cost": None}, 2, "s")  # diverged
    for edit, message in [
        ({"cost": -1.0}, "cost must be >= 0"),
        ({"dcost": [0.1]}, "dcost must be a list of 2"),
        ({"dconstraint": [0.0, float("inf")]}, "dconstraint must be a finite number"),
        ({"n_done": 7}, "n_done, n must be integers"),
        ({"progress": Evil()}, "object of type Evil"),
    ]:
        with pytest.raises(ValueError, match=message):
            check_gradient_result({**good, **edit}, 2, "s")
