"""Text around the generated C: templates kept as files, the Makefile, the parameter note.

The fixed text of what :func:`~cobot_design.codegen.export_c` and
:func:`~cobot_design.deploy.export_controller_c` write beside the C code (``Makefile``,
``README.md``, the example ``main.c``) lives in ``templates/<file>.in`` of the package
that writes it (package data), filled with :class:`string.Template`: ``${name}`` is a
value, ``$$`` a literal ``$`` (the Makefile's ``$$(CC)``). :func:`render` refuses a
missing value (``KeyError``), so a template and its caller cannot drift apart silently.
"""

from __future__ import annotations

import functools
import string
from importlib import resources

from ..params import ChainParams, CobotParams
from .model_functions import model_functions_for

__all__ = ["makefile", "parameter_note", "render", "template"]


@functools.cache
def template(package: str, name: str) -> string.Template:
    """The template ``templates/<name>.in`` of ``package`` (read once).

    Parameters
    ----------
    package : str
        Dotted package holding a ``templates/`` folder, e.g. ``"cobot_design.codegen"``.
    name : str
        File name without ``.in``, e.g. ``"Makefile"``.

    Returns
    -------
    string.Template
    """
    text = resources.files(package).joinpath("templates", f"{name}.in").read_text("utf-8")
    return string.Template(text)


def render(package: str, name: str, /, **values: object) -> str:
    """Fill a template of :func:`template` with ``values`` (each converted by ``str``).

    Parameters
    ----------
    package, name : str
        As in :func:`template`.
    **values
        One value per placeholder.

    Returns
    -------
    str

    Raises
    ------
    KeyError
        A placeholder without a value.
    """
    return template(package, name).substitute(values)


def makefile(name: str) -> str:
    """The ``Makefile`` beside generated C: the example, a static and a shared library.

    Parameters
    ----------
    name : str
        Base name of the ``.c``/``.h`` pair (``NAME`` in the Makefile).

    Returns
    -------
    str
    """
    return render(__package__, "Makefile", name=name)


def parameter_note(params: CobotParams | ChainParams, bound: bool) -> str:
    """Where the model functions' parameters come from, for the header and README.

    Parameters
    ----------
    params : CobotParams or ChainParams
        The robot.
    bound : bool
        Whether the parameters are compiled in as constants (else the input ``p``).

    Returns
    -------
    str
        One sentence listing the parameters in the order of ``p``.
    """
    values = params.symbol_values()
    order = model_functions_for(params.n_links).param_names
    if params == CobotParams():
        robot = "the paper's robot (Table 1)"
    elif isinstance(params, CobotParams):
        robot = "a 2-link robot of its own parameters (not Table 1)"
    else:
        robot = f"the {params.n_links}-link chain {params.name!r}"
    if bound:
        items = ", ".join(f"{k}={values[k]!r}" for k in order)
        return f"Model of {robot}; parameters compiled in as constants: {items}."
    defaults = ", ".join(f"{k}={values[k]!r}" for k in order)
    return (
        f"Model of {robot}; model functions take the parameter vector p as their last "
        f"input, ordered {', '.join(order)} (values of this robot: {defaults})."
    )
