"""Atomic writes give ordinary permissions (``0o666 & ~umask``), not mkstemp's 0600."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from cobot_design._io import atomic_write_text, new_file_mode
from cobot_design._pairs import save_pair


@pytest.fixture(params=[0o022, 0o027, 0o077])
def umask(request):
    old = os.umask(request.param)
    yield request.param
    os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_new_file_mode_follows_the_umask(umask):
    assert new_file_mode() == 0o666 & ~umask


def test_atomic_write_respects_the_umask(tmp_path, umask):
    p = atomic_write_text(tmp_path / "a.txt", "x")
    plain = tmp_path / "plain.txt"
    plain.write_text("x")  # what open() gives under this umask
    assert _mode(p) == _mode(plain) == 0o666 & ~umask


def test_saved_result_pair_respects_the_umask(tmp_path, umask):
    npz, js = tmp_path / "r.npz", tmp_path / "r.json"
    save_pair(npz, js, {"k": 1}, {"t": np.arange(3.0)})
    assert _mode(npz) == _mode(js) == 0o666 & ~umask


def test_no_temporary_file_is_left(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "x")
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_parse_toml_names_the_source_for_every_parser_failure():
    from cobot_design._io import parse_toml

    # tomllib recurses (RecursionError) and reads integers of any length (a ValueError
    # naming no file): both reached the user from --settings (exit 1 / no file named)
    for text, why in [
        ("a = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
        ("a = " + "9" * 5000 + "\n", "Exceeds the limit"),
        ("[a\n", "Expected ']'"),
    ]:
        with pytest.raises(ValueError, match=f"^settings file 'x.toml': not valid TOML: {why}"):
            parse_toml(text, "settings file 'x.toml'")
    assert parse_toml("a = 1\n", "s") == {"a": 1}
