from pathlib import Path

import pytest

from cobot_design import derive
from cobot_design.symbolic.report import derivation_markdown, write_derivation
from tools.generate_c import version_mismatch

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("robot", "name"), [(None, "paper_cobot"), (3, "chain3")])
def test_committed_derivation_equals_fresh_generation(tmp_path, robot, name):
    fresh = write_derivation(robot, tmp_path).read_text()
    committed = (ROOT / "derivations" / f"{name}.md").read_text()
    why = version_mismatch("sympy")
    if fresh != committed and why:
        pytest.skip(f"{why}: another SymPy may print other LaTeX")
    assert fresh == committed, (
        f"derivations/{name}.md is stale: run `cobot-design derive --links 3`"
    )


def test_document_cites_paper_equations():
    text = derivation_markdown(derive())
    for tag in ("Eq. (1)", "Eq. (3)", "Eq. (4)"):
        assert tag in text
    assert r"L_{1} L_{2} \sin{\left(q_{2} \right)}" in text


@pytest.mark.parametrize("name", ["../../x", "<absolute>", "a/b", ".."])
def test_derivation_never_writes_outside_out(tmp_path, name):
    """Issue 9 item 6: the chain's name became a path outside ``--out``."""
    from cobot_design import ChainParams, GearParams, LinkParams

    link = LinkParams(0.3, 0.1, 1.0, 0.01)
    chain = ChainParams((link, link), (GearParams(0.03, 0.01),), name="ok")
    if name == "<absolute>":  # an absolute name outside --out (inside tmp_path: checked)
        name = str(tmp_path / "evil")
    object.__setattr__(chain, "name", name)  # as if validation had been bypassed
    out = tmp_path / "a" / "b"
    with pytest.raises(ValueError, match="chain name must be a C identifier"):
        write_derivation(chain, out)
    assert not any(tmp_path.rglob("*"))


def test_derivation_refuses_an_existing_file_as_out(tmp_path):
    (tmp_path / "f").write_text("keep")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        write_derivation(None, tmp_path / "f")
    assert (tmp_path / "f").read_text() == "keep"
