"""Regenerate the gains shipped with the toolbox (``experiments/retuned_gains.json``).

Usage, from the repository root (so that its ``cobot_design`` is imported)::

    python -m tools.retune_shipped_gains [--budget N] [--grid G] [--t-f T]
        [--experiment circle ellipse] [--controller ...] [--out FILE]

Every controller compared by ``cobot-design reproduce`` is retuned for each experiment
by the same method (the batched coordinate search of
:func:`cobot_design.experiments.gains.retune`, from the fixed start gains of
:func:`~cobot_design.experiments.gains.start_gains`) with the same budget of simulations:
the number of coordinate rounds is chosen per controller so that rounds x grid values x
gains stays within ``--budget`` (a one-gain Cartesian baseline gets more rounds than a
four-gain law, not fewer simulations), so no controller wins the comparison by a larger
search. The number of simulations each search used is recorded in the file (``nfev``).

This is a maintainer's tool: it writes into the package (the default ``--out``). Users
retune with ``cobot-design retune --write FILE`` or ``cobot-design tune``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
import time
from pathlib import Path

from cobot_design.experiments.gains import GAIN_BOUNDS, GAINS_FILE, retune, write_gains
from cobot_design.experiments.setup import CONTROLLER_NAMES, EXPERIMENTS

COST = "rms + 0.1 max path error (mm) + 100 (1 - progress) + 10 min(peak w_s/100, 1)"


def rounds_for(budget: int, n_grid: int, n_gains: int) -> int:
    """Coordinate rounds that keep ``1 + rounds * (n_grid + 1) * n_gains`` within ``budget``.

    A sweep evaluates at most ``n_grid + 1`` values (the grid and the current value);
    clipping at the bounds only removes values, so the budget is an upper bound.

    Raises
    ------
    ValueError
        If the budget does not allow one round.
    """
    per_round = (n_grid + 1) * n_gains
    if budget < 1 + per_round:
        raise ValueError(
            f"--budget {budget} is below one round of {n_gains} gains x "
            f"{n_grid + 1} values + 1 = {1 + per_round} simulations"
        )
    return (budget - 1) // per_round


def main(argv: list[str] | None = None) -> int:
    """Retune and write the table; return the exit code."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--budget", type=int, default=120, help="simulations per search")
    ap.add_argument("--grid", type=int, default=7, help="values per coordinate sweep (odd)")
    ap.add_argument("--t-f", type=float, default=None, help="shorten runs to T_F seconds")
    ap.add_argument("--experiment", nargs="*", default=list(EXPERIMENTS), choices=EXPERIMENTS)
    ap.add_argument(
        "--controller", nargs="*", default=list(CONTROLLER_NAMES), choices=CONTROLLER_NAMES
    )
    ap.add_argument("--out", default=str(GAINS_FILE), help="the table (default: the package's)")
    args = ap.parse_args(argv)
    if args.grid < 3 or args.grid % 2 == 0:
        ap.error(f"--grid must be odd and >= 3, got {args.grid}")
    try:
        rounds = {
            name: rounds_for(args.budget, args.grid, len(GAIN_BOUNDS[name]))
            for name in args.controller
        }
    except ValueError as exc:
        ap.error(str(exc))
    t0 = time.perf_counter()
    entries: dict = {}
    for exp in args.experiment:
        for name in args.controller:
            n_rounds = rounds[name]
            res = retune(exp, name, t_f=args.t_f, n_rounds=n_rounds, n_grid=args.grid)
            entries.setdefault(exp, {})[name] = {
                "gains": [float(v) for v in res.x],
                "names": list(res.names),
                "cost": res.fun,
                "cost0": res.fun0,
                "nfev": res.nfev,
                "rounds": n_rounds,
                "note": res.message,
            }
            print(
                f"[{time.perf_counter() - t0:7.1f} s] {exp:8s} {name:26s} {n_rounds:2d} "
                f"rounds, {res.nfev:4d} simulations: cost {res.fun0:.4g} -> {res.fun:.4g}",
                flush=True,
            )
    settings = {
        "date": _dt.date.today().isoformat(),
        "sensing": "prototype",
        "human": "leader",
        "method": "coordinate",
        "budget": args.budget,
        "grid": args.grid,
        "t_f": args.t_f,
        "cost": COST,
        "tool": "tools/retune_shipped_gains.py",
    }
    print(f"wrote {write_gains(entries, settings, Path(args.out))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
