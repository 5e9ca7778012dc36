"""Build a notebook (without outputs) from a ``# %%`` cell script.

Usage: ``python tools/make_notebook.py notebooks/src/NAME.py notebooks/NAME.ipynb``

Cells start with ``# %%`` (code) or ``# %% [markdown]`` (Markdown, lines prefixed
``# ``). The ``.py`` sources are the editable form; the ``.ipynb`` is what users open.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat


def build(src: Path) -> nbformat.NotebookNode:
    """Parse a ``# %%`` script into a notebook."""
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    cells: list[tuple[str, list[str]]] = []
    for line in src.read_text().splitlines():
        if line.startswith("# %%"):
            cells.append(("markdown" if "[markdown]" in line else "code", []))
        elif cells:
            cells[-1][1].append(line)
    for kind, lines in cells:
        while lines and not lines[-1].strip():
            lines.pop()
        if kind == "markdown":
            text = "\n".join(ln[2:] if ln.startswith("# ") else ln.lstrip("#") for ln in lines)
            nb.cells.append(nbformat.v4.new_markdown_cell(text))
        else:
            nb.cells.append(nbformat.v4.new_code_cell("\n".join(lines)))
    return nb


def main(argv: list[str]) -> int:
    """Build ``argv[1]`` into ``argv[2]``."""
    src, dst = Path(argv[1]), Path(argv[2])
    nbformat.write(build(src), dst)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
