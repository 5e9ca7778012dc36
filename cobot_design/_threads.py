"""One lock for CasADi graph construction, which is not thread-safe.

Building CasADi expressions and Functions (SX/MX graphs, ``map``, ``cse``, code
generation) from several threads at once corrupts CasADi's shared state: a batch of
tuning scenarios of different structures, built in worker threads, crashed the process
(``malloc(): unaligned fastbin chunk detected``; a Jupyter kernel died). Every place
that may build a graph in a worker thread holds :data:`CASADI_LOCK`; evaluating
existing Functions and running compiled loops needs no lock and runs in parallel.
"""

from __future__ import annotations

import threading

__all__ = ["CASADI_LOCK"]

#: Re-entrant: a builder may call another (``prepare`` -> ``get_simulator``).
CASADI_LOCK = threading.RLock()
