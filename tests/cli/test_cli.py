import subprocess
import sys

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
        [sys.executable, "-m", "cobot_design", "--version"], capture_output=True, text=True,
        check=True,
    )  # fmt: skip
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
    assert "--links must be positive" in capsys.readouterr().err
