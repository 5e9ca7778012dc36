"""Execute every notebook headless so none can rot (fast mode via COBOT_FAST=1)."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from tools.make_notebook import build

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: Notebooks meant to show figures (their executed outputs must hold images).
SHOWS_FIGURES = {"02_simulation", "03_reproduce_paper", "04_manipulability", "06_tuning"}


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebooks found under notebooks/"


@pytest.mark.notebook
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("COBOT_FAST", "1")
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the kernel imports this tree, not another
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's own (inline) backend
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3", resources={
        "metadata": {"path": str(tmp_path)}})  # fmt: skip
    client.execute()
    images = sum("image/png" in out.get("data", {}) for cell in nb.cells
                 if cell.cell_type == "code" for out in cell.outputs)  # fmt: skip
    if path.stem in SHOWS_FIGURES:  # a library that selects Agg silenced these once
        assert images > 0, f"{path.name} shows no figure"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs_and_matches_source(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs, f"{path.name} is committed with outputs"
    src = ROOT / "notebooks" / "src" / f"{path.stem}.py"
    assert src.is_file(), f"missing source {src}"
    fresh = build(src)
    assert [c.source for c in fresh.cells] == [c.source for c in nb.cells], (
        f"{path.name} differs from {src.name}: run tools/make_notebook.py"
    )
