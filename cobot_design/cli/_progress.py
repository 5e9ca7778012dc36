"""Progress lines on stderr for long commands, stamped with the elapsed time."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


def stderr_progress() -> Callable[[str], None]:
    """Return ``say(msg)`` printing ``[  12.3 s] msg`` to stderr, timed from now."""
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    return say
