"""One lock for CasADi graph construction, which is not thread-safe.

Building CasADi expressions and Functions (SX/MX graphs, ``map``, ``cse``, code
generation) from several threads at once corrupts CasADi's shared state: a batch of
tuning scenarios of different structures, built in worker threads, crashed the process
(``malloc(): unaligned fastbin chunk detected``; a Jupyter kernel died). Every place
that may build a graph in a worker thread holds :data:`CASADI_LOCK`; evaluating
existing Functions and running compiled loops needs no lock and runs in parallel.

:data:`STOP_RUNS` is how an interrupt reaches runs in worker threads: an engine whose
``map`` is interrupted (Ctrl-C, ``SIGTERM``) sets it, long simulations check it between
blocks of samples and raise :class:`RunCancelled`, and the engine clears it once its
workers have stopped. A thread cannot be interrupted otherwise: without it a tuning run
of 6000 s scenarios took 105 s to exit after Ctrl-C.
"""

from __future__ import annotations

import threading

__all__ = ["CASADI_LOCK", "STOP_RUNS", "RunCancelled"]

#: Re-entrant: a builder may call another (``prepare`` -> ``get_simulator``).
CASADI_LOCK = threading.RLock()

#: Set while an interrupted engine stops its workers (module notes).
STOP_RUNS = threading.Event()


class RunCancelled(RuntimeError):
    """A simulation stopped between two blocks because :data:`STOP_RUNS` was set."""
