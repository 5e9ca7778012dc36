"""Where a benchmark ran: the fields every benchmark's ``--json`` output starts with."""

from __future__ import annotations

import os
import platform
from typing import Any

import casadi as ca


def machine_record(benchmark: str) -> dict[str, Any]:
    """The benchmark's name, the machine, its load at the end and the versions measured.

    Parameters
    ----------
    benchmark : str
        The script's name (``"bench_model"``...).

    Returns
    -------
    dict
        ``benchmark``, ``machine``, ``cpus``, ``load_average`` (1, 5 and 15 min),
        ``python``, ``casadi``.
    """
    return {
        "benchmark": benchmark,
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpus": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "python": platform.python_version(),
        "casadi": ca.__version__,
    }
