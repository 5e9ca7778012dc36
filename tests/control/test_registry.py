"""The one registry of controllers: a factory's own signature says whether it is sized."""

from __future__ import annotations

import pytest

from cobot_design.control import VelocityRatioController
from cobot_design.control.registry import (
    CONTROLLERS,
    get_controller,
    register_controller,
    takes_n_links,
)


def test_per_joint_laws_are_built_for_n_links_from_the_same_entry():
    assert get_controller("velocity-ratio-no-omega", n_links=3).n_links == 3
    assert get_controller("velocity-ratio-no-omega").n_links == 2
    sized = sorted(k for k, f in CONTROLLERS.items() if takes_n_links(f))
    assert sized == [
        "velocity-ratio",
        "velocity-ratio-as-printed",
        "velocity-ratio-no-omega",
        "velocity-ratio-no-omega-startup",
        "velocity-ratio-startup",
    ]
    # the recommended law keeps its tuned 2-link gains and starts from defaults for N = 3
    rec2, rec3 = (
        get_controller("velocity-ratio-no-omega-startup"),
        get_controller("velocity-ratio-no-omega-startup", n_links=3),
    )
    assert rec2.startup and rec3.startup and not rec3.use_omega and rec3.n_links == 3


def test_registered_factories_with_and_without_n_links(monkeypatch):
    calls = []

    def sized(n_links: int = 2):
        calls.append(n_links)
        return VelocityRatioController(n_links=n_links, name="toy-sized")

    monkeypatch.setitem(CONTROLLERS, "toy-sized", None)
    register_controller("toy-sized", sized)
    assert get_controller("toy-sized", n_links=4).n_links == 4 and calls == [4]
    # a replacement without n_links is called as given, whatever N (the user's choice)
    monkeypatch.setitem(CONTROLLERS, "velocity-ratio", CONTROLLERS["velocity-ratio"])
    with pytest.raises(ValueError, match="'velocity-ratio' is already registered"):
        register_controller("velocity-ratio", lambda: VelocityRatioController(use_omega=False))
    register_controller(
        "velocity-ratio", lambda: VelocityRatioController(use_omega=False), overwrite=True
    )
    assert get_controller("velocity-ratio", n_links=3).n_links == 2
    with pytest.raises(ValueError, match="unknown controller 'nope'; choose one of"):
        get_controller("nope")


@pytest.mark.parametrize(
    "name, factory, match",
    [
        ("", VelocityRatioController, "controller name must be a non-empty string, got ''"),
        (5, VelocityRatioController, "controller name must be a non-empty string, got 5"),
        ("toy-five", 5, "controller 'toy-five': factory must be callable, got 5"),
    ],
)
def test_register_controller_refuses_a_bad_name_or_factory_in_one_line(name, factory, match):
    before = dict(CONTROLLERS)
    with pytest.raises(ValueError, match=match):
        register_controller(name, factory)
    assert CONTROLLERS == before  # nothing half-registered
