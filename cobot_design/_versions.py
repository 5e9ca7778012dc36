"""Versions of the libraries whose output the package records (generated C, cache keys).

Package-private (``_versions``): imported by any module of ``cobot_design``; not API.
"""

from __future__ import annotations

import casadi as ca

#: The installed CasADi's version, written into generated C and compiled-loop cache keys.
CASADI_VERSION: str = ca.__version__  # type: ignore[attr-defined]  # casadi's stubs omit it
