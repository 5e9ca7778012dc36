"""``cobot-design stability``: linear analysis of the closed loop along a path, a gain map."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._io import atomic_write_text
from ._gains_option import HELP, add_gains_file_argument, gains_and_robot
from ._inputs import add_robot_arguments, read_path, read_settings
from ._names import RECOMMENDED_CONTROLLER
from ._output import CLIError, OutputDir
from ._run_options import add_duration_argument, add_path_argument


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``stability`` command to ``sub``."""
    p = sub.add_parser(
        "stability",
        help="eigenvalues of the linearised closed loop along a path and a stability map",
        description=(
            "Linearise the sampled closed loop (plant, motor, controller, velocity filter, "
            "human) about a nominal run, report the eigenvalues along the path, map the "
            "growth rate over two gains at one time, sweep T_s and the motor time "
            "constant, and write PNG figures, the results (.npz + .json) and summary.json."
        ),
    )
    add_path_argument(p)
    p.add_argument(
        "--controller",
        default=None,
        help=f"registered controller name (default: the --gains-file's, else "
        f"{RECOMMENDED_CONTROLLER}, the recommended one)",
    )
    add_gains_file_argument(
        p,
        HELP + "; --set overrides single gains; runs the file's robot unless --params or "
        "--links is given",
    )
    _add_map_options(p)
    _add_run_options(p)
    p.add_argument("--out", default="stability", help="output folder (default: %(default)s)")
    p.add_argument("--no-sweeps", action="store_true", help="skip the T_s and motor sweeps")
    p.add_argument(
        "--dpi", type=int, default=110, help="resolution of the PNG figures (default: %(default)s)"
    )
    p.set_defaults(func=run)


def _add_map_options(p: argparse.ArgumentParser) -> None:
    """The gain map (two gains, the others, ranges, grid, time, window) and the points."""
    p.add_argument(
        "--gains",
        nargs=2,
        default=None,
        metavar=("X", "Y"),
        help="the two gains of the map (default: K11 K21 if the controller has them, "
        "else its first two gains; no map for a controller with fewer than two)",
    )
    p.add_argument(
        "--set",
        nargs="*",
        default=[],
        metavar="NAME=VALUE",
        help="other gains (default: the controller's)",
    )
    p.add_argument(
        "--range",
        nargs=4,
        type=float,
        default=None,
        metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
        help="gain ranges, log grid (default: 1e-2 to 1e4 times the gain)",
    )
    p.add_argument(
        "--grid", type=int, default=11, help="grid points per gain (default: %(default)s)"
    )
    p.add_argument(
        "--t",
        type=float,
        default=None,
        help="time of the map's operating point, s (default: mid-run)",
    )
    p.add_argument(
        "--window", type=float, default=0.5, help="exponent window, s (default: %(default)s)"
    )
    p.add_argument(
        "--points",
        type=int,
        default=61,
        help="operating points along the path; the eigenvalue range printed "
        "depends on it (default: %(default)s)",
    )


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """The human, the sensing or the settings, the robot, the duration and the backend."""
    p.add_argument("--human", default=None, help="human model (default: the settings', leader)")
    run_set = p.add_mutually_exclusive_group()
    run_set.add_argument(
        "--sensing",
        choices=("ideal", "prototype"),
        default=None,
        help="sensor and motor preset (cobot_design.experiments; default: prototype, "
        "the encoders of every run)",
    )
    run_set.add_argument(
        "--settings",
        default=None,
        metavar="FILE.toml|PRESET",
        help="run settings: a TOML file (as simulate --save-settings writes) or a preset; "
        "--t-f and --backend override it",
    )
    add_robot_arguments(p)
    add_duration_argument(p, "duration of the run, s")
    p.add_argument(
        "--backend",
        choices=("auto", "vm"),
        default="auto",
        help="compiled simulator (auto, the default) or CasADi's virtual machine",
    )


def _gains(pairs: list[str]) -> dict[str, float]:
    out = {}
    for item in pairs:
        name, sep, value = item.partition("=")
        try:
            v = float(value)
        except ValueError:
            v = math.nan
        if not sep or not name or not math.isfinite(v):
            raise CLIError(f"--set expects NAME=VALUE with a finite value, got {item!r}")
        out[name] = v
    return out


def run(args: argparse.Namespace) -> int:
    """Execute ``stability``."""
    from ..experiments.setup import sensing_preset

    if args.grid < 1 or args.points < 2 or args.dpi < 10:
        raise CLIError("--grid >= 1, --points >= 2 and --dpi >= 10 are required")
    if args.settings is not None:
        settings: dict[str, Any] = {"settings": read_settings(args.settings)}
    else:
        settings = dict(sensing_preset(args.sensing or "prototype"))
    settings["backend"] = args.backend
    args.controller, gains, params = gains_and_robot(args, RECOMMENDED_CONTROLLER, args.path)
    if params is not None:
        settings["params"] = params
    if args.t_f is not None:
        settings["t_f"] = args.t_f
    merged = {**gains, **_gains(args.set)} or None
    if args.range is None:
        xv = yv = None
    else:
        x0, x1, y0, y1 = args.range
        if not min(x0, x1, y0, y1) > 0 or not np.all(np.isfinite(args.range)):
            raise CLIError(
                f"--range must be positive and finite (logarithmic grid), got {args.range}"
            )
        xv, yv = np.geomspace(x0, x1, args.grid), np.geomspace(y0, y1, args.grid)
    path = read_path(args.path, args.t_f)
    if args.gains is None:
        args.gains = _map_gains(args.controller, 2 if params is None else params.n_links)
    with OutputDir(args.out, "stability") as stage:
        line, files = _work(args, path, settings, merged, xv, yv, stage.stage)
    print(f"{line}; wrote {len(files)} files to {stage.path}")
    return 0


def _work(args, path, settings, gains, xv, yv, out: Path) -> tuple[str, list[str]]:
    """Analyse and write everything into ``out``; the summary line and the file names."""
    from ..analysis import linearise_loop, plot_eigenvalues, plot_path_stability

    lin = linearise_loop(
        path, args.controller, gains=gains, human=args.human, n_points=args.points, **settings
    )
    t_map = float(lin.metadata["t_f"]) / 2 if args.t is None else args.t
    smap = _stability_map(args, path, settings, gains, xv, yv, t_map)
    files: list[str] = []

    def save_fig(fig, name: str) -> None:
        fig.savefig(out / name, dpi=args.dpi)
        files.append(name)

    save_fig(plot_eigenvalues(lin).figure, "eigenvalues.png")
    save_fig(plot_path_stability(lin), "path_stability.png")
    results: list[tuple[Any, str]] = [(lin, "linearised")]
    if smap is not None:
        from ..analysis import plot_stability_map

        base = smap.base_gains
        mark = (
            base[smap.gain_names.index(smap.names[0])],
            base[smap.gain_names.index(smap.names[1])],
        )
        save_fig(plot_stability_map(smap, mark=mark).figure, "stability_map.png")
        results.append((smap, "stability_map"))
    summary = {
        "path": args.path,
        "controller": args.controller,
        "sensing": args.sensing or ("prototype" if args.settings is None else None),
        "settings": args.settings,
        "along_path": lin.summary(),
        "stability_map": None if smap is None else smap.summary(),
    }
    if not args.no_sweeps:
        from ..analysis import plot_timing_sweep

        for par, sw in _sweeps(args, path, settings, gains, t_map):
            save_fig(plot_timing_sweep(sw).figure, f"sweep_{par}.png")
            results.append((sw, f"sweep_{par}"))
            summary[f"sweep_{par}"] = sw.summary()
    for obj, name in results:
        obj.save(out / name)
        files += [f"{name}.npz", f"{name}.json"]
    summary["files"] = files + ["summary.json"]
    text = json.dumps(summary, indent=2, default=_json_default, ensure_ascii=False)
    atomic_write_text(out / "summary.json", text + "\n")
    return _summary_line(args, lin, smap), summary["files"]


def _stability_map(args, path, settings, gains, xv, yv, t_map: float) -> Any:
    """The gain map at ``t_map``, or ``None`` when the controller has no two gains."""
    if not args.gains:
        return None
    from ..analysis import stability_map

    return stability_map(
        path,
        args.controller,
        names=tuple(args.gains),
        x_values=xv,
        y_values=yv,
        t=t_map,
        gains=gains,
        human=args.human,
        window=args.window,
        **settings,
    )


def _sweeps(args, path, settings, gains, t_map: float) -> Iterator[tuple[str, Any]]:
    """``(parameter, sweep)`` of the T_s and the motor time-constant sweeps at ``t_map``."""
    from ..analysis import timing_sweep

    sweeps: tuple[tuple[Literal["T_s", "motor_tau"], tuple[float, ...]], ...] = (
        ("T_s", (2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2)),
        ("motor_tau", (2e-3, 5e-3, 1e-2, 2e-2, 5e-2)),
    )
    for par, vals in sweeps:
        s = dict(settings)
        s.pop("t_f", None)  # just past t and the window
        s.pop("motor" if par == "motor_tau" else "T_s", None)
        yield (
            par,
            timing_sweep(
                path,
                args.controller,
                parameter=par,
                values=vals,
                t=t_map,
                gains=gains,
                human=args.human,
                window=args.window,
                **s,
            ),
        )


def _summary_line(args, lin, smap) -> str:
    """The line printed: the growth rates along the path and the map's stable share."""
    along = lin.summary()
    line = (
        f"{args.controller} on {args.path}: frozen-time growth rate along the path "
        f"{np.min(lin.growth_rate):.3g} .. {along['growth_rate_max_1_s']:.3g} 1/s; "
    )
    if smap is None:
        return line + f"no map ({args.controller} has fewer than two gains)"
    return line + (
        f"map at t = {smap.t:g} s: {100 * smap.stable.mean():.0f}% of "
        f"{smap.names[0]} x {smap.names[1]} without a mode growing faster than "
        f"{smap.growth_tol:g} 1/s"
    )


def _map_gains(controller: str, n_links: int) -> list[str]:
    """The default gains of the map.

    K11, K21 (Eq. 10) if the controller has them, else its first two; none for a
    controller with fewer than two gains (no map then).
    """
    from ..control.registry import get_controller

    names = list(get_controller(controller, n_links=n_links).gain_names)
    if "K11" in names and "K21" in names:
        return ["K11", "K21"]
    return names[:2] if len(names) >= 2 else []


def _json_default(obj):
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {obj!r}")
