"""Honest selection: chosen on validation, never worse than the start, test never read."""

import numpy as np
import pytest

from cobot_design.tuning import DesignVariable, Scenario, ScenarioSet, TuningProblem
from cobot_design.tuning.methods import TuningResult
from cobot_design.tuning.selection import search_candidates, select

VARS = (DesignVariable("K11", 1e-3, 20.0, 0.0752), DesignVariable("K21", 1e-4, 2.0, 0.005))
START = np.array([0.0752, 0.005])
#: Where each set's (fake) optimum of K11 lies, per structure.
OPTIMUM = {
    ("velocity-ratio", "tr"): 1.0,
    ("velocity-ratio", "va"): 0.0752,  # the validation set prefers the start
    ("velocity-ratio", "te"): 3.0,
    ("velocity-ratio-no-omega", "tr"): 1.0,
    ("velocity-ratio-no-omega", "va"): 0.5,
    ("velocity-ratio-no-omega", "te"): 0.0752,
}

#: The smallest error of each structure (mm): without Omega the fake runs are better.
FLOOR = {"velocity-ratio": 1.0, "velocity-ratio-no-omega": 0.5}


def _sets(test_seed=30):
    def one(name, seed):
        return ScenarioSet([Scenario(name, "circle", human="noisy-leader", seed=seed, t_f=1.0)])

    return one("tr", 10), one("va", 20), one("te", test_seed)


def _problems(structures=("velocity-ratio",), validation=True, test_seed=30):
    tr, va, te = _sets(test_seed)
    return {
        s: TuningProblem(s, VARS, tr, te, validation=va if validation else ScenarioSet())
        for s in structures
    }


@pytest.fixture
def calls(monkeypatch):
    """Replace the simulations by a known cost: |ln(K11 / optimum)| * 10 mm per run."""
    seen = []

    def fake(self, X, scenarios=None, engine=None):
        X = self.check_X(X)
        scenarios = self.train if scenarios is None else scenarios
        seen.append((self.controller, tuple(s.name for s in scenarios)))
        per = []
        for s in scenarios:
            opt = OPTIMUM[(self.controller, s.name)]
            rows = []
            for x in X:
                e = 10.0 * abs(np.log(x[0] / opt)) + FLOOR[self.controller]
                rows.append(
                    {
                        "status": "ok",
                        "rms_path_error_mm": e,
                        "max_path_error_mm": e,
                        "progress": 1.0,
                        "end_reached": True,
                        "peak_motor_speed_rad_s": 10.0,
                        "rms_motor_speed_rad_s": 5.0,
                    }
                )
            per.append(rows)
        return self.score(X, scenarios, per)

    monkeypatch.setattr(TuningProblem, "evaluate", fake)
    return seen


def _result(best, history_x):
    hist = [
        {"iteration": i + 1, "n_simulations": i + 1, "best_x": list(x), "best_fun": 0.0}
        for i, x in enumerate(history_x)
    ]
    return TuningResult(
        x=np.asarray(best),
        fun=0.0,
        x0=START.copy(),
        fun0=1.0,
        nfev=len(hist),
        nit=len(hist),
        success=True,
        message="",
        names=("K11", "K21"),
        method="cma",
        history=hist,
    )


def test_search_candidates_are_best_start_and_the_last_distinct_incumbents():
    xs = [START, [0.2, 0.005], [0.2, 0.005], [0.5, 0.01], [0.8, 0.01], [1.0, 0.02]]
    c = search_candidates(_result([1.0, 0.02], xs), max_incumbents=2)
    assert list(c) == ["best", "start", "incumbent@4", "incumbent@5"]
    assert c["incumbent@5"].tolist() == [0.8, 0.01] and c["start"].tolist() == START.tolist()
    assert len(search_candidates(_result([1.0, 0.02], xs), max_incumbents=9)) == 5
    with pytest.raises(ValueError, match="max_incumbents"):
        search_candidates(_result(START, [START]), max_incumbents=-1)


def test_the_start_is_recommended_when_the_search_does_not_beat_it_on_validation(calls):
    problems = _problems()
    cands = {"velocity-ratio": {"best": [1.0, 0.005], "start": START}}
    sel = select(problems, cands)
    # the search's best wins on training (optimum 1.0) but not on validation
    assert sel.label == "start" and not sel.start_beaten and sel.set_name == "validation"
    assert sel.x.tolist() == START.tolist()
    assert sel.message.startswith("the search did not beat the start design on validation")
    assert "start design is recommended" in sel.message and "\n" not in sel.message
    assert sel.to_dict()["start_beaten"] is False
    # without a validation set the choice is made on training, and says so
    sel_tr = select(_problems(validation=False), cands)
    assert sel_tr.label == "best" and sel_tr.start_beaten and sel_tr.set_name == "train"
    assert "training (no validation set)" in sel_tr.message


def test_the_choice_is_never_worse_on_validation_than_the_start(calls):
    rng = np.random.default_rng(0)
    problems = _problems(("velocity-ratio", "velocity-ratio-no-omega"))
    for _ in range(10):
        cands = {
            s: {"start": START, **{f"c{i}": [rng.uniform(0.01, 5), 0.005] for i in range(3)}}
            for s in problems
        }
        sel = select(problems, cands)
        objectives = [c["objective"] for c in sel.scores]
        assert sel.chosen_score["objective"] == min(objectives)
        assert sel.chosen_score["objective"] <= sel.start_score["objective"]
        assert sel.start_beaten == (sel.chosen_score["objective"] < sel.start_score["objective"])


def test_the_test_set_is_never_simulated_nor_changes_the_choice(calls):
    cands = {
        s: {"start": START, "best": [1.0, 0.005], "other": [0.5, 0.005]}
        for s in ("velocity-ratio", "velocity-ratio-no-omega")
    }
    choices = []
    for seed in (30, 31):
        calls.clear()
        sel = select(_problems(tuple(cands), test_seed=seed), cands)
        assert all(names == ("va",) for _, names in calls)  # validation only
        choices.append((sel.structure, sel.label, sel.x.tolist()))
    assert choices[0] == choices[1]


def test_structures_are_chosen_on_validation_with_the_numbers(calls):
    problems = _problems(("velocity-ratio", "velocity-ratio-no-omega"))
    cands = {s: {"start": START, "best": [0.5, 0.005]} for s in problems}
    sel = select(problems, cands, start_structure="velocity-ratio")
    # no-omega's validation optimum is 0.5; velocity-ratio's is the start
    assert (sel.structure, sel.label) == ("velocity-ratio-no-omega", "best")
    assert sel.start_beaten
    assert sel.structures["velocity-ratio"]["label"] == "start"
    va = sel.structures["velocity-ratio-no-omega"]["objective"]
    assert va < sel.structures["velocity-ratio"]["objective"]
    assert sel.structure_message.startswith(
        "structure velocity-ratio-no-omega chosen on validation"
    )
    assert f"{va:.4g}" in sel.structure_message


def test_bad_selections_are_refused(calls):
    problems = _problems()
    with pytest.raises(ValueError, match="needs a 'start' candidate"):
        select(problems, {"velocity-ratio": {"best": START}})
    with pytest.raises(ValueError, match="no problem"):
        select(problems, {"velocity-ratio": {"start": START}, "classical": {"start": START}})
    with pytest.raises(ValueError, match="at least one"):
        select({}, {})


def test_candidates_are_compared_on_common_random_numbers():
    """Every candidate runs the same scenarios with the same noise: a design's costs do
    not depend on which other candidates share its batch (real runs, noisy humans)."""
    tr, va, te = _sets()
    va = ScenarioSet.grid(va[0], human=["noisy-leader", "noisy-pusher"])
    p = TuningProblem("velocity-ratio", VARS, tr, te, validation=va)
    a, b = [0.3, 0.01], [1.0, 0.02]
    together = p.evaluate([a, b, START], va)
    alone = p.evaluate([b], va)
    np.testing.assert_array_equal(together.costs[1], alone.costs[0])
    assert together.costs[0, 0] != together.costs[1, 0]  # the gains do reach the runs


def _lucky_problem(monkeypatch, n=10):
    """A problem whose fake validation costs are set per design (``COSTS``), per scenario."""
    costs = {}

    def fake(self, X, scenarios=None, engine=None):
        X = self.check_X(X)
        scenarios = self.train if scenarios is None else scenarios
        per = [
            [
                {
                    "status": "ok",
                    "rms_path_error_mm": float(costs[float(x[0])][j]),
                    "max_path_error_mm": float(costs[float(x[0])][j]),
                    "progress": 1.0,
                    "end_reached": True,
                    "peak_motor_speed_rad_s": 10.0,
                    "rms_motor_speed_rad_s": 0.0,
                }
                for x in X
            ]
            for j in range(len(scenarios))
        ]
        return self.score(X, scenarios, per)

    monkeypatch.setattr(TuningProblem, "evaluate", fake)
    tr, va, te = _sets()
    va = ScenarioSet(
        [
            Scenario(f"va{j}", "circle", human="noisy-leader", seed=100 + j, t_f=1.0)
            for j in range(n)
        ]
    )
    p = TuningProblem("velocity-ratio", VARS, tr, te, validation=va)
    return {"velocity-ratio": p}, costs


def test_a_lower_objective_won_on_a_few_scenarios_does_not_replace_the_start(monkeypatch):
    problems, costs = _lucky_problem(monkeypatch)
    # "lucky" is far better on 2 of 10 scenarios and a little worse on the other 8: its
    # objective (CVaR of the worst quarter, here the mean of the worst 3) is lower, but
    # only because of which scenarios were drawn
    costs[0.0752] = np.array([10.0, 10.0, 1, 1, 1, 1, 1, 1, 1, 1])
    costs[0.5] = np.array([1.0, 1.0, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5, 1.5])
    cands = {"velocity-ratio": {"start": START, "lucky": [0.5, 0.005]}}
    sel = select(problems, cands)
    lucky = next(s for s in sel.scores if s["label"] == "lucky")
    assert lucky["objective"] < sel.start_score["objective"]
    assert lucky["p_not_better"] > 0.05 and not lucky["significant"]
    assert sel.label == "start" and not sel.start_beaten
    assert "not beat the start design significantly" in sel.message and "p = " in sel.message
    assert sel.to_dict()["significance"]["level"] == 0.05
    # the test off (alpha = 1): the lowest objective wins, as before the test
    assert select(problems, cands, alpha=1.0).label == "lucky"


def test_a_design_better_on_every_scenario_replaces_the_start(monkeypatch):
    problems, costs = _lucky_problem(monkeypatch)
    rng = np.random.default_rng(1)
    base = rng.uniform(2.0, 8.0, 10)
    costs[0.0752] = base
    costs[0.5] = base - 0.5
    costs[0.7] = base + 0.1
    cands = {"velocity-ratio": {"start": START, "better": [0.5, 0.005], "worse": [0.7, 0.005]}}
    sel = select(problems, cands)
    assert (sel.label, sel.start_beaten) == ("better", True)
    assert sel.chosen_score["p_not_better"] == 0.0 and sel.level == 0.05 / 2
    assert "paired bootstrap p = 0 <= 0.025" in sel.message


def test_selection_options_are_checked(calls):
    problems = _problems()
    cands = {"velocity-ratio": {"start": START}}
    for bad in (0.0, 1.5, float("nan"), True):
        with pytest.raises(ValueError, match="alpha must be a number in"):
            select(problems, cands, alpha=bad)
    with pytest.raises(ValueError, match="n_boot must be an integer"):
        select(problems, cands, n_boot=0)
