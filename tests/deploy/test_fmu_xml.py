"""The model descriptions: value references, start values and declared dependencies."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pytest

from cobot_design.deploy.fmu_model import FmuModel, FmuVariable
from cobot_design.deploy.fmu_xml import build_description, model_description


def _model(feedthrough: bool) -> FmuModel:
    x = ca.SX.sym("x")
    return FmuModel(
        identifier="m",
        description="d",
        variables=(
            FmuVariable("a", "input", "discrete", "a", "rad", 0.5),
            FmuVariable("y", "output", "continuous", "y", "m"),
            FmuVariable("b", "input", "continuous", "b", "rad/s"),
            FmuVariable("K", "parameter", "tunable", "gain", None, 3.0),
        ),
        functions=(ca.Function("f", [x], [x]),),
        n_state=1,
        constants={"X0": np.zeros(1)},
        code="",
        T_s=0.002,
        stop_time=4.0,
        feedthrough=feedthrough,
    )


@pytest.mark.parametrize("feedthrough", [False, True])
def test_fmi2_description(feedthrough):
    root = ET.fromstring(model_description(_model(feedthrough), "{g}", "2.0", ["x.c"]))
    assert root.get("fmiVersion") == "2.0" and root.get("guid") == "{g}"
    sv = root.findall("ModelVariables/ScalarVariable")
    assert [(v.get("name"), v.get("valueReference")) for v in sv] == [
        ("a", "0"),
        ("y", "1"),
        ("b", "2"),
        ("K", "3"),
    ]
    assert sv[0].find("Real").get("start") == "0.5" and sv[1].find("Real").get("start") is None
    assert sv[3].get("variability") == "tunable" and sv[3].get("initial") == "exact"
    deps = {u.get("index"): u.get("dependencies") for u in root.iter("Unknown")}
    assert deps == {"2": "1 3" if feedthrough else ""}  # 1-based indices of the inputs
    exp = root.find("DefaultExperiment")
    assert (exp.get("stepSize"), exp.get("stopTime")) == ("0.002", "4.0")
    assert [f.get("name") for f in root.iter("File")] == ["x.c"]


@pytest.mark.parametrize("feedthrough", [False, True])
def test_fmi3_description(feedthrough):
    root = ET.fromstring(model_description(_model(feedthrough), "{g}", "3.0"))
    assert root.get("fmiVersion") == "3.0" and root.get("instantiationToken") == "{g}"
    fv = root.findall("ModelVariables/Float64")
    assert [(v.get("name"), v.get("valueReference")) for v in fv] == [
        ("time", "4"),
        ("a", "0"),
        ("y", "1"),
        ("b", "2"),
        ("K", "3"),
    ]
    assert fv[0].get("causality") == "independent"
    out = root.find("ModelStructure/Output")
    assert out.get("valueReference") == "1"
    assert out.get("dependencies") == ("0 2" if feedthrough else "")  # value references
    build = ET.fromstring(build_description(_model(feedthrough), ["x.c", "y.c"]))
    assert [f.get("name") for f in build.iter("SourceFile")] == ["x.c", "y.c"]


def test_the_plant_docstring_names_the_default_settings_it_uses():
    # it said the "ideal" settings, but the default is simulate's, the prototype encoders
    from cobot_design.deploy.fmu import export_plant_fmu
    from cobot_design.simulation.settings import DEFAULT_PRESET

    doc = " ".join(export_plant_fmu.__doc__.split())
    assert f'the ``"{DEFAULT_PRESET}"`` settings' in doc and '``"ideal"``' not in doc
