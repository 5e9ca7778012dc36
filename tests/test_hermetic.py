"""The suite runs with a cache folder of its own, never the user's ~/.cache."""

import os
import subprocess
import sys
from pathlib import Path

from cobot_design._cache import cache_dir


def test_cache_is_the_sessions_not_the_users():
    home_cache = Path(os.path.expanduser("~")) / ".cache" / "cobot_design"
    here = cache_dir()
    assert here == Path(os.environ["COBOT_DESIGN_CACHE"])
    assert home_cache not in (here, *here.parents)


def test_subprocesses_inherit_the_session_cache():
    code = "from cobot_design._cache import cache_dir; print(cache_dir())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert Path(out.stdout.strip()) == cache_dir()
