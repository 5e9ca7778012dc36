"""Bounds on a run's samples and memory: refused up front, naming the option and estimate."""

import gc
import math
import tracemalloc

import pytest

from cobot_design.simulation import budget, prepare, simulate, simulate_batch
from cobot_design.simulation.budget import (
    DEFAULT_MAX_MEMORY,
    MAX_MEMORY_ENV,
    MAX_SAMPLES,
    check_run,
    format_bytes,
    max_memory,
    run_memory,
)
from cobot_design.simulation.sensors import Sensors


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", DEFAULT_MAX_MEMORY),
        ("1000000", 1e6),
        ("512MiB", 512 * 2**20),
        ("16GiB", 16 * 2**30),
        ("2G", 2 * 2**30),
        ("8GB", 8e9),
        ("1.5e9", 1.5e9),
        ("unlimited", math.inf),
    ],
)
def test_limit_from_the_environment(monkeypatch, text, expected):
    monkeypatch.setenv(MAX_MEMORY_ENV, text)
    assert max_memory() == expected


@pytest.mark.parametrize("text", ["abc", "-1G", "0", "4 parsecs", "nan", "1e999"])
def test_bad_limit_names_the_variable(monkeypatch, text):
    monkeypatch.setenv(MAX_MEMORY_ENV, text)
    with pytest.raises(ValueError, match=f"{MAX_MEMORY_ENV} must be a positive size.*{text!r}"):
        max_memory()


def _values(est: int, rows: int) -> float:
    """The estimate in 8-byte values per (padded) sample."""
    return est / (8 * rows)


def test_estimate_counts_values_per_sample():
    # 1000 samples (one chunk), 26 stored values, 11 inputs, time-indexed, one noisy run:
    # inputs 11 and the shared time and progress 2, + max(32 reference temporaries,
    # in flight 11 + 2 + 6 + kept 26 + 0.25 of limit flags) = 58.25
    assert _values(run_memory(1000, 26, 11, time_indexed=True), 1000) == pytest.approx(58.25)
    # padded to whole chunks
    assert _values(run_memory(1001, 26, 11, time_indexed=True), 2000) == pytest.approx(58.25)
    # without noise the run needs little more than the reference's temporaries
    est = run_memory(1000, 26, 11, time_indexed=True, noise=False)
    assert _values(est, 1000) == pytest.approx(13 + 32.25)
    est = run_memory(1000, 3, 11, time_indexed=True, noise=False)
    assert _values(est, 1000) == pytest.approx(13 + 32)
    # a batch keeps every log; only `workers` runs are in flight
    est = run_memory(1000, 26, 11, time_indexed=True, n_runs=10, workers=2)
    assert _values(est, 1000) == pytest.approx(13 + 2 * 19 + 10 * 26.25)
    # log_every > 1: a buffer per worker (decimated by the compiled loop), 1/k of the
    # logs, flags, reference and time per run
    est = run_memory(1000, 26, 11, time_indexed=True, n_runs=10, workers=2, log_every=10)
    assert _values(est, 1000) == pytest.approx(11.2 + 2 * (19 + 2.6) + 10 * (26.25 + 8) / 10)
    # the virtual machine holds every logged signal of every sample in flight
    est = run_memory(
        1000,
        26,
        11,
        time_indexed=True,
        n_runs=10,
        workers=2,
        log_every=10,
        decimating=False,
        n_logged=30,
    )
    assert _values(est, 1000) == pytest.approx(11.2 + 2 * (19 + 30) + 34.25)
    assert format_bytes(36.5 * 2**30) == "36.5 GiB" and format_bytes(1536) == "1.5 KiB"


def test_estimate_bounds_the_measured_peak():
    """tracemalloc sees numpy's buffers: the estimate is above the peak, and close to it."""
    kw = dict(t_f=20.0, T_s=1.1e-3, sensors=Sensors.encoder(16384, 30))  # unshared T_s
    # build the loop and make the first-call imports (scipy.linalg for the filter: ~10 MB
    # of module objects that tracemalloc would count as the run's) before measuring
    simulate("circle", "velocity-ratio", "noisy-leader", **{**kw, "t_f": 0.5})
    gc.collect()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        r = simulate("circle", "velocity-ratio", "noisy-leader", **kw)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    prep = prepare("circle", "velocity-ratio", **kw)
    est = run_memory(prep.n_samples, prep.log_width, prep.sim.seq.size, time_indexed=True)
    assert r.t.size == prep.n_samples
    assert peak <= est <= 1.25 * peak, (peak, est)


def test_too_many_samples_refused_before_any_allocation():
    tracemalloc.start()
    try:
        with pytest.raises(
            ValueError,
            match=r"t_f = 1e\+07 s at T_s = 0.001 s is 10000000001 "
            r"samples, more than the 100000000 ",
        ):
            prepare("circle", "hold-ratio", t_f=1e7)
        with pytest.raises(ValueError, match=r"T_s = 1e-09 s is 200000001 samples"):
            simulate("circle", t_f=0.2, T_s=1e-9)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6
    assert MAX_SAMPLES == 100_000_000


def test_memory_limit_names_options_and_estimate(monkeypatch):
    with pytest.raises(
        ValueError,
        match=r"t_f = 20000 s at T_s = 0.001 s \(20000001 samples\) "
        r"needs about \d.\d\d GiB of memory.*limit of 4 GiB.*"
        "COBOT_DESIGN_MAX_MEMORY",
    ):
        simulate("circle", t_f=2e4)
    monkeypatch.setenv(MAX_MEMORY_ENV, "1MiB")
    with pytest.raises(
        ValueError,
        match=r"\(5001 samples\) needs about 2.12 MiB.*14 stored values.*limit of 1 MiB",
    ):
        simulate("circle", t_f=5.0, settings="ideal")  # q_meas, dq_meas are q, dq


def test_batch_and_decimation_are_counted(monkeypatch):
    prep = prepare("circle", "hold-ratio", t_f=2.0)
    one = run_memory(prep.n_samples, prep.log_width, prep.sim.seq.size, time_indexed=True)
    many = run_memory(
        prep.n_samples, prep.log_width, prep.sim.seq.size, time_indexed=True, n_runs=40, workers=2
    )
    thin = run_memory(
        prep.n_samples,
        prep.log_width,
        prep.sim.seq.size,
        time_indexed=True,
        n_runs=40,
        workers=2,
        log_every=20,
    )
    assert one < thin < many
    monkeypatch.setenv(MAX_MEMORY_ENV, str((one + thin) // 2))
    assert len(simulate_batch("circle", "hold-ratio", n_runs=1, t_f=2.0)) == 1
    with pytest.raises(
        ValueError,
        match=r"x 40 runs \(log_every = 1\).*use fewer runs "
        "or log_every > 1",
    ):
        simulate_batch("circle", "hold-ratio", n_runs=40, workers=2, t_f=2.0)
    monkeypatch.setenv(MAX_MEMORY_ENV, str((thin + many) // 2))
    runs = simulate_batch("circle", "hold-ratio", n_runs=40, workers=2, t_f=2.0, log_every=20)
    assert len(runs) == 40 and runs[0].t.size == -(-prep.n_samples // 20)


def test_check_run_returns_the_estimate():
    need = check_run(1000, 26, 11, t_f=1.0, T_s=1e-3, time_indexed=False)
    assert need == run_memory(1000, 26, 11, time_indexed=False)
    assert budget.__all__  # documented public names
