# ruff: noqa: E501  (the table of cases reads best one case per line)
"""The command line under bad input, faults and interrupts (issue 9, item 11).

Every case runs ``cobot_design.cli.main`` in-process and asserts: the exit code (2 for
bad input, 130 for Ctrl-C, 1 for a bug), exactly one line on stderr of the form
``cobot-design <command>: error: ...`` naming the offending input, no traceback, and
that the output folder's previous content is untouched (nothing added, nothing
changed). One case sends a real SIGINT to a ``reproduce`` subprocess.
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cobot_design.cli import main

ROOT = Path(__file__).resolve().parents[2]


# -- helpers ---------------------------------------------------------------------------
def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (hidden ones included) with its content."""
    if not folder.exists():
        return {}
    if folder.is_file():
        return {".": folder.read_bytes()}
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture
def previous(tmp_path: Path) -> Path:
    """An output folder holding a previous, complete result."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text('{"previous": true}\n')
    (out / "notes.txt").write_text("kept\n")
    return out


def _files(tmp: Path) -> dict[str, Path]:
    """Input files of the cases, created on demand."""
    f = {
        "missing": tmp / "nope.toml",
        "folder": tmp / "a_folder",
        "int_cobot": tmp / "int_cobot.toml",
        "int_links": tmp / "int_links.toml",
        "link_field": tmp / "link_field.toml",
        "deep": tmp / "deep.toml",
        "binary": tmp / "binary.toml",
        "syntax": tmp / "syntax.toml",
        "bad_rows": tmp / "bad_rows.csv",
        "letter_o": tmp / "letter_o.csv",
        "a_file": tmp / "a_file",
    }
    f["folder"].mkdir(exist_ok=True)
    f["int_cobot"].write_text("cobot = 5\n")
    f["int_links"].write_text("[chain]\nlinks = 5\n")
    f["link_field"].write_text(
        "[chain]\n[[chain.links]]\nlength = 0.3\n[[chain.links]]\nlength = 0.25\n"
    )
    f["deep"].write_text("a = " + "[" * 50_000 + "]" * 50_000 + "\n")
    f["binary"].write_bytes(b"\x00\x01\xff\xfe[cobot]")
    f["syntax"].write_text("[cobot\nL1 = \n")
    f["bad_rows"].write_text("x,y\n0.3,0.1\n0.35,oops\n")
    f["letter_o"].write_text("0.3,O.1\n0.35,0.1\n0.4,0.1\n")
    f["a_file"].write_text("not a folder\n")
    return f


def _run(argv: list[str], capsys) -> tuple[int, list[str], str]:
    code = main(argv)
    cap = capsys.readouterr()
    return code, cap.err.splitlines(), cap.out


def _assert_one_line(lines: list[str], command: str, kind: str, *names: str) -> None:
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith(f"cobot-design {command}: {kind}"), line
    assert "Traceback" not in line
    for name in names:
        assert name in line, (name, line)


# -- bad input: every case exits 2 with one line naming the input ------------------------
# (id, argv with {placeholders}, command, names expected in the message)
CASES = [
    # files: parameter files
    (
        "params-missing",
        "derive --params {missing}",
        "derive",
        ["--params", "nope.toml", "no such file"],
    ),
    ("params-folder", "derive --params {folder}", "derive", ["--params", "a_folder", "folder"]),
    ("params-cobot-int", "derive --params {int_cobot}", "derive", ["--params", "int_cobot.toml"]),
    ("params-links-int", "export-c --params {int_links}", "export-c", ["int_links.toml"]),
    ("params-link-field", "derive --params {link_field}", "derive", ["link_field.toml"]),
    ("params-deep", "derive --params {deep}", "derive", ["--params", "deep.toml"]),
    ("params-binary", "derive --params {binary}", "derive", ["binary.toml"]),
    (
        "params-syntax",
        "manipulability --path circle --params {syntax}",
        "manipulability",
        ["syntax.toml"],
    ),
    ("stability-params", "stability --params {missing}", "stability", ["--params", "nope.toml"]),
    # files: path files
    ("path-missing", "simulate --path {missing}", "simulate", ["--path", "nope.toml"]),
    ("path-folder", "simulate --path {folder}", "simulate", ["--path", "a_folder", "folder"]),
    ("path-binary", "simulate --path {binary}", "simulate", ["--path", "binary.toml", "UTF-8"]),
    ("path-rows", "stability --path {bad_rows}", "stability", ["bad_rows.csv:3"]),
    (
        "manip-path-folder",
        "manipulability --path {folder}",
        "manipulability",
        ["--path", "a_folder"],
    ),
    (
        "manip-letter-o",
        "manipulability --path {letter_o}",
        "manipulability",
        ["letter_o.csv:1", "O.1"],
    ),
    # outputs, refused before the work starts
    ("out-is-file", "simulate --out {a_file}", "simulate", ["--out", "a_file", "not a folder"]),
    ("out-under-file", "derive --out {a_file}/sub", "derive", ["--out", "a_file", "is a file"]),
    (
        "out-proc",
        "export-c --out /proc/cobot_design_x",
        "export-c",
        ["--out", "/proc/cobot_design_x"],
    ),
    ("manip-out-file", "manipulability --path circle --out {a_file}", "manipulability", ["--out"]),
    ("stability-out-file", "stability --out {a_file}", "stability", ["--out", "a_file"]),
    ("reproduce-out-file", "reproduce --out {a_file}", "reproduce", ["--out", "a_file"]),
    (
        "reproduce-json-dir",
        "reproduce --json {folder}",
        "reproduce",
        ["--json", "a_folder", "folder"],
    ),
    ("export-name-dots", "export-c --name ../../evil", "export-c", ["--name", "../../evil"]),
    ("export-name-abs", "export-c --name /tmp/evil", "export-c", ["--name", "/tmp/evil"]),
    ("export-ctrl-name", "export-c --controller classical --name a/b", "export-c", ["--name"]),
    ("export-prefix", "export-c --prefix 1x_", "export-c", ["--prefix", "1x_"]),
    ("export-int-type", "export-c --int-type int;evil", "export-c", ["--int-type"]),
    # options
    ("seed-negative", "simulate --seed -1", "simulate", ["--seed", "-1"]),
    ("t-f-nan", "simulate --t-f nan", "simulate", ["--t-f", "nan"]),
    ("T-s-negative", "simulate --T-s -1", "simulate", ["--T-s"]),
    ("counts-zero", "simulate --counts 0", "simulate", ["--counts"]),
    ("gain-syntax", "simulate --gain K11", "simulate", ["--gain", "NAME=VALUE"]),
    ("cutoff-nan", "export-c --controller classical --cutoff-hz nan", "export-c", ["--cutoff-hz"]),
    (
        "cutoff-negative",
        "export-c --controller classical --cutoff-hz -5",
        "export-c",
        ["--cutoff-hz"],
    ),
    ("unknown-option", "simulate --bogus 3", "simulate", ["--bogus"]),
    ("seeds-zero", "reproduce --seeds 0", "reproduce", ["--seeds"]),
    ("retune-grid", "retune --grid 0", "retune", ["--grid"]),
    ("stability-range", "stability --range 1 nan 1 2", "stability", ["--range"]),
    # limits: refused before anything is allocated
    (
        "limit-t-f-1e5",
        "simulate --t-f 1e5",
        "simulate",
        ["t_f = 100000 s", "100000001 samples", "100000000"],
    ),
    (
        "limit-T-s-1e-9",
        "simulate --t-f 0.2 --T-s 1e-9",
        "simulate",
        ["T_s = 1e-09 s", "200000001 samples"],
    ),
    ("limit-t-f-1e7", "simulate --t-f 1e7", "simulate", ["t_f = 1e+07 s", "10000000001 samples"]),
    (
        "limit-memory",
        "simulate --t-f 2e4",
        "simulate",
        ["GiB of memory", "COBOT_DESIGN_MAX_MEMORY"],
    ),
    (
        "limit-retune",
        "retune --experiment circle --controller classical --t-f 1e7",
        "retune",
        ["t_f = 1e+07 s"],
    ),
    ("limit-stability", "stability --t-f 1e7 --no-sweeps", "stability", ["t_f = 1e+07 s"]),
]


@pytest.mark.parametrize(
    ("argv", "command", "names"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input_is_one_line_exit_2_and_harms_nothing(
    tmp_path, previous, capsys, argv, command, names
):
    files = _files(tmp_path)
    args = argv.format(**files).split()
    if "--out" not in args and command != "retune":
        args += ["--out", str(previous)]
    before = {p: _snapshot(p) for p in (previous, files["a_file"], files["folder"])}
    code, err, out = _run(args, capsys)
    assert code == 2, (code, err)
    kind = "error:"
    _assert_one_line(err, command, kind, *names)
    assert out == ""
    for p, snap in before.items():
        assert _snapshot(p) == snap, p  # nothing written, nothing changed
    assert not list(tmp_path.glob("**/INCOMPLETE*"))


def test_read_only_output_folder(tmp_path, previous, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders; /proc covers the refusal")
    previous.chmod(0o500)
    try:
        code, err, _ = _run(["derive", "--out", str(previous)], capsys)
    finally:
        previous.chmod(0o700)
    assert code == 2
    _assert_one_line(err, "derive", "error:", "--out", "Permission denied")


# -- faults during the work: previous output intact, no staging folder, no hidden files --
def _fail_figures(exc: BaseException):
    def save_figures(result, folder):
        (Path(folder) / "path.png").write_bytes(b"half a figure")
        raise exc

    return save_figures


@pytest.mark.parametrize(
    ("exc", "code", "line"),
    [
        (KeyboardInterrupt(), 130, "cobot-design simulate: interrupted"),
        (
            OSError(errno.ENOSPC, "No space left on device", "x/path.png"),
            2,
            "cobot-design simulate: error: 'x/path.png': No space left on device",
        ),
        (
            RuntimeError("boom"),
            1,
            "cobot-design simulate: internal error: RuntimeError: boom "
            "(this is a bug, please report it; rerun with --debug or COBOT_DESIGN_DEBUG=1",
        ),
    ],
    ids=["ctrl-c", "disk-full", "bug"],
)
def test_failure_mid_write_keeps_the_previous_output(
    monkeypatch, previous, capsys, exc, code, line
):
    import cobot_design.simulation.plotting as cmd  # where simulate takes its figures from

    monkeypatch.setattr(cmd, "save_figures", _fail_figures(exc))
    before = _snapshot(previous)
    got, err, _ = _run(["simulate", "--t-f", "0.05", "--out", str(previous)], capsys)
    assert got == code
    assert len(err) == 1 and err[0].startswith(line), err
    assert _snapshot(previous) == before  # result.json of the new run was not moved in
    assert sorted(p.name for p in previous.iterdir()) == ["notes.txt", "result.json"]


def test_sigterm_mid_write_keeps_the_previous_output(monkeypatch, previous, capsys):
    import cobot_design.simulation.plotting as cmd  # where simulate takes its figures from

    def save_figures(result, folder):
        (Path(folder) / "path.png").write_bytes(b"half a figure")
        signal.raise_signal(
            signal.SIGTERM
        )  # in this thread; the handler raises at the next bytecode
        time.sleep(5)
        raise AssertionError("SIGTERM did not stop the command")

    monkeypatch.setattr(cmd, "save_figures", save_figures)
    before = _snapshot(previous)
    code, err, _ = _run(["simulate", "--t-f", "0.05", "--out", str(previous)], capsys)
    assert code == 143 and err == ["cobot-design simulate: terminated"]
    assert _snapshot(previous) == before
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored after the command


def test_unreadable_input_file_is_named(monkeypatch, tmp_path, capsys):
    import cobot_design.params as params

    f = tmp_path / "robot.toml"
    f.write_text("[cobot]\n")

    def load_params(path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(params, "load_params", load_params)
    code, err, _ = _run(["derive", "--params", str(f), "--out", str(tmp_path / "d")], capsys)
    assert code == 2
    _assert_one_line(
        err, "derive", "error:", f"--params {str(f)!r}: cannot read: Permission denied"
    )
    assert not (tmp_path / "d").exists()


def test_debug_shows_the_traceback_of_a_bug(monkeypatch, previous):
    import cobot_design.simulation.plotting as cmd  # where simulate takes its figures from

    monkeypatch.setattr(cmd, "save_figures", _fail_figures(RuntimeError("boom")))
    with pytest.raises(RuntimeError, match="boom"):
        main(["--debug", "simulate", "--t-f", "0.05", "--out", str(previous)])
    # after the command too, where the error hint's reader types it
    with pytest.raises(RuntimeError, match="boom"):
        main(["simulate", "--t-f", "0.05", "--out", str(previous), "--debug"])
    monkeypatch.setenv("COBOT_DESIGN_DEBUG", "1")
    with pytest.raises(RuntimeError, match="boom"):
        main(["simulate", "--t-f", "0.05", "--out", str(previous)])
    assert sorted(p.name for p in previous.iterdir()) == ["notes.txt", "result.json"]


def test_every_command_takes_debug_after_its_name():
    from cobot_design.cli import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in commands.choices.items():
        action = command._option_string_actions.get("--debug")
        assert action is not None, name
        # absent after the command, the value given before it stands
        assert action.default is argparse.SUPPRESS, name
    assert parser.parse_args(["--debug", "simulate"]).debug is True
    assert parser.parse_args(["simulate", "--debug"]).debug is True
    assert parser.parse_args(["simulate"]).debug is False


def test_success_replaces_files_and_leaves_no_trace(tmp_path, previous, capsys):
    code, err, out = _run(
        ["simulate", "--t-f", "0.05", "--no-plots", "--out", str(previous)], capsys
    )
    assert code == 0, err
    names = sorted(p.name for p in previous.iterdir())
    assert names == ["notes.txt", "result.json", "result.npz"]  # no staging, no .tmp
    assert b"previous" not in (previous / "result.json").read_bytes()
    assert f"wrote {previous / 'result.npz'}" in out
    # a new folder (and its missing parents) is created only by a successful run
    deep = tmp_path / "new" / "deeper"
    assert main(["simulate", "--t-f", "1e7", "--out", str(deep)]) == 2
    assert not (tmp_path / "new").exists()


def test_json_outside_out_is_written_at_the_end(tmp_path, monkeypatch, capsys):
    """``reproduce --json`` elsewhere: staged with the rest, moved in last."""
    import cobot_design.experiments as exps

    def fake_reproduce(*a, **k):
        return "rep"

    def fake_write(rep, out_dir, json_path):
        out_dir.mkdir(parents=True, exist_ok=True)
        files = {"report": out_dir / "report.md", "robustness": out_dir / "robustness.json"}
        for p in files.values():
            p.write_text("new\n")
        json_path.write_text("{}\n")
        return {**files, "json": json_path, "fig": out_dir / "fig.png"}

    monkeypatch.setattr(exps, "reproduce", fake_reproduce)
    monkeypatch.setattr(exps, "write_reproduction", fake_write)
    js = tmp_path / "elsewhere" / "summary.json"
    code, err, out = _run(["reproduce", "--out", str(tmp_path / "rep"), "--json", str(js)], capsys)
    assert code == 0, err
    assert js.read_text() == "{}\n" and f"wrote {js}" in out
    assert sorted(p.name for p in (tmp_path / "rep").iterdir()) == ["report.md", "robustness.json"]


# -- the module entry point ------------------------------------------------------------
def test_importing_main_does_not_run_the_cli():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run(
        [sys.executable, "-c", "import cobot_design.__main__"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 0 and r.stdout == "" and r.stderr == ""
    r = subprocess.run(
        [sys.executable, "-m", "cobot_design", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 0 and "usage: cobot-design" in r.stdout


# -- a real Ctrl-C ---------------------------------------------------------------------
# The child is the real command line, held at its worst moment: every file of the new
# run written into the staging folder, none moved in yet. SIGINT arrives there, so the
# test does not depend on how fast the machine is.
_HOLD = """
import sys, time
import cobot_design.experiments as exps
real = exps.write_reproduction
def held(*args, **kwargs):
    files = real(*args, **kwargs)
    print("READY: files staged", file=sys.stderr, flush=True)
    time.sleep(600)
    return files
exps.write_reproduction = held
from cobot_design.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigint_during_reproduce_keeps_the_previous_output(previous):
    """SIGINT with the new files staged: exit 130, one 'interrupted' line, old files."""
    before = _snapshot(previous)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            _HOLD,
            "reproduce",
            "circle",
            "--fast",
            "--no-robustness",
            "--out",
            str(previous),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        lines = []
        for line in proc.stderr:
            lines.append(line)
            if line.startswith("READY"):
                break
        staged = list(previous.glob("INCOMPLETE-reproduce-*"))
        assert len(staged) == 1, lines  # the new run sits in a folder marked as such
        assert (staged[0] / "report.md").is_file()
        proc.send_signal(signal.SIGINT)
        _, err_rest = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    lines += err_rest.splitlines(keepends=True)
    assert proc.returncode == 130, lines
    tail = [ln.rstrip("\n") for ln in lines if ln.strip()][-1]
    assert tail == "cobot-design reproduce: interrupted"
    assert not any("Traceback" in ln for ln in lines)
    assert _snapshot(previous) == before  # the previous output, complete and untouched
    assert sorted(p.name for p in previous.iterdir()) == ["notes.txt", "result.json"]


def _import_swallowing_the_signal(sig: int):
    """An import that turns the signal's exception into an ImportError, as numpy's does."""

    def build_parser():
        try:
            signal.raise_signal(sig)
            time.sleep(5)
        except BaseException:  # KeyboardInterrupt or the CLI's SIGTERM exception
            raise ImportError('PyCapsule_Import could not import module "datetime"') from None
        raise AssertionError("the signal did not interrupt")

    return build_parser


@pytest.mark.parametrize(
    ("sig", "code", "word"),
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")],
)
def test_a_signal_an_import_turns_into_an_import_error_still_ends_as_interrupted(
    monkeypatch, capsys, sig, code, word
):
    """A Ctrl-C in numpy's C-extension import was a 60-line ImportError, exit 1."""
    import cobot_design.cli as cli

    monkeypatch.setattr(cli, "build_parser", _import_swallowing_the_signal(sig))
    got, err, _ = _run(["simulate", "--help"], capsys)
    assert got == code and err == [f"cobot-design: {word}"], (got, err)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_an_import_error_without_a_signal_is_not_called_an_interrupt(monkeypatch, capsys):
    import cobot_design.cli as cli

    def build_parser():
        raise ImportError("no module named nowhere")

    monkeypatch.setattr(cli, "build_parser", build_parser)
    with pytest.raises(ImportError, match="nowhere"):
        cli.main(["simulate", "--help"])
