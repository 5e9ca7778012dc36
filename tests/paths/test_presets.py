"""The paper's presets: durations known without graphs, builders safe in threads."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from cobot_design.paths.presets import PAPER_DURATIONS, PAPER_EXPERIMENTS, get_experiment
from cobot_design.tuning.scenarios import PATH_INDEXED_SLACK, Scenario


def test_durations_table_matches_the_builders():
    assert set(PAPER_DURATIONS) == set(PAPER_EXPERIMENTS)
    for name, t_f in PAPER_DURATIONS.items():
        assert get_experiment(name).t_f == t_f
        s = Scenario("s", name, human="pusher", reference="path")
        assert s.duration == t_f * PATH_INDEXED_SLACK


def test_preset_builders_in_four_threads_do_not_crash():
    # Before the builders held CASADI_LOCK this killed the interpreter (SIGSEGV in
    # ca.jacobian, or a corrupted Function) in 3 of 3 tries; in a subprocess so a crash
    # fails this test instead of the whole suite.
    code = textwrap.dedent(
        """
        import threading
        from cobot_design.paths.presets import get_experiment
        from cobot_design.tuning.scenarios import Scenario

        errors = []

        def work(name):
            try:
                for _ in range(300):
                    get_experiment(name)
                    Scenario("s", name, human="pusher", reference="path").run_settings()
            except BaseException as exc:  # a corrupted graph raises instead of crashing
                errors.append(repr(exc))

        ts = [threading.Thread(target=work, args=(n,)) for n in ("circle", "ellipse") * 2]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        print("errors", errors)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, (out.returncode, out.stderr[-2000:])
    assert "errors []" in out.stdout, out.stdout + out.stderr[-2000:]


def test_presets_share_their_functions_so_no_thread_frees_them():
    # the crash above came back on a loaded machine (2 of 30 runs) while the lock was
    # held: a thread dropping its experiment freed graph nodes another was building on.
    # The Functions are built once and kept; each call still gets its own experiment.
    from cobot_design.paths.presets import get_experiment

    for name in ("circle", "ellipse"):
        a, b = get_experiment(name), get_experiment(name)
        assert a is not b and a.functions is not b.functions
        assert all(a.functions[k] is b.functions[k] for k in ("P", "dP", "ddP"))


def test_closedness_is_the_presets_attribute_and_keys_are_the_curves():
    from dataclasses import replace

    import numpy as np

    from cobot_design.paths import from_experiment

    for name, closed in (("circle", True), ("ellipse", False)):
        e = get_experiment(name)
        assert e.closed is closed and from_experiment(e).closed is closed
        # one derivative helper: the keys of every Curve, the same numbers either way
        assert set(e.functions) == set(from_experiment(e).functions) == {"P", "dP", "ddP"}
        t = np.linspace(0.0, e.t_f, 5)
        c = from_experiment(e)
        for got, want in ((e.X_d(t), c.P(t)), (e.dX_d(t), c.dP(t)), (e.ddX_d(t), c.ddP(t))):
            assert np.array_equal(got, want)
    # decided by the attribute, not by the name: the circle declared open is open
    assert not from_experiment(replace(get_experiment("circle"), closed=False)).closed
