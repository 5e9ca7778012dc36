from pathlib import Path

import pytest

from cobot_design import derive
from cobot_design.symbolic.report import derivation_markdown, write_derivation

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("robot", "name"), [(None, "paper_cobot"), (3, "chain3")])
def test_committed_derivation_equals_fresh_generation(tmp_path, robot, name):
    fresh = write_derivation(robot, tmp_path).read_text()
    committed = (ROOT / "derivations" / f"{name}.md").read_text()
    assert fresh == committed, (
        f"derivations/{name}.md is stale: run `cobot-design derive --links 3`"
    )


def test_document_cites_paper_equations():
    text = derivation_markdown(derive())
    for tag in ("Eq. (1)", "Eq. (3)", "Eq. (4)"):
        assert tag in text
    assert r"L_{1} L_{2} \sin{\left(q_{2} \right)}" in text
