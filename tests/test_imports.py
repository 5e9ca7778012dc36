"""``import cobot_design`` costs what it uses: heavy dependencies load on first use."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest

import cobot_design as cd


def _loaded(module: str, names: tuple[str, ...]) -> list[str]:
    """Which of ``names`` a fresh interpreter has imported after ``import module``."""
    code = f"import sys, {module}; print(sorted(m for m in {names!r} if m in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    return ast.literal_eval(out)


def test_import_loads_no_heavy_dependency():
    assert _loaded("cobot_design", ("sympy", "casadi", "control", "matplotlib", "scipy")) == []


def test_every_public_name_resolves():
    for name in cd.__all__:
        assert getattr(cd, name) is not None, name
    assert set(cd.__all__) <= set(dir(cd))


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        cd.nonexistent  # noqa: B018


def test_subpackages_are_attributes_on_first_use():
    code = "import cobot_design as cd; print(cd.simulation.rollout_function.__name__)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "rollout_function"


def test_the_analysis_package_loads_python_control_on_first_model():
    # every `manipulability` run imported python-control and scipy.signal (3.5 s of its
    # 9.4 s alone) through analysis.linear, which needs them only to build a StateSpace
    assert _loaded("cobot_design.analysis", ("control", "scipy.signal")) == []
