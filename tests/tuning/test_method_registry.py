"""The one registry of tuning methods: tune, the config and the CLI read it."""

from __future__ import annotations

import pytest

from cobot_design.tuning import METHODS, register_method, tune
from cobot_design.tuning.config import EXAMPLE_CONFIG, load_config
from cobot_design.tuning.method_registry import get_method, method_names


def test_every_built_in_method_is_registered_once():
    assert method_names() == ("cma", "coordinate", "gradient", "racing")
    assert all(METHODS[name].name == name and callable(METHODS[name].run) for name in METHODS)


def test_a_registered_method_is_dispatched_and_its_options_are_checked(monkeypatch):
    calls = []

    def fake(problem, budget, *, engine, seed, callback, state, **options):
        calls.append((budget, seed, options))
        return "done"

    monkeypatch.setitem(METHODS, "fake", None)  # removed again after the test
    register_method("fake", fake, options=("width",), overwrite=True)
    with pytest.raises(ValueError, match="'fake' is already registered"):
        register_method("fake", fake)
    from cobot_design.tuning import Scenario, ScenarioSet, TuningProblem, gain_variables

    train = ScenarioSet([Scenario("t", "circle", t_f=0.1)])
    prob = TuningProblem("velocity-ratio", gain_variables(["K11"], [0.07], [(1e-3, 20.0)]), train)
    assert tune(prob, "fake", budget=3, seed=2, options={"width": 1}) == "done"
    assert calls == [(3, 2, {"width": 1})]
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['sigma'\] for method 'fake'"):
        tune(prob, "fake", budget=3, options={"sigma": 1})
    with pytest.raises(ValueError, match="method must be one of .*'fake'.*got 'nope'"):
        tune(prob, "nope", budget=3)
    assert get_method("fake", "--method").run is fake
    # the configuration (and so --method) accepts it, and refuses an unregistered one
    cfg = load_config(EXAMPLE_CONFIG)
    assert cfg.with_overrides("fake", None, None).method == "fake"
    with pytest.raises(ValueError, match=r"--method must be one of \['cma', 'coordinate', 'fake'"):
        cfg.with_overrides("simplex", None, None)
