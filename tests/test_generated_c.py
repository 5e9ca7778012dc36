"""The committed C code under generated/c/ equals a fresh generation."""

from pathlib import Path

import pytest

from tools.generate_c import (
    GENERATED,
    _normalise,
    compare_or_update_directory,
    generate,
    version_mismatch,
)


def test_committed_c_equals_fresh_generation(tmp_path):
    files = generate(tmp_path)
    assert {p.relative_to(tmp_path).parts[0] for p in files} == {
        "README.md",
        "model",
        "velocity_ratio",
        "classical",
    }
    problems = compare_or_update_directory(tmp_path, GENERATED, update=False)
    why = version_mismatch("casadi", "sympy")
    if problems and why:
        pytest.skip(f"{why}: another CasADi may print other C ({len(problems)} files differ)")
    assert not problems, (
        "generated/c/ is stale: run `python tools/generate_c.py` and commit it\n"
        + "\n".join(problems)
    )


def test_compare_or_update_directory(tmp_path):
    fresh, committed = tmp_path / "fresh", tmp_path / "committed"
    (fresh / "a").mkdir(parents=True)
    (fresh / "a" / "x.c").write_text("/* CasADi 3.8.2 */ int x;\n")
    assert compare_or_update_directory(fresh, committed, update=False) == [
        f"{Path('a/x.c')}: missing from {committed}"
    ]
    assert compare_or_update_directory(fresh, committed, update=True)
    assert compare_or_update_directory(fresh, committed, update=False) == []
    # a generator version change alone is not a difference; a code change is
    (committed / "a" / "x.c").write_text("/* CasADi 3.9.0 */ int x;\n")
    assert compare_or_update_directory(fresh, committed, update=False) == []
    (committed / "a" / "x.c").write_text("/* CasADi 3.8.2 */ int y;\n")
    (committed / "stale.h").write_text("")
    problems = compare_or_update_directory(fresh, committed, update=False)
    assert [p.split(":")[0] for p in problems] == [str(Path("a/x.c")), "stale.h"]
    assert _normalise("cobot_design 0.1.0 (x)") == "cobot_design <version> (x)"
