"""cobot_design/ type-checks with mypy (configuration: ``[tool.mypy]`` in pyproject.toml).

mypy runs in-process through ``mypy.api.run`` with its incremental cache in
``.mypy_cache/`` of the repository (a warm run takes a few seconds; a cold one ~20 s).
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_package_type_checks():
    api = pytest.importorskip("mypy.api", reason="mypy is not installed (pip install -e '.[dev]')")
    stdout, stderr, status = api.run(
        [
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(ROOT / ".mypy_cache"),
            str(ROOT / "cobot_design"),
        ]
    )
    assert status == 0, stdout + stderr


def test_the_package_ships_its_type_marker():
    import tomllib

    assert (ROOT / "cobot_design" / "py.typed").is_file()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in data["tool"]["setuptools"]["package-data"]["cobot_design"]
