"""Test-suite settings shared by every test directory."""

from __future__ import annotations

import os

from hypothesis import settings

# On CI the property-based tests draw the same examples every run (a failure there is
# reproducible, not a coin flip); locally they explore new examples each run.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
