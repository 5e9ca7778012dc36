"""Property-based tests of bad input (issue 9): parameter files, path files, saved results.

Each property feeds random or randomly corrupted input to a loader and accepts exactly two
outcomes: a valid object (checked to be sane, or equal to what was saved) or a
``ValueError``. Any other exception, and any silently wrong load, fails.
"""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cobot_design import _pairs
from cobot_design.analysis import WorkspaceMap, workspace_map
from cobot_design.params import BOUNDS, ChainParams, CobotParams, load_params, params_from_toml
from cobot_design.paths.curves import load_curve
from cobot_design.simulation import simulate
from cobot_design.simulation.result import ARRAY_FIELDS, SimulationResult

FAST = settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


# -- parameter files ------------------------------------------------------------------
def _sane(p):
    """Every accepted robot is physical: finite, within BOUNDS, the sun inside the ring."""
    if isinstance(p, CobotParams):
        p = p.to_chain()
    assert isinstance(p, ChainParams)
    for link in p.links:
        for kind, v in (
            ("length", link.length),
            ("length", link.com),
            ("mass", link.mass),
            ("inertia", link.inertia),
            ("friction", link.friction),
        ):
            assert type(v) is float and math.isfinite(v) and 0 <= v <= BOUNDS[kind]
        assert 0 < link.length and 0 < link.mass and link.com <= link.length
    for gear in p.gears:
        assert 0 < gear.sun_radius < gear.ring_radius <= BOUNDS["radius"]
    assert len(p.gears) == len(p.links) - 1


def _load_toml(text, tmp_path):
    path = tmp_path / "p.toml"
    path.write_bytes(text.encode("utf-8"))
    try:
        p = load_params(path)
    except ValueError as exc:
        assert str(path) in str(exc)
        event("refused: ValueError naming the file")
        return None
    _sane(p)
    event("loaded: a sane robot")
    return p


@FAST
@given(st.text(max_size=300))
def test_random_text_is_a_robot_or_a_value_error(tmp_path, text):
    _load_toml(text, tmp_path)


VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.booleans(),
    st.text(max_size=5),
    st.just("0.3"),
    st.lists(st.floats(), max_size=2),
    st.sampled_from([0.0, 1e-9, 0.01, 0.03, 0.3, 1.0, 99.0, 1e308, -0.3]),
)
COBOT_KEYS = ["L1", "L2", "d1", "d2", "m1", "m2", "I1", "I2", "r_r", "r_s", "b1", "b2", "L3"]
LINK_KEYS = ["length", "com", "mass", "inertia", "friction", "colour"]


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


@FAST
@given(st.dictionaries(st.sampled_from(COBOT_KEYS), VALUES, max_size=6))
def test_cobot_tables_are_a_sane_robot_or_a_value_error(tmp_path, table):
    text = "[cobot]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in table.items())
    _load_toml(text, tmp_path)


def _mostly(good):
    """A good value three times in four, anything (``VALUES``) otherwise."""
    return st.one_of(good, good, good, VALUES)


LINK = st.fixed_dictionaries(
    {
        "length": _mostly(st.sampled_from([0.3, 0.2, 1.0])),
        "com": _mostly(st.sampled_from([0.1, 0.0, 0.15])),
        "mass": _mostly(st.sampled_from([1.0, 0.5])),
        "inertia": _mostly(st.sampled_from([0.01, 0.0])),
    },
    optional={"friction": _mostly(st.just(1e-3)), "colour": VALUES},
)
GEAR = st.fixed_dictionaries(
    {
        "ring_radius": _mostly(st.sampled_from([0.03, 0.02])),
        "sun_radius": _mostly(st.sampled_from([0.01, 0.005, 0.025])),
    },
    optional={"teeth": VALUES},
)


def _chain(n):
    right = st.lists(GEAR, min_size=max(n - 1, 0), max_size=max(n - 1, 0))
    return st.tuples(
        st.lists(LINK, min_size=n, max_size=n), st.one_of(right, right, st.lists(GEAR))
    )


NAMES = st.one_of(
    st.sampled_from([None, "arm_2", "chain3"]),
    st.sampled_from([None, "a1"]),
    st.text(max_size=12),
    st.just("../../x"),
    st.just("x */ int y = 1; /*"),
)


@FAST
@given(st.integers(0, 3).flatmap(_chain), NAMES)
def test_chain_tables_are_a_sane_robot_or_a_value_error(tmp_path, links_gears, name):
    links, gears = links_gears
    text = "[chain]\n" + ("" if name is None else f"name = {json.dumps(name)}\n")
    for link in links:
        text += "[[chain.links]]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in link.items())
    for gear in gears:
        text += "[[chain.gears]]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in gear.items())
    p = _load_toml(text, tmp_path)
    if p is not None:
        assert p.name.isidentifier() and "/" not in p.name and len(p.name) <= 64


GOOD = (
    "[cobot]\nL1 = 0.32\nL2 = 0.23\nd1 = 0.16\nd2 = 0.1171\nm1 = 0.66\nm2 = 0.452\n"
    "I1 = 0.013\nI2 = 0.005\nr_r = 0.0305\nr_s = 0.0075\n"
)


@FAST
@given(
    st.integers(0, len(GOOD) - 1),
    st.integers(0, 3),
    st.sampled_from(["", "x", "=", "[", "]", '"', "\n", "\x00", "e", "-", ".", "#", "{"]),
)
def test_mutated_files_are_a_sane_robot_or_a_value_error(tmp_path, at, cut, insert):
    _load_toml(GOOD[:at] + insert + GOOD[at + cut :], tmp_path)


def test_random_bytes_and_nesting():
    for text in ("a = " + "[" * 10_000, "a = " + "{b = " * 5_000, "[[" * 5_000):
        with pytest.raises(ValueError):
            params_from_toml(text, "deep.toml")


# -- path files -----------------------------------------------------------------------
TOKENS = st.sampled_from(
    [
        "0.3",
        "-0.1",
        "0.35",
        ".2",
        "1e-2",
        "0.4",
        "0.25",
        "x",
        "y",
        "O.1",
        "nan",
        "inf",
        "1_0",
        "",
        "abc",
        "1e999",
        "0x1",
        "+0.1",
        "0.3.4",
        "x[m]",
        "# c",
    ]
)
NUMBERS = st.sampled_from(["0.3", "-0.1", "0.35", ".2", "1e-2", "0.4", "0.25", "+0.1", "0"])
ROW = st.one_of(
    st.tuples(NUMBERS, NUMBERS).map(list),
    st.tuples(NUMBERS, NUMBERS).map(list),
    st.lists(TOKENS, min_size=0, max_size=3),
)
LINES = st.lists(ROW, min_size=0, max_size=7)
SEPS = st.sampled_from([",", ", ", " ", "\t", " , "])


def _expected_points(lines):
    """The reference reading of the documented format; None if it must be refused."""
    import re

    number = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
    label = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\[[A-Za-z0-9_/^.]*\]|\([A-Za-z0-9_/^.]*\))?")
    typo = str.maketrans("OoIl", "0011")
    rows, first = [], True
    for line in lines:
        fields = line.split("#", 1)[0].replace(",", " ").split()
        if not fields:
            continue
        was_first, first = first, False
        if (
            was_first
            and len(fields) == 2
            and all(label.fullmatch(f) and not number.fullmatch(f.translate(typo)) for f in fields)
        ):
            continue
        if len(fields) != 2 or not all(number.fullmatch(f) for f in fields):
            return None
        rows.append([float(f) for f in fields])
    return rows


@FAST
@given(LINES, SEPS)
def test_random_waypoint_files_load_every_row_or_refuse(tmp_path, lines, sep):
    text_lines = [sep.join(tokens) for tokens in lines]
    path = tmp_path / "w.csv"
    path.write_text("\n".join(text_lines) + "\n")
    expected = _expected_points(text_lines)
    try:
        curve = load_curve(path, t_f=5.0, closed=False)
    except ValueError as exc:
        assert str(path) in str(exc)
        event("refused: ValueError naming the file")
        return
    # loaded: the format admitted it, and no row was dropped (the chord length says so)
    assert expected is not None and len(expected) >= 2
    pts = np.array(expected)
    assert curve.s1 == pytest.approx(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    assert np.allclose(curve.P(0.0), pts[0])
    event("loaded: every row kept")


@FAST
@given(st.binary(max_size=200))
def test_random_bytes_as_a_waypoint_file(tmp_path, data):
    path = tmp_path / "b.csv"
    path.write_bytes(data)
    try:
        load_curve(path, t_f=5.0)
        event("loaded")
    except ValueError as exc:
        assert str(path) in str(exc)
        event("refused: ValueError naming the file")


# -- saved results --------------------------------------------------------------------
class _Saved(tuple):
    def __repr__(self):  # hypothesis prints fixtures of failing examples
        return "<saved results>"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("saved")
    a = simulate("circle", "velocity-ratio", "leader", t_f=0.03, backend="vm")
    b = simulate("circle", "velocity-ratio", "leader", t_f=0.05, backend="vm")
    a.save(d / "a")
    b.save(d / "b")
    w = workspace_map(resolution=6)
    w.save(d / "w")
    return _Saved((d, a, w))


def _same(x, y):
    assert x.status == y.status and x.message == y.message and x.t_diverged == y.t_diverged
    assert json.dumps(x.metrics, sort_keys=True) == json.dumps(y.metrics, sort_keys=True)
    for name in ARRAY_FIELDS:
        assert np.array_equal(getattr(x, name), getattr(y, name)), name


CORRUPTION = st.one_of(
    st.tuples(st.just("truncate"), st.sampled_from(["npz", "json"]), st.floats(0, 1)),
    st.tuples(
        st.just("flip"), st.sampled_from(["npz", "json"]), st.floats(0, 1), st.integers(1, 255)
    ),
    st.tuples(st.just("swap"), st.sampled_from(["npz", "json"])),
    st.tuples(
        st.just("status"),
        st.sampled_from(["ok", "diverged", "saturated", "nonsense", "", None, 1, [1]]),
        st.booleans(),
    ),
    st.tuples(st.just("json"), st.sampled_from(["[]", "[1, 2]", "null", "1", '"x"', "{}"])),
)


def _corrupt(d, base, how):
    npz, js = d / f"{base}.npz", d / f"{base}.json"
    kind = how[0]
    if kind in ("truncate", "flip"):
        f = npz if how[1] == "npz" else js
        data = bytearray(f.read_bytes())
        at = min(int(how[2] * len(data)), len(data) - 1)
        if kind == "truncate":
            data = data[:at]
        else:
            data[at] ^= how[3]
        f.write_bytes(bytes(data))
    elif kind == "swap":  # the other run's file of that kind
        shutil.copy(d / f"b.{how[1]}", npz if how[1] == "npz" else js)
    elif kind == "status":
        meta = json.loads(js.read_text())
        meta["status"] = how[1]
        if how[2]:  # a careful edit keeps the checksum consistent
            meta["checksum"] = _pairs._checksum(meta)
        js.write_text(json.dumps(meta))
    else:
        js.write_text(how[1])


@FAST
@given(CORRUPTION)
def test_corrupted_simulation_results_are_refused_or_intact(runs, tmp_path, how):
    d, a, _ = runs
    for ext in (".npz", ".json"):
        shutil.copy(d / f"a{ext}", tmp_path / f"a{ext}")
    shutil.copy(d / "b.npz", tmp_path / "b.npz")
    shutil.copy(d / "b.json", tmp_path / "b.json")
    _corrupt(tmp_path, "a", how)
    try:
        back = SimulationResult.load(tmp_path / "a")
    except ValueError as exc:
        assert str(tmp_path / "a") in str(exc)
        event("refused: ValueError naming the file")
        return
    _same(back, a)  # loaded: then it is exactly what was saved
    event("loaded: identical to what was saved")


@FAST
@given(CORRUPTION.filter(lambda h: h[0] != "swap"))
def test_corrupted_analysis_results_are_refused_or_intact(runs, tmp_path, how):
    d, _, w = runs
    for ext in (".npz", ".json"):
        shutil.copy(d / f"w{ext}", tmp_path / f"w{ext}")
    _corrupt(tmp_path, "w", how)
    try:
        back = WorkspaceMap.load(tmp_path / "w")
    except ValueError as exc:
        assert str(tmp_path / "w") in str(exc)
        event("refused: ValueError naming the file")
        return
    for name in ("x", "y", "q", "reachable"):
        assert np.array_equal(getattr(back, name), getattr(w, name), equal_nan=True)
    assert back.params == w.params and back.elbow == w.elbow
    event("loaded: identical to what was saved")


def test_loading_never_leaves_or_damages_files(runs, tmp_path):
    d, a, _ = runs
    for ext in (".npz", ".json"):
        shutil.copy(d / f"a{ext}", tmp_path / f"a{ext}")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    _same(SimulationResult.load(tmp_path / "a"), a)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert Path(tmp_path / "a.npz").exists()
