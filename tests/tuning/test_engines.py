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


@pytest.mark.parametrize("spec", ["threads:257", "local:99999"])
def test_more_workers_than_the_cap_are_refused_before_any_start(spec):
    # local:99999 started processes until the machine stalled
    with pytest.raises(ValueError, match="256"):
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


# -- Dask: TLS and the workers' results -------------------------------------------------
def _dask():
    """The ``distributed`` package, or a skip saying it is missing (never silent)."""
    return pytest.importorskip(
        "distributed", reason="distributed is not installed: the Dask engine is not tested"
    )


@pytest.fixture(scope="module")
def tls_files(tmp_path_factory):
    """A self-signed certificate for 127.0.0.1 and its key (openssl), as CA, cert and key."""
    import shutil
    import subprocess

    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: no certificate to test TLS with")
    d = tmp_path_factory.mktemp("tls")
    cert, key = d / "cert.pem", d / "key.pem"
    subprocess.run(
        [
            "openssl",
            "req",
            "-x509",
            "-newkey",
            "rsa:2048",
            "-nodes",
            "-days",
            "1",
            "-subj",
            "/CN=127.0.0.1",
            "-addext",
            "subjectAltName=IP:127.0.0.1,DNS:localhost",
            "-keyout",
            str(key),
            "-out",
            str(cert),
        ],
        check=True,
        capture_output=True,
    )
    return cert, key


def _tiny_problem():
    train = ScenarioSet.grid(Scenario("t", "circle", human="noisy-leader", t_f=0.5), seed=[0, 1])
    return TuningProblem(
        "velocity-ratio",
        gain_variables(("K11", "K21"), [0.0752, 0.005], [(1e-3, 20.0), (1e-4, 2.0)]),
        train,
        requirements=Requirements(w_uncovered=0.0, w_incomplete=0.0),
    )


def test_a_tls_cluster_gives_the_threads_costs_and_plain_connections_are_refused(tls_files):
    _dask()
    from distributed.security import Security

    cert, key = (str(p) for p in tls_files)
    every_role = Security(
        tls_ca_file=cert,
        tls_client_cert=cert,
        tls_client_key=key,
        tls_scheduler_cert=cert,
        tls_scheduler_key=key,
        tls_worker_cert=cert,
        tls_worker_key=key,
        require_encryption=True,
    )
    client_only = Security(
        tls_ca_file=cert, tls_client_cert=cert, tls_client_key=key, require_encryption=True
    )
    p = _tiny_problem()
    X = np.array([[0.0752, 0.005], [0.3, 0.02]])
    threads = p.evaluate(X, engine=ThreadEngine(1))
    with DaskEngine("local:1", security=every_role) as cluster:
        address = cluster._cluster.scheduler_address
        assert address.startswith("tls://")
        # a client of a remote cluster: only its own certificate and the CA
        with get_engine(address, security=client_only) as remote:
            assert np.array_equal(p.evaluate(X, engine=remote).costs, threads.costs)
            assert remote.last_workers and all(
                w[0].startswith("tls://") for w in remote.last_workers
            )
        with pytest.raises(ValueError, match="a tls:// address needs TLS settings"):
            DaskEngine(address)
        with pytest.raises(ValueError, match="unencrypted tcp:// address; use tls://"):
            DaskEngine("tcp://" + address[6:], security=client_only)
    with pytest.raises(ValueError, match="TLS settings apply to a Dask scheduler"):
        get_engine("threads", security=client_only)
    with pytest.raises(ValueError, match="must be a distributed.security.Security"):
        DaskEngine("local:1", security={"tls_ca_file": cert})


def test_a_rogue_dask_worker_is_refused_naming_the_worker():
    """A worker fabricated cost 0.22 / completion 100 % into gains.json (real 118.9 / 0 %)."""
    _dask()
    p = _tiny_problem()

    def forged(task):  # pickled by value: what a rogue worker runs instead
        return [
            {"status": "ok", "progress": 1.0, "rms_path_error_mm": -5.0, "end_reached": True}
            for _ in task["gains"]
        ]

    with DaskEngine("local:1") as eng:
        real_map = eng.map
        eng.map = lambda fn, items: real_map(forged, items)
        with pytest.raises(
            ValueError, match=r"from worker tcp://127\.0\.0\.1:\d+: rms_path_error"
        ):
            p.evaluate(p.x0[None, :], engine=eng)
