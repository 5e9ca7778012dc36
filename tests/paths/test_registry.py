"""The path registry: registration rules, resolution, caching, and the contract of every path."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cobot_design.paths import (
    PATHS,
    from_experiment,
    get_path,
    is_path_name,
    parametric_curve,
    path_names,
    register_path,
)
from cobot_design.paths.registry import path_duration, path_fingerprint
from cobot_design.simulation.run import resolve_path
from tests.paths._path_contract import check_curve, check_simulates, check_start_reachable


def _loop(name: str = "toy-loop", r: float = 0.03) -> object:
    return parametric_curve(
        lambda s: ca.vertcat(0.45 + r * ca.cos(s), r * ca.sin(s)),
        0.0,
        2 * np.pi,
        t_f=20.0,
        closed=True,
        name=name,
    )


@pytest.fixture
def registry(monkeypatch):
    """Registrations made in a test are undone after it."""
    saved = dict(PATHS)
    yield PATHS
    PATHS.clear()
    PATHS.update(saved)


# -- the contract, over every registered path -------------------------------------------
@pytest.mark.parametrize("name", path_names())
def test_every_registered_path_evaluates_starts_reachably_and_simulates(name):
    curve = check_curve(name)
    check_start_reachable(curve)
    check_simulates(name)


def test_the_built_in_paths_are_the_papers_as_before():
    assert path_names() == ("circle", "ellipse")
    for name, closed, t_f in (("circle", True, 30.0), ("ellipse", False, 20.0)):
        curve = get_path(name)
        assert curve.closed is closed and curve.t_f == t_f and curve.name == name
        assert curve.key == from_experiment(name).key  # the same graph as before
        assert resolve_path(name) is curve  # simulate's resolution reads the registry
        assert path_duration(name) == t_f and path_fingerprint(name) is None


# -- registration -----------------------------------------------------------------------
@pytest.mark.parametrize(
    "name", ["", "1loop", "a:b", "generated", "loop.csv", "dir/loop", "a b", 3, None]
)
def test_a_bad_name_is_refused_naming_it(registry, name):
    with pytest.raises(ValueError, match=r"path name must be letters.*got " + repr(name)[:3]):
        register_path(name, _loop())


def test_a_path_that_is_neither_curve_nor_factory_is_refused(registry):
    with pytest.raises(
        ValueError, match=r"path 'toy': must be a Curve or a factory .*got ndarray"
    ):
        register_path("toy", np.zeros((3, 2)))
    assert "toy" not in PATHS


def test_a_taken_name_is_refused_unless_overwritten(registry):
    with pytest.raises(ValueError, match=r"path 'circle' is already registered \(overwrite"):
        register_path("circle", _loop())
    toy = _loop()
    register_path("circle", toy, overwrite=True)
    assert get_path("circle").key == toy.key  # replaced for every reader
    assert resolve_path("circle") is get_path("circle")
    assert get_path("circle").name == "circle"  # renamed: results name it by its key
    assert path_fingerprint("circle") == get_path("circle").key  # no longer the paper's


def test_a_factory_is_called_once_and_again_after_a_re_registration(registry):
    calls = []

    def make():
        calls.append(1)
        return _loop()

    register_path("toy", make)
    assert calls == []  # lazy: no graph built at registration
    a = get_path("toy")
    assert get_path("toy") is a and len(calls) == 1
    register_path("toy", lambda: _loop(r=0.04), overwrite=True)
    b = get_path("toy")
    assert b is not a and b.P(0.0) == pytest.approx([0.49, 0.0])
    assert path_duration("toy") == 20.0 and path_fingerprint("toy") == b.key


def test_a_factory_that_fails_or_returns_no_curve_is_named(registry):
    register_path("toy", lambda: np.zeros(2))
    with pytest.raises(
        ValueError, match=r"path 'toy': its factory must return a Curve, got ndarray"
    ):
        get_path("toy")
    register_path("toy", lambda: 1 / 0, overwrite=True)
    with pytest.raises(ValueError, match=r"path 'toy': its factory failed \(ZeroDivisionError"):
        resolve_path("toy")


def test_unknown_names_list_the_registered_ones(registry):
    register_path("toy", _loop())
    with pytest.raises(
        ValueError, match=r"unknown path 'nope'; choose one of \['circle', 'ellipse', 'toy'\]"
    ):
        get_path("nope")
    with pytest.raises(ValueError, match=r"unknown path 3"):
        get_path(3)
    assert is_path_name("toy") and is_path_name("generated:arc:1") and not is_path_name("x.csv")
    assert not is_path_name(get_path("toy"))


def test_generated_specs_resolve_through_the_registry_as_before():
    from cobot_design.paths import generated_curve

    assert get_path("generated:arc:3") is generated_curve("generated:arc:3")
    assert path_fingerprint("generated:arc:3") is None
    with pytest.raises(ValueError, match="generated-path spec"):
        get_path("generated:nope:1")


def test_a_re_registered_path_is_a_new_run_not_the_cached_one(registry):
    # simulate's prepared-run cache keys a name by its registry entry
    from cobot_design import simulate

    register_path("toy", lambda: _loop(r=0.03))  # a factory: a value the cache keys
    check_simulates("toy", t_f=0.2)
    register_path("toy", lambda: _loop(r=0.04), overwrite=True)
    for _ in range(2):  # the second run from the cache
        r = simulate("toy", "hold-ratio", "leader", t_f=0.2)
        assert r.X_d[0] == pytest.approx([0.49, 0.0])


def test_a_curve_registered_as_an_object_simulates(registry):
    register_path("toy", _loop(r=0.03))
    check_simulates("toy", t_f=0.2)
    assert get_path("toy").name == "toy"  # renamed copy; the graph is the curve's
