"""``cobot-design retune``: retune controller gains for the simulated plant."""

from __future__ import annotations

import argparse
import datetime as _dt

from ._output import check_output_file
from ._progress import stderr_progress
from ._types import positive_float, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``retune`` command to ``sub``."""
    from ..experiments.setup import CONTROLLER_NAMES, EXPERIMENTS

    p = sub.add_parser(
        "retune",
        help="retune the reproduction's controller gains by a batched coordinate search",
        description=(
            "Search each controller's gains on the simulated plant (prototype sensing, "
            "leader human) per experiment, minimising path error with penalties for "
            "divergence, incomplete paths and motor speed. --write stores them in the "
            "package's retuned_gains.json, used by `cobot-design reproduce`."
        ),
    )
    p.add_argument("--experiment", nargs="*", default=list(EXPERIMENTS), choices=EXPERIMENTS)
    p.add_argument(
        "--controller", nargs="*", default=list(CONTROLLER_NAMES), choices=CONTROLLER_NAMES
    )
    p.add_argument("--rounds", type=positive_int, default=4, help="coordinate sweeps (default 4)")
    p.add_argument("--grid", type=positive_int, default=7,
                   help="values per coordinate sweep (default 7)")  # fmt: skip
    p.add_argument("--t-f", type=positive_float, default=None, help="shorten runs to T_F seconds")
    p.add_argument("--write", action="store_true", help="store the gains in retuned_gains.json")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``retune``."""
    from ..experiments.gains import GAINS_FILE, retune, write_gains

    if args.write:  # before the search, not after it
        check_output_file(GAINS_FILE, "--write")
    say = stderr_progress()

    entries: dict = {}
    for exp in args.experiment:
        for name in args.controller:
            res = retune(exp, name, t_f=args.t_f, n_rounds=args.rounds, n_grid=args.grid,
                         progress=lambda m, e=exp, n=name: say(f"{e} / {n}: {m}"))  # fmt: skip
            entries.setdefault(exp, {})[name] = {
                "gains": [float(v) for v in res.x],
                "names": list(res.names),
                "cost": res.fun,
                "cost0": res.fun0,
                "nfev": res.nfev,
                "note": res.message,
            }
            gains = " ".join(f"{k}={v:.5g}" for k, v in zip(res.names, res.x, strict=True))
            print(f"{exp:8s} {name:26s} {gains}  cost {res.fun0:.4g} -> {res.fun:.4g}")
    if args.write:
        settings = {
            "date": _dt.date.today().isoformat(), "sensing": "prototype", "human": "leader",
            "rounds": args.rounds, "grid": args.grid, "t_f": args.t_f,
            "cost": "rms + 0.1 max path error (mm) + 100 (1 - progress) + 10 min(peak w_s/100, 1)",
        }  # fmt: skip
        print(f"wrote {write_gains(entries, settings)}")
    return 0
