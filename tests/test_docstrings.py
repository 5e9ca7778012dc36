"""The public API is documented in numpydoc and typed (docs/design-notes.md, conventions).

For every module of ``cobot_design`` and every name in its ``__all__``: a docstring; for
functions and methods with parameters, a ``Parameters`` section naming each of them; a
``Returns`` (or ``Yields``) section when the annotation says something is returned; an
annotation on every parameter and on the return. Classes may document their constructor
parameters in the class docstring (``Parameters``, or ``Attributes`` for dataclass
fields); a method that overrides a documented method of a ``cobot_design`` base class
may inherit its sections. Modeled on python-control's ``control/tests/docstrings_test.py``.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import Any

import pytest
from numpydoc.docscrape import NumpyDocString

import cobot_design

# Modules exempt from the numpydoc and type checks (docstring present only). Empty:
# the simulator, path-indexed references and hold-ratio controller have landed.
STILL_MOVING: set[str] = set()

_EMPTY = inspect.Parameter.empty
_SELF = {"self", "cls"}


def _modules() -> list[ModuleType]:
    mods = [cobot_design]
    for info in pkgutil.walk_packages(cobot_design.__path__, prefix="cobot_design."):
        mods.append(importlib.import_module(info.name))  # __main__ too: guarded, not run
    return mods


MODULES = _modules()


def _public_module(mod: ModuleType) -> bool:
    return not any(part.startswith("_") for part in mod.__name__.split("."))


_OWN = ("cobot_design", __name__)  # this module too, for the checker's own test below


def _own(obj: Any) -> bool:
    module = getattr(obj, "__module__", None) or ""
    return any(module == own or module.startswith(own + ".") for own in _OWN)


def _items() -> list[tuple[str, Any]]:
    """``(qualified name, object)`` for every function and class in an ``__all__``, once."""
    seen: dict[int, str] = {}
    out = []
    for mod in MODULES:
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or not _own(obj):
                continue  # constants, and names re-exported from elsewhere
            if id(obj) in seen:
                continue
            seen[id(obj)] = qual = f"{obj.__module__}.{obj.__qualname__}"
            out.append((qual, obj))
    return sorted(out)


ITEMS = _items()


def _moving(qual: str) -> bool:
    return any(qual == m or qual.startswith(m + ".") for m in STILL_MOVING)


def _methods(cls: type) -> Iterator[tuple[str, Callable[..., Any] | property]]:
    """Public methods and properties of ``cls`` and of its private cobot_design bases.

    Public bases are checked as items of their own.
    """
    seen = set()
    for klass in cls.__mro__:
        if not _own(klass) or (klass is not cls and not klass.__name__.startswith("_")):
            continue
        for name, attr in vars(klass).items():
            if name.startswith("_") or name in seen:
                continue
            if isinstance(attr, (staticmethod, classmethod)):
                attr = attr.__func__
            if inspect.isfunction(attr) or isinstance(attr, property):
                if isinstance(attr, property) or not _is_generated(klass, name):
                    seen.add(name)
                    yield f"{klass.__module__}.{klass.__qualname__}.{name}", attr


def _is_generated(klass: type, name: str) -> bool:
    """Methods written by ``dataclasses`` (none public) or by ``typing``."""
    return getattr(getattr(klass, name), "__module__", "") in ("dataclasses", "typing")


def _sections(doc: str | None) -> NumpyDocString:
    return NumpyDocString(doc or "")


def _documented_names(doc: NumpyDocString, *sections: str) -> set[str]:
    names = set()
    for section in sections:
        for param in doc[section]:
            for name in re.split(r"\s*,\s*", param.name.strip()):
                names.add(name.lstrip("*"))
    return names


def _returns_something(annotation: Any) -> bool:
    return annotation not in (_EMPTY, None, "None", type(None))


def _is_generator(annotation: Any) -> bool:
    text = annotation if isinstance(annotation, str) else repr(annotation)
    return bool(re.match(r"^(collections\.abc\.|typing\.)?(Iterator|Generator)\b", text))


def _signature(func: Callable[..., Any]) -> inspect.Signature:
    return inspect.signature(func, eval_str=False)


def _check_annotations(where: str, sig: inspect.Signature, *, init: bool = False) -> list[str]:
    problems = []
    for p in sig.parameters.values():
        if p.name not in _SELF and p.annotation is _EMPTY:
            problems.append(f"{where}: parameter {p.name!r} has no type annotation")
    if not init and sig.return_annotation is _EMPTY:
        problems.append(f"{where}: no return annotation")
    return problems


def _check_sections(
    where: str, sig: inspect.Signature, doc: NumpyDocString, *, returns: bool = True
) -> list[str]:
    problems = []
    params = [p.name for p in sig.parameters.values() if p.name not in _SELF]
    if params:
        documented = _documented_names(doc, "Parameters", "Other Parameters", "Attributes")
        if not doc["Parameters"] and not doc["Attributes"]:
            problems.append(f"{where}: no Parameters section for {params}")
        else:
            missing = [name for name in params if name not in documented]
            if missing:
                problems.append(f"{where}: Parameters does not name {missing}")
    if returns and _returns_something(sig.return_annotation):
        section = "Yields" if _is_generator(sig.return_annotation) else "Returns"
        if not doc["Returns"] and not doc["Yields"]:
            problems.append(f"{where}: returns {sig.return_annotation} but has no {section}")
    return problems


def _base_doc(cls: type, name: str) -> NumpyDocString | None:
    """Sections of the nearest cobot_design base-class method ``name`` that has any."""
    for klass in cls.__mro__[1:]:
        attr = vars(klass).get(name)
        if attr is not None and _own(klass):
            doc = _sections(inspect.getdoc(attr))
            if doc["Parameters"] or doc["Returns"] or doc["Yields"]:
                return doc
    return None


def _check_function(where: str, func: Callable[..., Any], owner: type | None = None) -> list[str]:
    if not (func.__doc__ or "").strip():
        return [f"{where}: no docstring"]
    sig = _signature(func)
    doc = _sections(func.__doc__)
    if owner is not None and not (doc["Parameters"] or doc["Returns"] or doc["Yields"]):
        doc = _base_doc(owner, func.__name__) or doc  # an override inheriting its sections
    return _check_annotations(where, sig) + _check_sections(where, sig, doc)


def _check_class(where: str, cls: type) -> list[str]:
    if not (cls.__doc__ or "").strip():
        return [f"{where}: no docstring"]
    problems: list[str] = []
    init = vars(cls).get("__init__")
    if init is not None and inspect.isfunction(init) and _own(init):
        sig = _signature(init)
        doc = _sections(cls.__doc__)
        if init.__doc__ and not (doc["Parameters"] or doc["Attributes"]):
            doc = _sections(init.__doc__)
        if not _is_generated(cls, "__init__"):
            problems += _check_annotations(f"{where}.__init__", sig, init=True)
        problems += _check_sections(f"{where} (constructor)", sig, doc, returns=False)
    for qual, attr in _methods(cls):
        if isinstance(attr, property):
            if not (attr.__doc__ or "").strip():
                problems.append(f"{qual}: property has no docstring")
            elif attr.fget is not None and "return" not in attr.fget.__annotations__:
                problems.append(f"{qual}: property has no return annotation")
        else:
            problems += _check_function(qual, attr, owner=cls)
    return problems


def test_public_modules_declare_all():
    missing = [m.__name__ for m in MODULES if _public_module(m) and not hasattr(m, "__all__")]
    assert not missing, f"modules without __all__: {missing}"


@pytest.mark.parametrize("mod", MODULES, ids=[m.__name__ for m in MODULES])
def test_module_docstring_and_all(mod):
    assert (mod.__doc__ or "").strip(), f"{mod.__name__} has no module docstring"
    for name in getattr(mod, "__all__", ()):
        assert hasattr(mod, name), f"{mod.__name__}.__all__ names {name!r}, which is missing"


@pytest.mark.parametrize(("qual", "obj"), ITEMS, ids=[q for q, _ in ITEMS])
def test_public_api_numpydoc_and_types(qual, obj):
    if _moving(qual):
        assert (obj.__doc__ or "").strip(), f"{qual}: no docstring"
        return
    problems = _check_class(qual, obj) if inspect.isclass(obj) else _check_function(qual, obj)
    assert not problems, "\n".join(problems)


def test_allow_list_is_current():
    # every entry names a real module, so a rename cannot silently widen the exemption
    names = {m.__name__ for m in MODULES}
    assert STILL_MOVING <= names, sorted(STILL_MOVING - names)


def _example(a: int, *args: float, key: str = "x", **kwargs: Any) -> int:
    """Document every parameter, varargs included.

    Parameters
    ----------
    a : int
        First.
    *args : float
        More.
    key : str
        A key.
    **kwargs
        Anything else.

    Returns
    -------
    int
        ``a``.
    """
    return a


@dataclasses.dataclass(frozen=True)
class _Result:
    """A result.

    Attributes
    ----------
    x : float
        A value.
    """

    x: float

    def doubled(self, factor: float = 2.0) -> float:
        """Scaled value: no Parameters section, so the checker must complain."""
        return self.x * factor


def test_checker_accepts_a_good_function_and_flags_a_bad_method():
    assert _check_function("_example", _example) == []
    problems = _check_class("_Result", _Result)
    assert any("no Parameters section for ['factor']" in p for p in problems), problems
    assert any("no Returns" in p for p in problems), problems
    assert not any("constructor" in p for p in problems), problems
