"""``python -m cobot_design`` runs the command line (importing this module does not)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
