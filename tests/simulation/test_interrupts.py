"""Long runs go in blocks: interruptible between them, and the same to the bit."""

from __future__ import annotations

import numpy as np
import pytest

import cobot_design.simulation._loop_driver as driver
from cobot_design._threads import STOP_RUNS, RunCancelled
from cobot_design.simulation import simulate


def _run():
    return simulate("circle", "velocity-ratio", "pusher", t_f=3.0, reference="path")


def test_a_run_in_blocks_equals_the_one_call_run(monkeypatch):
    one = _run()
    monkeypatch.setattr(driver, "ONE_CALL_SAMPLES", 500)
    monkeypatch.setattr(driver, "STREAM_BLOCK", 1000)  # 3000 samples: three blocks
    blocks = _run()
    assert one.status == blocks.status == "ok"
    assert one.metrics == blocks.metrics
    np.testing.assert_array_equal(one.q, blocks.q)
    np.testing.assert_array_equal(one.w_s, blocks.w_s)


def test_a_long_run_stops_when_its_engine_is_interrupted(monkeypatch):
    monkeypatch.setattr(driver, "ONE_CALL_SAMPLES", 500)
    monkeypatch.setattr(driver, "STREAM_BLOCK", 1000)
    STOP_RUNS.set()
    try:
        with pytest.raises(RunCancelled, match=r"run stopped at sample 0 of 300\d: interrupted"):
            _run()
    finally:
        STOP_RUNS.clear()
    assert _run().status == "ok"  # cleared: runs go on


def test_no_stretch_of_a_run_goes_unchecked_beyond_one_block():
    """A run of 20 000 samples (under the old one-call limit of 2^18) went in one call
    that never looked at STOP_RUNS; it now stops at its first block whatever t_f."""
    assert driver.ONE_CALL_SAMPLES <= driver.STREAM_BLOCK <= 1 << 14
    STOP_RUNS.set()
    try:
        with pytest.raises(RunCancelled, match=r"run stopped at sample 0 of 2000\d: interrupted"):
            simulate("circle", "velocity-ratio", "pusher", t_f=20.0, reference="path")
    finally:
        STOP_RUNS.clear()
