"""Paths by name: the one registry of named paths, for the API, the configuration and the CLI.

:data:`PATHS` maps a name to a :class:`~cobot_design.paths.curves.Curve` or to a factory
returning one; the paper's circle (Eq. 11) and ellipse (Eq. 12) are its built-in
entries, and :func:`register_path` adds more. Every place that takes a path by name
reads it through :func:`get_path` (or :func:`is_path_name` to tell a name from a file):
``simulate(path=...)`` and everything that prepares a run, the tuning scenarios and
configuration files (``path = "name"``), and the command line's ``--path``. A
generated-path spec ``"generated:<family>:<seed>[:key=value...]"``
(:mod:`~cobot_design.paths.generate`) is a name too, of a drawn path; any other string
is a waypoint file (:func:`~cobot_design.paths.curves.load_curve`).

A name is letters, digits, ``-`` and ``_``, starting with a letter, and not
``"generated"``: it has no ``:`` (kept for generated-path specs) and no ``.`` or ``/``
(it never reads as a file).
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable
from dataclasses import replace

from .._threads import CASADI_LOCK
from .curves import Curve, from_experiment
from .generate import SPEC_PREFIX, generated_curve, is_generated
from .presets import PAPER_DURATIONS

__all__ = [
    "PATHS",
    "PathFactory",
    "register_path",
    "get_path",
    "is_path_name",
    "path_names",
    "path_duration",
    "path_fingerprint",
]

#: A path factory: called with no arguments, it returns a new :class:`Curve`.
PathFactory = Callable[[], Curve]

#: What a path name may be (module notes).
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")


class _PaperPath:
    """The factory of one of the paper's presets; its duration is known without graphs."""

    def __init__(self, name: str) -> None:
        self.name, self.t_f = name, PAPER_DURATIONS[name]

    def __call__(self) -> Curve:
        return from_experiment(self.name)

    def __repr__(self) -> str:
        return f"paper preset {self.name!r}"


#: The registered paths, by name: a :class:`Curve`, or a factory of one (called once, on
#: first use, its curve then shared). :func:`register_path` adds to it.
PATHS: dict[str, Curve | PathFactory] = {name: _PaperPath(name) for name in PAPER_DURATIONS}

# the curve each factory made, with the factory that made it (a re-registration makes anew)
_MADE: dict[str, tuple[object, Curve]] = {}
_LOCK = threading.Lock()


def register_path(name: str, path: Curve | PathFactory, *, overwrite: bool = False) -> None:
    """Register a path under ``name``.

    Parameters
    ----------
    name : str
        The name :func:`get_path` (and ``simulate(path=name)``, a scenario's ``path``,
        ``--path``) will know it by: letters, digits, ``-`` and ``_``, starting with a
        letter (module notes).
    path : Curve or callable
        The curve, or a factory called with no arguments on first use that returns
        one (a lazy registration builds no CasADi graph until the path is run).
    overwrite : bool
        Replace a path already registered under ``name`` (the paper's included);
        without it a taken name is refused, as the other registries do.

    Raises
    ------
    ValueError
        ``name`` not a well-formed name (module notes), ``path`` neither a
        :class:`Curve` nor callable, or the name taken (and not ``overwrite``).

    Examples
    --------
    >>> import casadi as ca
    >>> from cobot_design.paths import parametric_curve
    >>> register_path("small-loop", lambda: parametric_curve(
    ...     lambda s: ca.vertcat(0.45 + 0.03 * ca.cos(s), 0.03 * ca.sin(s)),
    ...     0.0, 2 * ca.pi, t_f=20.0, closed=True, name="small-loop"))
    >>> get_path("small-loop").closed
    True
    >>> register_path("small-loop", get_path("circle"))
    Traceback (most recent call last):
    ...
    ValueError: path 'small-loop' is already registered (overwrite=True replaces it)
    >>> del PATHS["small-loop"]
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or is_generated(name):
        raise ValueError(
            f"path name must be letters, digits, '-' or '_' starting with a letter, not "
            f"{SPEC_PREFIX!r} (no ':', '.' or '/': those are generated-path specs and "
            f"files), got {name!r}"
        )
    if not isinstance(path, Curve) and not callable(path):
        raise ValueError(
            f"path {name!r}: must be a Curve or a factory returning one, got "
            f"{type(path).__name__} {path!r:.60}"
        )
    if name in PATHS and not overwrite:
        raise ValueError(f"path {name!r} is already registered (overwrite=True replaces it)")
    PATHS[name] = path


def is_path_name(path: object) -> bool:
    """Whether ``path`` names a path: a registered name or a generated-path spec.

    Parameters
    ----------
    path : object

    Returns
    -------
    bool
        True for a key of :data:`PATHS` and for any string starting ``"generated:"``
        (well-formed or not: :func:`get_path` checks the rest); False for anything else
        (a waypoint file, a Curve).
    """
    return isinstance(path, str) and (path in PATHS or is_generated(path))


def path_names() -> tuple[str, ...]:
    """The registered path names, sorted.

    Returns
    -------
    tuple of str
    """
    return tuple(sorted(PATHS))


def _unknown(name: object) -> ValueError:
    return ValueError(
        f"unknown path {name!r}; choose one of {list(path_names())} or a generated-path "
        f"spec 'generated:<family>:<seed>'"
    )


def get_path(name: str) -> Curve:
    """The :class:`Curve` a name names: a registered path or a generated-path spec.

    Parameters
    ----------
    name : str
        A key of :data:`PATHS` or ``"generated:<family>:<seed>[:key=value...]"``.

    Returns
    -------
    Curve
        Named ``name`` (a registered curve of another name is a copy renamed, so that
        a result's ``metadata["path"]`` resolves again; its graph and
        :attr:`~cobot_design.paths.curves.Curve.key` are the curve's). Shared: a
        factory is called once per registration (holding
        :data:`~cobot_design._threads.CASADI_LOCK`), a generated curve is cached by its
        spec.

    Raises
    ------
    ValueError
        An unknown name (listing the registered ones), a malformed spec (naming it),
        or a factory that fails or does not return a Curve (naming the path).
    """
    if is_generated(name):
        return generated_curve(str(name))
    entry = PATHS.get(name) if isinstance(name, str) else None
    if entry is None:
        raise _unknown(name)
    with CASADI_LOCK:  # one builder at a time; a second caller finds it made
        with _LOCK:
            made = _MADE.get(name)
        if made is not None and made[0] is entry:
            return made[1]
        curve = entry if isinstance(entry, Curve) else _call(name, entry)
        if curve.name != name:  # results record the name they can be resolved by again
            curve = replace(curve, name=name)
        with _LOCK:
            _MADE[name] = (entry, curve)
        return curve


def _call(name: str, factory: PathFactory) -> Curve:
    try:
        curve = factory()
    except Exception as exc:  # the user's factory: any error, named in one line
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        raise ValueError(f"path {name!r}: its factory failed ({text[:200]})") from None
    if not isinstance(curve, Curve):
        raise ValueError(
            f"path {name!r}: its factory must return a Curve, got "
            f"{type(curve).__name__} {curve!r:.60}"
        )
    return curve


def path_duration(name: str) -> float:
    """The default traversal time of a registered path, s (its curve's ``t_f``).

    The paper's presets give theirs without building a CasADi graph (30 s circle,
    20 s ellipse); another registered path is built (:func:`get_path`).

    Parameters
    ----------
    name : str
        A key of :data:`PATHS`.

    Returns
    -------
    float
        Seconds.

    Raises
    ------
    ValueError
        See :func:`get_path`.
    """
    entry = PATHS.get(name) if isinstance(name, str) else None
    if isinstance(entry, _PaperPath):
        return entry.t_f
    if entry is None:
        raise _unknown(name)
    return get_path(name).t_f


def path_fingerprint(name: str) -> str | None:
    """What a run on a named path depends on beyond the name, for fingerprints.

    Parameters
    ----------
    name : str
        A key of :data:`PATHS` or a generated-path spec.

    Returns
    -------
    str or None
        ``None`` for the paper's presets as built in and for a generated-path spec
        (the name and the package version fix them); for another registered path, its
        curve's :attr:`~cobot_design.paths.curves.Curve.key` (a re-registered curve
        is another fingerprint).

    Raises
    ------
    ValueError
        See :func:`get_path`.
    """
    if is_generated(name) or isinstance(PATHS.get(name), _PaperPath):
        return None
    return get_path(name).key
