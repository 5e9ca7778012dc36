"""Versions of the libraries whose output the package records (generated C, cache keys).

Package-private (``_versions``): imported by any module of ``cobot_design``; not API.
"""

from __future__ import annotations

import casadi as ca


def casadi_version() -> str:
    """The installed CasADi's version (read on each call: tests may patch it).

    Returns
    -------
    str
        ``casadi.__version__``, written into generated C and compiled-loop cache keys.
    """
    return str(ca.__version__)  # type: ignore[attr-defined]  # casadi's stubs omit it
