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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import quoteattr

import casadi as ca
import numpy as np

from .._io import atomic_write
from .._threads import builds_graphs
from .._validate import identifier as check_identifier
from .._version import __version__
from ..codegen.c_export import silence_unused_parameters
from ..simulation._compile import find_compiler

__all__ = ["FmuVariable", "FmuModel", "FmiVersion", "build_fmu", "fmu_platform", "c_array"]

Causality = Literal["input", "output", "parameter"]
FmiVersion = Literal["2.0", "3.0"]
Variability = Literal["fixed", "tunable", "discrete", "continuous"]

#: Units used by the FMUs and their SI base units (FMI 2.0 ``<BaseUnit>`` exponents).
_UNITS = {"rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "m": {"m": 1}, "s": {"s": 1}}

#: Standard FMI headers shipped in ``sources/`` (package templates), by FMI version.
_HEADERS = {
    "2.0": ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    "3.0": ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}


@dataclass(frozen=True)
class FmuVariable:
    """One ``Real`` variable of an FMU (its value reference is its position).

    Parameters
    ----------
    name : str
        Variable name (flat naming convention).
    causality : {"input", "output", "parameter"}
        FMI 2.0 causality.
    variability : {"fixed", "tunable", "discrete", "continuous"}
        FMI 2.0 variability (parameters: ``"fixed"`` or ``"tunable"``).
    description : str
        One line, with the unit.
    unit : str or None
        ``"rad"``, ``"rad/s"``, ``"m"``, ``"s"`` or ``None`` (dimensionless or mixed).
    start : float
        Value after instantiation: the XML ``start`` of inputs and parameters; for
        outputs (``initial="calculated"``, no ``start`` in the XML) the value before
        initialisation computes it.
    """

    name: str
    causality: Causality
    variability: Variability
    description: str
    unit: str | None = None
    start: float = 0.0

    def __post_init__(self) -> None:
        if self.causality not in ("input", "output", "parameter"):
            raise ValueError(f"causality of {self.name!r} must be input, output or parameter")
        if self.causality == "parameter" and self.variability not in ("fixed", "tunable"):
            raise ValueError(f"parameter {self.name!r} must be fixed or tunable")
        if self.causality != "parameter" and self.variability not in ("discrete", "continuous"):
            raise ValueError(f"{self.causality} {self.name!r} must be discrete or continuous")
        if self.unit is not None and self.unit not in _UNITS:
            raise ValueError(f"unit of {self.name!r} must be one of {sorted(_UNITS)}")
        if not np.isfinite(self.start):
            raise ValueError(f"start of {self.name!r} must be finite, got {self.start!r}")


@dataclass(frozen=True)
class FmuModel:
    """A discrete-time model sampled at ``T_s``, ready for :func:`build_fmu`.

    Parameters
    ----------
    identifier : str
        ``modelIdentifier`` (a C identifier): the binary's and the zip's name.
    description : str
        One line for the XML.
    variables : sequence of FmuVariable
        The ``Real`` variables; value reference ``i`` is ``variables[i]``.
    functions : sequence of casadi.Function
        Generated into ``<identifier>_casadi.c``, callable from :attr:`code` by name
        with CasADi's convention (dense arguments, the work arrays of ``ModelData``).
    n_state : int
        Length of the state ``d->x``.
    constants : mapping of str to numpy.ndarray
        ``static const double NAME[]`` arrays of ``model.c`` (and ``NAME_N``, their
        lengths, as macros).
    code : str
        The C of ``model.c`` after the tables: it defines ``void model_reset(ModelData*
        d)`` (start values and initial state), ``int model_outputs(ModelData* d, long k,
        const char** why)`` (outputs at ``t_k`` from the state, at the end of
        initialisation) and ``int model_sample(ModelData* d, long k, const char** why)``
        (one sample at ``t_k = k T_s``; non-zero with ``*why`` set on failure). It may
        use ``MODEL_START`` (the start values), ``MODEL_NR``, ``MODEL_T_S`` and one
        ``VR_<name>`` macro per variable.
    T_s : float
        Sample period, s (the default experiment's step).
    stop_time : float
        The default experiment's stop time, s.
    k_max : int
        Last sample index the model can run to (``-1``: none); steps past it fail.
    k_max_why : str
        Why ``k_max`` exists, for the error message.
    feedthrough : bool
        Whether the outputs at ``t_k`` depend on the inputs at ``t_k`` (declared in the
        model structure; ``model_outputs`` then reads the inputs).
    """

    identifier: str
    description: str
    variables: tuple[FmuVariable, ...]
    functions: tuple[ca.Function, ...]
    n_state: int
    constants: Mapping[str, np.ndarray]
    code: str
    T_s: float
    stop_time: float
    k_max: int = -1
    k_max_why: str = ""
    feedthrough: bool = False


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


def _xml(model: FmuModel, guid: str, sources: Sequence[str]) -> str:
    vs = model.variables
    used_units = sorted({v.unit for v in vs if v.unit is not None})
    units = "\n".join(
        f"    <Unit name={quoteattr(u)}><BaseUnit "
        + " ".join(f'{k}="{e}"' for k, e in _UNITS[u].items())
        + "/></Unit>"
        for u in used_units
    )
    rows = []
    for i, v in enumerate(vs):
        attrs = [
            f"name={quoteattr(v.name)}",
            f'valueReference="{i}"',
            f"description={quoteattr(v.description)}",
            f'causality="{v.causality}"',
            f'variability="{v.variability}"',
        ]
        real = [] if v.unit is None else [f"unit={quoteattr(v.unit)}"]
        if v.causality == "output":
            attrs.append('initial="calculated"')
        else:
            if v.causality == "parameter":
                attrs.append('initial="exact"')
            real.append(f'start="{float(v.start)!r}"')
        rows.append(
            f"    <ScalarVariable {' '.join(attrs)}>\n"
            f"      <Real {' '.join(real)}/>\n    </ScalarVariable>"
        )
    outputs = [i + 1 for i, v in enumerate(vs) if v.causality == "output"]
    inputs = [i + 1 for i, v in enumerate(vs) if v.causality == "input"]
    deps = " ".join(map(str, inputs)) if model.feedthrough else ""
    unknown = "\n".join(f'      <Unknown index="{i}" dependencies="{deps}"/>' for i in outputs)
    files = "\n".join(f"      <File name={quoteattr(s)}/>" for s in sources)
    experiment = f'stopTime="{float(model.stop_time)!r}" stepSize="{float(model.T_s)!r}"'
    unit_block = f"  <UnitDefinitions>\n{units}\n  </UnitDefinitions>\n" if units else ""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName={quoteattr(model.identifier)}
  guid="{guid}"
  description={quoteattr(model.description)}
  generationTool="cobot-design {__version__}"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier={quoteattr(model.identifier)}
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
{files}
    </SourceFiles>
  </CoSimulation>
{unit_block}  <LogCategories>
    <Category name="logStatusError" description="errors (always logged)"/>
  </LogCategories>
  <DefaultExperiment startTime="0" {experiment}/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknown}
    </Outputs>
    <InitialUnknowns>
{unknown}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _units_xml(model: FmuModel, extra: Sequence[str] = ()) -> str:
    used = sorted({v.unit for v in model.variables if v.unit is not None} | set(extra))
    units = "\n".join(
        f"    <Unit name={quoteattr(u)}><BaseUnit "
        + " ".join(f'{k}="{e}"' for k, e in _UNITS[u].items())
        + "/></Unit>"
        for u in used
    )
    return f"  <UnitDefinitions>\n{units}\n  </UnitDefinitions>\n" if units else ""


def _xml3(model: FmuModel, token: str) -> str:
    """FMI 3.0 ``modelDescription.xml``: value reference ``i`` is variable ``i``, time last."""
    vs = model.variables
    rows = [
        f'    <Float64 name="time" valueReference="{len(vs)}" causality="independent" '
        'variability="continuous" description="time" unit="s"/>'
    ]
    for i, v in enumerate(vs):
        attrs = [
            f"name={quoteattr(v.name)}",
            f'valueReference="{i}"',
            f"description={quoteattr(v.description)}",
            f'causality="{v.causality}"',
            f'variability="{v.variability}"',
        ]
        if v.unit is not None:
            attrs.append(f"unit={quoteattr(v.unit)}")
        if v.causality == "output":
            attrs.append('initial="calculated"')
        else:
            attrs.append(f'start="{float(v.start)!r}"')
        rows.append(f"    <Float64 {' '.join(attrs)}/>")
    outputs = [i for i, v in enumerate(vs) if v.causality == "output"]
    inputs = [i for i, v in enumerate(vs) if v.causality == "input"]
    deps = " ".join(map(str, inputs)) if model.feedthrough else ""
    structure = "\n".join(
        f'    <{tag} valueReference="{i}" dependencies="{deps}"/>'
        for tag in ("Output", "InitialUnknown")
        for i in outputs
    )
    experiment = f'stopTime="{float(model.stop_time)!r}" stepSize="{float(model.T_s)!r}"'
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName={quoteattr(model.identifier)}
  instantiationToken="{token}"
  description={quoteattr(model.description)}
  generationTool="cobot-design {__version__}"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier={quoteattr(model.identifier)}
    canHandleVariableCommunicationStepSize="true"
    fixedInternalStepSize="{float(model.T_s)!r}"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    hasEventMode="false"
    providesIntermediateUpdate="false"
    canReturnEarlyAfterIntermediateUpdate="false"/>
{_units_xml(model, ["s"])}  <LogCategories>
    <Category name="logStatusError" description="errors (always logged)"/>
  </LogCategories>
  <DefaultExperiment startTime="0" {experiment}/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
{structure}
  </ModelStructure>
</fmiModelDescription>
"""


def _build_description(model: FmuModel, c_files: Sequence[str]) -> str:
    """FMI 3.0 ``sources/buildDescription.xml``: the C files of the binary."""
    files = "\n".join(f"      <SourceFile name={quoteattr(f)}/>" for f in c_files)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier={quoteattr(model.identifier)}>
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
    <Library name="m"/>
  </BuildConfiguration>
</fmiBuildDescription>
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
        A bad identifier or variable name, or an unsupported platform.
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
    if fmi_version == "2.0":
        xml = _xml(model, guid, c_files)
    else:
        xml = _xml3(model, guid)
        sources["buildDescription.xml"] = _build_description(model, c_files)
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
