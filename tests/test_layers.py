"""Imports point down the layers (docs/design-notes.md section 2); numerics never use SymPy."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "cobot_design"

# rank of each top-level module/sub-package; a module may import only lower or equal ranks
RANK = {
    "_version": 0, "_versions": 0, "_io": 0, "_cache": 0, "_validate": 0, "_pairs": 0,
    "_threads": 0, "params": 0,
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
    "cli": 10, "__init__": 11, "__main__": 11,
}  # fmt: skip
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
