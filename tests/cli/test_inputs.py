from cobot_design.cli import main
from cobot_design.simulation import SimulationResult


def test_simulate_path_takes_a_generated_path_spec(tmp_path, capsys):
    out = tmp_path / "g"
    argv = ["simulate", "--path", "generated:segment:1", "--t-f", "1", "--no-plots"]
    assert main([*argv, "--out", str(out)]) == 0
    r = SimulationResult.load(out / "result")
    assert r.metadata["path"] == "generated:segment:1" and r.t[-1] == 1.0
    assert main(["simulate", "--path", "generated:segmnt:1", "--out", str(out)]) == 2
    assert "--path: generated-path spec 'generated:segmnt:1': unknown family" in (
        capsys.readouterr().err
    )


def test_a_mistyped_waypoint_file_is_said_to_be_missing(tmp_path):
    # "'nosuch.csv' is neither" listed what a path may be without saying the file is absent
    import pytest

    from cobot_design.cli._inputs import read_path
    from cobot_design.cli._output import CLIError

    with pytest.raises(CLIError, match=r"'nosuch\.csv' is neither \(no such file\)$"):
        read_path("nosuch.csv")
