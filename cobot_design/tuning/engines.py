"""Where the runs go: threads on this machine, or Dask workers on one or more machines.

An :class:`Engine` maps a function over items and returns the results in order. The
tuning layer maps :func:`~cobot_design.tuning.problem.run_scenario` over tasks of one
scenario and ``k`` gain vectors each (plain data in, metrics dicts out), so a result
depends only on the task, never on the engine or the number of workers.

- :class:`ThreadEngine` (the default): a thread pool on this machine. The compiled loop
  releases the GIL, so threads run simulations in parallel.
- :class:`DaskEngine`: a ``distributed`` client, either of a ``LocalCluster`` of ``N``
  single-threaded worker processes (``"local:N"``) or of a running scheduler
  (``"tcp://host:port"``). Workers import this package and build or load the compiled
  loop from their own cache (``COBOT_DESIGN_CACHE``, inherited by local workers).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

from .._threads import map_in_threads

__all__ = ["Engine", "ThreadEngine", "DaskEngine", "get_engine"]

#: Seconds to wait for a scheduler before reporting it unreachable.
CONNECT_TIMEOUT_S = 5.0


@runtime_checkable
class Engine(Protocol):
    """Maps a function over items, keeping their order."""

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``[fn(item) for item in items]``, computed by the engine's workers.

        Parameters
        ----------
        fn : callable
            A module-level (picklable) function of one argument.
        items : sequence
            Its arguments (picklable plain data).

        Returns
        -------
        list
            The results, in the order of ``items``.
        """
        ...

    def close(self) -> None:
        """Release the workers (the engine cannot be used afterwards)."""
        ...


class ThreadEngine:
    """A thread pool on this machine.

    Parameters
    ----------
    workers : int, optional
        Threads (default: the number of CPUs).
    """

    def __init__(self, workers: int | None = None) -> None:
        if workers is None:
            workers = os.cpu_count() or 1
        if isinstance(workers, bool) or not float(workers).is_integer() or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        self.workers = int(workers)

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """Run ``fn`` over ``items`` in threads (see :meth:`Engine.map`).

        Parameters
        ----------
        fn : callable
        items : sequence

        Returns
        -------
        list
        """
        items = list(items)
        if self.workers == 1 or len(items) <= 1:
            return [fn(it) for it in items]
        return map_in_threads(fn, items, self.workers)  # interruptible (_threads)

    def close(self) -> None:
        """Nothing to release (threads live for one :meth:`map`)."""

    def __enter__(self) -> ThreadEngine:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ThreadEngine(workers={self.workers})"


class DaskEngine:
    """A Dask ``distributed`` client (module notes).

    Parameters
    ----------
    address : str
        ``"local:N"`` starts a ``LocalCluster`` of ``N`` worker processes with one thread
        each (closed by :meth:`close`); ``"tcp://host:port"`` connects to a running
        scheduler.

    Raises
    ------
    ValueError
        A malformed address, or a scheduler that cannot be reached within
        :data:`CONNECT_TIMEOUT_S` seconds (naming the address).
    """

    def __init__(self, address: str) -> None:
        import distributed

        self.address = address
        self._cluster = None
        self.client: distributed.Client | None = None
        m = re.fullmatch(r"local:(\d+)", address) if isinstance(address, str) else None
        if m:
            n = int(m.group(1))
            if n < 1:
                raise ValueError(f"scheduler address {address!r}: need at least 1 worker")
            self._cluster = distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,
            )
            self.client = distributed.Client(self._cluster)
        elif isinstance(address, str) and re.fullmatch(r"tcp://[^\s:/]+:\d+", address):
            try:
                self.client = distributed.Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError) as exc:
                raise ValueError(
                    f"scheduler {address!r} cannot be reached within "
                    f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__})"
                ) from None
        else:
            raise ValueError(
                f"scheduler address must be 'local:N' or 'tcp://host:port', got {address!r}"
            )

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """Run ``fn`` over ``items`` on the workers (see :meth:`Engine.map`).

        Parameters
        ----------
        fn : callable
        items : sequence

        Returns
        -------
        list
        """
        items = list(items)
        if not items:
            return []
        if self.client is None:
            raise RuntimeError("this engine was closed")
        futures = self.client.map(fn, items, pure=False)
        return self.client.gather(futures)

    def close(self) -> None:
        """Close the client and, for ``"local:N"``, shut the cluster down."""
        client, cluster = getattr(self, "client", None), self._cluster
        self._cluster = None
        if client is not None:
            client.close()
            self.client = None
        if cluster is not None:
            cluster.close()

    def __enter__(self) -> DaskEngine:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"DaskEngine({self.address!r})"


def get_engine(spec: str | Engine | None = None) -> Engine:
    """An engine from a spec.

    Parameters
    ----------
    spec : str or Engine or None
        ``None`` or ``"threads"``: :class:`ThreadEngine` with one thread per CPU;
        ``"threads:N"``: ``N`` threads; ``"local:N"`` or ``"tcp://host:port"``:
        :class:`DaskEngine`; an engine is returned as is.

    Returns
    -------
    Engine

    Raises
    ------
    ValueError
        An unknown spec, or an unreachable scheduler.
    """
    if spec is None or spec == "threads":
        return ThreadEngine()
    if isinstance(spec, Engine) and not isinstance(spec, str):
        return spec
    if isinstance(spec, str):
        m = re.fullmatch(r"threads:(\d+)", spec)
        if m:
            return ThreadEngine(int(m.group(1)))
        if spec.startswith(("local:", "tcp://")):
            return DaskEngine(spec)
    raise ValueError(
        f"engine must be 'threads', 'threads:N', 'local:N' or 'tcp://host:port', got {spec!r}"
    )
