"""``cobot-design export-fmu plant|controller``."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cobot_design import simulate
from cobot_design.cli import main
from cobot_design.simulation._compile import find_compiler

from ..deploy._fmi_client import Slave, co_simulate

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")


def test_plant_and_controller_from_the_command_line(tmp_path, capsys):
    common = ["--path", "ellipse", "--settings", "prototype", "--reference", "path"]
    common += ["--t-f", "0.5", "--out", str(tmp_path / "fmu")]
    assert main(["export-fmu", "plant", "--human", "pusher", *common]) == 0
    gain = ["--controller", "velocity-ratio", "--gain", "K11=2.5", "--name", "vr"]
    assert main(["export-fmu", "controller", *gain, *common]) == 0
    out = capsys.readouterr().out
    assert "tunable parameters: K11, K12, K21, K22" in out
    plant, ctrl = tmp_path / "fmu" / "cobot_plant.fmu", tmp_path / "fmu" / "vr.fmu"
    assert validate_fmu(str(plant)) == [] and validate_fmu(str(ctrl)) == []
    c = Slave(ctrl, tmp_path / "c")
    assert c.var["K11"].start == "2.5"  # the --gain is the parameter's start value
    r = simulate(
        "ellipse",
        "velocity-ratio",
        "pusher",
        settings="prototype",
        reference="path",
        t_f=0.5,
        gains={"K11": 2.5},
    )
    y = co_simulate(Slave(plant, tmp_path / "p"), c, r.t.size)
    assert np.abs(np.column_stack([y["q_1"], y["q_2"]]) - r.q).max() <= 1e-6


def test_controller_takes_the_plants_human_and_gets_its_stop_time(tmp_path, capsys, monkeypatch):
    # `export-fmu controller` refused --human, so on a generated path its stop time was
    # the leader's traversal time while the plant's was the pusher's
    import cobot_design.deploy.fmu as fmu

    monkeypatch.setattr(fmu, "build_fmu", lambda model, out, v: out / f"{model.identifier}.fmu")
    stops = []
    for kind, human in (("plant", "pusher"), ("controller", "pusher"), ("controller", "leader")):
        argv = ["export-fmu", kind, "--path", "generated:arc:3", "--human", human]
        out = tmp_path / f"{kind}-{human}"
        assert main([*argv, "--seed", "3", "--out", str(out)]) == 0
        stops.append(float(capsys.readouterr().out.split("stop time ")[1].split()[0]))
    # the pusher's time is the plant's and the controller's, and not the leader's
    assert stops[0] == stops[1] != stops[2]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["plant", "--controller", "cartesian"], "--controller and --gain apply to the"),
        (["controller", "--gain", "K11"], "--gain must be NAME=VALUE"),
        (["plant", "--path", "nowhere.csv"], "nowhere.csv"),
        ([], "required: {plant,controller}"),  # no kind: the line names the choices
    ],
)
def test_bad_options_are_one_line_errors(tmp_path, capsys, argv, message):
    assert main(["export-fmu", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_no_compiler_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    import cobot_design.deploy.fmu_build as fmu_build

    monkeypatch.setattr(fmu_build, "find_compiler", lambda: None)
    assert main(["export-fmu", "plant", "--t-f", "0.1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "error: no C compiler found" in err and err.count("\n") == 1


def test_the_help_names_the_settings_default_the_fmus_use(tmp_path, capsys):
    # the help said "(default: ideal)" while the FMUs were built with the prototype's
    # encoders, as simulate's are (description: "encoders")
    from cobot_design.cli._names import DEFAULT_SETTINGS_PRESET

    assert main(["export-fmu", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    settings_help = text.split("--settings FILE.toml|PRESET run settings")[1].split("--t-f")[0]
    assert f"(default: {DEFAULT_SETTINGS_PRESET}" in settings_help
    assert main(["export-fmu", "plant", "--t-f", "0.01", "--out", str(tmp_path)]) == 0
    with zipfile.ZipFile(tmp_path / "cobot_plant.fmu") as fmu:
        assert "encoders" in fmu.read("modelDescription.xml").decode()
