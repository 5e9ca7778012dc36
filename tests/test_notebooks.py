"""Execute every notebook headless so none can rot (fast mode via COBOT_FAST=1)."""

from pathlib import Path

import jupytext
import nbformat
import pytest
from jupytext.config import find_jupytext_configuration_file, load_jupytext_configuration_file
from jupytext.formats import long_form_multiple_formats
from jupytext.paired_paths import paired_paths
from nbclient import NotebookClient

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
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    images = sum(
        "image/png" in out.get("data", {})
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
    )
    if path.stem in SHOWS_FIGURES:  # a library that selects Agg silenced these once
        assert images > 0, f"{path.name} shows no figure"
    # each figure once: a cell ending in a plotting call also returned its Figure or
    # Axes, shown a second time (or as a "<Axes: ...>" line) under the inline figure
    for i, cell in enumerate(nb.cells):
        for out in getattr(cell, "outputs", []):
            if out.get("output_type") != "execute_result":
                continue
            data = out.get("data", {})
            text = data.get("text/plain", "")
            shown = "image/png" in data or text.startswith(("<Figure", "<Axes", "Text("))
            assert not shown, (
                f"{path.name} cell {i} shows a returned figure: {cell.source.splitlines()[-1]}"
            )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_without_outputs_and_matches_source(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs, f"{path.name} is committed with outputs"
    src = ROOT / "notebooks" / "src" / f"{path.stem}.py"
    assert src.is_file(), f"missing source {src}"
    script = jupytext.read(src, fmt="py:percent")
    assert [(c.cell_type, c.source) for c in script.cells] == [
        (c.cell_type, c.source) for c in nb.cells
    ], f"{path.name} differs from {src.name}: run jupytext --sync {src.relative_to(ROOT)}"


def test_jupytext_pairs_each_notebook_with_its_script():
    config_file = find_jupytext_configuration_file(str(ROOT / "notebooks"))
    assert config_file is not None, "jupytext.toml not found"
    config = load_jupytext_configuration_file(config_file)
    for path in NOTEBOOKS:
        formats = long_form_multiple_formats(config.default_formats(str(path)))
        pairs = {Path(p) for p, _ in paired_paths(str(path), "ipynb", formats)}
        assert ROOT / "notebooks" / "src" / f"{path.stem}.py" in pairs, (path, pairs)
        assert any(f.get("format_name") == "percent" for f in formats), formats
