"""Sphinx configuration of the cobot_design documentation site.

Build: ``python -m sphinx -W -b html docs docs/_build/html`` (no warning allowed).

Environment switches (both off by default, so the build needs no network and runs
in the unit-test suite in seconds):

- ``COBOT_DOCS_EXECUTE=1``: myst-nb executes the notebooks of ``notebooks/`` in their
  default mode (``COBOT_FAST`` unset; ``COBOT_DOCS_EXECUTE=fast`` for the fast mode) and
  renders their outputs; ``.ci/run`` builds this way. Off (the default), each notebook
  page shows the outputs stored in ``docs/_notebooks/`` by ``python -m
  tools.execute_notebooks`` (default mode); a stored copy whose cells differ from the
  committed notebook's is not shown: the build warns and shows the notebook without
  outputs.
- ``COBOT_DOCS_INTERSPHINX=1``: link to the NumPy, SciPy, CasADi, python-control,
  Matplotlib and Python inventories. Off, no mapping is configured: fetching an
  inventory offline would warn and fail ``-W``.

Results tables are generated at build time by ``docs/_ext/results_tables.py`` from the
committed JSON outputs in ``docs/_data/``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS / "_ext"))

import cobot_design  # noqa: E402

project = "cobot_design"
author = "cobot_design authors"
copyright = "cobot_design authors, BSD-3-Clause"  # noqa: A001
release = cobot_design.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    # MathJax 3 bundled into _static/mathjax: the math renders offline, no CDN
    "sphinx-mathjax-offline",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "myst_nb",
    "results_tables",
    "api_summaries",
]

html_theme = "furo"
html_title = f"cobot_design {release}"
templates_path = ["_templates"]
exclude_patterns = [
    "_build",
    "_data",
    "_ext",
    "_templates",
    "**.ipynb_checkpoints",
    "notebooks/src",
]

# Notebooks live in the repository's notebooks/ folder; docs/notebooks is a build-time
# copy (made below), so the site shows exactly the committed notebooks.
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
EXECUTE = os.environ.get("COBOT_DOCS_EXECUTE", "")
nb_execution_mode = "force" if EXECUTE in ("1", "fast") else "off"
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_execution_in_temp = True  # whatever a notebook writes stays out of the source tree
if EXECUTE:  # the kernels import this tree, as the build does, not another install
    os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
if EXECUTE == "fast":
    os.environ["COBOT_FAST"] = "1"  # executed notebooks use their fast mode
elif EXECUTE == "1":
    os.environ.pop("COBOT_FAST", None)  # their default mode, as a reader runs them

autosummary_generate = True
autosummary_ignore_module_all = False
autodoc_default_options = {"members": True, "undoc-members": False}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

intersphinx_mapping: dict[str, tuple[str, None]] = {}
if os.environ.get("COBOT_DOCS_INTERSPHINX") == "1":
    intersphinx_mapping = {
        "python": ("https://docs.python.org/3", None),
        "numpy": ("https://numpy.org/doc/stable", None),
        "scipy": ("https://docs.scipy.org/doc/scipy", None),
        "matplotlib": ("https://matplotlib.org/stable", None),
        "control": ("https://python-control.readthedocs.io/en/latest", None),
        "casadi": ("https://web.casadi.org/python-api", None),
    }

suppress_warnings: list[str] = []


def _cells(nb: dict) -> list[tuple[str, str]]:
    def text(src: str | list[str]) -> str:
        return "".join(src) if isinstance(src, list) else src

    return [(c["cell_type"], text(c["source"])) for c in nb["cells"]]


def _copy_notebooks(app) -> None:
    """Copy the notebooks into ``docs/notebooks`` (git-ignored) for myst-nb.

    Executing (``COBOT_DOCS_EXECUTE``), the committed notebooks; otherwise each one's
    stored executed copy from ``docs/_notebooks`` while its cells equal the committed
    notebook's, else the committed notebook, with a warning naming the stale copy.
    """
    import json

    from sphinx.util import logging

    log = logging.getLogger(__name__)
    dst = DOCS / "notebooks"
    dst.mkdir(exist_ok=True)
    for old in dst.glob("*.ipynb"):
        if not (ROOT / "notebooks" / old.name).exists():
            old.unlink()
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        data = nb.read_bytes()
        stored = STORED / nb.name
        if not EXECUTE:
            if not stored.is_file():
                log.warning(f"{nb.name}: no stored outputs; run python -m tools.execute_notebooks")
            elif _cells(json.loads(stored.read_bytes())) != _cells(json.loads(data)):
                log.warning(
                    f"docs/_notebooks/{nb.name} is stale (its cells differ from "
                    f"notebooks/{nb.name}): run python -m tools.execute_notebooks {nb.stem}"
                )
            else:
                data = stored.read_bytes()
        target = dst / nb.name
        if not target.exists() or target.read_bytes() != data:
            target.write_bytes(data)


#: Executed copies of the notebooks (default mode), written by tools/execute_notebooks.py.
STORED = DOCS / "_notebooks"
exclude_patterns.append("_notebooks")


def setup(app):
    """Copy the notebooks once the builder exists, before the sources are read."""
    app.connect("builder-inited", _copy_notebooks)
    return {"parallel_read_safe": True}
