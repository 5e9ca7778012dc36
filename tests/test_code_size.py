"""Code size limits: no module over 800 lines, no function over 80 code lines.

A function's size counts the lines of its body that hold code: the signature, blank lines,
comment-only lines and the lines of docstrings (of the function and of anything nested in it)
are not counted. Nested functions count towards the function that holds them.
"""

import ast
import io
import tokenize
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "cobot_design"
MODULES = sorted(PKG.rglob("*.py"))
MAX_MODULE_LINES = 800
MAX_FUNCTION_CODE_LINES = 80


def _code_lines(source: str) -> set[int]:
    """Line numbers holding at least one token that is not a comment or a line break."""
    skip = {
        tokenize.COMMENT,
        tokenize.NL,
        tokenize.NEWLINE,
        tokenize.INDENT,
        tokenize.DEDENT,
        tokenize.ENCODING,
        tokenize.ENDMARKER,
    }
    lines: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in skip:
            lines.update(range(tok.start[0], tok.end[0] + 1))
    return lines


def _docstring_lines(tree: ast.AST) -> set[int]:
    """Line numbers of every module, class and function docstring."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if (
            isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and node.body
        ):
            first = node.body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                lines.update(range(first.lineno, (first.end_lineno or first.lineno) + 1))
    return lines


def function_sizes(path: Path) -> list[tuple[str, int]]:
    """``(qualified name, code lines)`` of every function and method of ``path``."""
    source = path.read_text()
    tree = ast.parse(source)
    code = _code_lines(source) - _docstring_lines(tree)
    sizes: list[tuple[str, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                span = range(child.body[0].lineno, (child.end_lineno or child.lineno) + 1)
                sizes.append((prefix + child.name, sum(1 for n in span if n in code)))
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
    return sizes


def test_no_module_over_the_line_limit():
    """Every module of ``cobot_design`` has at most 800 lines."""
    offenders = []
    for path in MODULES:
        n = len(path.read_text().splitlines())
        if n > MAX_MODULE_LINES:
            offenders.append(f"{path.relative_to(PKG.parent)}: {n} lines")
    assert not offenders, f"modules over {MAX_MODULE_LINES} lines:\n" + "\n".join(offenders)


def test_no_function_over_the_code_line_limit():
    """Every function of ``cobot_design`` has at most 80 code lines."""
    offenders = []
    for path in MODULES:
        for name, n in function_sizes(path):
            if n > MAX_FUNCTION_CODE_LINES:
                offenders.append(f"{path.relative_to(PKG.parent)}:{name}: {n} code lines")
    assert not offenders, f"functions over {MAX_FUNCTION_CODE_LINES} code lines:\n" + "\n".join(
        offenders
    )


def test_the_counter_skips_docstrings_comments_and_blank_lines(tmp_path):
    """The measure counts code only, so the limits are about code, not about prose."""
    src = tmp_path / "m.py"
    src.write_text(
        'def f(x):\n    """Doc.\n\n    More.\n    """\n    # note\n\n    y = (x +\n'
        "         1)\n    def g():\n        '''Inner.'''\n        return 2\n    return y\n"
    )
    assert dict(function_sizes(src)) == {"f": 5, "f.g": 1}
