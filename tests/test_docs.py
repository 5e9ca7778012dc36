"""The documentation site builds with no warning, its tables come from the committed
JSON outputs, and every Python example of its pages runs as written.

The build here renders the notebooks with their stored outputs (``docs/_notebooks``),
without executing them (``tests/test_notebooks.py``
executes them); ``.ci/run`` also builds the site with ``COBOT_DOCS_EXECUTE=1``, which
executes the notebooks (default mode) inside the build.
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.glob("*.md"))
BLOCKS = [
    (page, i, code)
    for page in PAGES
    for i, code in enumerate(re.findall(r"```python\n(.*?)```", page.read_text("utf-8"), re.S))
]
#: Pages the index must list (issue 11's list, plus the notebooks).
REQUIRED_PAGES = (
    "getting-started",
    "model",
    "simulation",
    "controllers",
    "reproducing",
    "tuning",
    "analysis",
    "code-export",
    "design-notes",
    "reliability",
    "benchmarks",
    "api",
    "notebooks",
)


def _results_tables():
    spec = importlib.util.spec_from_file_location(
        "results_tables", DOCS / "_ext" / "results_tables.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _env() -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("COBOT_DOCS_EXECUTE", "COBOT_DOCS_INTERSPHINX")
    }
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            "-d",
            str(out / "doctrees"),
            str(DOCS),
            str(out / "html"),
        ],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "WARNING" not in proc.stderr and "ERROR" not in proc.stderr, proc.stderr[-4000:]
    return out / "html"


def test_site_builds_without_warnings_and_has_every_page(site):
    for page in REQUIRED_PAGES:
        assert (site / f"{page}.html").is_file(), page
    index = (site / "index.html").read_text("utf-8")
    for page in REQUIRED_PAGES:
        assert f'href="{page}.html"' in index, f"index does not link {page}"
    api = site / "generated"  # one page per subpackage, every name of its __all__
    for name in (
        "cobot_design.simulation.simulate",
        "cobot_design.symbolic.derive",
        "cobot_design.control.VelocityRatioController",
        "cobot_design.simulation.SimulationResult.save",
    ):
        module = ".".join(name.split(".")[:2])
        page = (api / f"{module}.html").read_text("utf-8")
        assert f'id="{name}"' in page, f"no API entry for {name}"
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    for nb in notebooks:
        assert (site / "notebooks" / f"{nb}.html").is_file(), nb


def test_the_default_build_shows_the_notebooks_outputs_and_the_front_pages_figures(site):
    # the default build held one figure in all: notebook pages showed code, no output
    import nbformat

    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        stored = nbformat.read(DOCS / "_notebooks" / path.name, as_version=4)
        images = sum(
            "image/png" in o.get("data", {}) for c in stored.cells for o in c.get("outputs", [])
        )
        page = (site / "notebooks" / f"{path.stem}.html").read_text("utf-8")
        assert page.count('class="cell_output') > 0, path.stem  # printed output shown
        assert page.count("<img") >= images, (path.stem, images)
    index = (site / "index.html").read_text("utf-8")
    figures = (
        "workspace_maps.png",
        "animation.gif",
        "fig11_ellipse_motor.png",
        "convergence.png",
        "sensitivity.png",
    )
    for figure in figures:
        assert figure in index and (site / "_images" / figure).is_file(), figure
    assert index.count("<img") == len(figures) and "velocity_ratio_controller" in index


def test_math_renders_offline_from_the_site_itself(site):
    # MathJax from a CDN showed raw "\\(\\dot q_2\\)" without a network
    page = (site / "model.html").read_text("utf-8")  # the derivation: math throughout
    assert 'src="_static/mathjax/tex-chtml.js"' in page
    assert (site / "_static" / "mathjax" / "tex-chtml.js").is_file()
    assert (site / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2").is_dir()
    for html in site.rglob("*.html"):
        text = html.read_text("utf-8")
        assert "cdn.jsdelivr.net" not in text and "mathjax@" not in text, html.name


def test_api_summaries_are_whole_sentences(site):
    # autosummary cut "the paper's presets (Eqs. 11, 12)" at "(Eqs." and showed
    # "(module notes)" pointers in tables of names
    import html as _html
    import re

    cells = []
    for page in (site / "generated").glob("*.html"):
        text = page.read_text("utf-8")
        cells += re.findall(r'<tr class="row-[a-z]+"><td>.*?</td>\s*<td>(.*?)</td>', text, re.S)
    summaries = [_html.unescape(re.sub("<.*?>", "", c)).strip() for c in cells]
    assert len(summaries) > 100
    cut = [t for t in summaries if re.search(r"\b(Eqs?|Sect|Figs?)\.$", t)]
    assert not cut, cut
    assert not [t for t in summaries if "module notes" in t or "class notes" in t]
    api = (site / "api.html").read_text("utf-8")
    assert "presets (Eqs. 11, 12)" in _html.unescape(api)


def test_site_tables_show_the_committed_reproduction(site):
    html = (site / "reproducing.html").read_text("utf-8")
    data = json.loads((DOCS / "_data" / "reproduction.json").read_text("utf-8"))
    fmt = _results_tables()._g
    for runs in data.values():
        for run in runs.values():
            assert f"{fmt(run['rms_path_error_mm'])} / {fmt(run['max_path_error_mm'])}" in html
    assert "docs/_data/reproduction.json" in html  # the provenance line


def test_table_builders_read_every_row_and_both_vocabularies(tmp_path, monkeypatch):
    rt = _results_tables()
    head, rows = rt.reproduce_rows()
    data = json.loads((DOCS / "_data" / "reproduction.json").read_text("utf-8"))
    assert len(rows) == sum(len(runs) for runs in data.values())
    assert all(len(r) == len(head) for r in rows)
    # the newer vocabulary: the run's status and the task's completion named apart
    run = {
        "rms_path_error_mm": 1.0,
        "max_path_error_mm": 2.0,
        "peak_motor_speed_rad_s": 3.0,
        "min_abs_det_J": 0.5,
        "run_status": "saturated",
        "task_completed": True,
    }
    (tmp_path / "reproduction.json").write_text(json.dumps({"circle": {"cartesian": run}}))
    monkeypatch.setattr(rt, "DATA", tmp_path)
    _, rows = rt.reproduce_rows()
    assert rows == [
        ["circle", "Cartesian J^-1 baseline", "", "saturated", "yes", "1 / 2", "3", "0.5"]
    ]


def test_every_table_has_its_data_and_provenance():
    rt = _results_tables()
    prov = json.loads((DOCS / "_data" / "provenance.json").read_text("utf-8"))
    used = set()
    for page in PAGES:
        used |= set(re.findall(r"```\{results-table\} (\S+)", page.read_text("utf-8")))
    assert used == set(rt.TABLES), used ^ set(rt.TABLES)
    for name, (builder, data_file) in rt.TABLES.items():
        head, rows = builder()
        assert rows and all(len(r) == len(head) for r in rows), name
        assert {"command", "when_utc", "machine"} <= set(prov[data_file]), data_file


def test_nothing_points_outside_the_repository():
    outside = ("../" + "shared", "DESIGN" + ".md")  # split: a grep for them finds no test
    for page in [*PAGES, ROOT / "README.md"]:
        text = page.read_text("utf-8")
        assert not any(o in text for o in outside), page.name
        links = re.findall(r"\]\(([^)\s]+)\)", text)
        links += re.findall(r"```\{include\} (\S+)", text)
        for link in links:
            if re.match(r"[a-z]+://", link) or link.startswith("#"):
                continue
            target = (page.parent / link.split("#")[0]).resolve()
            assert target.is_relative_to(ROOT), (page.name, link)
            assert target.exists(), (page.name, link)


def test_the_docs_have_examples():
    assert len(BLOCKS) >= 8


@pytest.mark.parametrize("page,i,code", BLOCKS, ids=[f"{p.stem}-{i}" for p, i, _ in BLOCKS])
def test_docs_example_runs(page, i, code, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"{page.name} block {i}:\n{proc.stderr[-3000:]}"


def test_the_getting_started_claims_about_params_match_every_commands_help():
    # "every command takes --params robot.toml" was false for tune, reproduce, retune
    import re

    from cobot_design.cli import build_parser

    text = (DOCS / "getting-started.md").read_text("utf-8")
    claim = re.search(r"`derive`.*?take `--params robot.toml`", text, re.S).group(0)
    named = set(re.findall(r"`([a-z-]+)`", claim)) - {"--params robot.toml"}
    parser = build_parser()
    commands = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    takes = {n for n, c in commands.choices.items() if "--params" in c._option_string_actions}
    assert named == takes, (named, takes)


@pytest.mark.parametrize("page", ["README.md", "docs/getting-started.md"])
def test_the_command_tables_list_every_command(page):
    # export-fmu landed without a row in either table of commands
    from cobot_design.cli import build_parser

    commands = next(
        a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction"
    ).choices
    rows = set(
        re.findall(r"^\| `cobot-design ([a-z-]+)` \|", (ROOT / page).read_text("utf-8"), re.M)
    )
    assert rows == set(commands), (sorted(set(commands) - rows), sorted(rows - set(commands)))


def test_the_export_c_default_gains_the_docs_state_are_the_controllers():
    # code-export.md said export-c defaults to the paper's circle gains, which the
    # recommended law (the default everywhere else) does not have
    import numpy as np

    from cobot_design.control import PAPER_GAINS_CLASSICAL, PAPER_GAINS_VELOCITY_RATIO
    from cobot_design.control.registry import get_controller

    text = re.sub(r"\s+", " ", (DOCS / "code-export.md").read_text("utf-8"))
    said = re.search(
        r"the paper's circle gains for `velocity-ratio` and `classical`, \(([^)]*)\) "
        r"for the recommended `velocity-ratio-no-omega-startup`",
        text,
    )
    assert said, "the defaults sentence of export-c moved"
    recommended = [float(g) for g in said.group(1).split(",")]
    assert np.array_equal(get_controller("velocity-ratio-no-omega-startup").gains, recommended)
    assert np.array_equal(
        get_controller("velocity-ratio").gains, PAPER_GAINS_VELOCITY_RATIO["circle"]
    )
    assert np.array_equal(get_controller("classical").gains, PAPER_GAINS_CLASSICAL["circle"])


def test_the_commands_said_to_read_a_gains_file_are_those_with_gains_file():
    # export-fmu controller takes --gains-file but was missing from tuning.md's list
    import argparse

    from cobot_design.cli import build_parser

    def takes(parser):
        found = "--gains-file" in parser._option_string_actions
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                found = any([found, *(takes(c) for c in a.choices.values())])
        return found

    commands = next(
        a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction"
    ).choices
    readers = {name for name, c in commands.items() if takes(c)}
    text = re.sub(r"\s+", " ", (DOCS / "tuning.md").read_text("utf-8"))
    said = re.search(r"a gains file that (.*?) read with `--gains-file`", text).group(1)
    named = {m.split()[0] for m in re.findall(r"`([a-z-]+(?: [a-z-]+)?)`", said)}
    assert named == readers, (named, readers)


def test_the_front_pages_board_loop_has_the_code_export_steps():
    # index.md's loop skipped the reference (code-export.md's step 3), as if the law
    # alone were the board's sample
    index = (DOCS / "index.md").read_text("utf-8")
    loop = index.split("```c", 1)[1].split("```", 1)[0]
    steps = re.findall(r"/\* (\d)\. ([^*]*)\*/", loop)
    assert [int(n) for n, _ in steps] == [1, 2, 3, 4, 5], steps
    assert "reference" in steps[2][1]
    export = (DOCS / "code-export.md").read_text("utf-8")
    assert "3. compute the reference `q_d, dq_d, X_d, dX_d` at `t`" in export
    assert "`NAME_step(q_meas, t, state, w_s_cmd)`" in index
    assert "| `NAME_step` | `q_meas[N], t, state[NAME_STATE_SIZE], w_s_cmd[G]` |" in export


def _command_mentions(text: str) -> list[tuple[str, str]]:
    """(command, the rest of the mention) for each ``cobot-design CMD ...`` in ``text``,
    and each inline ```CMD --flag ...``` naming a command of the CLI."""
    from cobot_design.cli import build_parser

    commands = next(
        a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction"
    ).choices
    names = "|".join(sorted(map(re.escape, commands), key=len, reverse=True))
    text = re.sub(r"\\\n\s*", " ", text)  # shell line continuations
    found = re.findall(rf"cobot-design\s+({names})\b([^`\n]*)", text)
    found += re.findall(rf"`({names})\s+(--[^`\n]*)`", text)
    return found


def test_every_flag_the_docs_give_a_command_exists():
    # getting-started.md said every command takes --params, which tune, reproduce and
    # retune did not; a flag named in the docs must be one of that command's options
    from cobot_design.cli import build_parser

    parser = build_parser()
    commands = next(
        a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"
    ).choices
    checked, wrong = 0, []
    for page in [*PAGES, ROOT / "README.md"]:
        for command, rest in _command_mentions(page.read_text("utf-8")):
            rest = rest.split("#")[0].split(";")[0].split("&&")[0].split("|")[0]
            options = commands[command]._option_string_actions
            for flag in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", rest):
                checked += 1
                if flag not in options and flag not in parser._option_string_actions:
                    wrong.append(f"{page.name}: {command} {flag}")
    assert checked > 30, checked  # the pattern finds the docs' command lines
    assert not wrong, wrong


def test_the_flag_check_finds_a_false_claim():
    mentions = _command_mentions("run `cobot-design tune --config t.toml --params robot.toml`")
    assert mentions == [("tune", " --config t.toml --params robot.toml")]
    assert _command_mentions("or `export-c --controller velocity-ratio`") == [
        ("export-c", "--controller velocity-ratio")
    ]
