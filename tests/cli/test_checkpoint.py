"""The tune checkpoint's signature (cobot_design/cli/_checkpoint.py)."""

from __future__ import annotations

import json
import os
import shutil
import stat

import numpy as np
import pytest

from cobot_design.cli import main
from cobot_design.cli._checkpoint import KEY_ENV, load_key, sign, verify
from cobot_design.cli._tune import _checksum
from tests._tiny_tune import finished_tiny_run


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A finished tiny run (its checkpoint signed under the session's key)."""
    return finished_tiny_run(tmp_path_factory.mktemp("ck"))


def _forge(path, edit):
    """Edit as a forger who knows the format but not the key: the checksum recomputed."""
    ck = json.loads(path.read_text())
    edit(ck)
    ck["checksum"] = _checksum(ck)
    path.write_text(json.dumps(ck))


def _not_incumbent(state):
    """(iteration, point) of a recorded value that never became the best so far."""
    best = np.inf
    for i, rec in enumerate(state["iterations"]):
        for j, f in enumerate(rec["f"]):
            if f is not None and f >= best and j != int(np.argmin(rec["f"])):
                return i, j
        best = min(best, min(v for v in rec["f"] if v is not None))
    raise AssertionError("every record became the incumbent")


@pytest.mark.parametrize("factor", [10.0, 1.001, 0.5])
def test_a_forged_value_is_refused_naming_the_file_and_the_field(run, tmp_path, capsys, factor):
    """Before: a value forged upward on a design that never became the incumbent was not
    re-simulated and steered the resumed search (other gains, exit 0); now any forged
    value, up or down, is refused before anything is simulated."""
    config, full = run
    out = tmp_path / "out"
    shutil.copytree(full, out)
    where = {}

    def edit(ck):
        state = ck["states"]["velocity-ratio"]
        i, j = where["ij"] = _not_incumbent(state)
        state["iterations"][i]["f"][j] *= factor

    _forge(out / "checkpoint.json", edit)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    args = ["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    i, _ = where["ij"]
    assert len(err) == 1
    assert (
        f"{out / 'checkpoint.json'}: field states['velocity-ratio'].iterations[{i}].f " in err[0]
    )
    assert "does not match its signature" in err[0]
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_a_checkpoint_of_another_key_is_refused(run, tmp_path, capsys, monkeypatch):
    config, full = run
    out = tmp_path / "out"
    shutil.copytree(full, out)
    args = ["tune", "--config", str(config), "--out", str(out), "--resume", "--no-progress"]
    monkeypatch.setenv(KEY_ENV, str(tmp_path / "keys" / "none.key"))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "no checkpoint key" in err and "none.key" in err and len(err.splitlines()) == 1
    other = tmp_path / "keys" / "other.key"
    monkeypatch.setenv(KEY_ENV, str(other))
    load_key()  # another user's or machine's key
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "field version does not match its signature" in err and str(other) in err


def test_the_key_is_created_private_and_refused_when_others_may_read_it(tmp_path, monkeypatch):
    path = tmp_path / "state" / "k.key"
    monkeypatch.setenv(KEY_ENV, str(path))
    key = load_key()
    assert len(key) == 32 and stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_key(create=False) == key
    os.chmod(path, 0o644)
    with pytest.raises(ValueError, match=r"k\.key: must be yours and readable by you only"):
        load_key()
    link = tmp_path / "link.key"
    link.symlink_to(path)
    monkeypatch.setenv(KEY_ENV, str(link))
    with pytest.raises(ValueError, match=r"link\.key: "):
        load_key()
    bad = tmp_path / "bad.key"
    bad.write_text("not hex\n")
    os.chmod(bad, 0o600)
    monkeypatch.setenv(KEY_ENV, str(bad))
    with pytest.raises(ValueError, match=r"bad\.key: not 64 hexadecimal digits"):
        load_key()


def _body(f):
    return {
        "version": 4,
        "states": {"s": {"iterations": [{"X": [[1.0]], "f": [f]}, {"X": [[2.0]], "f": [3.0]}]}},
    }


def test_moved_added_removed_and_mixed_fields_are_named():
    key = bytes(range(32))
    a, b = sign(_body(1.0), key), sign(_body(2.0), key)
    verify(a, key, "ck.json")
    swapped = json.loads(json.dumps(a))
    it = swapped["states"]["s"]["iterations"]
    it[0], it[1] = it[1], it[0]
    with pytest.raises(ValueError, match=r"ck\.json: field states\['s'\]\.iterations\[0\]\.X "):
        verify(swapped, key, "ck.json")
    added = json.loads(json.dumps(a))
    added["states"]["s"]["iterations"].append({"X": [[0.0]], "f": [-1.0]})
    with pytest.raises(ValueError, match=r"iterations\[2\]\.X has no signature"):
        verify(added, key, "ck.json")
    removed = json.loads(json.dumps(a))
    removed["states"]["s"]["iterations"].pop()
    with pytest.raises(ValueError, match=r"iterations\[1\]\.X was removed"):
        verify(removed, key, "ck.json")
    mixed = json.loads(json.dumps(a))  # each field genuinely signed, from two checkpoints
    mixed["states"]["s"]["iterations"][0]["f"] = b["states"]["s"]["iterations"][0]["f"]
    mixed["signatures"] = {
        **a["signatures"],
        **{k: v for k, v in b["signatures"].items() if "0].f" in k},
    }
    with pytest.raises(ValueError, match="field 'signature' does not match: its fields come from"):
        verify(mixed, key, "ck.json")
    with pytest.raises(ValueError, match="field 'signatures' is missing"):
        verify(_body(1.0), key, "ck.json")
