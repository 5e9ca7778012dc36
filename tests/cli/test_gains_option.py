"""``--gains-file`` runs the robot its gains were tuned for (cli/_gains_option.py)."""

import json

import pytest

from cobot_design.cli import main
from cobot_design.params import CobotParams, save_params
from cobot_design.simulation._compile import find_compiler
from cobot_design.tuning.gains_file import robot_hash, robot_record

VR = {"K11": 1.25, "K12": 1.43, "K21": 0.003, "K22": 0.054}
SIM = ["simulate", "--t-f", "0.1", "--no-plots"]


def _file(tmp_path, name="g.json", **entries):
    path = tmp_path / name
    path.write_text(json.dumps({"controller": "velocity-ratio", "gains": VR, **entries}))
    return path


def _robot_of(out):
    return json.loads((out / "result.json").read_text())["metadata"]["params"]["values"]


def test_simulate_runs_the_co_designed_robot_of_the_file(tmp_path, capsys):
    """Before, the file's tuned robot parameters were ignored: Table 1 ran, silently."""
    gf = _file(tmp_path, params={"r_r": 0.05, "m1": 5.0})
    out = tmp_path / "sim"
    assert main([*SIM, "--gains-file", str(gf), "--out", str(out)]) == 0
    values = _robot_of(out)
    assert values["r_r"] == 0.05 and values["m1"] == 5.0 and values["m2"] == CobotParams().m2
    # the note is a sentence (it read "...: 2-link, not Table 1, (hash)")
    note = f"note: running the robot of --gains-file {gf}, a 2-link robot other than "
    note += f"Table 1's ({robot_hash(CobotParams(r_r=0.05, m1=5.0))}).\n"
    assert note in capsys.readouterr().err


def test_robots_are_named_as_noun_phrases():
    from cobot_design.cli._gains_option import describe_robot
    from cobot_design.params import example_chain

    assert describe_robot(None) == f"Table 1's robot ({robot_hash(CobotParams())})"
    other = CobotParams(m1=0.7)
    assert describe_robot(other) == f"a 2-link robot other than Table 1's ({robot_hash(other)})"
    chain = example_chain(3)
    want = f"the 3-link robot {chain.name!r} ({robot_hash(chain)})"
    assert describe_robot(chain) == want


def test_params_that_contradict_the_tuned_ones_are_refused_naming_them(tmp_path, capsys):
    gf = _file(tmp_path, params={"r_r": 0.05})
    table1 = save_params(CobotParams(), tmp_path / "t1.toml")
    out = tmp_path / "sim"
    rc = main([*SIM, "--gains-file", str(gf), "--params", str(table1), "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "r_r=0.05" in err and "r_r=0.0305" in err and err.count("\n") == 1
    assert not out.exists()
    same = save_params(CobotParams(r_r=0.05, m2=0.5), tmp_path / "same.toml")  # agrees on r_r
    rc = main([*SIM, "--gains-file", str(gf), "--params", str(same), "--out", str(out)])
    assert rc == 0 and _robot_of(out)["m2"] == 0.5
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and "m2 = 0.5, tuned for 0.452" in err


def test_another_robot_is_warned_about_once_naming_both_and_a_match_is_not(tmp_path, capsys):
    tuned_for = CobotParams(m1=0.8)
    gf = _file(tmp_path, robot=robot_record(tuned_for))
    other = save_params(CobotParams(), tmp_path / "t1.toml")
    out = tmp_path / "a"
    assert main([*SIM, "--gains-file", str(gf), "--params", str(other), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if ln.startswith("warning:"))
    assert robot_hash(tuned_for) in line and robot_hash(CobotParams()) in line
    assert "was tuned for a 2-link robot other than Table 1's (" in line
    assert "this run's robot is Table 1's robot (" in line
    assert "m1 = 0.66, tuned for 0.8" in line and f"--params {other}" in line
    match = save_params(tuned_for, tmp_path / "m.toml")
    out = tmp_path / "b"
    assert main([*SIM, "--gains-file", str(gf), "--params", str(match), "--out", str(out)]) == 0
    assert "warning" not in capsys.readouterr().err
    out = tmp_path / "c"  # no --params: the file's robot runs
    assert main([*SIM, "--gains-file", str(gf), "--out", str(out)]) == 0
    assert _robot_of(out)["m1"] == 0.8 and "warning" not in capsys.readouterr().err


def test_an_old_file_without_a_robot_runs_as_before_without_warning(tmp_path, capsys):
    gf = _file(tmp_path)
    out = tmp_path / "sim"
    assert main([*SIM, "--gains-file", str(gf), "--links", "2", "--out", str(out)]) == 0
    assert _robot_of(out)["m1"] == CobotParams().m1
    assert "warning" not in capsys.readouterr().err


def test_gains_of_another_layout_are_refused(tmp_path, capsys):
    from cobot_design.params import example_chain

    gf = tmp_path / "c.json"
    gf.write_text(
        json.dumps(
            {
                "controller": "velocity-ratio",
                "links": 3,
                "gains": {"K13": 0.1},
                "robot": robot_record(example_chain(3)),
            }
        )
    )
    out = tmp_path / "sim"
    assert main([*SIM, "--gains-file", str(gf), "--links", "2", "--out", str(out)]) == 2
    assert "gains of a 3-link robot; --links 2 is a 2-link robot" in capsys.readouterr().err
    assert not out.exists()
    data = json.loads(gf.read_text())
    del data["robot"]
    gf.write_text(json.dumps(data))  # a layout, no robot: nothing to run it on
    assert main([*SIM, "--gains-file", str(gf), "--out", str(out)]) == 2
    assert "names no robot: give it with --params or --links" in capsys.readouterr().err
    assert main([*SIM, "--gains-file", str(gf), "--links", "3", "--out", str(out)]) == 0


def test_stability_runs_the_files_robot(tmp_path, capsys):
    gf = _file(tmp_path, params={"m1": 2.0})
    out = tmp_path / "st"
    args = ["stability", "--gains-file", str(gf), "--no-sweeps", "--grid", "1", "--points", "2"]
    args += ["--t-f", "0.5", "--window", "0.1"]
    assert main([*args, "--out", str(out)]) == 0
    meta = json.loads((out / "linearised.json").read_text())["metadata"]
    assert meta["params"]["values"]["m1"] == 2.0
    table1 = save_params(CobotParams(), tmp_path / "t1.toml")
    rc = main([*args, "--params", str(table1), "--out", str(tmp_path / "x")])
    assert rc == 2 and "m1=2" in capsys.readouterr().err


@pytest.mark.parametrize("entries", [{"params": {"r_r": 0.05}}, {"links": 3, "gains": {}}])
def test_reproduce_refuses_what_it_cannot_apply(tmp_path, entries):
    from cobot_design.cli._output import CLIError
    from cobot_design.cli._reproduce import _gains_files

    gf = _file(tmp_path, **entries)
    with pytest.raises(CLIError, match="Table 1|2-link"):
        _gains_files([str(gf)], ("circle",))


def test_reproduce_warns_for_gains_tuned_on_another_robot(tmp_path, capsys):
    from cobot_design.cli._reproduce import _gains_files

    gf = _file(tmp_path, robot=robot_record(CobotParams(m2=0.6)))
    assert _gains_files([str(gf)], ("circle", "ellipse"))["ellipse"] == {"velocity-ratio": VR}
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and "m2 = 0.452, tuned for 0.6" in err
    _gains_files([str(_file(tmp_path, "t1.json", robot=robot_record(CobotParams())))], ("circle",))
    assert "warning" not in capsys.readouterr().err


def test_export_c_compiles_in_the_files_robot_or_the_given_one(tmp_path, capsys):
    gf = _file(tmp_path, params={"r_r": 0.05})
    out = tmp_path / "c"
    base = ["export-c", "--gains-file", str(gf), "--no-example", "--no-estimator"]
    assert main([*base, "--out", str(out)]) == 0
    header = (out / "velocity_ratio.h").read_text()
    assert "r_r=0.05" in header
    table1 = save_params(CobotParams(), tmp_path / "t1.toml")
    rc = main([*base, "--params", str(table1), "--out", str(tmp_path / "d")])
    assert rc == 2 and "r_r = 0.0305, tuned for 0.05" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_export_c_refuses_another_robot_unless_forced(tmp_path, capsys):
    gf = _file(tmp_path, robot=robot_record(CobotParams(m1=0.8)))
    table1 = save_params(CobotParams(), tmp_path / "t1.toml")
    base = ["export-c", "--gains-file", str(gf), "--params", str(table1), "--no-example"]
    assert main([*base, "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "m1 = 0.66, tuned for 0.8" in err and "--force-robot" in err
    assert not (tmp_path / "a").exists()
    assert main([*base, "--force-robot", "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and robot_hash(CobotParams()) in err
    assert "m1=0.66" in (tmp_path / "b" / "velocity_ratio.h").read_text()
    rc = main(["export-c", "--controller", "classical", "--force-robot", "--out", "x"])
    assert rc == 2 and "--force-robot applies to --gains-file" in capsys.readouterr().err


@pytest.mark.skipif(find_compiler() is None, reason="needs a C compiler")
def test_export_fmu_controller_refuses_another_robot_unless_forced(tmp_path, capsys):
    # export-c refused gains tuned for another robot, but export-fmu controller only
    # warned and built the FMU (a deployment artefact) for the --params robot
    gf = _file(tmp_path, robot=robot_record(CobotParams(m1=0.8)))
    table1 = save_params(CobotParams(), tmp_path / "t1.toml")
    base = ["export-fmu", "controller", "--gains-file", str(gf), "--params", str(table1)]
    base += ["--t-f", "0.2"]
    assert main([*base, "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "m1 = 0.66, tuned for 0.8" in err and "--force-robot" in err
    assert not (tmp_path / "a").exists()
    assert main([*base, "--force-robot", "--out", str(tmp_path / "b")]) == 0
    assert capsys.readouterr().err.count("warning:") == 1
    plant = ["export-fmu", "plant", "--gains-file", str(gf), "--params", str(table1)]
    assert main([*plant, "--t-f", "0.2", "--out", str(tmp_path / "p")]) == 0  # a warning
    assert capsys.readouterr().err.count("warning:") == 1
    assert main([*plant, "--force-robot", "--out", str(tmp_path / "q")]) == 2
    assert "--force-robot applies to the controller FMU" in capsys.readouterr().err


def test_a_robust_file_whose_ranges_hold_table_1_runs_table_1_without_a_note(tmp_path, capsys):
    # a tuning that spread masses +-10 % around Table 1 records the middle of each drawn
    # range (m1 = 0.66176 for the shipped example), so `simulate --gains-file` ran that
    # robot with a note "other than Table 1's"; the gains were tuned for Table 1 too
    mid = CobotParams(m1=0.66176, m2=0.45032)
    varied = {"m1": [0.6, 0.72352], "m2": [0.41, 0.49064]}
    gf = _file(tmp_path, robot=robot_record(mid, varied))
    out = tmp_path / "sim"
    assert main([*SIM, "--gains-file", str(gf), "--out", str(out)]) == 0
    assert _robot_of(out) == {k: float(v) for k, v in CobotParams().symbol_values().items()}
    assert "note:" not in capsys.readouterr().err
    # ranges that do not hold Table 1: the file's robot runs, with the note
    off = _file(tmp_path, "off.json", robot=robot_record(mid, {"m1": [0.65, 0.67352]}))
    assert main([*SIM, "--gains-file", str(off), "--out", str(tmp_path / "off")]) == 0
    assert _robot_of(tmp_path / "off")["m1"] == 0.66176
    assert "note: running the robot of --gains-file" in capsys.readouterr().err


def test_reproduce_takes_the_recommended_laws_gains_for_beyond_only(tmp_path, capsys):
    """Before, a gains file of the recommended law was refused and --beyond took none."""
    from cobot_design.cli._reproduce import _beyond_gains, _gains_files

    rec = tmp_path / "rec.json"
    gains = {"K11": 2.0, "K12": 1.5, "K21": 0.3, "K22": 0.1}
    rec.write_text(json.dumps({"controller": "velocity-ratio-no-omega-startup", "gains": gains}))
    vr = _file(tmp_path)
    files = [str(rec), str(vr)]
    assert _gains_files(files, ("circle",)) == {"circle": {"velocity-ratio": VR}}
    both = {"velocity-ratio-no-omega-startup": gains, "velocity-ratio": VR}
    assert _beyond_gains(files, True) == both
    rc = main(["reproduce", "--gains-file", str(rec), "--out", str(tmp_path / "r")])
    assert rc == 2 and not (tmp_path / "r").exists()
    assert (
        f"--gains-file {rec}: controller 'velocity-ratio-no-omega-startup' is compared "
        "only beyond the paper's paths; add --beyond"
    ) in capsys.readouterr().err
    printed = tmp_path / "p.json"
    printed.write_text(json.dumps({"controller": "velocity-ratio-startup", "gains": gains}))
    assert _beyond_gains([str(printed)], True) == {"velocity-ratio-startup": gains}
