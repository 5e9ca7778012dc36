"""The first-order filter's zoh kept on disk: expm's bits, verified, and scipy-free warm."""

import json
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from cobot_design import _cache
from cobot_design.simulation import _zoh_cache as zc

REPO = Path(__file__).resolve().parents[2]
W, T_S = 2 * np.pi * 30.0, 1e-3


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(folder))
    monkeypatch.setattr(zc, "_MEMO", {})
    return folder


def _expm_bits(w, T_s):
    ms = expm(T_s * np.array([[-w, 1.0], [0.0, 0.0]]))
    return float(ms[0, 0]), float(ms[0, 1])


def _stored(cache):
    return cache / zc.file_name(W, T_S)


@pytest.mark.parametrize(("w", "T_s"), [(W, T_S), (2 * np.pi * 7.77, 1 / 3), (0.5, 2e-4)])
def test_the_stored_and_reread_values_are_expms_bits(cache, w, T_s):
    first = zc.first_order_zoh(w, T_s)  # computed and stored
    assert first == _expm_bits(w, T_s)
    zc._MEMO.clear()
    again = zc.first_order_zoh(w, T_s)  # read back from the file
    assert again == first and [x.hex() for x in again] == [x.hex() for x in first]
    assert (cache / zc.file_name(w, T_s)).is_file()


def test_a_read_value_comes_from_the_file_not_from_scipy(cache, monkeypatch):
    want = zc.first_order_zoh(W, T_S)
    zc._MEMO.clear()

    def no_scipy(w, T_s):
        raise AssertionError("recomputed although the file is there")

    monkeypatch.setattr(zc, "zoh_by_expm", no_scipy)
    assert zc.first_order_zoh(W, T_S) == want


def test_a_corrupted_file_is_refused_and_computed_again(cache):
    want = zc.first_order_zoh(W, T_S)
    zc._MEMO.clear()
    path = _stored(cache)
    doc = json.loads(path.read_text())
    doc["A_d"] = (0.5).hex()
    path.write_text(json.dumps(doc))  # the digest record no longer matches
    with pytest.warns(RuntimeWarning, match="digest mismatch"):
        assert zc.first_order_zoh(W, T_S) == want
    zc._MEMO.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # replaced by a good file: no warning now
        assert zc.first_order_zoh(W, T_S) == want


def test_a_verified_file_of_another_filter_is_computed_again(cache):
    want = zc.first_order_zoh(W, T_S)
    zc._MEMO.clear()
    path = _stored(cache)
    other = zc._encode(W * 2, T_S, (0.25, 0.5))
    path.unlink()
    _cache.store_file(cache, path, other)  # verified, but not the file of (W, T_S)
    with pytest.warns(RuntimeWarning, match="does not decode"):
        assert zc.first_order_zoh(W, T_S) == want


def test_an_unusable_cache_folder_just_computes(tmp_path, monkeypatch):
    monkeypatch.setattr(zc, "_MEMO", {})
    monkeypatch.setenv("COBOT_DESIGN_CACHE", "relative/cache")
    assert zc.first_order_zoh(W, T_S) == _expm_bits(W, T_S)


def test_the_key_follows_the_filter_and_the_period():
    names = {zc.file_name(w, t) for w in (W, W * (1 + 1e-16) + 1e-12) for t in (T_S, 2e-3)}
    assert len(names) == 4


def test_a_warm_process_discretises_the_filter_without_scipy(cache):
    code = textwrap.dedent(
        """
        import json, sys
        from cobot_design.simulation.sensors import Sensors
        Ad, Bd, Cd = Sensors.encoder(16384, 30.0).discrete_filter(1e-3)
        print(json.dumps({"scipy": "scipy.linalg" in sys.modules,
                          "bits": [Ad[0, 0].hex(), Bd[0, 0].hex()]}))
        """
    )
    env = {**os.environ, "COBOT_DESIGN_CACHE": str(cache), "PYTHONPATH": str(REPO)}

    def run():
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, cwd=REPO, check=True, capture_output=True
        )
        return json.loads(out.stdout.decode().strip().splitlines()[-1])

    cold, warm = run(), run()
    assert cold["scipy"] is True and warm["scipy"] is False
    assert warm["bits"] == cold["bits"] == [x.hex() for x in _expm_bits(W, T_S)]
