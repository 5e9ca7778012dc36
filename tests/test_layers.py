"""Imports point down the layers (docs/design-notes.md section 2); numerics never use SymPy."""

import ast
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "cobot_design"

# rank of each top-level module/sub-package; a module may import only lower or equal ranks
RANK = {
    "_version": 0,
    "_versions": 0,
    "_io": 0,
    "_cache": 0,
    "_validate": 0,
    "_pairs": 0,
    "_threads": 0,
    "params": 0,
    "symbolic": 1,
    "codegen": 2,
    "model": 3,
    "paths": 4,
    "control": 5,
    "simulation": 6,
    "analysis": 7,
    "deploy": 7,
    "tuning": 8,
    "experiments": 9,
    "cli": 10,
    "__init__": 11,
    "__main__": 11,
}
NO_SYMPY = {"model", "paths", "control", "simulation"}


def _layer(path: Path) -> str:
    rel = path.relative_to(PKG)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path):
    tree = ast.parse(path.read_text())
    pkg_parts = path.relative_to(PKG).parent.parts
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(pkg_parts[: len(pkg_parts) - node.level + 1])
                target = [*base, *(node.module.split(".") if node.module else [])]
                if target:
                    yield "cobot_design." + ".".join(target), node.lineno
                else:
                    for alias in node.names:
                        yield "cobot_design." + alias.name, node.lineno
            elif node.module:
                yield node.module, node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno


MODULES = sorted(PKG.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=[str(p.relative_to(PKG)) for p in MODULES])
def test_imports_point_down(path):
    layer = _layer(path)
    assert layer in RANK, f"{layer} has no rank in tests/test_layers.py"
    for name, line in _imports(path):
        parts = name.split(".")
        if parts[0] == "sympy":
            assert layer not in NO_SYMPY, f"{path.name}:{line} imports SymPy in {layer}"
        if parts[0] != "cobot_design" or len(parts) < 2:
            continue
        target = parts[1]
        assert target in RANK, f"{path.name}:{line} imports unknown layer {target}"
        assert RANK[target] <= RANK[layer], (
            f"{path.relative_to(PKG)}:{line} ({layer}) imports {name} from a higher layer"
        )


def _is_module(dotted: str) -> bool:
    """Whether ``cobot_design.<...>`` names a module or package of the source tree."""
    rel = Path(*dotted.split(".")[1:])
    return (PKG / rel).with_suffix(".py").is_file() or (PKG / rel / "__init__.py").is_file()


def _private_imports(path: Path):
    """``(line, module, name)`` of each private name ``path`` imports from another module."""
    tree = ast.parse(path.read_text())
    pkg_parts = path.relative_to(PKG).parent.parts
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = list(pkg_parts[: len(pkg_parts) - node.level + 1])
            tail = node.module.split(".") if node.module else []
            module = ".".join(["cobot_design", *base, *tail])
        elif node.module and node.module.split(".")[0] == "cobot_design":
            module = node.module
        else:
            continue  # another distribution: its own business
        for alias in node.names:
            name = alias.name
            if not name.startswith("_") or name.startswith("__"):
                continue
            if _is_module(f"{module}.{name}"):
                continue  # a package-private module (``from .. import _cache``)
            yield node.lineno, module, name


@pytest.mark.parametrize("path", MODULES, ids=[str(p.relative_to(PKG)) for p in MODULES])
def test_no_private_name_crosses_a_module(path):
    """A ``_name`` is private to the module that defines it.

    The rule, for every module of ``cobot_design``: ``from <module> import _name`` is
    refused when ``<module>`` is another module (relative or absolute) and ``_name`` (one
    leading underscore, not a dunder) is not itself a module. Allowed: importing a
    package-private module (``from .. import _cache``, ``from ._linearise import x``) and
    the public names of such a module (``from ._measures import frozen``): a module whose
    own name starts with ``_`` is not API, and the names it shares with its neighbours
    are public inside it. Importing a module and reading ``module._name`` is not an
    import and is not checked here; writing into another object's private attribute is
    kept out by review (``Curve.key``/``Curve.ends`` replaced ``curve._cache`` writes).
    """
    bad = [
        f"{path.relative_to(PKG)}:{line} imports {name} from {module}"
        for line, module, name in _private_imports(path)
    ]
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_the_private_name_rule_can_fail(tmp_path, monkeypatch):
    pkg = tmp_path / "cobot_design"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "_helpers.py").write_text("def shared():\n    pass\n")
    (pkg / "sub" / "a.py").write_text("def _x():\n    pass\n")
    (pkg / "sub" / "b.py").write_text(
        "from . import _helpers\nfrom ._helpers import shared\nfrom .a import _x\n"
        "from cobot_design.sub.a import _x as _y\nfrom os import _exit\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "PKG", pkg)
    found = [(line, m, n) for line, m, n in _private_imports(pkg / "sub" / "b.py")]
    assert found == [(3, "cobot_design.sub.a", "_x"), (4, "cobot_design.sub.a", "_x")]
