"""The XML of an FMU: ``modelDescription.xml`` (FMI 2.0 and 3.0) and FMI 3.0's build description.

Every variable is a ``Real`` (FMI 3.0: ``Float64``) whose value reference is its
position in :attr:`FmuModel.variables` (FMI 3.0 adds the independent variable ``time``
after them); outputs are ``initial="calculated"``, inputs and parameters carry their
start values; the model structure lists every output with the inputs it depends on
(all of them with :attr:`FmuModel.feedthrough`, else none).
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

from .._version import __version__
from .fmu_model import UNITS, FmiVersion, FmuModel

__all__ = ["model_description", "build_description"]


def model_description(
    model: FmuModel, guid: str, fmi_version: FmiVersion, sources: Sequence[str] = ()
) -> str:
    """The ``modelDescription.xml`` of ``model``.

    Parameters
    ----------
    model : FmuModel
        The sampled model.
    guid : str
        The GUID (FMI 2.0) or instantiation token (FMI 3.0), ``{...}``.
    fmi_version : {"2.0", "3.0"}
        The FMI version.
    sources : sequence of str
        C files of ``sources/`` (FMI 2.0's ``<SourceFiles>``; FMI 3.0 lists them in
        :func:`build_description`).

    Returns
    -------
    str
    """
    if fmi_version == "2.0":
        return _xml(model, guid, sources)
    return _xml3(model, guid)


def _xml(model: FmuModel, guid: str, sources: Sequence[str]) -> str:
    vs = model.variables
    used_units = sorted({v.unit for v in vs if v.unit is not None})
    units = "\n".join(
        f"    <Unit name={quoteattr(u)}><BaseUnit "
        + " ".join(f'{k}="{e}"' for k, e in UNITS[u].items())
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
    structure = "\n".join(f'      <Unknown index="{i}" dependencies="{deps}"/>' for i in outputs)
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
{structure}
    </Outputs>
    <InitialUnknowns>
{structure}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _units_xml(model: FmuModel, extra: Sequence[str] = ()) -> str:
    used = sorted({v.unit for v in model.variables if v.unit is not None} | set(extra))
    units = "\n".join(
        f"    <Unit name={quoteattr(u)}><BaseUnit "
        + " ".join(f'{k}="{e}"' for k, e in UNITS[u].items())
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


def build_description(model: FmuModel, c_files: Sequence[str]) -> str:
    """FMI 3.0 ``sources/buildDescription.xml``: the C files of the binary.

    Parameters
    ----------
    model : FmuModel
        The sampled model (its ``modelIdentifier``).
    c_files : sequence of str
        The C files of ``sources/``.

    Returns
    -------
    str
    """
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
