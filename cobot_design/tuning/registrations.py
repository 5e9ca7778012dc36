"""The registrations a task names, sent with it to worker processes (Dask).

A path, controller, human or sensing preset registered in this process
(:func:`~cobot_design.paths.register_path`,
:func:`~cobot_design.control.registry.register_controller`,
:func:`~cobot_design.simulation.human.register_human`,
:func:`~cobot_design.simulation.settings.register_sensing`) exists in this process only:
a worker process imports the package and knows the built-in names. The tuning tasks
name what they run (``controller``; the scenario's ``path``, ``human``, ``sensing``), so
:func:`with_registrations` pickles (``cloudpickle``) the registry entry of each name a
task uses and wraps the mapped function so that, in the worker, each entry whose
pickle differs from the worker's own entry of that name (a name it lacks, or one
overwritten here) is registered there first, once per worker process and entry. A
built-in the client left alone pickles to the same bytes on both sides and is not
touched.

An entry that cannot be pickled is refused here, naming it, before any task is sent.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Callable, Iterable, Mapping
from typing import Any

__all__ = ["WithRegistrations", "registrations_of", "with_registrations"]

#: Per worker process: the digest of the entry last applied for (kind, name).
_APPLIED: dict[tuple[str, str], bytes] = {}
_LOCK = threading.Lock()


def _registries() -> dict[str, tuple[Mapping[str, Any], Callable[[str, Any], Any]]]:
    """Per kind: the registry and how to register an entry in it (replacing one)."""
    from ..control.registry import CONTROLLERS, register_controller
    from ..paths.registry import PATHS, register_path
    from ..simulation.human import HUMANS, register_human
    from ..simulation.settings import SENSING_PRESETS, register_sensing

    return {
        "controller": (CONTROLLERS, lambda n, v: register_controller(n, v, overwrite=True)),
        "path": (PATHS, lambda n, v: register_path(n, v, overwrite=True)),
        "human": (HUMANS, lambda n, v: register_human(v, overwrite=True)),
        "sensing": (SENSING_PRESETS, lambda n, v: register_sensing(n, v, overwrite=True)),
    }


def _names(items: Iterable[Any]) -> set[tuple[str, str]]:
    """The (kind, name) pairs the tasks name: their controller and scenario's entries."""
    out: set[tuple[str, str]] = set()
    for task in items:
        if not isinstance(task, Mapping):
            continue
        if isinstance(task.get("controller"), str):
            out.add(("controller", task["controller"]))
        scenario = task.get("scenario")
        if isinstance(scenario, Mapping):
            for kind, key in (("path", "path"), ("human", "human"), ("sensing", "sensing")):
                if isinstance(scenario.get(key), str):
                    out.add((kind, scenario[key]))
    return out


def registrations_of(items: Iterable[Any]) -> tuple[tuple[str, str, bytes], ...]:
    """The pickled registry entries the tasks ``items`` name.

    Parameters
    ----------
    items : iterable
        Tasks: mappings with a ``controller`` name and a ``scenario`` dict
        (:meth:`~cobot_design.tuning.scenario.Scenario.to_dict`); others are skipped.

    Returns
    -------
    tuple of (str, str, bytes)
        ``(kind, name, pickle)`` for each registered name used, sorted; a name no
        registry holds (a waypoint file, a generated-path spec) is left out.

    Raises
    ------
    ValueError
        An entry that cannot be pickled, naming it.
    """
    import cloudpickle  # type: ignore[import-untyped]

    regs = _registries()
    out = []
    for kind, name in sorted(_names(items)):
        table = regs[kind][0]
        if name not in table:
            continue
        try:
            blob = cloudpickle.dumps(table[name])
        except Exception as exc:  # the user's object: any error, named in one line
            text = " ".join(f"{type(exc).__name__}: {exc}".split())
            raise ValueError(
                f"{kind} {name!r} is registered in this process only and cannot be sent "
                f"to the worker processes ({text[:200]}); register it in a module they "
                "import, or run on threads"
            ) from None
        out.append((kind, name, blob))
    return tuple(out)


def _apply(shipped: tuple[tuple[str, str, bytes], ...]) -> None:
    """In a worker: register each shipped entry the worker lacks or holds otherwise."""
    import cloudpickle

    if not shipped:
        return
    regs = _registries()
    with _LOCK:
        for kind, name, blob in shipped:
            digest = hashlib.sha256(blob).digest()
            if _APPLIED.get((kind, name)) == digest:
                continue
            table, register = regs[kind]
            current = table.get(name)
            if current is None or cloudpickle.dumps(current) != blob:
                register(name, cloudpickle.loads(blob))
            _APPLIED[(kind, name)] = digest


class WithRegistrations:
    """``fn`` run after the shipped registrations are in place (module notes).

    Parameters
    ----------
    fn : callable
        The task function (e.g. :func:`~cobot_design.tuning.problem.run_scenario`).
    shipped : tuple
        :func:`registrations_of` the tasks.
    """

    def __init__(self, fn: Callable[[Any], Any], shipped: tuple[tuple[str, str, bytes], ...]):
        self.fn, self.shipped = fn, shipped

    def __call__(self, item: Any) -> Any:
        """Register what is shipped (once per worker process), then run ``fn(item)``.

        Parameters
        ----------
        item : Any
            A task.

        Returns
        -------
        Any
            ``fn(item)``.
        """
        _apply(self.shipped)
        return self.fn(item)


def with_registrations(fn: Callable[[Any], Any], items: Iterable[Any]) -> Callable[[Any], Any]:
    """``fn``, carrying the registrations ``items`` name to the process that runs it.

    Parameters
    ----------
    fn : callable
        The task function.
    items : iterable
        The tasks it will be mapped over.

    Returns
    -------
    callable
        ``fn`` itself when no task names a registered entry, else a
        :class:`WithRegistrations`.

    Raises
    ------
    ValueError
        A registered entry that cannot be pickled (:func:`registrations_of`).
    """
    shipped = registrations_of(items)
    return WithRegistrations(fn, shipped) if shipped else fn
