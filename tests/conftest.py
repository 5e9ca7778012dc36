"""Test-suite settings shared by every test directory.

The suite leaves the user's world alone: compiled loops and generated functions go to
a cache folder of the session's own (``$COBOT_DESIGN_CACHE`` is set for the whole run,
subprocesses and doctests included, and the folder is removed at the end), never to
``~/.cache/cobot_design``; the tune checkpoints' signing key is kept there too. To keep
a warm cache between runs on purpose, point ``COBOT_DESIGN_TEST_CACHE`` at an absolute
folder; it is used instead and kept.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile

from hypothesis import settings

# On CI the property-based tests draw the same examples every run (a failure there is
# reproducible, not a coin flip); locally they explore new examples each run.
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# A process started in the background of a shell script (`nohup pytest &`) inherits
# SIGINT ignored, and Python then installs no Ctrl-C handler; the tests of the CLI's
# Ctrl-C handling need the one every interactive process has.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# Set at import: this conftest is loaded before any test or doctest module is collected.
# Under pytest-xdist (`-n 2`) the controller loads it first and its workers, started
# after, inherit its environment: they share the controller's folder (the caches are
# safe for concurrent processes: a lock per entry, every read verified) instead of each
# compiling the same loops again, and only the controller removes it.
_KEPT = os.environ.get("COBOT_DESIGN_TEST_CACHE")
_CONTROLLERS = os.environ.get("_COBOT_DESIGN_SESSION_CACHE", "")
_SHARED = bool(os.environ.get("PYTEST_XDIST_WORKER")) and os.path.isdir(_CONTROLLERS)
if _KEPT:
    if not os.path.isabs(_KEPT):
        raise RuntimeError(f"COBOT_DESIGN_TEST_CACHE must be an absolute path, got {_KEPT!r}")
    os.makedirs(_KEPT, mode=0o700, exist_ok=True)
    _SESSION_CACHE = _KEPT
elif _SHARED:
    _SESSION_CACHE = _CONTROLLERS
else:
    _SESSION_CACHE = tempfile.mkdtemp(prefix="cobot_design_test_cache_")
    os.environ["_COBOT_DESIGN_SESSION_CACHE"] = _SESSION_CACHE
os.environ["COBOT_DESIGN_CACHE"] = _SESSION_CACHE
# the tune checkpoints' signing key too (never ~/.local/state/cobot_design)
os.environ["COBOT_DESIGN_CHECKPOINT_KEY"] = os.path.join(_SESSION_CACHE, "checkpoint.key")


def pytest_sessionfinish(session, exitstatus):
    if not _KEPT and not _SHARED:
        shutil.rmtree(_SESSION_CACHE, ignore_errors=True)
