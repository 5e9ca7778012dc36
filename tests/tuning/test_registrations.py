"""Registrations travel with the tasks to worker processes (tuning/registrations.py)."""

from __future__ import annotations

import threading
from functools import partial

import numpy as np
import pytest

from cobot_design.control.registry import CONTROLLERS, register_controller
from cobot_design.control.velocity_ratio import VelocityRatioController
from cobot_design.paths.generate import generated_curve
from cobot_design.paths.registry import PATHS, get_path, register_path
from cobot_design.simulation.human import HUMANS, Human, register_human
from cobot_design.tuning import DesignVariable, Scenario, ScenarioSet, TuningProblem
from cobot_design.tuning.engines import DaskEngine, ThreadEngine
from cobot_design.tuning.registrations import WithRegistrations, registrations_of


@pytest.fixture
def registered():
    register_path("reg-arc", generated_curve("generated:arc:5"))
    register_controller("reg-vr", partial(VelocityRatioController, use_omega=False))
    register_human(Human("reg-leader", stiffness=200.0))
    yield
    PATHS.pop("reg-arc", None)
    CONTROLLERS.pop("reg-vr", None)
    HUMANS.pop("reg-leader", None)


def _task() -> dict:
    scenario = Scenario("a", "reg-arc", human="reg-leader", t_f=0.5)
    return {"scenario": scenario.to_dict(), "controller": "reg-vr"}


def test_a_process_without_the_registrations_gets_them_and_keeps_its_built_ins(registered):
    task = _task()
    shipped = registrations_of([task])
    names = [(kind, name) for kind, name, _ in shipped]
    assert names == [
        ("controller", "reg-vr"),
        ("human", "reg-leader"),
        ("path", "reg-arc"),
        ("sensing", "prototype"),
    ]
    built_in = CONTROLLERS["velocity-ratio"], HUMANS["leader"], PATHS["circle"]
    # a fresh worker: the package's built-ins, none of this process's registrations
    PATHS.pop("reg-arc")
    CONTROLLERS.pop("reg-vr")
    HUMANS.pop("reg-leader")

    def seen(t):
        return Scenario.from_dict(t["scenario"]).human, get_path("reg-arc").closed

    assert WithRegistrations(seen, shipped)(task) == ("reg-leader", False)
    assert isinstance(CONTROLLERS["reg-vr"](), VelocityRatioController)
    assert HUMANS["reg-leader"].stiffness == 200.0
    # the built-ins this process left alone pickle alike and are not replaced
    assert (CONTROLLERS["velocity-ratio"], HUMANS["leader"], PATHS["circle"]) == built_in
    assert CONTROLLERS["velocity-ratio"] is built_in[0] and PATHS["circle"] is built_in[2]


def test_an_entry_that_cannot_travel_is_refused_naming_it(registered):
    class Holding:  # a factory holding a lock: no pickle
        lock = threading.Lock()

        def __init__(self):
            self.lock = threading.Lock()

        def __call__(self):
            return VelocityRatioController()

    register_controller("reg-vr", Holding(), overwrite=True)
    with pytest.raises(ValueError, match="controller 'reg-vr' is registered in this process"):
        registrations_of([_task()])


def test_a_dask_worker_runs_what_this_process_registered(registered):
    """The worker knew only the built-in names: 'path must be one of [circle, ellipse]'."""
    train = ScenarioSet([Scenario("a", "reg-arc", human="reg-leader", t_f=0.5)])
    p = TuningProblem("reg-vr", (DesignVariable("K11", 1e-3, 20.0, 1.0),), train)
    X = np.array([[1.0], [2.0]])
    threads = p.evaluate(X, engine=ThreadEngine(1))
    with DaskEngine("local:1") as eng:
        dask = p.evaluate(X, engine=eng)
    assert np.array_equal(threads.costs, dask.costs)
    assert threads.metrics == dask.metrics
