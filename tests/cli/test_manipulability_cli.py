import json

import numpy as np
import pytest

from cobot_design.analysis import ManipulabilityProfile, WorkspaceMap
from cobot_design.cli import main


def test_ellipse_rightmost_point_shows_as_singular(tmp_path, capsys):
    out = tmp_path / "ellipse"
    args = [
        "manipulability",
        "--path",
        "ellipse",
        "--out",
        str(out),
        "--resolution",
        "40",
        "--dpi",
        "30",
    ]
    assert main([*args, "--points", "201"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["singular"] is True
    w = summary["profile"]["minima"]["yoshikawa"]
    assert w["value"] < 1e-12 and w["t_s"] == 10.0 and w["X_m"] == [0.55, 0.0]
    for name in summary["files"]:
        assert (out / name).is_file(), name
    assert {"workspace_maps.png", "ellipses.png", "profile.png", "joint_space_map.png"} <= set(
        summary["files"]
    )
    assert WorkspaceMap.load(out / "workspace_map").x.size == 40
    assert ManipulabilityProfile.load(out / "profile").minimum().index == 100
    assert "SINGULAR" in capsys.readouterr().out


def test_csv_path_and_circle_regular(tmp_path, capsys):
    X = 0.38 + 0.08 * np.cos(np.linspace(0, 2 * np.pi, 25))
    Y = -0.20 - 0.08 * np.sin(np.linspace(0, 2 * np.pi, 25))
    csv = tmp_path / "my_path.csv"
    csv.write_text("x,y  # metres\n" + "\n".join(f"{x},{y}" for x, y in zip(X, Y, strict=True)))
    out = tmp_path / "csv"
    assert (
        main(
            [
                "manipulability",
                "--path",
                str(csv),
                "--out",
                str(out),
                "--resolution",
                "20",
                "--dpi",
                "30",
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["singular"] is False and summary["profile"]["source"] == "my_path"
    # profiled along the spline simulate --path follows (timed by the file's speed)
    assert 0 <= summary["profile"]["minima"]["yoshikawa"]["t_s"]
    assert "regular" in capsys.readouterr().out


def test_a_file_is_profiled_along_the_spline_simulate_follows(tmp_path, capsys):
    # the corners of this file's spline bulge 7.7 mm beyond the reach (|X| = 0.5577 m)
    # while every point is inside: the points alone were profiled as "regular"
    corner = tmp_path / "corner.csv"
    corner.write_text("0.30,-0.06\n0.545,-0.06\n0.545,0.06\n0.30,0.06\n")
    out = tmp_path / "o"
    assert main(["manipulability", "--path", str(corner), "--out", str(out)]) == 2
    assert "is outside the workspace" in capsys.readouterr().err
    assert main(["simulate", "--path", str(corner), "--out", str(tmp_path / "s")]) == 2
    assert "leaves the reachable workspace" in capsys.readouterr().err


def test_bad_input_errors(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("0.3,0.0\n0.4,0.1\n0.6,0.0\n")
    base = ["manipulability", "--out", str(tmp_path / "o"), "--resolution", "10"]
    assert main([*base, "--path", str(bad)]) == 2
    # the spline through the points (what simulate follows) leaves first at t = 17.02 s
    err = capsys.readouterr().err
    assert "(t = 17.02 s, X = (0.548417, 0.0424154) m, |X| = 0.550055 m) is outside" in err
    bad.write_text("0.3,0.0\n0.4,abc\n")
    assert main([*base, "--path", str(bad)]) == 2
    assert "bad.csv:2: expected two numbers" in capsys.readouterr().err
    bad.write_text("0.3,0.0,1.0\n")
    assert main([*base, "--path", str(bad)]) == 2
    assert "expected two columns" in capsys.readouterr().err
    bad.write_text("x,y\n")
    assert main([*base, "--path", str(bad)]) == 2
    assert "no points" in capsys.readouterr().err
    assert main([*base, "--path", "nope.csv"]) == 2
    assert "'nope.csv' is neither" in capsys.readouterr().err
    assert main([*base, "--path", "circle", "--extent", "0", "0.01", "0", "0.01"]) == 2
    assert "has no reachable point" in capsys.readouterr().err
    four = tmp_path / "chain4.toml"  # N = 3 maps: test_three_link_chain_end_to_end
    four.write_text(
        "[chain]\n"
        + "[[chain.links]]\nlength = 0.3\ncom = 0.1\nmass = 1.0\ninertia = 0.01\n" * 4
        + "[[chain.gears]]\nring_radius = 0.03\nsun_radius = 0.0075\n" * 3
    )
    assert main([*base, "--path", "circle", "--params", str(four)]) == 2
    assert "maps take N = 2 or 3 links, the robot has N = 4" in capsys.readouterr().err


def test_three_link_chain_end_to_end(tmp_path, capsys):
    """``--links 3`` and the same chain from a TOML file: maps, profile, figures."""
    from cobot_design.params import example_chain, save_params

    out = tmp_path / "chain"
    base = [
        "manipulability",
        "--path",
        "ellipse",
        "--resolution",
        "16",
        "--points",
        "51",
        "--dpi",
        "30",
    ]
    assert (
        main(
            [
                *base,
                "--links",
                "3",
                "--out",
                str(out),
                "--best-for",
                "invcondition",
                "--self-motion",
                "31",
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    for name in summary["files"]:
        assert (out / name).is_file(), name
    assert {"workspace_maps.png", "ellipses.png", "profile.png", "joint_space_map.png"} <= set(
        summary["files"]
    )
    wmap = WorkspaceMap.load(out / "workspace_map")
    assert wmap.params.n_links == 3 and wmap.best_for == "invcondition"
    assert wmap.self_motion_samples == 31 and wmap.elbow == 0
    prof = ManipulabilityProfile.load(out / "profile")
    assert prof.q.shape == (51, 3) and prof.minimum().index == 25  # stretched at t_f / 2
    assert summary["singular"] is True and "SINGULAR" in capsys.readouterr().out
    toml = save_params(example_chain(3), tmp_path / "chain.toml")
    out2 = tmp_path / "chain_toml"
    assert (
        main(
            [
                *base,
                "--params",
                str(toml),
                "--out",
                str(out2),
                "--best-for",
                "invcondition",
                "--self-motion",
                "31",
            ]
        )
        == 0
    )
    again = WorkspaceMap.load(out2 / "workspace_map")
    for k in again.values:
        assert np.array_equal(again.values[k], wmap.values[k], equal_nan=True)


def test_chain_options_refused_where_they_do_not_apply(tmp_path, capsys):
    base = ["manipulability", "--out", str(tmp_path / "x"), "--resolution", "8"]
    assert main([*base, "--path", "ellipse", "--links", "4"]) == 2
    assert "take N = 2 or 3 links, the robot has N = 4" in capsys.readouterr().err
    assert main([*base, "--path", "ellipse", "--best-for", "dynamic"]) == 2
    assert "--best-for applies to chains of N = 3" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("path", ["file", "generated:segment:3:links=3"])
def test_a_chain_is_profiled_along_the_curve_simulate_builds(tmp_path, capsys, path):
    """A chain with a waypoint file was refused ("profiled along a preset") although
    simulate takes the same chain and path; a generated spec was read as a file."""
    from cobot_design.analysis import ManipulabilityProfile

    if path == "file":
        csv = tmp_path / "p.csv"
        csv.write_text("x,y\n0.30,0.10\n0.35,0.15\n0.40,0.10\n")
        path = str(csv)
    out = tmp_path / "x"
    args = ["manipulability", "--out", str(out), "--resolution", "8", "--links", "3"]
    assert main([*args, "--path", path, "--points", "41"]) == 0
    prof = ManipulabilityProfile.load(out / "profile")
    assert prof.q.shape == (41, 3) and np.all(np.isfinite(prof.q))


def test_a_generated_path_is_profiled_for_two_links(tmp_path, capsys):
    out = tmp_path / "x"
    args = ["manipulability", "--out", str(out), "--resolution", "8"]
    assert main([*args, "--path", "generated:arc:5", "--points", "21"]) == 0
    assert "generated:arc:5: min w" in capsys.readouterr().out


def test_whitespace_separated_points_as_simulate_reads_them(tmp_path, capsys):
    # the docs (getting-started) and `simulate --path` take "x y" lines; manipulability
    # read each whole line as one cell, took every line for a header and said "no points"
    rows = [(0.45, -0.05), (0.5, 0.0), (0.45, 0.05)]
    spaced, commas = tmp_path / "spaced.txt", tmp_path / "commas.csv"
    spaced.write_text("x y\n" + "".join(f"{x} {y}\n" for x, y in rows))
    commas.write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in rows))
    base = ["manipulability", "--resolution", "10", "--dpi", "30"]
    for f in (spaced, commas):
        assert main([*base, "--path", str(f), "--out", str(tmp_path / f.stem)]) == 0
    a, b = (json.loads((tmp_path / n / "summary.json").read_text()) for n in ("spaced", "commas"))
    assert a["profile"]["minima"] == b["profile"]["minima"]
    capsys.readouterr()


def test_only_the_first_line_may_be_a_header(tmp_path, capsys):
    # a second line of labels was skipped as another header
    bad = tmp_path / "two_headers.csv"
    bad.write_text("x,y\nfoo,bar\n0.3,0.1\n0.4,0.1\n")
    args = ["manipulability", "--path", str(bad), "--out", str(tmp_path / "o")]
    assert main([*args, "--resolution", "10"]) == 2
    assert "two_headers.csv:2: expected two numbers" in capsys.readouterr().err


def test_singular_tol_must_be_below_one(tmp_path, capsys):
    # sigma_min / sigma_max <= 1: a tolerance of 1 or more called every path singular
    args = ["manipulability", "--path", "circle", "--out", str(tmp_path / "o")]
    assert main([*args, "--resolution", "10", "--singular-tol", "2"]) == 2
    err = capsys.readouterr().err
    assert "--singular-tol must lie in (0, 1)" in err and "got 2" in err


def test_path_files_are_read_with_the_readers_limits(tmp_path, capsys):
    # a FIFO or /dev/zero as --path blocked forever / read until memory ran out (the
    # other readers refuse them: benchmarks/attack_inputs.py); inf named no file
    import os

    base = ["manipulability", "--out", str(tmp_path / "o"), "--resolution", "10"]
    fifo = tmp_path / "p.csv"
    os.mkfifo(fifo)
    assert main([*base, "--path", str(fifo)]) == 2
    assert "p.csv' is not a regular file" in capsys.readouterr().err
    assert main([*base, "--path", "/dev/zero"]) == 2
    assert "'/dev/zero' is not a regular file" in capsys.readouterr().err
    inf = tmp_path / "inf.csv"
    inf.write_text("0.3,0.0\ninf,0.1\n")
    assert main([*base, "--path", str(inf)]) == 2
    assert "inf.csv:2: the point [inf, 0.1] is not finite" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_one_point_along_the_path_is_refused_naming_the_option(tmp_path, capsys):
    # it was refused as "n_points must be at least 2", the Python argument's name
    args = ["manipulability", "--path", "circle", "--points", "1", "--out", str(tmp_path / "m")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "argument --points: must be at least 2, got 1" in err
    assert not (tmp_path / "m").exists()


def test_the_path_defaults_to_the_circle_as_in_every_command(tmp_path, capsys):
    # --path was required, the one option of simulate, stability, export-c and
    # manipulability without a default (the docs: "every option has a default")
    out = tmp_path / "m"
    args = ["manipulability", "--out", str(out), "--resolution", "20", "--dpi", "30"]
    assert main([*args, "--points", "21"]) == 0
    assert capsys.readouterr().out.startswith("circle: ")
    assert json.loads((out / "summary.json").read_text())["singular"] is False


def test_the_command_list_names_every_path_it_takes(capsys):
    # cobot-design --help said "(circle, ellipse or a CSV file)": no generated paths
    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    line = text.split("manipulability manipulability maps")[1].split(" simulate ")[0]
    assert "generated" in line


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0.35,0.12\n", "one.csv: a path needs at least 2 distinct points x,y, got 1 point"),
        (
            "x,y\n0.35,0.12\n0.35,0.12\n",
            "one.csv: a path needs at least 2 distinct points x,y, got 2 points, all at "
            "(0.35, 0.12) m",
        ),
    ],
)
def test_a_path_file_of_one_point_is_refused(tmp_path, capsys, text, message):
    # one point was accepted and gave a "profile" at that point; simulate refuses a
    # waypoint file of fewer than 2 waypoints
    one = tmp_path / "one.csv"
    one.write_text(text)
    args = ["manipulability", "--path", str(one), "--out", str(tmp_path / "o")]
    assert main([*args, "--resolution", "8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "o").exists()


def test_a_path_file_of_a_million_rows_is_refused_up_front(tmp_path, capsys):
    # 10^6 rows were parsed and profiled (13 s, 547 MB; killed at 60 s under load); the
    # cap is simulate --path's, counted before any row is parsed
    big = tmp_path / "big.csv"
    big.write_text("0.35,0.12\n" * 1_000_000)
    args = ["manipulability", "--path", str(big), "--out", str(tmp_path / "o")]
    assert main([*args, "--resolution", "8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "big.csv: 1000000 lines of x,y points, more than 4097, the most a path" in err[0]
    assert not (tmp_path / "o").exists()
