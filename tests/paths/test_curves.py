import os

import casadi as ca
import numpy as np
import pytest

from cobot_design.paths.curves import (
    from_experiment,
    load_curve,
    parametric_curve,
    waypoint_spline,
)
from cobot_design.paths.presets import get_experiment


def test_presets_match_paper_equations():
    # Eq. 11 at t = 0: t_n = -pi -> (0.38 - 0.08, -0.20) ; Eq. 12 at t = 10 s: (0.55, 0)
    c = from_experiment("circle")
    assert np.allclose(c.P(0.0), [0.30, -0.20], atol=1e-15)
    assert c.closed and c.t_f == 30.0 and np.allclose(c.P(30.0), c.P(0.0), atol=1e-15)
    e = from_experiment("ellipse")
    assert np.allclose(e.P(10.0), [0.55, 0.0], atol=1e-15)
    assert not e.closed and e.t_f == 20.0
    exp = get_experiment("ellipse")
    t = np.linspace(0, 20, 7)
    assert np.allclose(e.P(t), exp.X_d(t), atol=1e-15)


def test_derivatives_by_ad_match_finite_differences():
    c = from_experiment("circle")
    s, h = 7.3, 1e-6
    fd = (c.P(s + h) - c.P(s - h)) / (2 * h)
    assert np.allclose(c.dP(s), fd, atol=1e-9)
    fd2 = (c.dP(s + h) - c.dP(s - h)) / (2 * h)
    assert np.allclose(c.ddP(s), fd2, atol=1e-9)


def test_parametric_curve_and_length():
    c = parametric_curve(
        lambda s: (0.4 + 0.05 * ca.cos(s), 0.05 * ca.sin(s)), 0, 2 * np.pi, t_f=10, closed=True
    )
    assert c.length() == pytest.approx(2 * np.pi * 0.05, rel=1e-6)
    assert c.rate == pytest.approx(2 * np.pi / 10)
    assert c.nearest([0.4, 0.2]) == pytest.approx(np.pi / 2, abs=1e-9)


def test_parametric_curve_rejects_wrong_shape():
    with pytest.raises(ValueError, match="2-vector"):
        parametric_curve(lambda s: ca.vertcat(s, s, s), 0, 1)
    with pytest.raises(ValueError, match="s0 < s1"):
        parametric_curve(lambda s: ca.vertcat(s, s), 1, 1)


def test_waypoint_spline_interpolates_and_is_periodic():
    pts = np.array([[0.3, -0.2], [0.4, -0.25], [0.45, -0.1], [0.35, -0.05]])
    sp = waypoint_spline(pts, t_f=10, closed=True)
    knots = np.concatenate(
        [[0], np.cumsum(np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1))]
    )
    assert np.allclose(sp.P(knots[:-1]), pts, atol=1e-12)
    # periodic: C1 across the closing point, and evaluation wraps
    assert np.allclose(sp.dP(1e-9), sp.dP(sp.s1 - 1e-9), atol=1e-6)
    assert np.allclose(sp.P(sp.s1 + 0.05), sp.P(0.05), atol=1e-12)
    open_sp = waypoint_spline(pts, t_f=5)
    assert np.allclose(open_sp.P(open_sp.s1), pts[-1], atol=1e-12)


def test_waypoint_spline_bad_input():
    with pytest.raises(ValueError, match="coincide"):
        waypoint_spline([[0.3, 0.1], [0.3, 0.1], [0.4, 0.0]], t_f=1)
    with pytest.raises(ValueError, match="shape"):
        waypoint_spline([[0.3, 0.1]], t_f=1)


def test_load_curve(tmp_path):
    f = tmp_path / "square.csv"
    f.write_text("x,y\n0.3,-0.1\n0.4,-0.1\n0.4,0.0\n0.3,0.0\n0.3,-0.1\n")
    c = load_curve(f, t_f=8)
    assert c.closed and c.name == "square" and c.t_f == 8
    assert np.allclose(c.P(0.0), [0.3, -0.1])
    bad = tmp_path / "bad.txt"
    bad.write_text("0.3 0.1\n0.4 0.1 0.2\n")
    with pytest.raises(ValueError, match="expected 2 columns"):
        load_curve(bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_curve(tmp_path / "missing.csv")


SQUARE = "0.3,-0.1\n0.4,-0.1\n0.4,0.0\n0.3,0.0\n"


@pytest.mark.parametrize(
    "header",
    [
        "x,y\n",
        "x, y\n",
        "x y\n",
        "x_m,y_m\n",
        "x[m],y[m]\n",
        "X(m)\tY(m)\n",
        "# exported by a CAD tool\n\nx,y  # metres\n",
        "# only a comment\n",
        "",
    ],
)
def test_load_curve_accepts_headers_and_comments(tmp_path, header):
    f = tmp_path / "sq.csv"
    f.write_text(header + SQUARE + "# trailing comment\n")
    c = load_curve(f, t_f=4)
    assert np.allclose(c.P(0.0), [0.3, -0.1])
    # four waypoints, three segments of 0.1 m: no row was dropped as a header
    assert c.s1 == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        # issue 9 item 2: a mistyped first row was dropped as a "header", silently
        ("0.3,O.1\n" + SQUARE, r":1: field 2 'O\.1' is not a number \(a mistyped 0\?\)"),
        ("O.3,0.1\n" + SQUARE, r":1: field 1 'O\.3' is not a number"),
        ("O1,O2\n" + SQUARE, r":1: field 1 'O1' is not a number \(a mistyped 0\?\)"),
        ("x,0.1\n" + SQUARE, r":1: field 1 'x' is not a number"),
        ("x,y,z\n" + SQUARE, r":1: expected 2 columns x, y, got 3"),
        ("x,y\nx,y\n" + SQUARE, r":2: field 1 'x' is not a number"),
        (SQUARE + "0.5,abc\n", r":5: field 2 'abc' is not a number"),
        (SQUARE + "0.5\n", r":5: expected 2 columns x, y, got 1"),
        (SQUARE + "nan,0.1\n", r":5: field 1 'nan' is not a number"),
        (SQUARE + "inf,0.1\n", r":5: field 1 'inf' is not a number"),
        (SQUARE + "1_0,0.1\n", r":5: field 1 '1_0' is not a number"),
        (SQUARE + "1e999,0.1\n", r"waypoint 5 is not finite"),
        ("x,y\n0.3,0.1\n", r"needs at least 2 waypoints, got 1"),
        ("0.3,0.1\n0.3,0.1\n", r"waypoints 0 and 1 coincide"),
    ],
)
def test_load_curve_refuses_malformed_rows(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        load_curve(f)
    assert str(f) in str(info.value)


def test_load_curve_refuses_special_and_binary_files(tmp_path):
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    for path, match in (
        (fifo, "not a regular file"),
        (tmp_path, "is a folder"),
        ("/dev/zero", "not a regular file"),
    ):
        with pytest.raises(ValueError, match=match):
            load_curve(path)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"0.3,0.1\n\xff\xfe\n")
    with pytest.raises(ValueError, match=rf"path file '{binary}' is not UTF-8"):
        load_curve(binary)


def test_waypoint_file_with_a_utf8_byte_order_mark(tmp_path):
    # Excel's "CSV UTF-8" starts the file with U+FEFF: the header 'x,y' was refused as
    # "field 1 '\ufeffx' is not a number"
    plain, marked = tmp_path / "plain.csv", tmp_path / "marked.csv"
    text = "x,y\n0.3,0.1\n0.4,0.15\n0.45,0.05\n"
    plain.write_text(text, encoding="utf-8")
    marked.write_text(text, encoding="utf-8-sig")
    assert marked.read_bytes().startswith(b"\xef\xbb\xbf")
    np.testing.assert_array_equal(load_curve(marked).table.knots, load_curve(plain).table.knots)
    marked.write_text("0.3,0.1\n0.4,0.15\n", encoding="utf-8-sig")  # no header
    assert load_curve(marked).s1 == pytest.approx(np.hypot(0.1, 0.05))


@pytest.mark.parametrize("offset", [(0.0, 0.0), (1e-16, 0.0), (0.0, 1e-16), (-1e-16, -1e-16)])
def test_nearest_on_a_closed_curve_maps_its_seam_to_the_start(offset):
    # P(s1) = P(s0) on a closed curve: a start pose 1e-16 m off the seam (an N-link
    # chain's redundancy-resolved start) came out at s1, progress 100 %, and the run
    # ended at t = 0 as "task completed"
    c = from_experiment("circle")
    assert c.closed
    X = np.asarray(c.P(c.s0), dtype=float).ravel() + np.array(offset)
    assert c.nearest(X) == pytest.approx(c.s0, abs=1e-9)
    quarter = c.s0 + 0.25 * (c.s1 - c.s0)  # elsewhere the nearest point is unchanged
    assert c.nearest(np.asarray(c.P(quarter)).ravel()) == pytest.approx(quarter, abs=1e-9)
    end = c.s1 - 0.01 * (c.s1 - c.s0)
    assert c.nearest(np.asarray(c.P(end)).ravel()) == pytest.approx(end, abs=1e-9)


def test_three_waypoints_back_to_the_first_are_a_closed_path_too_short(tmp_path):
    # "closed when the last waypoint equals the first" held only from 4 points: 3 points
    # A, B, A became an open there-and-back with a cusp at B (|dP/ds| = 0), and a run
    # along it stalled at 50 % progress with a 100 mm "path error"
    f = tmp_path / "aba.csv"
    f.write_text("0.3,0.1\n0.4,0.1\n0.3,0.1\n")
    with pytest.raises(ValueError, match=r"aba\.csv: a closed spline needs at least 3 distinct"):
        load_curve(f)
    assert not load_curve(f, closed=False).closed  # asked for: an open path as before


def test_an_unrelated_file_named_as_a_path_is_not_quoted(tmp_path):
    # path = "/etc/passwd" echoed the file's first line in the error
    secret = tmp_path / "notes.txt"
    secret.write_text("user:secret-token-123:/home/user:/bin/sh\nsecond line\n")
    with pytest.raises(ValueError) as info:
        load_curve(secret)
    msg = str(info.value)
    assert "secret-token" not in msg and "is this a waypoint file?" in msg
    typo = tmp_path / "typo.csv"
    typo.write_text("0.3,O.1\n0.4,0.2\n")
    with pytest.raises(ValueError, match=r"field 2 'O\.1' is not a number \(a mistyped 0\?\)"):
        load_curve(typo)  # a waypoint typo is still shown


def test_a_waypoint_file_of_too_many_rows_is_refused_before_it_is_parsed(tmp_path):
    # 10^6 rows were all parsed (manipulability: 13 s, 547 MB) before any refusal; the
    # largest spline table holds 4096 segments, so 4097 waypoints, checked up front
    from cobot_design.paths.curves import MAX_WAYPOINTS, check_waypoint_count

    assert MAX_WAYPOINTS == 4097
    rows = "".join(f"{0.3 + 1e-5 * i:.6f},0.1\n" for i in range(MAX_WAYPOINTS))
    check_waypoint_count("ok.csv", "x,y\n# a comment\n\n" + rows)  # the limit, a header
    with pytest.raises(ValueError, match=r"big\.csv: 4099 lines of x,y points, more than 4097"):
        check_waypoint_count("big.csv", "x,y\n" + rows + "0.5,0.1\n")
    big = tmp_path / "big.csv"
    big.write_text("0.35,0.12\n" * 1_000_000)  # every row alike: refused on its count
    with pytest.raises(ValueError, match=r"big\.csv: 1000000 lines of x,y points"):
        load_curve(big)


def test_nearest_on_an_ease_in_curve_stays_finite_where_the_speed_is_zero():
    # P = (0.4 + 0.1 s^2, 0): dP/ds = 0 at s0 made the Newton step 0/0 and the run's
    # start failed with "s must be finite, got nan"
    c = parametric_curve(lambda s: ca.vertcat(0.4 + 0.1 * s**2, 0 * s), 0, 1, t_f=10)
    assert c.nearest(c.P(0.0)) == 0.0
    assert c.nearest([0.4, 0.01]) == 0.0
    assert c.nearest([0.45, 0.02]) == pytest.approx(np.sqrt(0.5), abs=1e-9)
    smooth = parametric_curve(lambda s: ca.vertcat(0.4 + 0.1 * (3 * s**2 - 2 * s**3), 0 * s), 0, 1)
    assert smooth.nearest(smooth.P(1.0)) == 1.0  # zero speed at the end too
    assert smooth.nearest(smooth.P(0.3)) == pytest.approx(0.3, abs=1e-9)


def test_a_curve_of_zero_length_is_refused_naming_it():
    with pytest.raises(ValueError, match=r"curve 'dot' has zero length: P\(s\) = \[0.4, 0.1\]"):
        parametric_curve(lambda s: ca.vertcat(0.4 + 0 * s, 0.1 + 0 * s), 0, 1, name="dot")


def test_a_closed_curve_whose_ends_do_not_meet_is_refused():
    # closed=True on a 0.1 m segment was taken: the reference jumped 0.1 m in one sample
    # at the end of each lap and the run still reported "ok"
    segment = lambda s: ca.vertcat(0.3 + 0.1 * s, 0.05 + 0 * s)  # noqa: E731
    with pytest.raises(ValueError, match=r"curve 'seg' is closed=True .* = 100 mm"):
        parametric_curve(segment, 0, 1, t_f=10, closed=True, name="seg")
    assert not parametric_curve(segment, 0, 1, t_f=10).closed  # open: as before
    loop = lambda s: ca.vertcat(0.4 + 0.05 * ca.cos(s), 0.05 * ca.sin(s))  # noqa: E731
    assert parametric_curve(loop, 0, 2 * np.pi, closed=True).closed  # rounding only
    with pytest.raises(ValueError, match=r"ends do not meet: \|P\(s1\) - P\(s0\)\| = 0.159265 mm"):
        parametric_curve(loop, 0, 6.28, closed=True)  # 2 pi rounded: 0.16 mm apart
