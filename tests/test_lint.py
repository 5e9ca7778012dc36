"""The code base is ruff clean (lint and import order) and ruff formatted, notebooks included.

The formatter owns the layout: no formatter exemption comments either.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# ruff of this interpreter (a dev dependency): a missing ruff fails here, never skips,
# and another ruff on PATH is not mistaken for it
RUFF = [sys.executable, "-m", "ruff"]


def test_ruff_clean():
    out = subprocess.run([*RUFF, "check", str(ROOT)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_formatted():
    out = subprocess.run([*RUFF, "format", "--check", str(ROOT)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_no_formatter_exemptions():
    marks = ("fmt: " + "skip", "fmt: " + "off")  # split: this file must not match itself
    hits = [
        f"{path.relative_to(ROOT)}:{i}"
        for path in ROOT.rglob("*.py")
        if not any(part.startswith(".") for part in path.relative_to(ROOT).parts)
        for i, line in enumerate(path.read_text("utf-8").splitlines(), 1)
        if any(m in line for m in marks)
    ]
    assert not hits, "formatter exemptions:\n" + "\n".join(hits)
