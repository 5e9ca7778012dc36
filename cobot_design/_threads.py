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

import functools
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from typing import Any, TypeVar

_T = TypeVar("_T")

__all__ = ["CASADI_LOCK", "STOP_RUNS", "RunCancelled", "builds_graphs", "map_in_threads"]

#: Re-entrant: a builder may call another (``prepare`` -> ``get_simulator``).
CASADI_LOCK = threading.RLock()


def builds_graphs(fn: Callable[..., _T]) -> Callable[..., _T]:
    """Decorate a function that builds CasADi graphs: it runs holding :data:`CASADI_LOCK`.

    Parameters
    ----------
    fn : callable
        A builder (SX symbols, Jacobians, Functions, ``map``, code generation).

    Returns
    -------
    callable
        ``fn`` with the lock held around each call (re-entrant: builders may nest).
    """

    @functools.wraps(fn)
    def locked(*args: Any, **kwargs: Any) -> _T:
        with CASADI_LOCK:
            return fn(*args, **kwargs)

    return locked


#: Set while an interrupted engine stops its workers (module notes).
STOP_RUNS = threading.Event()


class RunCancelled(RuntimeError):
    """A simulation stopped between two blocks because :data:`STOP_RUNS` was set."""


def map_in_threads(fn: Callable[[Any], _T], items: Iterable[Any], workers: int) -> list[_T]:
    """``[fn(item) for item in items]`` in up to ``workers`` threads, in order.

    An interrupt (Ctrl-C, or ``SIGTERM`` raised as an exception by the CLI) or a run's
    error stops the map at once: queued items never start, running ones stop at their
    next block (:data:`STOP_RUNS`), then the error is raised. The caller waits in steps
    of 0.25 s, so a signal's handler runs while the workers compute.

    Parameters
    ----------
    fn : callable
        Function of one item.
    items : iterable
        Its arguments.
    workers : int
        Threads (>= 1).

    Returns
    -------
    list
        The results, in the order of ``items``.
    """
    items = list(items)
    ex = ThreadPoolExecutor(max_workers=max(1, min(workers, len(items))))
    try:
        futures = [ex.submit(fn, it) for it in items]
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=0.25, return_when=FIRST_EXCEPTION)
            if any(f.exception() is not None for f in done):
                break
        return [f.result() for f in futures]  # raises the first run's error
    except BaseException:
        ex.shutdown(wait=False, cancel_futures=True)  # first, so no worker takes one
        STOP_RUNS.set()
        try:
            ex.shutdown(wait=True)
        finally:
            STOP_RUNS.clear()
        raise
    finally:
        ex.shutdown(wait=True)
