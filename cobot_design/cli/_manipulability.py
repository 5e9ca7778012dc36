"""``cobot-design manipulability``: maps, profiles and a summary for a path."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text, read_text_file
from .._validate import positive
from ._inputs import add_robot_arguments, check_file, path_choices, read_robot, reading
from ._output import CLIError, OutputDir
from ._types import int_at_least, positive_int

_PRESETS = ("circle", "ellipse")
_MEASURES = ("yoshikawa", "invcondition", "minsingular", "dynamic")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``manipulability`` command to ``sub``."""
    p = sub.add_parser(
        "manipulability",
        help="manipulability maps and the profile of a path (circle, ellipse, generated or "
        "a CSV file)",
        description=(
            "Map the Yoshikawa, inverse-condition, minimum-singular-value and dynamic "
            "manipulability over the workspace and joint space, profile them along a path "
            "and write PNG figures, the results (.npz + .json) and summary.json."
        ),
    )
    p.add_argument(
        "--path",
        default="circle",
        help=f"{path_choices()} (profiled along the curve simulate --path follows: a "
        "file's spline, a spec's or registered path's curve; default: circle)",
    )
    p.add_argument(
        "--out", default="manipulability", help="output folder (default: manipulability)"
    )
    add_robot_arguments(p, "; maps take N = 2 or 3")
    p.add_argument(
        "--redundancy",
        choices=["nominal", "manipulability"],
        default=None,
        help="N > 2 links: the joint reference's redundancy resolution along "
        "the path (default: nominal)",
    )
    p.add_argument(
        "--best-for",
        choices=list(_MEASURES),
        default=None,
        help="N = 3 links: the measure maximised over each point's self-motion "
        "in the workspace map (default: yoshikawa)",
    )
    p.add_argument(
        "--self-motion",
        type=positive_int,
        default=None,
        metavar="S",
        help="N = 3 links: samples along each arc of the self-motion (default: 61)",
    )
    p.add_argument(
        "--resolution", type=positive_int, default=300, help="workspace grid points per axis"
    )
    p.add_argument(
        "--points",
        type=int_at_least(2),
        default=1001,
        help="samples along the path, >= 2",
    )
    p.add_argument("--elbow", type=int, choices=(1, -1), default=1, help="IK branch (+1: paper)")
    p.add_argument(
        "--extent",
        type=float,
        nargs=4,
        default=None,
        metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
        help="workspace grid bounds in m (default: the whole workspace)",
    )
    p.add_argument(
        "--singular-tol",
        type=float,
        default=1e-6,
        help="call the path singular where sigma_min/sigma_max falls below this",
    )
    p.add_argument("--dpi", type=int, default=110, help="resolution of the PNG figures")
    p.set_defaults(func=run)


def read_points(path: str | Path) -> np.ndarray:
    """Read a CSV of ``x,y`` points in m (optional header line, ``#`` comments).

    Fields are separated by commas and/or whitespace, as ``simulate --path`` reads them
    (:func:`~cobot_design.paths.curves.load_curve`). The first line that is not blank
    or a comment counts as a header only if none of its cells is a number, so a
    malformed first data row (``0.3,O.1``) is an error, not a dropped header.

    The file's limits are ``simulate --path``'s: at most 16 MiB and
    :data:`~cobot_design.paths.curves.MAX_WAYPOINTS` lines of points, counted before
    any is parsed; and a path has at least 2 distinct points.

    Raises
    ------
    ValueError
        A missing file, too many lines, a row without two numbers (naming the line), or
        fewer than 2 distinct points (naming the count).
    """
    path = Path(path)
    if not path.exists():
        raise CLIError(
            f"--path must be one of {', '.join(_PRESETS)} or a CSV file of x,y points in m; "
            f"{str(path)!r} is neither"
        )
    check_file("--path", path, "CSV file of x,y points")
    # here, not at import: --help stays light
    from ..paths.curves import MAX_PATH_FILE_BYTES, check_waypoint_count

    rows: list[list[float]] = []
    with reading("--path", path):  # a regular file of bounded size (a FIFO blocked forever)
        text = read_text_file(path, "--path file", MAX_PATH_FILE_BYTES)
    check_waypoint_count(path, text)  # 10^6 rows took 13 s and 547 MB
    text_lines = text.splitlines()
    seen = False  # a line that is not blank or a comment
    for lineno, line in enumerate(text_lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        cells = text.replace(",", " ").split()
        first, seen = not seen, True
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if first and not any(_is_number(c) for c in cells):
                continue  # the header line
            raise ValueError(
                f"{path}:{lineno}: expected two numbers x,y in m, got {line!r}"
            ) from None
        if len(values) != 2:
            raise ValueError(f"{path}:{lineno}: expected two columns x,y, got {len(values)}")
        if not all(np.isfinite(values)):
            raise ValueError(f"{path}:{lineno}: the point {values} is not finite")
        rows.append(values)
    if not rows:
        raise ValueError(f"{path}: no points (expected lines of x,y in m)")
    points = np.array(rows, dtype=float)
    if len(rows) < 2 or np.all(points == points[0]):  # one point was profiled as a path
        raise ValueError(
            f"{path}: a path needs at least 2 distinct points x,y, got {len(rows)} "
            f"point{'s' if len(rows) > 1 else ''}"
            + (f", all at ({points[0, 0]:g}, {points[0, 1]:g}) m" if len(rows) > 1 else "")
        )
    return points


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def run(args: argparse.Namespace) -> int:
    """Execute ``manipulability``."""
    positive("--singular-tol", args.singular_tol)
    if args.singular_tol >= 1:  # sigma_min / sigma_max <= 1: every path would be singular
        raise CLIError(f"--singular-tol must lie in (0, 1), got {args.singular_tol:g}")
    if args.dpi < 10:
        raise CLIError(f"--dpi must be at least 10, got {args.dpi}")
    params = read_robot(args)
    n = 2 if params is None else params.n_links
    if n > 3:
        raise CLIError(f"manipulability maps take N = 2 or 3 links, the robot has N = {n}")
    if n == 2:
        for opt, val in (
            ("--redundancy", args.redundancy),
            ("--best-for", args.best_for),
            ("--self-motion", args.self_motion),
        ):
            if val is not None:
                raise CLIError(f"{opt} applies to chains of N = 3 links, the robot has N = 2")
    from ..paths.registry import is_path_name  # here, not at import: --help stays light

    points: Any
    if args.path in _PRESETS:
        points = None
    else:
        # the curve simulate --path builds from the same file, spec or registered name:
        # a chain resolves its redundancy along it, and the spline through a file's
        # points is what a run follows (its corners can leave the workspace where the
        # points do not: the points alone were profiled as "regular" while simulate
        # refused the path)
        from ..simulation.run import resolve_path

        if not is_path_name(args.path):
            read_points(args.path)  # the file's checks and messages
        points = resolve_path(args.path)
    with OutputDir(args.out, "manipulability") as stage:
        files = _work(args, params, points, stage.stage)
    print(files.pop())
    print(f"wrote {len(files)} files to {stage.path}")
    return 0


def _work(args: argparse.Namespace, params, points, out: Path) -> list[str]:
    """Compute and write everything into ``out``; the file names, then the summary line."""
    from ..analysis import (
        joint_space_map,
        path_profile,
        plot_joint_space_map,
        plot_manipulability_ellipses,
        plot_profile,
        plot_workspace_maps,
        workspace_map,
    )
    from ..paths import get_experiment

    chain = params is not None and params.n_links > 2
    if points is None or not isinstance(points, np.ndarray):  # a preset or a curve
        source = get_experiment(args.path) if points is None else points
        profile = path_profile(
            source, params, n_points=args.points, elbow=args.elbow, redundancy=args.redundancy
        )
    else:
        profile = path_profile(points, params, elbow=args.elbow, source=Path(args.path).stem)
    wmap = workspace_map(
        params,
        resolution=args.resolution,
        extent=args.extent,
        elbow=args.elbow,
        best_for=args.best_for,
        self_motion=args.self_motion,
    )
    # a chain's measures do not depend on q1: the slice of its shape joints q2, q3
    jmap = joint_space_map(params, joints=(1, 2)) if chain else joint_space_map(params)
    files = []

    def save_fig(fig, name: str) -> None:
        fig.savefig(out / name, dpi=args.dpi)
        files.append(name)

    save_fig(plot_workspace_maps(wmap, paths=profile), "workspace_maps.png")
    save_fig(plot_joint_space_map(jmap, trajectories=profile).figure, "joint_space_map.png")
    save_fig(plot_profile(profile), "profile.png")
    ellipses = plot_manipulability_ellipses(profile, loci=wmap.singular_loci)
    save_fig(ellipses.figure, "ellipses.png")
    for obj, name in ((wmap, "workspace_map"), (profile, "profile")):
        obj.save(out / name)
        files += [f"{name}.npz", f"{name}.json"]

    prof = profile.summary()
    inv = profile.minimum("invcondition")
    singular = inv.value < args.singular_tol
    summary = {
        "path": args.path,
        "params": (params or wmap.params).symbol_values(),
        "singular": singular,
        "singular_tol": args.singular_tol,
        "profile": prof,
        "workspace_map": wmap.summary(),
        "files": files + ["summary.json"],
    }
    try:
        text = json.dumps(summary, indent=2, allow_nan=False, ensure_ascii=False)
    except ValueError:  # pragma: no cover - the analysis already rejects non-finite values
        raise ValueError("the summary holds a non-finite value") from None
    atomic_write_text(out / "summary.json", text + "\n")
    w = profile.minimum("yoshikawa")
    at = f"t = {w.t:g} s, " if w.t is not None else f"s = {w.s:.4g} m, "
    return summary["files"] + [
        f"{profile.source}: min w = {w.value:.3g} m² at {at}X = ({w.X[0]:.4f}, {w.X[1]:.4f}) m; "
        f"min sigma_min/sigma_max = {inv.value:.3g} -> {'SINGULAR' if singular else 'regular'}"
    ]
