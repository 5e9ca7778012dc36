"""The committed artefacts record the CasADi and SymPy versions they were generated with.

``generated/versions.json`` (written by ``tools/generate_c.py``) names them; with those
versions installed the artefacts must be reproduced byte for byte, with others the
comparisons in tests/test_generated_c.py and tests/symbolic/test_report.py skip, saying
which version differs (another CasADi may print other C, another SymPy other LaTeX).
"""

import re

import pytest

from tools.generate_c import (
    GENERATED,
    compare_or_update_directory,
    generate,
    recorded_versions,
    version_mismatch,
)


def test_the_record_names_the_casadi_of_every_generated_file():
    made = recorded_versions()["casadi"]
    seen = set()
    for path in GENERATED.rglob("*"):
        if path.is_file():
            seen |= set(re.findall(r"\bCasADi\s+(\d+\.\d+\.\d+)", path.read_text()))
    assert seen == {made}, f"generated/c names CasADi {sorted(seen)}, the record {made}"


def test_generated_c_is_byte_identical_with_the_recorded_versions(tmp_path):
    why = version_mismatch("casadi", "sympy")
    if why:
        pytest.skip(f"{why}: the byte-for-byte comparison needs the recorded versions")
    generate(tmp_path)
    fresh = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    committed = {
        p.relative_to(GENERATED): p.read_bytes() for p in GENERATED.rglob("*") if p.is_file()
    }
    assert sorted(fresh) == sorted(committed)
    differ = [str(k) for k in fresh if fresh[k] != committed[k]]
    assert not differ, f"differ byte for byte (versions included): {differ}"
    assert compare_or_update_directory(tmp_path, GENERATED, update=False) == []
