"""Write n2_reference.json: the paper cobot's preset runs, for the N = 2 regression test.

Run from the root of the tree whose numbers are the reference (it was generated at main
ef761fc, before N-link support; the numbers equal those of 67e1bfd, where the branch
started, bit for bit, under the renamed status and metrics):
``python tests/simulation/data/make_n2_reference.py > tests/simulation/data/n2_reference.json``.
Regenerate it only for a deliberate numerical change of the N = 2 loop, and say so.
Regenerated on the branch i24-speed, where the time-indexed ``dq_d`` became the closed
form (``derivations/ik_rate.md``): the runs moved by <= 1.4e-9 rad in ``q_end`` and
<= 8e-10 rad/s in ``w_s_end``, except ``ellipse/classical`` (``J^-1`` through the
stretched arm, saturated: round-off grows there to 0.4 rad and 0.4 % of its path error).
"""

import json
import sys

import cobot_design as cd

CONTROLLERS = (
    "hold-ratio",
    "velocity-ratio",
    "velocity-ratio-as-printed",
    "classical",
    "cartesian",
    "cartesian-dls",
)


def main() -> None:
    out = {}
    for path in ("circle", "ellipse"):
        for ctrl in CONTROLLERS:
            r = cd.simulate(path, ctrl, "leader", settings="ideal")
            out[f"{path}/{ctrl}"] = {
                "status": r.status,
                "metrics": {
                    k: v
                    for k, v in r.metrics.items()
                    if isinstance(v, (int, float, bool)) or v is None
                },
                "q_end": r.q[-1].tolist(),
                "w_s_end": r.w_s[-1].tolist(),
            }
    json.dump(out, sys.stdout, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
