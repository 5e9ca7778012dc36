"""The model's Functions cached on disk: exact, verified, keyed, and SymPy-free to load."""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from cobot_design.codegen import _function_cache as fc
from cobot_design.codegen.model_functions import ModelFunctions, _derive_and_build
from tests.codegen._clib import needs_cc

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(folder))
    return folder


class Builds:
    """``build`` argument that derives and counts its calls."""

    def __init__(self, n):
        self.n, self.calls = n, 0

    def __call__(self) -> ModelFunctions:
        self.calls += 1
        return _derive_and_build(self.n)


def _load(n):
    """Through the cache, failing if anything is derived or any warning is raised."""

    def forbidden():
        raise AssertionError("derived although the cache holds the model")

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fc.cached_model_functions(n, forbidden)


def _max_rel_diff(a: ModelFunctions, b: ModelFunctions, rng) -> float:
    """Largest |a - b| / max(|b|, 1e-300) over every output at 20 random points."""
    assert a.param_names == b.param_names and set(a.functions) == set(b.functions)
    worst = 0.0
    for name, fa in a.functions.items():
        fb = b.functions[name]
        assert fa.name_in() == fb.name_in() and fa.name_out() == fb.name_out()
        for _ in range(20):
            args = [rng.uniform(-3, 3, fa.sparsity_in(i).shape) for i in range(fa.n_in())]
            outs_a = fa(*args) if fa.n_out() > 1 else [fa(*args)]
            outs_b = fb(*args) if fb.n_out() > 1 else [fb(*args)]
            for ya, yb in zip(outs_a, outs_b, strict=True):
                ya, yb = np.array(ya), np.array(yb)
                assert np.all(np.isfinite(yb))
                rel = np.abs(ya - yb) / np.maximum(np.abs(yb), 1e-300)
                worst = max(worst, float(rel.max(initial=0.0)))
    return worst


@pytest.mark.parametrize("n", [2, 3])
def test_cached_functions_equal_freshly_derived_ones(cache, n):
    build = Builds(n)
    first = fc.cached_model_functions(n, build)  # derives and stores
    assert build.calls == 1
    path = cache / fc.file_name(n)
    assert path.is_file() and path.with_name(path.name + ".sha256").is_file()
    assert not os.stat(path).st_mode & 0o077
    loaded = _load(n)  # from the file
    assert loaded is not first and loaded.n_links == n and loaded.n_gears == n - 1
    fresh = _derive_and_build(n)
    rng = np.random.default_rng(n)
    assert _max_rel_diff(loaded, fresh, rng) <= 1e-15
    # the same graph: the compiled loop's key (SHA-256 of generated C) is unchanged
    for name, f in fresh.functions.items():
        assert _c_source(f) == _c_source(loaded.functions[name]), name


def _c_source(f: ca.Function) -> str:
    gen = ca.CodeGenerator("a")
    gen.add(f)
    return gen.dump()


def _planted(n) -> bytes:
    """A well-formed file of the N-link model whose mass matrix is wrong (times 2)."""
    mf = _derive_and_build(n)
    f = mf.functions["mass_matrix"]
    q, p = ca.SX.sym("q", n), ca.SX.sym("p", f.numel_in(1))
    bad = ca.Function("mass_matrix", [q, p], [2 * f(q, p)], ["q", "p"], ["M"])
    return fc._encode(
        ModelFunctions(n, n - 1, mf.param_names, {**mf.functions, "mass_matrix": bad})
    )


def _assert_rebuilt_not_loaded(path, n, match):
    build = Builds(n)
    with pytest.warns(RuntimeWarning, match=match):
        got = fc.cached_model_functions(n, build)
    assert build.calls == 1
    q, p = [0.3, -1.1, 0.7][:n], np.linspace(0.1, 1.0, len(got.param_names))
    good = np.array(_derive_and_build(n).functions["mass_matrix"](q, p))
    assert np.array_equal(np.array(got.functions["mass_matrix"](q, p)), good)
    # the file is replaced by a verified genuine one: the next call loads it silently
    assert np.array_equal(np.array(_load(n).functions["mass_matrix"](q, p)), good)


def _write(path: Path, data: bytes, mode=0o600):
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    path.write_bytes(data)
    os.chmod(path, mode)


def _record(path: Path, data: bytes, mode=0o600):
    _write(
        path.with_name(path.name + ".sha256"),
        f"{hashlib.sha256(data).hexdigest()}  {path.name}\n".encode(),
        mode,
    )


def test_a_planted_file_without_a_record_is_refused(cache):
    path = cache / fc.file_name(2)
    _write(path, _planted(2))
    _assert_rebuilt_not_loaded(path, 2, "no digest record")


def test_a_corrupted_file_is_refused(cache):
    fc.cached_model_functions(2, Builds(2))
    path = cache / fc.file_name(2)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    _assert_rebuilt_not_loaded(path, 2, "digest mismatch")


def test_a_planted_file_with_a_replaced_record_that_others_can_write_is_refused(cache):
    path = cache / fc.file_name(2)
    data = _planted(2)
    _write(path, data, mode=0o666)
    _record(path, data)
    _assert_rebuilt_not_loaded(path, 2, "writable by group or others")


@pytest.mark.parametrize("data", [b"\x00garbage", b'{"format": 1}', b"[1, 2]"])
def test_a_verified_file_that_does_not_decode_is_rebuilt(cache, data):
    path = cache / fc.file_name(2)
    _write(path, data)
    _record(path, data)
    _assert_rebuilt_not_loaded(path, 2, "does not decode")


def test_a_file_of_another_n_is_rebuilt(cache):
    path = cache / fc.file_name(2)
    data = _planted(3)
    _write(path, data)
    _record(path, data)
    _assert_rebuilt_not_loaded(path, 2, "not a model-function file of this N")


def test_an_unusable_cache_folder_just_derives(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("not a folder")
    for folder in ("relative/cache", str(tmp_path / "file" / "cache")):
        monkeypatch.setenv("COBOT_DESIGN_CACHE", folder)
        build = Builds(2)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            mf = fc.cached_model_functions(2, build)
        assert build.calls == 1 and "constrained_dynamics" in mf.functions


def test_a_read_only_cache_folder_just_derives(cache):
    cache.mkdir(mode=0o500)
    if os.access(cache, os.W_OK):  # root ignores the mode
        pytest.skip("this user can write a read-only folder")
    build = Builds(2)
    assert "mass_matrix" in fc.cached_model_functions(2, build).functions
    assert build.calls == 1 and not any(cache.iterdir())


def test_the_key_follows_n_and_every_keyed_source(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    for rel in fc.KEY_SOURCES:
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fc._PKG / rel, pkg / rel)
    base = fc.cache_key(2)
    assert fc.cache_key(3) != base
    monkeypatch.setattr(fc, "_PKG", pkg)
    assert fc.cache_key(2) == base  # the bytes count, not where they are
    keys = {base}
    for rel in fc.KEY_SOURCES:
        original = (pkg / rel).read_bytes()
        (pkg / rel).write_bytes(original + b"\n# an edit\n")
        key = fc.cache_key(2)
        assert key not in keys, f"an edit of {rel} keeps the key"
        keys.add(key)
        assert fc.file_name(2) == f"model_functions_N2_{key[:16]}.casadi"
        (pkg / rel).write_bytes(original)
    assert fc.cache_key(2) == base
    monkeypatch.setattr(ca, "__version__", "0.0.0")
    assert fc.cache_key(2) != base


SIM = textwrap.dedent("""
    import json, sys, warnings
    warnings.simplefilter("error")
    import cobot_design as cd
    r = cd.simulate("circle", "velocity-ratio", "leader", t_f=1.0)
    print(json.dumps({"q": r.q.tolist(), "w_s": r.w_s.tolist(), "status": r.status,
                      "metrics": {k: v for k, v in r.metrics.items()
                                  if isinstance(v, (int, float, str))},
                      "sympy": "sympy" in sys.modules,
                      "derived": "cobot_design.symbolic.derive" in sys.modules}))
""")


def _simulate_in_a_fresh_process(cache: Path) -> dict:
    env = {**os.environ, "COBOT_DESIGN_CACHE": str(cache), "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", SIM], cwd=REPO, env=env, text=True, capture_output=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@needs_cc
def test_a_warm_simulation_imports_no_sympy_and_derives_nothing(cache):
    first = _simulate_in_a_fresh_process(cache)  # derives, compiles, fills the cache
    assert first["derived"] and first["status"] == "ok"
    files = sorted(p.name for p in cache.iterdir())
    assert any(f.startswith("model_functions_N2_") for f in files)
    assert any(f.endswith(".so") for f in files)
    second = _simulate_in_a_fresh_process(cache)
    assert second["sympy"] is False and second["derived"] is False
    assert sorted(p.name for p in cache.iterdir()) == files  # the same loop, found
    assert {k: second[k] for k in ("q", "w_s", "status", "metrics")} == {
        k: first[k] for k in ("q", "w_s", "status", "metrics")
    }
