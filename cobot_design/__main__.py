"""``python -m cobot_design`` runs the command line (importing this module does not).

A ``SIGINT`` or ``SIGTERM`` that comes before :func:`cobot_design.cli.main` handles
them (while the interpreter starts, tens of milliseconds, before any input is read) or
after it returned (every output in place) ends the process with the signal's default
code; no output can be partial either way (:mod:`cobot_design.cli._output`).
"""

import sys

if __name__ == "__main__":
    try:
        from .cli import main
    except KeyboardInterrupt:  # Ctrl-C while the command line imports: nothing done yet
        print("cobot-design: interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(main())
