"""The one registry of tuning methods: :func:`register_method`, read by everything else.

:func:`~cobot_design.tuning.methods.tune` dispatches through it; the configuration's
``method`` (:mod:`~cobot_design.tuning.config`), ``cobot-design tune --method`` and the
docs read its names. A method is a function

``method(problem, budget, *, engine, seed, callback, state, **options) -> TuningResult``

(the contract of :func:`~cobot_design.tuning.methods.tune`, whose notes describe the
built-in ones). Each module registers its own method when it is imported (the package
imports them all), so the registry imports no method module and the modules that
share :mod:`~cobot_design.tuning.methods`' bookkeeping form no cycle.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

from .._validate import unknown_keys

__all__ = ["TuningMethod", "METHODS", "register_method", "get_method", "method_names"]


@dataclass(frozen=True)
class TuningMethod:
    """A registered tuning method.

    Parameters
    ----------
    name : str
        Its name (``tune(problem, name, ...)``, ``method = "name"`` in a config).
    run : callable
        ``run(problem, budget, *, engine, seed, callback, state, **options)``, returning
        a :class:`~cobot_design.tuning.methods.TuningResult`.
    options : frozenset of str or None
        The option names it takes (checked before it runs, naming the unknown ones);
        ``None``: it checks its own.
    summary : str
        One line for listings (``--help``, docs).
    plans_by_budget : bool
        Whether the points it asks depend on its budget from the first iteration on (a
        sweep's grid, racing's start design and restarts): a resumed run then replays
        only with the budget it was recorded with.
    """

    name: str
    run: Callable[..., Any]
    options: frozenset[str] | None = None
    summary: str = ""
    plans_by_budget: bool = False

    def check_options(self, options: Collection[str]) -> None:
        """Refuse option names this method does not take.

        Parameters
        ----------
        options : collection of str
            The given option names.

        Raises
        ------
        ValueError
            Naming the unknown options and the allowed ones.
        """
        if self.options is None:
            return
        unknown = unknown_keys(options, self.options)
        if unknown:
            raise ValueError(
                f"unknown option(s) {unknown} for method {self.name!r}; "
                f"allowed: {sorted(self.options)}"
            )


#: The tuning methods by name, in registration order (:func:`register_method`).
METHODS: dict[str, TuningMethod] = {}


def register_method(
    name: str,
    run: Callable[..., Any],
    *,
    options: Collection[str] | None = None,
    summary: str = "",
    overwrite: bool = False,
    plans_by_budget: bool = False,
) -> TuningMethod:
    """Register a tuning method under ``name`` (the one list of methods).

    Parameters
    ----------
    name : str
        The method's name.
    run : callable
        ``run(problem, budget, *, engine, seed, callback, state, **options)`` returning a
        :class:`~cobot_design.tuning.methods.TuningResult` (module notes).
    options : collection of str, optional
        Option names it takes (checked by :func:`~cobot_design.tuning.methods.tune`);
        ``None``: the method checks its own.
    summary : str
        One line for listings.
    overwrite : bool
        Replace a method already registered under ``name``.
    plans_by_budget : bool
        The points it asks depend on its budget (:class:`TuningMethod`): ``tune
        --resume`` then refuses another budget before replaying.

    Returns
    -------
    TuningMethod
        The registered entry.

    Raises
    ------
    ValueError
        Empty or taken name (unless ``overwrite``), or ``run`` not callable.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"method name must be a non-empty string, got {name!r}")
    if not callable(run):
        raise ValueError(f"method {name!r}: run must be callable, got {run!r}")
    if name in METHODS and not overwrite:
        raise ValueError(f"tuning method {name!r} is already registered")
    entry = TuningMethod(
        name, run, None if options is None else frozenset(options), summary, plans_by_budget
    )
    METHODS[name] = entry
    return entry


def method_names() -> tuple[str, ...]:
    """Names of the registered methods, sorted.

    Returns
    -------
    tuple of str
    """
    return tuple(sorted(METHODS))


def get_method(name: str, where: str = "method") -> TuningMethod:
    """The registered method ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`METHODS`.
    where : str
        The field named in the message (e.g. ``"method"`` or ``"--method"``).

    Returns
    -------
    TuningMethod

    Raises
    ------
    ValueError
        ``"{where} must be one of [...], got ..."``.
    """
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise ValueError(f"{where} must be one of {list(method_names())}, got {name!r}") from None
