import numpy as np
import pytest

from cobot_design.control import PAPER_GAINS_VELOCITY_RATIO as PAPER
from cobot_design.tuning import (
    DaskEngine,
    Requirements,
    Scenario,
    ScenarioSet,
    ThreadEngine,
    TuningProblem,
    gain_variables,
    get_engine,
    tune,
)
from cobot_design.tuning import engines as engines_module


def _square(x):
    return x * x


def test_thread_engine_keeps_order():
    with ThreadEngine(3) as eng:
        assert eng.map(_square, range(10)) == [x * x for x in range(10)]
    assert get_engine(None).workers >= 1
    assert get_engine("threads:2").workers == 2
    eng = ThreadEngine(1)
    assert get_engine(eng) is eng


@pytest.mark.parametrize("spec", ["threads:x", "gpu", "local:", "tcp://host", "udp://h:1"])
def test_bad_specs(spec):
    with pytest.raises(ValueError, match="must be"):
        get_engine(spec)


def test_unreachable_scheduler_names_the_address(monkeypatch):
    monkeypatch.setattr(engines_module, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(ValueError, match=r"'tcp://127\.0\.0\.1:9' cannot be reached"):
        DaskEngine("tcp://127.0.0.1:9")


def test_dask_local_cluster_gives_the_same_costs_and_gains_as_threads():
    names = ("K11", "K12", "K21", "K22")
    bounds = [(1e-3, 20.0)] * 2 + [(1e-4, 2.0)] * 2
    train = ScenarioSet.grid(
        Scenario("t", "circle", human="noisy-leader", t_f=1.0),
        seed=[0, 1],
        resolution=[16384, 2000],
    )
    p = TuningProblem(
        "velocity-ratio",
        gain_variables(names, PAPER["circle"], bounds),
        train,
        requirements=Requirements(w_uncovered=0.0, w_incomplete=0.0),
    )
    X = np.array([PAPER["circle"], PAPER["ellipse"], [0.3, 0.3, 0.02, 0.02]])
    opts = {"popsize": 4}
    threads = p.evaluate(X, engine=ThreadEngine(2))
    t_res = tune(p, "cma", budget=4 * 9, seed=3, engine=ThreadEngine(2), options=opts)
    with DaskEngine("local:2") as eng:
        dask = p.evaluate(X, engine=eng)
        d_res = tune(p, "cma", budget=4 * 9, seed=3, engine=eng, options=opts)
        n_workers = len(eng.client.scheduler_info()["workers"])
    assert n_workers == 2
    assert np.array_equal(threads.costs, dask.costs)  # bit for bit
    assert threads.metrics == dask.metrics
    assert np.array_equal(t_res.x, d_res.x) and t_res.fun == d_res.fun
    assert [h["best_fun"] for h in t_res.history] == [h["best_fun"] for h in d_res.history]


def test_an_interrupted_thread_map_cancels_queued_runs_and_stops_running_ones():
    import signal
    import threading

    from cobot_design._threads import STOP_RUNS

    started = []

    def run(i):
        started.append(i)
        if i == 0:  # the first run interrupts the caller, as Ctrl-C would
            threading.Timer(0.05, signal.raise_signal, (signal.SIGINT,)).start()
        # a long run: ends only when the engine asks its runs to stop
        assert STOP_RUNS.wait(timeout=60), "the interrupted engine did not stop its runs"
        return i

    with pytest.raises(KeyboardInterrupt):
        ThreadEngine(2).map(run, list(range(20)))
    assert len(started) == 2  # the queued runs never started (the old map ran all 20)
    assert not STOP_RUNS.is_set()  # cleared for the next map
