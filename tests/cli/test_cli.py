import json
import subprocess
import sys

import pytest

from cobot_design import __version__
from cobot_design.cli import main


def test_version(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert __version__ in capsys.readouterr().out


def test_console_script_runs():
    out = subprocess.run(
        [sys.executable, "-m", "cobot_design", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert __version__ in out.stdout


def test_derive_writes_documents(tmp_path, capsys):
    assert main(["derive", "--out", str(tmp_path), "--links", "3"]) == 0
    assert (tmp_path / "paper_cobot.md").is_file()
    assert (tmp_path / "chain3.md").is_file()


def test_derive_bad_params_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[cobot]\nL1 = -1.0\n")
    assert main(["derive", "--params", str(bad), "--out", str(tmp_path)]) == 2
    assert "L1 must be positive, got -1.0" in capsys.readouterr().err


def test_derive_bad_links(tmp_path, capsys):
    assert main(["derive", "--links", "0", "--out", str(tmp_path)]) == 2
    assert "argument --links: must be 2 to 8 links" in capsys.readouterr().err
    # one link wrote chain1.md; 99 failed after the paper robot's derivation
    for n in ("1", "99"):
        assert main(["derive", "--links", n, "--out", str(tmp_path / "d")]) == 2
        assert "--links: must be 2 to 8 links" in capsys.readouterr().err
        assert not (tmp_path / "d").exists()


def test_export_c_defaults(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["export-c", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out / 'cobot_model.c'}" in text
    assert "constrained_dynamics: arg[5] res[2] iw[0] w[0]" in text
    assert {p.name for p in out.iterdir()} == {
        "cobot_model.c",
        "cobot_model.h",
        "main.c",
        "Makefile",
        "README.md",
    }


def test_export_c_options(tmp_path, capsys):
    params = tmp_path / "robot.toml"
    params.write_text("[cobot]\nL1 = 0.4\n")
    args = [
        "export-c",
        "--out",
        str(tmp_path / "c"),
        "--functions",
        "mass_matrix",
        "jacobian",
        "--params",
        str(params),
        "--name",
        "arm",
        "--prefix",
        "arm_",
        "--params-as-input",
        "--int-type",
        "int",
        "--no-example",
    ]
    assert main(args) == 0
    assert {p.name for p in (tmp_path / "c").iterdir()} == {"arm.c", "arm.h"}
    hdr = (tmp_path / "c" / "arm.h").read_text()
    assert "int arm_mass_matrix(" in hdr and "int arm_jacobian(" in hdr
    assert "L1=0.4" in hdr and "#define casadi_int int" in hdr


def test_export_c_list(capsys):
    assert main(["export-c", "--list"]) == 0
    names = capsys.readouterr().out.split()
    assert "constrained_dynamics" in names and "jacobian_det" in names


def test_export_c_bad_function(tmp_path, capsys):
    assert main(["export-c", "--out", str(tmp_path), "--functions", "inverse"]) == 2
    err = capsys.readouterr().err
    assert "export-c: error: unknown model function 'inverse'; available" in err


def test_export_c_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    assert main(["export-c", "--out", str(f)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


def test_reproduce_cli_fast(tmp_path, capsys):
    out = tmp_path / "rep"
    rec = tmp_path / "rec.json"  # the recommended law's gains file goes to --beyond
    gains = {"K11": 1.0, "K12": 1.0, "K21": 0.2, "K22": 0.2}
    rec.write_text(json.dumps({"controller": "velocity-ratio-no-omega-startup", "gains": gains}))
    assert (
        main(
            [
                "reproduce",
                "circle",
                "--fast",
                "--no-robustness",
                "--out",
                str(out),
                "--json",
                str(tmp_path / "r.json"),
                "--beyond",
                "--gains-file",
                str(rec),
            ]
        )
        == 0
    )
    assert (tmp_path / "r.json").is_file() and (out / "report.md").is_file()
    assert (out / "fig06_circle_path.png").is_file()
    captured = capsys.readouterr()
    assert "[circle 1/8] velocity-ratio" in captured.err  # progress display
    # the optional experiment beyond the paper's paths (issue 21 item 4), fast: 12 + 6
    beyond = json.loads((out / "beyond.json").read_text())
    assert (beyond["n_tasks"], beyond["n_segments"]) == (12, 6)
    assert len(beyond["rows"]) == 7 and (out / "beyond.png").stat().st_size > 10_000
    report = (out / "beyond.md").read_text()
    assert "| velocity-ratio-no-omega-startup, gains file |" in report
    assert beyond["rows"]["velocity-ratio-no-omega-startup, gains file"]["gains"] == gains
    assert "Motor near the singular pose" in report
    assert f"wrote {out / 'beyond.md'}" in captured.out


def test_ctrl_c_inside_a_string_exec_still_exits_130_under_python_m(tmp_path):
    """A Ctrl-C landing in a string exec (a dataclass made while a module imports) set
    CPython's 'unhandled KeyboardInterrupt' flag although the CLI caught it: `python -m`
    then killed itself with SIGINT at exit (-2, 4 of 14 early interrupts of tune)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "ki_helper.py").write_text(
        "import sys\n"
        "import cobot_design.cli._tune as t\n"
        "from cobot_design.cli import main\n"
        "def interrupted(args):\n"
        "    exec('raise KeyboardInterrupt', {})\n"
        "t.run = interrupted\n"
        "sys.exit(main(['tune', '--config', 'c.toml', '--out', 'o']))\n"
    )
    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, str(tmp_path)])}
    proc = subprocess.run(
        [sys.executable, "-m", "ki_helper"], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == "cobot-design tune: interrupted"


@pytest.mark.filterwarnings("default::cobot_design.simulation.vocabulary.RenamedWarning")
def test_a_warning_is_one_line_naming_the_file_not_the_library_source(tmp_path, capsys):
    # an old name in a settings file warned in Python's format: the library's file and
    # line, then its source line `return cls.from_dict(data, source)` on a second line
    settings = tmp_path / "old.toml"
    settings.write_text("[limits]\ncompletion_tol = 0.005\n")
    argv = ["simulate", "--settings", str(settings), "--t-f", "0.05", "--no-plots"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"cobot-design simulate: warning (RenamedWarning): {settings} [limits]: "
        "'completion_tol' is the old name of 'end_tol'; read as 'end_tol' (rename it)"
    ], err


@pytest.mark.parametrize(
    "sig, code, word", [("INT", 130, "interrupted"), ("TERM", 143, "terminated")]
)
def test_a_signal_while_the_commands_import_is_one_line_not_a_traceback(
    monkeypatch, capsys, sig, code, word
):
    """SIGINT in the first half-second of `tune` (build_parser importing the commands,
    numpy among them) ended in a KeyboardInterrupt traceback, SIGTERM with -15
    (benchmarks/attack_inputs.py: 5 of 6 early signals); no input is read by then."""
    import signal

    import cobot_design.cli as cli

    real = cli.build_parser

    def slow_import():
        signal.raise_signal(getattr(signal, f"SIG{sig}"))  # lands while the modules load
        return real()

    monkeypatch.setattr(cli, "build_parser", slow_import)
    assert main(["tune", "--print-example"]) == code
    assert capsys.readouterr().err == f"cobot-design: {word}\n"


def test_every_option_of_every_command_has_a_help():
    # reproduce's positional experiment and --sensing, retune's --experiment and
    # --controller and export-c's --real-type showed in --help with no word on them
    import argparse

    from cobot_design.cli import build_parser

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    bare = [
        f"{name} {' '.join(action.option_strings) or action.dest}"
        for name, parser in sub.choices.items()
        for action in parser._actions
        if not action.help
    ]
    assert bare == []


def test_a_closed_stdout_pipe_ends_quietly_with_141(tmp_path):
    """`simulate ... | head` ended with 'error: Broken pipe' and exit 2."""
    import os
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": root}
    read, write = os.pipe()
    os.close(read)  # the reader has gone before the first line is written
    try:
        argv = ["simulate", "--t-f", "0.05", "--no-plots", "--out", str(tmp_path / "o")]
        proc = subprocess.run(
            [sys.executable, "-m", "cobot_design", *argv],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=tmp_path,
        )
    finally:
        os.close(write)
    assert (proc.returncode, proc.stderr) == (141, "")
    assert (tmp_path / "o" / "result.json").is_file()  # the work was done and kept


def test_no_command_is_a_usage_error_with_the_help_on_stderr(capsys):
    """`cobot-design` alone printed the help on stdout and exited 0."""
    assert main([]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.startswith("usage: cobot-design")
    assert "simulate" in captured.err


def test_signals_between_the_parse_and_the_command_are_one_line(monkeypatch, capsys):
    """SIGTERM had its default action (-15) between the parse and the command, and a
    Ctrl-C there (here: while the help prints) was a KeyboardInterrupt traceback."""
    import signal

    import cobot_design.cli as cli

    handlers = []
    monkeypatch.setattr(
        cli._Parser, "print_help", lambda self, *a: handlers.append(signal.getsignal(15))
    )
    assert cli.main([]) == 2  # no command: the help, a usage error
    assert handlers[0] not in (signal.SIG_DFL, signal.SIG_IGN, None)

    def interrupted(self, *a):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli._Parser, "print_help", interrupted)
    assert cli.main([]) == 130
    assert capsys.readouterr().err == "cobot-design: interrupted\n"
