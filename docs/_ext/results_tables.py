"""Sphinx directives that build the site's results tables from committed JSON outputs.

The numbers on the site are never typed by hand: each table is read at build time from
a file of ``docs/_data/`` that a real run wrote (``python -m tools.refresh_docs_data``
regenerates all of them on the machine at hand):

- ``reproduction.json`` and ``robustness.json``: ``cobot-design reproduce`` (full runs);
- ``bench_model.json``: ``python benchmarks/bench_model.py --json FILE``;
- ``bench_controller.json``: ``python benchmarks/bench_controller.py --json FILE``;
- ``bench_onboard.json``: ``python benchmarks/bench_onboard.py --json FILE``;
- ``bench_tuning.json``: ``python benchmarks/bench_tuning.py --json FILE``;
- ``bench_loop_floor.json``: ``python benchmarks/bench_loop_floor.py --json FILE``;
- ``bench_stability.json``: ``python benchmarks/bench_stability.py --json FILE``;
- ``provenance.json``: for each of them, the command, when (UTC) and on what machine.

Directive (MyST: ```` ```{results-table} NAME ```` ````):

- ``results-table``: one of :data:`TABLES` (``reproduce``, ``robustness``,
  ``bench-model``, ``bench-controller``, ``bench-onboard``, ``bench-tuning``,
  ``bench-loop-floor``, ``bench-stability``);
Each table is followed by a line saying which command wrote its data file, when and where.

The JSON vocabulary of ``reproduce`` is read tolerantly: the task's completion is
``task_completed`` (or, in older files, ``completed``) and the run's physical status is
``run_status`` (or ``status``).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

DATA = Path(__file__).resolve().parents[1] / "_data"

#: Readable names of the reproduction's controller labels (unknown labels print as is).
LABELS = {
    "velocity-ratio": "velocity-ratio (Eq. 10)",
    "velocity-ratio-paper-gains": "velocity-ratio, paper gains",
    "velocity-ratio-no-omega": "velocity-ratio without Omega",
    "velocity-ratio-as-printed": "velocity-ratio as printed",
    "classical": "classical (Eqs. 2-3)",
    "classical-paper-gains": "classical, paper gains",
    "cartesian": "Cartesian J^-1 baseline",
    "cartesian-dls": "Cartesian DLS baseline",
}
#: Row order of the reproduction table.
ORDER = (
    "velocity-ratio",
    "velocity-ratio-paper-gains",
    "velocity-ratio-no-omega",
    "velocity-ratio-as-printed",
    "classical",
    "classical-paper-gains",
    "cartesian",
    "cartesian-dls",
)


def load(name: str) -> Any:
    """Read ``docs/_data/NAME`` (a clear error naming the file if it is missing)."""
    path = DATA / name
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run python -m tools.refresh_docs_data")
    return json.loads(path.read_text(encoding="utf-8"))


def _g(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits (whole from 1000 on; an exponent below 1e-3)."""
    if x == 0:
        return "0"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    v = float(f"{x:.{digits}g}")
    if abs(v) < 1e-3:
        return f"{v:.{digits - 1}e}".replace("e-0", "e-")
    return f"{v:.12g}"


def _first(d: dict[str, Any], *keys: str) -> Any:
    for k in keys:
        if k in d:
            return d[k]
    raise KeyError(f"none of {keys} in {sorted(d)}")


def reproduce_rows() -> tuple[list[str], list[list[str]]]:
    """The figures of merit of every (experiment, controller) of ``reproduction.json``."""
    data = load("reproduction.json")
    head = [
        "path",
        "controller",
        "gains",
        "run status",
        "task completed",
        "RMS / max path error (mm)",
        "peak motor speed (rad/s)",
        "min abs(det J) (m^2)",
    ]
    rows = []
    for exp in ("circle", "ellipse"):
        runs = data.get(exp, {})
        for label in [k for k in ORDER if k in runs] + [k for k in runs if k not in ORDER]:
            r = runs[label]
            done = _first(r, "task_completed", "completed")
            rows.append(
                [
                    exp,
                    LABELS.get(label, label),
                    r.get("gain_source", ""),
                    str(_first(r, "run_status", "status")),
                    "yes" if done else "no",
                    f"{_g(r['rms_path_error_mm'])} / {_g(r['max_path_error_mm'])}",
                    _g(r["peak_motor_speed_rad_s"]),
                    _g(r["min_abs_det_J"], 2),
                ]
            )
    return head, rows


def robustness_rows() -> tuple[list[str], list[list[str]]]:
    """Completion rate, median RMS and median peak motor speed per robustness cell."""
    data = load("robustness.json")
    cells = data["robustness"]
    ctrls: list[str] = []
    for c in cells:
        if c["controller"] not in ctrls:
            ctrls.append(c["controller"])
    keys: list[tuple[str, str, str]] = []
    table: dict[tuple[str, str, str], dict[str, str]] = {}
    for c in cells:
        enc = c["encoder_counts_per_rev"]
        key = (c["experiment"], c["human"], "ideal" if enc is None else str(enc))
        if key not in table:
            keys.append(key)
            table[key] = {}
        table[key][c["controller"]] = (
            f"{100 * c['task_completed_rate']:.0f}%, {_g(c['rms_path_error_mm_median'])}, "
            f"{_g(c['peak_motor_speed_rad_s_median'], 2)}"
        )
    head = ["path", "human", "encoder (counts/rev)"] + [LABELS.get(c, c) for c in ctrls]
    rows = [[*k, *(table[k].get(c, "-") for c in ctrls)] for k in keys]
    return head, rows


def bench_model_rows() -> tuple[list[str], list[list[str]]]:
    """Time per evaluation (ns) of each path of ``bench_model.json`` and its speed-up."""
    ns = load("bench_model.json")["ns_per_call"]
    funcs = list(ns)
    head = ["path"] + [f"{f} (ns, speed-up)" for f in funcs]
    rows = []
    for path in ns[funcs[0]]:
        row = [path]
        for f in funcs:
            v, base = ns[f][path], ns[f]["lambdify"]
            row.append(f"n/a ({v})" if isinstance(v, str) else f"{_g(v)} ({_g(base / v, 2)}x)")
        rows.append(row)
    return head, rows


def bench_controller_rows() -> tuple[list[str], list[list[str]]]:
    """Time per call (ns) of each controller path of ``bench_controller.json``."""
    ns = load("bench_controller.json")["ns_per_call"]
    ctrls = list(ns)
    paths: list[str] = []
    for c in ctrls:
        paths += [p for p in ns[c] if p not in paths]
    head = ["path"] + [f"{c} (ns)" for c in ctrls]
    rows = [[p, *(_g(ns[c][p]) if p in ns[c] else "-" for c in ctrls)] for p in paths]
    rows.append(
        [
            "ratio Python call / C controller",
            *(
                f"{ns[c]['python call'] / ns[c]['C controller']:,.0f}x"
                if "C controller" in ns[c]
                else "-"
                for c in ctrls
            ),
        ]
    )
    return head, rows


def bench_tuning_rows() -> tuple[list[str], list[list[str]]]:
    """Each tuning method at 25/50/100% of the budget, from ``bench_tuning.json``."""
    data = load("bench_tuning.json")
    head = [
        "method",
        "share of budget",
        "runs",
        "wall (s)",
        "best training objective",
        "held-out cost",
        "held-out task completed",
    ]
    s = data["start"]
    rows = [
        [
            "start (paper's circle gains)",
            "-",
            str(data["n_train"]),
            "-",
            _g(s["best_training_objective"]),
            _g(s["held_out_cost"]),
            f"{100 * s['held_out_task_completed_rate']:.0f}%",
        ]
    ]
    for r in data["rows"]:
        rows.append(
            [
                r["method"],
                f"{100 * r['budget_fraction']:.0f}%",
                str(r["n_simulations"]),
                f"{r['wall_s']:.1f}",
                _g(r["best_training_objective"]),
                _g(r["held_out_cost"]),
                f"{100 * r['held_out_task_completed_rate']:.0f}%",
            ]
        )
    return head, rows


def bench_loop_floor_rows() -> tuple[list[str], list[list[str]]]:
    """The loop and its variants against the floor, per controller (``bench_loop_floor``)."""
    data = load("bench_loop_floor.json")
    ctrls = list(data["controllers"])
    names = list(data["controllers"][ctrls[0]]["rows"])
    head = ["loop"] + [f"{c}: SX instr, sin+cos, ns/sample, ratio" for c in ctrls]
    rows = []
    for name in names:
        row = [name]
        for c in ctrls:
            r = data["controllers"][c]["rows"][name]
            row.append(
                f"{r['sx_instructions']}, {r['sin_cos']}, {r['ns_per_sample']:.0f}, "
                f"{r['ratio']:.2f}x"
            )
        rows.append(row)
    return head, rows


def bench_stability_rows() -> tuple[list[str], list[list[str]]]:
    """Each way of computing the stability grid, per metric (``bench_stability.json``)."""
    data = load("bench_stability.json")
    head = ["map", "path", "wall (s)", "points/s", "CPU per point (ms)", "cores busy"]
    rows = []
    for metric, m in data["maps"].items():
        for r in m["rows"]:
            rows.append(
                [
                    metric,
                    r["path"],
                    f"{r['wall_s']:.2f}",
                    f"{r['points_per_s']:.1f}",
                    f"{r['cpu_ms_per_point']:.2f}",
                    f"{r['cores_busy']:.2f}",
                ]
            )
        rows.append(
            [
                metric,
                "speed-up (wall, CPU)",
                f"{m['speedup_wall']:.2f}x",
                f"{m['speedup_cpu']:.2f}x CPU",
                "",
                "",
            ]
        )
    return head, rows


def bench_onboard_rows() -> tuple[list[str], list[list[str]]]:
    """SIL vs simulate and the C step's cost per sample, per case of ``bench_onboard.json``."""
    data = load("bench_onboard.json")
    head = [
        "case",
        "SIL - simulate max abs(dq) (rad)",
        "median (ns)",
        "p99 (ns)",
        "worst, best of 3 (ns)",
        "worst, one pass (ns)",
        "x86 instructions",
        "stack bound (B)",
        "constants (kB)",
        "work arrays (kB)",
    ]
    rows = []
    for c in data["cases"]:
        rows.append(
            [
                f"{c['case']} ({_g(c['t_f'])} s)",
                _g(c["max_dq_rad"], 2),
                _g(c["median_ns"]),
                _g(c["p99_ns"]),
                _g(c["max_of_best_ns"]),
                _g(c["max_ns"]),
                f"{c['x86_instructions']:,}",
                f"{c['stack_bound_bytes']:,}",
                _g(c["constants_bytes"] / 1e3),
                _g(c["work_bytes"] / 1e3),
            ]
        )
    return head, rows


#: Table name -> (builder, data file).
TABLES: dict[str, tuple[Callable[[], tuple[list[str], list[list[str]]]], str]] = {
    "reproduce": (reproduce_rows, "reproduction.json"),
    "robustness": (robustness_rows, "robustness.json"),
    "bench-model": (bench_model_rows, "bench_model.json"),
    "bench-controller": (bench_controller_rows, "bench_controller.json"),
    "bench-onboard": (bench_onboard_rows, "bench_onboard.json"),
    "bench-tuning": (bench_tuning_rows, "bench_tuning.json"),
    "bench-loop-floor": (bench_loop_floor_rows, "bench_loop_floor.json"),
    "bench-stability": (bench_stability_rows, "bench_stability.json"),
}


def table_node(head: Sequence[str], rows: Sequence[Sequence[str]]) -> nodes.table:
    """A docutils table with one header row."""
    table = nodes.table(classes=["results-table"])
    group = nodes.tgroup(cols=len(head))
    table += group
    for _ in head:
        group += nodes.colspec(colwidth=1)

    def row(cells: Sequence[str]) -> nodes.row:
        r = nodes.row()
        for c in cells:
            entry = nodes.entry()
            entry += nodes.paragraph(text=c)
            r += entry
        return r

    thead = nodes.thead()
    thead += row(head)
    tbody = nodes.tbody()
    for cells in rows:
        tbody += row(cells)
    group += thead
    group += tbody
    return table


def provenance(data_file: str) -> dict[str, Any]:
    """Which command wrote ``data_file``, when (UTC) and on what machine."""
    prov = load("provenance.json").get(data_file)
    if prov is None:
        raise KeyError(f"docs/_data/provenance.json has no entry for {data_file}")
    return prov


def provenance_node(data_file: str) -> nodes.paragraph:
    """One paragraph: the data file, the command that wrote it, when and where."""
    prov = provenance(data_file)
    para = nodes.paragraph(classes=["results-provenance"])
    para += nodes.emphasis(text="Generated from ")
    para += nodes.literal(text=f"docs/_data/{data_file}")
    para += nodes.emphasis(text=", written by ")
    para += nodes.literal(text=prov["command"])
    para += nodes.emphasis(
        text=(
            f" on {prov['when_utc']} UTC ({prov['wall_s']} s wall), {prov['machine']}, load "
            f"average {prov['load_average']}; cobot_design {prov['version']}."
        )
    )
    return para


class ResultsTable(SphinxDirective):
    """``{results-table} NAME``: a table built from its JSON file, with its provenance."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        """Build the table and a provenance line."""
        name = self.arguments[0]
        if name not in TABLES:
            raise self.error(f"unknown results table {name!r}; choose one of {list(TABLES)}")
        builder, data_file = TABLES[name]
        self.env.note_dependency(str(DATA / data_file))
        self.env.note_dependency(str(DATA / "provenance.json"))
        head, rows = builder()
        return [table_node(head, rows), provenance_node(data_file)]


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the directives."""
    app.add_directive("results-table", ResultsTable)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
