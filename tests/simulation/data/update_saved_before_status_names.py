"""Refresh the numbers of saved_before_status_names.{json,npz}, keeping its old names.

The pair was written by a version before the status/task split (status ``"completed"``,
metric ``"completed"``, metadata ``"completion_tol"``): ``tests/simulation/test_result.py``
and ``test_settings.py`` load it through the renaming and compare it with the same run
simulated now, to 1e-9 relative. After a deliberate numerical change of that run (say so
in the commit), run from the root of the tree
``python tests/simulation/data/update_saved_before_status_names.py``: it simulates the
run again (circle, velocity-ratio, leader, ideal sensing, 0.05 s, VM backend), puts its
arrays in place of the stored ones (same names, shapes and dtypes) and its floating
metrics in place of the stored ones of the same name, leaves every old name and all
other metadata as they were, and rewrites the pair with ``save_pair`` (a new run id and
checksum). It prints how far each array and metric moved.
"""

import json
from pathlib import Path

import numpy as np

from cobot_design._pairs import save_pair
from cobot_design.simulation import simulate

HERE = Path(__file__).parent
STEM = HERE / "saved_before_status_names"


def main() -> None:
    js, npz = STEM.with_suffix(".json"), STEM.with_suffix(".npz")
    meta = json.loads(js.read_text(encoding="utf-8"))
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    new = simulate("circle", "velocity-ratio", "leader", t_f=0.05, backend="vm", settings="ideal")
    for name, old in arrays.items():
        value = np.asarray(getattr(new, name, old))
        if value.shape != old.shape or value.dtype != old.dtype:
            raise SystemExit(
                f"{name}: {value.shape} {value.dtype}; stored {old.shape} {old.dtype}"
            )

        moved = float(np.max(np.abs(value.astype(float) - old.astype(float)), initial=0.0))
        print(f"{name:16s} moved by {moved:.3g}")
        arrays[name] = value
    for name, old in meta["metrics"].items():
        value = new.metrics.get(name)
        if isinstance(old, float) and isinstance(value, float):
            print(f"{name:26s} {old!r} -> {value!r}")
            meta["metrics"][name] = value
    for key in ("run_id", "arrays", "checksum"):
        meta.pop(key)
    save_pair(npz, js, meta, arrays)


if __name__ == "__main__":
    main()
