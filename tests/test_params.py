import math
import os

import pytest

from cobot_design import (
    ChainParams,
    CobotParams,
    GearParams,
    LinkParams,
    load_params,
    save_params,
)
from cobot_design.params import BOUNDS, DEFAULT_FRICTION, MAX_PARAMS_BYTES

TABLE_1 = {
    "L1": 0.3200,
    "L2": 0.2300,
    "d1": 0.1600,
    "d2": 0.1171,
    "m1": 0.6600,
    "m2": 0.4520,
    "I1": 0.0130,
    "I2": 0.0050,
    "r_r": 0.0305,
    "r_s": 0.0075,
}


def test_defaults_are_table_1():
    p = CobotParams()
    for name, value in TABLE_1.items():
        assert getattr(p, name) == value
    assert p.b1 == p.b2 == DEFAULT_FRICTION


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("L1", 0.0, "L1 must be positive"),
        ("L2", -0.1, "L2 must be positive"),
        ("m1", 0.0, "m1 must be positive"),
        ("m2", -1.0, "m2 must be positive"),
        ("r_r", 0.0, "r_r must be positive"),
        ("r_s", -0.01, "r_s must be positive"),
        ("I1", -1e-3, "I1 must be non-negative"),
        ("I2", -1.0, "I2 must be non-negative"),
        ("b1", -1e-4, "b1 must be non-negative"),
        ("b2", -1.0, "b2 must be non-negative"),
        ("L1", math.nan, "L1 must be finite"),
        ("m2", math.inf, "m2 must be finite"),
        ("d1", math.nan, "d1 must be finite"),
        ("d1", 0.5, r"d1 must lie in \[0, L1=0.32\], got 0.5"),
        ("d2", -0.01, r"d2 must lie in \[0, L2=0.23\], got -0.01"),
        ("r_s", "abc", "r_s must be a real number, got 'abc'"),
    ],
)
def test_cobot_params_reject_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        CobotParams(**{field: value})


def test_cobot_params_frozen():
    p = CobotParams()
    with pytest.raises(AttributeError):
        p.L1 = 1.0  # type: ignore[misc]


def test_cobot_is_chain_n2():
    chain = CobotParams().to_chain()
    assert chain.n_links == 2
    assert chain.symbol_values() == CobotParams().symbol_values()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length": 0.0, "com": 0.0, "mass": 1.0, "inertia": 0.0}, "length must be positive"),
        ({"length": 1.0, "com": 1.5, "mass": 1.0, "inertia": 0.0}, r"com must lie in \[0"),
        ({"length": 1.0, "com": 0.5, "mass": 0.0, "inertia": 0.0}, "mass must be positive"),
        ({"length": 1.0, "com": 0.5, "mass": 1.0, "inertia": -1.0}, "inertia must be non"),
        (
            {"length": 1.0, "com": 0.5, "mass": 1.0, "inertia": 0.0, "friction": math.nan},
            "friction must be finite",
        ),
    ],
)
def test_link_params_reject_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LinkParams(**kwargs)


def test_gear_params_reject_bad_values():
    with pytest.raises(ValueError, match="sun_radius must be positive, got 0.0"):
        GearParams(0.03, 0.0)
    with pytest.raises(ValueError, match="ring_radius must be finite"):
        GearParams(math.inf, 0.01)


def test_chain_needs_n_minus_1_gears():
    link = LinkParams(0.3, 0.15, 1.0, 0.01)
    with pytest.raises(ValueError, match="gears must hold N - 1 = 2"):
        ChainParams((link, link, link), (GearParams(0.03, 0.01),))
    with pytest.raises(ValueError, match="links must hold at least one link"):
        ChainParams((), ())


def test_chain_symbol_names_n3():
    link = LinkParams(0.3, 0.15, 1.0, 0.01)
    gear = GearParams(0.03, 0.01)
    names = ChainParams((link,) * 3, (gear,) * 2).symbol_values()
    assert {"L3", "d3", "m3", "I3", "b3", "r_r1", "r_s2"} <= set(names)


def test_toml_round_trip_cobot(tmp_path):
    p = CobotParams(L1=0.4, b2=0.01)
    path = save_params(p, tmp_path / "robot.toml")
    assert load_params(path) == p


def test_toml_round_trip_chain(tmp_path):
    chain = ChainParams(
        (
            LinkParams(0.3, 0.1, 1.0, 0.01),
            LinkParams(0.2, 0.1, 0.5, 0.0, 0.002),
            LinkParams(0.1, 0.05, 0.2, 0.001),
        ),
        (GearParams(0.03, 0.01), GearParams(0.02, 0.005)),
        name="three",
    )
    path = save_params(chain, tmp_path / "chain.toml")
    assert load_params(path) == chain


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[cobot]\nL1 = 0.3\nL3 = 0.1\n", r"unknown field 'L3' in \[cobot\] \(value 0.1\)"),
        ("[robot]\nL1 = 0.3\n", "unknown field 'robot'"),
        ("[cobot]\nL1 = -0.3\n", "L1 must be positive, got -0.3"),
        # both in one line (the unknown field was named alone, the bad value hidden)
        (
            "[cobot]\nL1 = -0.3\nL3 = 0.1\n",
            r": unknown field 'L3' in \[cobot\] \(value 0.1\), and L1 must be positive, "
            r"got -0.3; allowed fields: \[[^\n]*\]$",
        ),
        (
            "[chain]\n[[chain.links]]\nlength = 1.0\ncom = 0.5\nmass = -1.0\ninertia = 0.1\n"
            "colour = 1\n",
            r"unknown field 'colour' in \[\[chain.links\]\] #1 \(value 1\), and .*mass",
        ),
        ("[cobot]\nL1 = nan\n", "L1 must be finite"),
        ("[cobot\nL1 = 0.3\n", "not valid TOML"),
        ("", "neither"),
        (
            "[chain]\n[[chain.links]]\nlength = 1.0\ncom = 0.5\nmass = 1.0\ninertia = 0.1\n"
            "colour = 1\n",
            r"unknown field 'colour' in \[\[chain.links\]\] #1",
        ),
    ],
)
def test_load_params_rejects_bad_files(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        load_params(path)


LINK = "[[chain.links]]\nlength = 0.3\ncom = 0.1\nmass = 1.0\ninertia = 0.01\n"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        # issue 9 item 12: nonsense that used to be accepted or crash with a TypeError
        ("[cobot]\nL1 = true\n", r"L1 must be a real number, got True"),
        ("[cobot]\nL1 = 1e308\n", r"L1 = 1e\+308 m exceeds the bound 100.0 m"),
        ("[cobot]\nm1 = 1e5\n", r"m1 = 100000.0 kg exceeds the bound 10000.0 kg"),
        ("[cobot]\nI2 = 1e9\n", r"I2 = 1000000000.0 kg m\^2 exceeds"),
        ("[cobot]\nb1 = 1e6\n", r"b1 = 1000000.0 N m s/rad exceeds"),
        ("[cobot]\nr_r = 50.0\n", r"r_r = 50.0 m exceeds the bound 10.0 m"),
        ("[cobot]\nr_s = 0.05\n", r"r_s = 0.05 m must be smaller than r_r = 0.0305 m: .*planets"),
        ("[cobot]\nr_s = 0.0305\n", r"r_s = 0.0305 m must be smaller than r_r"),
        ("cobot = 5\n", r"\[cobot\] must be a table, got 5"),
        ("chain = 5\n", r"\[chain\] must be a table, got 5"),
        ("[chain]\nlinks = 5\n", r"\[chain.links\] must be an array of tables"),
        ("[chain]\nlinks = [1]\n", r"\[chain.links\] #1 must be a table, got 1"),
        (
            "[chain]\n" + LINK.replace("inertia = 0.01\n", ""),
            r"missing field 'inertia' in \[\[chain.links\]\] #1",
        ),
        (
            "[chain]\n" + LINK + LINK + "[[chain.gears]]\nring_radius = 0.03\n",
            r"missing field 'sun_radius' in \[\[chain.gears\]\] #1",
        ),
        ("[chain]\nname = 5\n" + LINK, r"\[chain\] name must be a C identifier.*got 5"),
        ("a = " + "[" * 3000 + "]" * 3000 + "\n", "not valid TOML: nested too deeply"),
        ("[cobot]\nm1 = " + "9" * 5000 + "\n", "bad.toml'?: not valid TOML: Exceeds the limit"),
    ],
)
def test_load_params_rejects_nonsense(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        load_params(path)
    assert str(info.value).startswith(f"{path}: ")  # the message names the file


@pytest.mark.parametrize(
    "name",
    [
        "int injected_symbol = 42;",
        "x */ int injected_symbol = 42; /*",
        "../../x",
        "/tmp/x",
        "a b",
        "",
        "1abc",
        "x" * 65,
        "naïve",
    ],
)
def test_chain_name_must_be_an_identifier(tmp_path, name):
    escaped = name.replace("\\", "\\\\").replace('"', '\\"')
    path = tmp_path / "evil.toml"
    path.write_text(f'[chain]\nname = "{escaped}"\n{LINK}')
    with pytest.raises(ValueError, match=r"\[chain\] name must be a C identifier and file stem"):
        load_params(path)
    with pytest.raises(ValueError, match="chain name must be a C identifier"):
        ChainParams((LinkParams(0.3, 0.1, 1.0, 0.01),), (), name=name)


def test_chain_name_accepted():
    assert ChainParams((LinkParams(0.3, 0.1, 1.0, 0.01),), (), name="arm_2b").name == "arm_2b"
    assert ChainParams((LinkParams(0.3, 0.1, 1.0, 0.01),), (), name="x" * 64).name == "x" * 64


def test_load_params_refuses_special_files_before_reading(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # reading would block forever (no writer)
    for path, match in (
        (fifo, "is not a regular file"),
        ("/dev/zero", "is not a regular file"),
        (tmp_path, "is a folder"),
        (tmp_path / "none.toml", "does not exist"),
    ):
        with pytest.raises(ValueError, match=match):
            load_params(path)


def test_load_params_caps_size_and_names_undecodable_file(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("[cobot]\n" + "# padding\n" * (MAX_PARAMS_BYTES // 10 + 1))
    with pytest.raises(ValueError, match=rf"larger than {MAX_PARAMS_BYTES} bytes"):
        load_params(big)
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe[cobot]\n\x00")
    with pytest.raises(ValueError, match=rf"^parameter file '{binary}' is not UTF-8"):
        load_params(binary)


def test_bounds_accept_large_but_plausible_robots():
    p = CobotParams(L1=99.0, L2=1.0, d1=50.0, m1=9e3, I1=9e6, b1=9e3, r_r=9.0, r_s=8.9)
    assert p.L1 == 99.0 and p.r_s == 8.9
    assert BOUNDS == {
        "length": 100.0,
        "mass": 1e4,
        "inertia": 1e7,
        "friction": 1e4,
        "radius": 10.0,
    }


def test_example_chain_keeps_the_paper_reach_and_build():
    from cobot_design.params import example_chain

    two = example_chain(2)
    assert [lk.length for lk in two.links] == pytest.approx([0.32, 0.23], abs=1e-15)
    for n in (3, 4, 5):
        p = example_chain(n)
        L = [lk.length for lk in p.links]
        assert p.n_links == n and math.fsum(L) == pytest.approx(0.55, abs=1e-15)
        assert [L[i + 1] / L[i] for i in range(n - 1)] == pytest.approx([0.23 / 0.32] * (n - 1))
        assert all(g.ring_radius == 0.0305 and g.sun_radius == 0.0075 for g in p.gears)
    for bad in (1, 2.0, True, "3"):
        with pytest.raises(ValueError, match="n_links must be an integer >= 2"):
            example_chain(bad)


def test_parameter_file_with_a_utf8_byte_order_mark(tmp_path):
    # a TOML file saved with a BOM (Windows editors) was "not valid TOML: Invalid
    # statement (at line 1, column 1)"
    f = tmp_path / "robot.toml"
    f.write_text("[cobot]\nL1 = 0.32\nr_s = 0.0075\n", encoding="utf-8-sig")
    assert load_params(f) == CobotParams(L1=0.32, r_s=0.0075)
