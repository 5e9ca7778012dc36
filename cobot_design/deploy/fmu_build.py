r"""Package a sampled model as an FMI co-simulation FMU: sources, binary, XML, zip.

:func:`build_fmu` is the generic part of :mod:`cobot_design.deploy.fmu`: it takes a
discrete-time model sampled at ``T_s`` (CasADi Functions, the C that calls them each
sample, its constants and its variables) and writes ``DIR/<identifier>.fmu``, a zip
of

- ``modelDescription.xml``: FMI 2.0 (or 3.0), co-simulation only, every variable a
  ``Real`` (FMI 3.0: ``Float64``) with its value reference, causality, variability,
  unit and description; the default experiment's step is ``T_s``; the model structure
  declares the direct feedthrough of the inputs to the outputs, or none;
- ``sources/``: ``fmu_fmi2.c`` (FMI 3.0: ``fmu_fmi3.c``; the hand-written FMI
  interface, a package template), ``model.h``, ``model.c`` (the model's tables and its
  sample function), ``<identifier>_casadi.c``/``.h`` (CasADi's code generation,
  ``<math.h>`` only) and the three standard FMI headers (2-clause BSD, Modelica
  Association), listed in ``<SourceFiles>`` (FMI 3.0: ``sources/buildDescription.xml``)
  so a tool can rebuild the binary for another platform;
- ``binaries/<platform>/<identifier>.so`` (``.dylib`` on macOS; platform ``linux64``,
  FMI 3.0 ``x86_64-linux``) built with the local C compiler (``$CC``, ``cc``, ``gcc``
  or ``clang``), only the ``fmi2*``/``fmi3*`` functions exported.

The zip is written to a temporary file and renamed (atomic). Nothing in the FMU refers
to the folder it was built in: the binary needs its own file only (the resource
location is not read).

Sampled semantics (``fmu_fmi2.c``, ``fmu_fmi3.c``): a step ``(t, h)`` requires ``t`` to
be the FMU's own time and ``h`` a whole number ``n >= 1`` of sample periods; it runs
the samples ``t_k = k T_s`` in ``[t, t + h)``, each reading the inputs set before the
step (held over it). The outputs at ``t_k`` are computed from the state (and, with
direct feedthrough, the inputs set at ``t_k``) when read after new inputs, or before
the sample; after a step they keep their value until new inputs are set.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from .._io import atomic_write
from .._threads import builds_graphs
from .._validate import identifier as check_identifier
from ..codegen.c_export import silence_unused_parameters
from ..simulation._compile import find_compiler
from .fmu_model import FmiVersion, FmuModel
from .fmu_xml import build_description, model_description

__all__ = ["build_fmu", "fmu_platform", "c_array"]

#: Standard FMI headers shipped in ``sources/`` (package templates), by FMI version.
_HEADERS = {
    "2.0": ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    "3.0": ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}


def fmu_platform(fmi_version: FmiVersion = "2.0") -> tuple[str, str]:
    """The platform folder (of ``binaries/``) and shared-library suffix of this machine.

    Parameters
    ----------
    fmi_version : {"2.0", "3.0"}
        FMI 2.0 names platforms ``linux64``, FMI 3.0 ``x86_64-linux``.

    Returns
    -------
    tuple of str
        E.g. ``("linux64", ".so")``, ``("x86_64-linux", ".so")``,
        ``("darwin64", ".dylib")``.

    Raises
    ------
    ValueError
        Another platform (the FMU's sources still build there by hand).
    """
    import platform as _platform

    bits64 = sys.maxsize > 2**32
    machine = _platform.machine().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    for prefix, fmi2, fmi3, suffix in (
        ("linux", "linux64", "linux", ".so"),
        ("darwin", "darwin64", "darwin", ".dylib"),
    ):
        if sys.platform.startswith(prefix) and bits64:
            return (fmi2, suffix) if fmi_version == "2.0" else (f"{arch}-{fmi3}", suffix)
    raise ValueError(
        f"platform {sys.platform!r} ({64 if bits64 else 32}-bit): FMU binaries are built "
        "for 64-bit Linux and macOS only"
    )


def c_array(values: np.ndarray | Sequence[float]) -> str:
    """A C initialiser ``{v0, v1, ...}`` that reads back to the same doubles (``%.17g``).

    Parameters
    ----------
    values : array_like
        Finite numbers.

    Returns
    -------
    str
        ``{0}`` for an empty array (C forbids empty initialisers).
    """
    v = np.asarray(values, dtype=float).ravel()
    if not np.isfinite(v).all():
        raise ValueError("C constants must be finite")
    if v.size == 0:
        return "{0}"
    items = [repr(float(x)) for x in v]  # shortest round-trip form
    lines = [", ".join(items[i : i + 6]) for i in range(0, len(items), 6)]
    return "{\n  " + ",\n  ".join(lines) + "\n}"


def _template_text(name: str) -> str:
    return resources.files(__package__).joinpath("templates", f"{name}.in").read_text("utf-8")


@builds_graphs
def _casadi_sources(model: FmuModel) -> tuple[str, str, dict[str, int]]:
    """CasADi's C for the model's functions, its header and the largest work sizes."""
    base = f"{model.identifier}_casadi"
    gen = ca.CodeGenerator(base, {"with_header": True})
    for f in model.functions:
        gen.add(f)
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(str(Path(tmp)) + "/")
        c_text = silence_unused_parameters((Path(tmp) / f"{base}.c").read_text())
        h_text = (Path(tmp) / f"{base}.h").read_text()
    sizes = {"ARG": 1, "RES": 1, "IW": 1, "W": 1}
    for f in model.functions:
        for key in sizes:
            m = re.search(rf"#define {re.escape(f.name())}_SZ_{key} (\d+)", h_text)
            if m is None:  # pragma: no cover - CasADi's header format changed
                raise RuntimeError(f"no {f.name()}_SZ_{key} in CasADi's header")
            sizes[key] = max(sizes[key], int(m.group(1)))
    return c_text, h_text, sizes


def _model_header(model: FmuModel, guid: str, sizes: dict[str, int]) -> str:
    vr_macros = "\n".join(f"#define VR_{v.name} {i}" for i, v in enumerate(model.variables))
    consts = "\n".join(
        f"#define {k}_N {np.asarray(v).size}\nextern const double {k}[];"
        for k, v in model.constants.items()
    )
    why = model.k_max_why.replace("\\", "\\\\").replace('"', '\\"')
    return f"""/* The model behind the FMI 2.0 interface of fmu_fmi2.c (by cobot-design). */
#ifndef MODEL_H
#define MODEL_H
#include "{model.identifier}_casadi.h"

#define MODEL_IDENTIFIER_STRING "{model.identifier}"
#define MODEL_GUID "{guid}"
#define MODEL_NR {len(model.variables)}
#define MODEL_NX {max(model.n_state, 1)}
#define MODEL_T_S {float(model.T_s)!r}
#define MODEL_K_MAX {int(model.k_max)}L
#define MODEL_K_MAX_WHY "{why}"

/* value references */
{vr_macros}

/* everything one instance holds: variables, state, CasADi's work arrays */
typedef struct {{
  double r[MODEL_NR];
  double x[MODEL_NX];
  double x_next[MODEL_NX];
  const casadi_real* arg[{sizes["ARG"]}];
  casadi_real* res[{sizes["RES"]}];
  casadi_int iw[{sizes["IW"]}];
  casadi_real w[{sizes["W"]}];
}} ModelData;

extern const char* const MODEL_NAMES[MODEL_NR];
extern const char* const MODEL_CAUSALITY[MODEL_NR];
extern const int MODEL_SETTABLE[MODEL_NR];
extern const double MODEL_START[MODEL_NR];
{consts}

void model_reset(ModelData* d);
int model_outputs(ModelData* d, long k, const char** why);
int model_sample(ModelData* d, long k, const char** why);
#endif
"""


def _model_source(model: FmuModel) -> str:
    def c_str(s: str) -> str:
        return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'

    vs = model.variables
    settable = [int(v.causality == "input" or v.variability == "tunable") for v in vs]
    names = ", ".join(c_str(v.name) for v in vs)
    kinds = {"input": "an input", "output": "an output"}
    caus = ", ".join(c_str(kinds.get(v.causality, f"a {v.variability} parameter")) for v in vs)
    consts = "\n".join(f"const double {k}[] = {c_array(v)};" for k, v in model.constants.items())
    return f"""/* Tables and sample function of {model.identifier} (written by cobot-design). */
#include <math.h>
#include <string.h>
#include "model.h"

const char* const MODEL_NAMES[MODEL_NR] = {{{names}}};
const char* const MODEL_CAUSALITY[MODEL_NR] = {{{caus}}};
const int MODEL_SETTABLE[MODEL_NR] = {{{", ".join(map(str, settable))}}};
const double MODEL_START[MODEL_NR] = {c_array([v.start for v in vs])};

{consts}

{model.code}
"""


def _compile(src_dir: Path, c_files: Sequence[str], lib: Path, cc: str) -> None:
    import subprocess

    cmd = [
        cc,
        "-O2",
        "-std=c99",
        "-fPIC",
        "-shared",
        "-fvisibility=hidden",
        "-I.",
        *c_files,
        "-o",
        str(lib),
        "-lm",
    ]
    proc = subprocess.run(
        cmd, cwd=src_dir, capture_output=True, text=True, stdin=subprocess.DEVNULL
    )
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        raise RuntimeError(f"compiling the FMU with {cc} failed: {' | '.join(tail)}")


def build_fmu(
    model: FmuModel, out_dir: str | os.PathLike[str], fmi_version: FmiVersion = "2.0"
) -> Path:
    """Write ``out_dir/<identifier>.fmu`` for ``model`` (see the module notes).

    Parameters
    ----------
    model : FmuModel
        The sampled model.
    out_dir : path-like
        Folder of the FMU (created if needed).
    fmi_version : {"2.0", "3.0"}
        FMI 2.0 (``fmu_fmi2.c``, variables of type ``Real``) or FMI 3.0
        (``fmu_fmi3.c``, ``Float64`` variables, the independent variable ``time``,
        sources listed in ``sources/buildDescription.xml``).

    Returns
    -------
    pathlib.Path
        The FMU file.

    Raises
    ------
    ValueError
        A bad identifier or variable name, ``out_dir`` an existing file, or an
        unsupported platform.
    RuntimeError
        No C compiler, or the build failed (the compiler's last lines).
    """
    check_identifier("modelIdentifier", model.identifier)
    names = [v.name for v in model.variables]
    for n in names:
        check_identifier("FMU variable name", n)
    if len(set(names)) != len(names):
        raise ValueError(f"FMU variable names must be unique, got {names}")
    if not (np.isfinite(model.T_s) and model.T_s > 0):
        raise ValueError(f"T_s must be a positive number of seconds, got {model.T_s!r}")
    if fmi_version not in _HEADERS:
        raise ValueError(f"fmi_version must be '2.0' or '3.0', got {fmi_version!r}")
    if Path(out_dir).exists() and not Path(out_dir).is_dir():  # else FileExistsError
        raise ValueError(f"out_dir {str(out_dir)!r} is a file, not a folder")
    platform, suffix = fmu_platform(fmi_version)
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found ($CC, cc, gcc, clang): an FMU needs one")
    c_casadi, h_casadi, sizes = _casadi_sources(model)
    body = _model_source(model)
    # the GUID names the content: the same model gives the same GUID
    digest = hashlib.sha256((c_casadi + body + repr(model.variables)).encode()).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    base = f"{model.identifier}_casadi"
    wrapper = "fmu_fmi2.c" if fmi_version == "2.0" else "fmu_fmi3.c"
    sources = {
        wrapper: _template_text(wrapper),
        "model.c": body,
        f"{base}.c": c_casadi,
        "model.h": _model_header(model, guid, sizes),
        f"{base}.h": h_casadi,
        **{h: _template_text(h) for h in _HEADERS[fmi_version]},
    }
    c_files = [k for k in sources if k.endswith(".c")]
    xml = model_description(model, guid, fmi_version, c_files)
    if fmi_version == "3.0":
        sources["buildDescription.xml"] = build_description(model, c_files)
    with tempfile.TemporaryDirectory(prefix="cobot-fmu-") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, text in sources.items():
            (src / name).write_text(text)
        lib = Path(tmp) / f"{model.identifier}{suffix}"
        _compile(src, c_files, lib, cc)
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("modelDescription.xml", xml)
            for name, text in sources.items():
                zf.writestr(f"sources/{name}", text)
            zf.write(lib, f"binaries/{platform}/{model.identifier}{suffix}")
    data = buf.getvalue()
    return atomic_write(Path(out_dir) / f"{model.identifier}.fmu", lambda fh: fh.write(data))
