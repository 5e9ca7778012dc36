"""Execute the notebooks in their default mode and store the executed copies for the docs.

``notebooks/*.ipynb`` are committed without outputs (``tests/test_notebooks.py``). The
documentation site shows each notebook's outputs from its executed copy in
``docs/_notebooks/`` (committed), written by this tool; ``docs/conf.py`` uses a copy only
while its cells equal the committed notebook's, so a stale copy is never shown.

Usage (from the repository root)::

    python -m tools.execute_notebooks            # every notebook
    python -m tools.execute_notebooks 02 04      # notebooks whose name starts with 02, 04

Each notebook runs headless in a temporary directory, in its default mode (``COBOT_FAST``
unset), importing this tree; the wall time of each is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
EXECUTED = ROOT / "docs" / "_notebooks"


def _strip(nb: nbformat.NotebookNode) -> None:
    """Drop what changes from run to run but not what the page shows; record the mode.

    ``metadata["cobot_design"]["mode"]`` says how the copy was made (the tests check it).
    """
    nb.metadata = {k: v for k, v in nb.metadata.items() if k in ("kernelspec", "language_info")}
    nb.metadata["cobot_design"] = {"mode": "default", "made_by": "tools/execute_notebooks.py"}
    for cell in nb.cells:
        cell.metadata.pop("execution", None)


def execute(path: Path, timeout: float = 3600.0) -> tuple[nbformat.NotebookNode, float]:
    """Execute the notebook at ``path`` in its default mode.

    Parameters
    ----------
    path : Path
        A notebook of ``notebooks/``.
    timeout : float
        Per-cell time limit, s.

    Returns
    -------
    tuple of (NotebookNode, float)
        The executed notebook and its wall time, s.
    """
    os.environ.pop("COBOT_FAST", None)  # the default mode
    os.environ.pop("MPLBACKEND", None)  # the kernel's inline backend
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory() as tmp:
        client = NotebookClient(
            nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": tmp}}
        )
        start = time.perf_counter()
        client.execute()
        wall = time.perf_counter() - start
    _strip(nb)
    return nb, wall


def main(argv: list[str] | None = None) -> int:
    """Execute the selected notebooks and write their copies to ``docs/_notebooks``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("prefixes", nargs="*", help="notebook name prefixes (default: all)")
    args = parser.parse_args(argv)
    paths = sorted(NOTEBOOKS.glob("*.ipynb"))
    if args.prefixes:
        paths = [p for p in paths if p.stem.startswith(tuple(args.prefixes))]
        if not paths:
            raise SystemExit(f"no notebook starts with {args.prefixes}")
    EXECUTED.mkdir(exist_ok=True)
    for path in paths:
        nb, wall = execute(path)
        nbformat.write(nb, EXECUTED / path.name)
        print(f"{path.stem}: {wall:.0f} s (default mode)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
