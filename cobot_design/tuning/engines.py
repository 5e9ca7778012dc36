"""Where the runs go: threads on this machine, or Dask workers on one or more machines.

An :class:`Engine` maps a function over items and returns the results in order. The
tuning layer maps :func:`~cobot_design.tuning.problem.run_scenario` over tasks of one
scenario and ``k`` gain vectors each (plain data in, metrics dicts out), so a result
depends only on the task, never on the engine or the number of workers.

- :class:`ThreadEngine` (the default): a thread pool on this machine. The compiled loop
  releases the GIL, so threads run simulations in parallel.
- :class:`DaskEngine`: a ``distributed`` client, either of a ``LocalCluster`` of ``N``
  single-threaded worker processes (``"local:N"``) or of a running scheduler
  (``"tcp://host:port"``, or ``"tls://host:port"`` with a ``security``). Workers import
  this package and build or load the compiled loop from their own cache
  (``COBOT_DESIGN_CACHE``, inherited by local workers); the paths, controllers, humans
  and sensing presets registered in this process that the tasks name travel with them
  (:mod:`~cobot_design.tuning.registrations`).

A scheduler is a trusted party: connecting to one runs the code it sends (the client
unpickles what the workers return), so only the command line or the Python API may name
one, never a configuration file. For a cluster on other machines use TLS: pass
``security=distributed.security.Security(tls_ca_file=..., tls_client_cert=...,
tls_client_key=..., require_encryption=True)`` (or ``tune --tls-ca/--tls-cert/--tls-key``)
and a ``tls://`` address, so that the client talks only to a scheduler whose certificate
the CA signed. What the workers return is checked before it enters a cost
(:mod:`~cobot_design.tuning.worker_results`), naming the worker
(:attr:`DaskEngine.last_workers`).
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
#: Most threads (``threads:N``) or local worker processes (``local:N``) an engine
#: starts: ``local:99999`` started processes until the machine stalled.
MAX_WORKERS = 256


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
        if workers > MAX_WORKERS:
            raise ValueError(f"workers = {workers!r} is more than {MAX_WORKERS}")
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
        each (closed by :meth:`close`); ``"tcp://host:port"`` or ``"tls://host:port"``
        connects to a running scheduler (trusted: module notes).
    security : distributed.security.Security, optional
        TLS settings (module notes); required by a ``tls://`` address, refused with a
        ``tcp://`` one (which is never encrypted); with ``"local:N"`` the local cluster
        uses them too.

    Attributes
    ----------
    last_workers : list of tuple of str
        After :meth:`map`, the address of the worker(s) that computed each item.

    Raises
    ------
    ValueError
        A malformed address or security, or a scheduler that cannot be reached within
        :data:`CONNECT_TIMEOUT_S` seconds (naming the address).
    """

    def __init__(self, address: str, security: Any = None) -> None:
        import distributed
        from distributed.security import Security

        self.address = address
        self._cluster = None
        self.client: distributed.Client | None = None
        self.last_workers: list[tuple[str, ...]] = []
        if security is not None and not isinstance(security, Security):
            raise ValueError(
                f"security must be a distributed.security.Security, got {type(security).__name__}"
            )
        m = re.fullmatch(r"local:(\d+)", address) if isinstance(address, str) else None
        remote = isinstance(address, str) and re.fullmatch(r"(tcp|tls)://[^\s:/]+:\d+", address)
        if m:
            n = int(m.group(1))
            if not 1 <= n <= MAX_WORKERS:
                raise ValueError(
                    f"scheduler address {address!r}: the workers must be 1 to {MAX_WORKERS}"
                )
            tls = {} if security is None else {"security": security, "protocol": "tls://"}
            self._cluster = distributed.LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,
                **tls,
            )
            self.client = distributed.Client(self._cluster, security=security)
        elif remote:
            if address.startswith("tls://") and security is None:
                raise ValueError(
                    f"scheduler {address!r}: a tls:// address needs TLS settings "
                    f"(security=..., or --tls-ca/--tls-cert/--tls-key)"
                )
            if address.startswith("tcp://") and security is not None:
                raise ValueError(
                    f"scheduler {address!r}: TLS settings were given for an unencrypted "
                    f"tcp:// address; use tls://{address[6:]}"
                )
            try:
                self.client = distributed.Client(
                    address, timeout=f"{CONNECT_TIMEOUT_S}s", security=security
                )
            except (OSError, TimeoutError) as exc:
                raise ValueError(
                    f"scheduler {address!r} cannot be reached within "
                    f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__})"
                ) from None
        else:
            raise ValueError(
                f"scheduler address must be 'local:N', 'tcp://host:port' or "
                f"'tls://host:port', got {address!r}"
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
        from .registrations import with_registrations

        fn = with_registrations(fn, items)  # what this process registered, to the workers
        futures = self.client.map(fn, items, pure=False)
        results = self.client.gather(futures)
        try:  # who computed what, for the checks' messages (worker_results)
            who = self.client.who_has(futures)
            self.last_workers = [tuple(who.get(f.key, ())) for f in futures]
        except Exception:  # noqa: BLE001 - best effort: the results stand without names
            self.last_workers = []
        return results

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


def get_engine(spec: str | Engine | None = None, security: Any = None) -> Engine:
    """An engine from a spec.

    Parameters
    ----------
    spec : str or Engine or None
        ``None`` or ``"threads"``: :class:`ThreadEngine` with one thread per CPU;
        ``"threads:N"``: ``N`` threads; ``"local:N"``, ``"tcp://host:port"`` or
        ``"tls://host:port"``: :class:`DaskEngine`; an engine is returned as is.
    security : distributed.security.Security, optional
        TLS settings of a :class:`DaskEngine` (refused for threads).

    Returns
    -------
    Engine

    Raises
    ------
    ValueError
        An unknown spec, or an unreachable scheduler.
    """
    dask = isinstance(spec, str) and spec.startswith(("local:", "tcp://", "tls://"))
    if security is not None and not dask:
        raise ValueError(
            f"TLS settings apply to a Dask scheduler (local:N, tls://host:port), not {spec!r}"
        )
    if spec is None or spec == "threads":
        return ThreadEngine()
    if isinstance(spec, Engine) and not isinstance(spec, str):
        return spec
    if isinstance(spec, str):
        m = re.fullmatch(r"threads:(\d+)", spec)
        if m:
            return ThreadEngine(int(m.group(1)))
        if dask:
            return DaskEngine(spec, security=security)
    raise ValueError(
        f"engine must be 'threads', 'threads:N', 'local:N', 'tcp://host:port' or "
        f"'tls://host:port', got {spec!r}"
    )
