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


def test_every_path_option_says_it_takes_a_generated_path():
    # simulate, export-fmu and stability read generated paths but their --help
    # offered only circle, ellipse or a waypoint file
    import argparse

    from cobot_design.cli import build_parser

    def parsers(p, name):
        yield name, p
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for sub, c in a.choices.items():
                    yield from parsers(c, f"{name} {sub}")

    checked = []
    for name, p in parsers(build_parser(), "cobot-design"):
        action = p._option_string_actions.get("--path")
        if action is not None:
            checked.append(name)
            assert "generated" in action.help, (name, action.help)
    assert len(checked) >= 5, checked
