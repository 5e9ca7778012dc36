"""Execute every notebook headless so none can rot: each in its fast mode (COBOT_FAST=1),
the cheap ones in their default mode too; the docs' stored executed copies stay current."""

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
SHOWS_FIGURES = {
    "02_simulation",
    "03_reproduce_paper",
    "04_manipulability",
    "06_tuning",
    "07_three_link",
}
#: Notebooks cheap enough in their default mode for the suite (30 s or less from a cold
#: cache; 01 has no fast mode). The rest run in their default mode in CI's executed docs
#: build (.ci/run) and in tools/execute_notebooks.py.
DEFAULT_MODE_IN_SUITE = ["02_simulation", "05_code_export", "07_three_link"]
STORED = ROOT / "docs" / "_notebooks"


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebooks found under notebooks/"


def _execute(path, tmp_path, monkeypatch, fast):
    if fast:
        monkeypatch.setenv("COBOT_FAST", "1")
    else:  # the default mode, as a reader runs it
        monkeypatch.delenv("COBOT_FAST", raising=False)
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the kernel imports this tree, not another
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's own (inline) backend
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    _check_outputs(path, nb)


@pytest.mark.notebook
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    _execute(path, tmp_path, monkeypatch, fast=True)


@pytest.mark.notebook
@pytest.mark.parametrize("name", DEFAULT_MODE_IN_SUITE)
def test_notebook_executes_in_its_default_mode(name, tmp_path, monkeypatch):
    # notebook 04 once failed in its default mode, which no test ran
    _execute(ROOT / "notebooks" / f"{name}.ipynb", tmp_path, monkeypatch, fast=False)


def _check_outputs(path, nb):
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


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_the_docs_show_each_notebooks_current_outputs(path):
    # the default docs build showed the notebooks' code without any output
    stored = STORED / path.name
    fix = f"run python -m tools.execute_notebooks {path.stem}"
    assert stored.is_file(), f"no stored outputs for {path.name}: {fix}"
    nb, run = nbformat.read(path, as_version=4), nbformat.read(stored, as_version=4)
    assert [(c.cell_type, c.source) for c in run.cells] == [
        (c.cell_type, c.source) for c in nb.cells
    ], f"docs/_notebooks/{path.name} is stale: {fix}"
    code = [c for c in run.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code), f"{stored.name} was not run through"
    assert not any(o.get("output_type") == "error" for c in code for o in c.outputs)
    _check_outputs(path, run)
    assert run.metadata.get("cobot_design", {}).get("mode") == "default", f"{fix} (default mode)"


def test_jupytext_pairs_each_notebook_with_its_script():
    config_file = find_jupytext_configuration_file(str(ROOT / "notebooks"))
    assert config_file is not None, "jupytext.toml not found"
    config = load_jupytext_configuration_file(config_file)
    for path in NOTEBOOKS:
        formats = long_form_multiple_formats(config.default_formats(str(path)))
        pairs = {Path(p) for p, _ in paired_paths(str(path), "ipynb", formats)}
        assert ROOT / "notebooks" / "src" / f"{path.stem}.py" in pairs, (path, pairs)
        assert any(f.get("format_name") == "percent" for f in formats), formats
