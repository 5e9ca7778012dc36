"""The model's CasADi Functions cached on disk, so a process that finds them skips SymPy.

:func:`~cobot_design.codegen.model_functions.model_functions_for` derives the N-link
model with SymPy and translates it into CasADi Functions (~0.3 s, plus ~0.4-1.6 s to
import SymPy). This module keeps the result in the compiled-loop cache folder, one file
per N, written with :meth:`casadi.Function.serialize` and read back with
:meth:`casadi.Function.deserialize` (exact: the same expression graph, the same
constants, bit for bit).

Key
    The file name carries N and a SHA-256 of what determines the Functions: the
    package version, the CasADi version, SymPy's (its ``release.py``, read without
    importing SymPy), and the bytes of the source files that derive and translate the
    model (:data:`KEY_SOURCES`), so an edit of the derivation or the translation makes
    a new file.
Rules
    Those of :mod:`cobot_design._cache` (private folder, digest record written when
    the file is built, verification before use, atomic publication, builders' lock).
    A file that fails verification or does not decode is not used: the model is
    derived again and the file replaced, with a :class:`RuntimeWarning`. When the
    folder is refused or cannot be written the model is derived for the process and
    nothing is stored (silently: the compiled loop reports the folder).
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from .. import _cache
from .._version import __version__
from .._versions import casadi_version
from .model_functions import ModelFunctions

__all__ = ["KEY_SOURCES", "cache_key", "cached_model_functions", "file_name"]

#: The files, relative to the package, whose bytes determine the Functions.
KEY_SOURCES = (
    "symbolic/derive.py",
    "codegen/model_functions.py",
    "codegen/sympy_to_casadi.py",
    "params.py",
)
_PKG = Path(__file__).resolve().parents[1]
_FORMAT = 1
#: Largest model-function file accepted from the cache, bytes (N = 2: ~50 kB).
MAX_FILE_BYTES = 1 << 28
_WHAT = "model-function file"


def _sympy_version() -> str:
    """SymPy's ``release.py`` (its ``__version__``) as text; ``"unknown"`` if absent.

    Found without importing SymPy or ``importlib.metadata`` (30-50 ms of a warm process).
    """
    spec = importlib.util.find_spec("sympy")
    if spec is None or not spec.submodule_search_locations:
        return "unknown"
    try:
        path = Path(next(iter(spec.submodule_search_locations))) / "release.py"
        return path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return "unknown"


def cache_key(n_links: int) -> str:
    """SHA-256 of what determines the N-link model's Functions.

    Parameters
    ----------
    n_links : int
        Number of links N.

    Returns
    -------
    str
        64 hex digits over N, the format, the package, CasADi and SymPy versions and
        the bytes of :data:`KEY_SOURCES` (read from the package folder).
    """
    h = hashlib.sha256()
    head = {
        "n_links": int(n_links),
        "format": _FORMAT,
        "cobot_design": __version__,
        "casadi": casadi_version(),
        "sympy": _sympy_version(),
    }
    h.update(json.dumps(head, sort_keys=True).encode())
    for rel in KEY_SOURCES:
        data = (_PKG / rel).read_bytes()
        h.update(f"\0{rel}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def file_name(n_links: int) -> str:
    """Name of the N-link model's file in the cache folder.

    Parameters
    ----------
    n_links : int
        Number of links N.

    Returns
    -------
    str
        ``model_functions_N<N>_<first 16 hex digits of the key>.casadi``.
    """
    return f"model_functions_N{int(n_links)}_{cache_key(n_links)[:16]}.casadi"


def _encode(mf: ModelFunctions) -> bytes:
    return json.dumps(
        {
            "format": _FORMAT,
            "n_links": mf.n_links,
            "n_gears": mf.n_gears,
            "param_names": list(mf.param_names),
            "functions": {name: f.serialize() for name, f in mf.functions.items()},
        }
    ).encode("ascii")


def _decode(data: bytes, n_links: int) -> ModelFunctions:
    """The Functions in ``data``; ValueError if it is not a file of the N-link model."""
    try:
        doc = json.loads(data.decode("ascii"))
        ok = (
            isinstance(doc, dict)
            and doc.get("format") == _FORMAT
            and doc.get("n_links") == n_links
            and doc.get("n_gears") == n_links - 1
            and isinstance(doc.get("param_names"), list)
            and all(isinstance(s, str) for s in doc["param_names"])
            and isinstance(doc.get("functions"), dict)
            and all(isinstance(v, str) for v in doc["functions"].values())
        )
        if not ok:
            raise TypeError("not a model-function file of this N")
        fns = {str(k): ca.Function.deserialize(v) for k, v in doc["functions"].items()}
    except (UnicodeDecodeError, ValueError, RuntimeError, TypeError) as exc:
        raise ValueError(f"does not decode ({exc})") from None
    n_p = len(doc["param_names"])
    for name, f in fns.items():
        if f.name() != name or f.name_in(f.n_in() - 1) != "p" or f.numel_in(f.n_in() - 1) != n_p:
            raise ValueError(f"function {name!r} does not match its parameters")
    return ModelFunctions(
        n_links=n_links, n_gears=n_links - 1, param_names=list(doc["param_names"]), functions=fns
    )


def cached_model_functions(n_links: int, build: Callable[[], ModelFunctions]) -> ModelFunctions:
    """The N-link model's Functions from the cache, or ``build()`` and store them.

    Parameters
    ----------
    n_links : int
        Number of links N.
    build : callable
        Derives and translates the model (imports SymPy); called only when the cache
        has no verified, decodable file for this key.

    Returns
    -------
    ModelFunctions

    Warns
    -----
    RuntimeWarning
        A cached file was refused (planted, corrupt, not ours, or not decodable) and
        is rebuilt.
    """
    return _cache.cached_value(
        file_name(n_links),
        build,
        _encode,
        lambda data: _decode(data, n_links),
        limit=MAX_FILE_BYTES,
        what=_WHAT,
        label="model functions",
        again="deriving them again",
        stacklevel=3,
    )
