"""Whole one-line summaries in the API tables (autosummary).

autosummary takes a docstring's first sentence, splitting at ". ": the package's
docstrings cite the paper ("the paper's presets (Eqs. 11 and 12)", "(Eq. 1)", "Sect.
3.1.1", "Fig. 11"), which cut the summary at "(Eqs.". These abbreviations are known to
it here, and the pointer "(module notes)" / "(class notes)", which means something in
the docstring but nothing in a table of names, is left out of the summary only.
"""

from __future__ import annotations

import re
from typing import Any

from sphinx.ext import autosummary

#: Abbreviations of the paper's references that end in a period inside a sentence.
PAPER_ABBREVIATIONS = ("Eq.", "Eqs.", "Sect.", "Fig.", "Figs.", "cf.", "approx.")
_NOTES = re.compile(r"\s*\((?:see\s+)?(?:the\s+)?(?:module|class)\s+notes\)")


def _summary_without_notes(doc: Any, settings: Any) -> str:
    return _NOTES.sub("", _extract_summary(doc, settings))


_extract_summary = autosummary.extract_summary


def setup(app: Any) -> dict[str, Any]:
    """Register the abbreviations and the summary filter."""
    known = tuple(autosummary.WELL_KNOWN_ABBREVIATIONS)
    autosummary.WELL_KNOWN_ABBREVIATIONS = known + tuple(
        a for a in PAPER_ABBREVIATIONS if a not in known
    )
    autosummary.extract_summary = _summary_without_notes
    return {"parallel_read_safe": True, "parallel_write_safe": True}
