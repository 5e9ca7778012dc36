"""Templates of the text around generated C (cobot_design/codegen/c_text.py)."""

import tomllib
from pathlib import Path

import pytest

from cobot_design.codegen.c_text import makefile, render

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "cobot_design"


def test_render_refuses_a_missing_value():
    with pytest.raises(KeyError, match="name"):
        render("cobot_design.codegen", "Makefile")


def test_the_makefile_keeps_its_make_variables():
    text = makefile("cobot_model")
    assert "NAME = cobot_model\n" in text
    assert "\t$(CC) $(CFLAGS) -o $@ main.o $(NAME).o $(LDLIBS)\n" in text
    assert "$$" not in text and "${" not in text


def test_every_template_is_package_data():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    globs = data["package-data"]
    templates = sorted(PKG.rglob("templates/*.in"))
    assert templates, "no template found"
    for t in templates:
        package = ".".join(t.relative_to(ROOT).parent.parent.parts)
        assert "templates/*.in" in globs.get(package, []), f"{t} is not package data"
