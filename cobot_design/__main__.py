"""``python -m cobot_design`` runs the command line (importing this module does not).

A ``SIGINT`` or ``SIGTERM`` that comes before :func:`cobot_design.cli.main` handles
them (while the interpreter starts, tens of milliseconds, before any input is read) or
after it returned (every output in place) ends the process with the signal's default
code; no output can be partial either way (:mod:`cobot_design.cli._output`).

An interrupted command (130, 143) ends at once when :func:`~cobot_design.cli.main`
returns, its streams flushed, without the interpreter's finalization: that took 0.5-1 s
after a ``tune`` of 1500 s scenarios (its objects freed one by one), 2-3 s under load,
beyond the 2 s an interrupt may take. Nothing is left to do then: the outputs are in
place or left as they were, the staging folder and the lock are removed, the engine is
closed (context managers and ``finally`` blocks, all run before ``main`` returns), and
the ``atexit`` functions are run first (the private cache folder's removal).
"""

import atexit
import os
import sys

if __name__ == "__main__":
    try:
        from .cli import main

        code = main()
    except KeyboardInterrupt:  # in the command line's import (nothing done yet) or after
        print("cobot-design: interrupted", file=sys.stderr)
        code = 130
    if code in (130, 143):  # interrupted: end now (module notes)
        atexit._run_exitfuncs()  # what was registered still runs (the private cache folder)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
