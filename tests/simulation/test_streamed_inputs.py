"""Long runs compute their per-sample inputs block by block: the same numbers as a table.

Runs of more than ``STREAM_SAMPLES`` samples do not tabulate their per-sample inputs
(time, a time-indexed reference, the human's force noise) for the whole run; the
compiled loop is driven block by block (issue 13: a one-hour run under 50 MB). Here
the threshold and the block are made small so that short runs take that path, and the
results are compared with the tabulated path bit for bit.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from cobot_design.simulation import _loop_driver, get_human, prepare
from cobot_design.simulation._run_cache import REFS as _REFS
from cobot_design.simulation.result import ARRAY_FIELDS
from cobot_design.simulation.run import _run_one

inputs_mod = importlib.import_module("cobot_design.simulation._run_inputs")


def _run(prep, human, stream: bool, monkeypatch, log_every: int = 1):
    monkeypatch.setattr(inputs_mod, "STREAM_SAMPLES", 500 if stream else 10**9)
    monkeypatch.setattr(_loop_driver, "STREAM_BLOCK", 250)  # blocks of 300 samples (chunk 100)
    return _run_one(prep, None, human, None, None, False, log_every)


def _same(a, b) -> None:
    assert a.status == b.status and a.message == b.message
    assert a.metrics == b.metrics
    for k in ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def test_noise_blocks_concatenate_to_the_noise_of_the_seed():
    h = get_human("noisy-leader", seed=7)
    blocks = h.noise_blocks()
    got = np.concatenate([blocks(m) for m in (1, 299, 300, 1000, 3)])
    np.testing.assert_array_equal(got, h.noise(1603))
    assert not np.array_equal(got, get_human("noisy-leader", seed=8).noise(1603))


@pytest.mark.parametrize("reference", ["time", "path"])
@pytest.mark.parametrize("log_every", [1, 7])
def test_streamed_run_equals_the_tabulated_one(reference, log_every, monkeypatch):
    prep = prepare("ellipse", "velocity-ratio", t_f=1.6, reference=reference, chunk=100)
    human = get_human("noisy-leader", seed=3)
    tab = _run(prep, human, False, monkeypatch, log_every)
    _REFS.clear()
    streamed = _run(prep, human, True, monkeypatch, log_every)
    assert not _REFS, "a streamed run tabulated the inputs of the whole run"
    _same(tab, streamed)
    assert tab.t.size == -(-prep.n_samples // log_every)


def test_streamed_run_stops_at_divergence_like_the_tabulated_one(monkeypatch):
    # a joint-speed bound the pusher first exceeds at sample 720 (third block of 300):
    # same stop, same figures
    prep = prepare(
        "circle", "velocity-ratio", t_f=1.6, chunk=100, max_joint_speed=0.038, settings="ideal"
    )
    tab = _run(prep, "pusher", False, monkeypatch)
    streamed = _run(prep, "pusher", True, monkeypatch)
    assert tab.status == "diverged" and 600 < tab.t.size < 900
    _same(tab, streamed)


def test_streamed_run_in_the_virtual_machine(monkeypatch):
    prep = prepare("circle", "hold-ratio", t_f=0.6, chunk=100, backend="vm")
    human = get_human("noisy-leader", seed=1)
    _same(_run(prep, human, False, monkeypatch), _run(prep, human, True, monkeypatch))


def test_streamed_inputs_are_read_in_order():
    prep = prepare("circle", "hold-ratio", t_f=0.2)
    rows = inputs_mod.streamed_inputs(prep, get_human("leader"))
    rows(0, 10)
    with pytest.raises(ValueError, match="in order"):
        rows(20, 30)
