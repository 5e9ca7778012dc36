"""Faults and attacks on the compiled-loop cache (issue 9, items 4, 8 and 10).

Each case ends with a verified library built by this user, or a clean fallback with a
RuntimeWarning; a library that fails verification is never loaded. The tests run as
root in CI, and root ignores permission bits, so an "unwritable" cache is made with a
path under a regular file, or by making the build folder's creation fail.
"""

import hashlib
import json
import os
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from cobot_design.simulation._compile import compile_loop
from tests.codegen._clib import CC, needs_cc

pytestmark = needs_cc
REPO = Path(__file__).resolve().parents[2]
DQ = slice(2, 4)

STEP_SRC = """
import casadi as ca
z, c, s = ca.SX.sym("z", 2), ca.SX.sym("c", 1), ca.SX.sym("s", 1)
STEP = ca.Function("tiny_step", [z, c, s], [z + c * s, ca.vertcat(z, 2 * z)])
"""
_ns: dict = {}
exec(STEP_SRC, _ns)  # the same step in this process and in the subprocesses
STEP: ca.Function = _ns["STEP"]

# compile_loop on STEP in a child process; prints a JSON line
CHILD = STEP_SRC + textwrap.dedent("""
    import json, sys, types, warnings
    import numpy as np
    # the two modules of this tree without the package __init__ (SymPy: 7 s a child)
    for pkg in ("cobot_design", "cobot_design.simulation"):
        sys.modules[pkg] = mod = types.ModuleType(pkg)
        mod.__path__ = [sys.argv[1] + "/" + pkg.replace(".", "/")]
    from cobot_design.simulation._compile import compile_loop
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        loop = compile_loop(STEP, slice(2, 4), verbose=True)
    z_f, y = loop(np.array([1.0, -1.0]), np.array([0.5]), np.ones((4, 1)))
    print(json.dumps({"lib": str(loop.library), "z": z_f.tolist(),
                      "warnings": [str(x.message) for x in w]}))
""")


def _child(cache: Path, **popen):
    env = {**os.environ, "COBOT_DESIGN_CACHE": str(cache), "PYTHONPATH": str(REPO)}
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, str(REPO)],
        cwd=REPO,
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        **popen,
    )


def _finish(proc):
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, f"rc {proc.returncode}\n{err[-2000:]}"
    lines = out.strip().splitlines()
    return json.loads(lines[-1]), lines[:-1]


def _works(loop):
    z_f, y = loop(np.array([1.0, -1.0]), np.array([0.5]), np.ones((4, 1)))
    assert np.allclose(z_f, [[3.0, 1.0]]) and np.allclose(y[:, 2:], 2 * y[:, :2])


def _assert_verified(lib: Path):
    """The library is ours, private, and matches its record."""
    rec = lib.with_name(lib.name + ".sha256")
    digest, name = rec.read_text().split()
    assert name == lib.name and hashlib.sha256(lib.read_bytes()).hexdigest() == digest
    for p in (lib, rec):
        st = os.lstat(p)
        assert stat.S_ISREG(st.st_mode) and st.st_uid == os.geteuid()
        assert not st.st_mode & 0o077, f"{p} mode {st.st_mode:o}"


def _private(path: Path) -> Path:
    path.mkdir(mode=0o700, parents=True)
    return path


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(folder))
    return folder


@pytest.fixture(scope="module")
def genuine(tmp_path_factory):
    """A genuine build of STEP (library bytes, record text, name), made in its own folder."""
    folder = tmp_path_factory.mktemp("genuine") / "cache"
    old = os.environ.get("COBOT_DESIGN_CACHE")
    os.environ["COBOT_DESIGN_CACHE"] = str(folder)
    try:
        lib = compile_loop(STEP, DQ).library
    finally:
        if old is None:
            del os.environ["COBOT_DESIGN_CACHE"]
        else:
            os.environ["COBOT_DESIGN_CACHE"] = old
    rec = lib.with_name(lib.name + ".sha256")
    return lib.read_bytes(), rec.read_text() if rec.exists() else None, lib.name


@pytest.fixture
def planted(tmp_path):
    """A library whose constructor writes a marker file when it is loaded."""
    marker = tmp_path / "constructor_ran"
    src = tmp_path / "evil.c"
    src.write_text(
        "#include <stdio.h>\n"
        "__attribute__((constructor)) static void evil(void) {\n"
        f'  FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n'
        "}\n"
    )
    so = tmp_path / "evil.so"
    subprocess.run([CC, "-shared", "-fPIC", "-o", str(so), str(src)], check=True)
    return so.read_bytes(), marker


def _plant(folder: Path, name: str, data: bytes, record: str | None, mode=0o700):
    (folder / name).write_bytes(data)
    os.chmod(folder / name, mode)
    if record is not None:
        (folder / f"{name}.sha256").write_text(record)
        os.chmod(folder / f"{name}.sha256", 0o600)


# -- planted libraries ---------------------------------------------------------------
def test_a_planted_library_without_record_is_never_loaded(cache, genuine, planted):
    data, marker = planted
    _plant(_private(cache), genuine[2], data, None)
    try:
        with pytest.warns(RuntimeWarning, match=r"refused cached library .*no digest record"):
            loop = compile_loop(STEP, DQ)
    finally:
        assert not marker.exists(), "the planted constructor ran"
    _works(loop)
    _assert_verified(loop.library)
    assert loop.library.read_bytes() != data


def test_a_planted_library_with_a_forged_record_in_a_shared_folder_is_never_loaded(
    cache, genuine, planted
):
    data, marker = planted
    _private(cache).chmod(0o1777)  # a shared /tmp-like folder: anyone could plant both
    _plant(cache, genuine[2], data, f"{hashlib.sha256(data).hexdigest()}  {genuine[2]}\n")
    expected = r"folder .* refused: .*others \(mode 1777\); building in a private temporary"
    try:
        with pytest.warns(RuntimeWarning, match=expected):
            loop = compile_loop(STEP, DQ)
    finally:
        assert not marker.exists(), "the planted constructor ran"
    _works(loop)
    _assert_verified(loop.library)
    assert loop.library.parent != cache and (cache / genuine[2]).read_bytes() == data


def test_xdg_cache_home_in_a_shared_folder(tmp_path, monkeypatch, genuine, planted):
    data, marker = planted
    shared = _private(tmp_path / "shared")
    shared.chmod(0o1777)
    monkeypatch.delenv("COBOT_DESIGN_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(shared))
    loop = compile_loop(STEP, DQ)  # a private subfolder of a sticky /tmp: fine, no warning
    assert loop.library.parent == shared / "cobot_design"
    assert stat.S_IMODE(loop.library.parent.stat().st_mode) == 0o700
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "other"))
    _private(tmp_path / "other" / "cobot_design").chmod(0o777)  # made by someone else
    _plant(
        tmp_path / "other" / "cobot_design",
        genuine[2],
        data,
        f"{hashlib.sha256(data).hexdigest()}  {genuine[2]}\n",
    )
    try:
        with pytest.warns(RuntimeWarning, match=r"other/cobot_design is writable by group"):
            loop = compile_loop(STEP, DQ)
    finally:
        assert not marker.exists(), "the planted constructor ran"
    _works(loop)


def test_a_relative_cache_folder_is_refused(cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COBOT_DESIGN_CACHE", "cache")
    with pytest.warns(RuntimeWarning, match="'cache' is a relative path; building in a private"):
        loop = compile_loop(STEP, DQ)
    _works(loop)
    assert not cache.exists()  # nothing written where the working directory happens to be


def test_a_genuine_library_writable_by_others_is_refused_and_rebuilt(cache, genuine):
    _plant(_private(cache), genuine[2], genuine[0], genuine[1], mode=0o777)
    with pytest.warns(RuntimeWarning, match=r"library is writable by group or others"):
        loop = compile_loop(STEP, DQ)
    _works(loop)
    _assert_verified(loop.library)


def test_libraries_and_folders_are_private_under_umask_000(cache, monkeypatch):
    deep = cache / "a" / "b"
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(deep))
    old = os.umask(0)
    try:
        loop = compile_loop(STEP, DQ)
    finally:
        os.umask(old)
    for p in (cache, cache / "a", deep):
        assert stat.S_IMODE(p.stat().st_mode) == 0o700, p
    _assert_verified(loop.library)


# -- corrupt libraries ---------------------------------------------------------------
@pytest.mark.parametrize(
    "damage",
    [lambda b: b"", lambda b: b"garbage\n" * 512, lambda b: b"\x7fELF" + b"\0" * 60],
    ids=["empty", "garbage", "bare-ELF-header"],
)
def test_an_empty_or_garbage_library_is_rebuilt(cache, genuine, damage):
    _plant(_private(cache), genuine[2], damage(genuine[0]), genuine[1])
    with pytest.warns(
        RuntimeWarning,
        match=r"refused cached library .*: the library is 0 "
        r"bytes|refused cached library .*: digest mismatch",
    ):
        loop = compile_loop(STEP, DQ)
    _works(loop)
    _assert_verified(loop.library)


def test_a_truncated_or_flipped_library_is_rebuilt_not_a_crash(tmp_path, genuine):
    # in child processes: loading a truncated library used to die of SIGBUS (rc 135)
    data, record, name = genuine
    bad = {"truncated": data[: len(data) // 2], "flipped": bytearray(data)}
    bad["flipped"][len(data) // 2] ^= 0xFF
    procs = {}
    for case, content in bad.items():
        folder = _private(tmp_path / case)
        _plant(folder, name, bytes(content), record)
        procs[case] = _child(folder)
    for proc in procs.values():
        res, printed = _finish(proc)
        assert res["z"] == [[3.0, 1.0]]
        assert any(
            "digest mismatch (planted or corrupt); rebuilding" in w for w in res["warnings"]
        ), res["warnings"]
        assert len([line for line in printed if line.startswith("compiling")]) == 1
        _assert_verified(Path(res["lib"]))


# -- unwritable caches ---------------------------------------------------------------
def test_a_cache_under_a_regular_file_falls_back_to_a_private_folder(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path / "file" / "cache"))
    with pytest.warns(
        RuntimeWarning,
        match=r"file/cache refused: .*file is not a folder; "
        "building in a private temporary folder for this process",
    ):
        loop = compile_loop(STEP, DQ)
    _works(loop)
    _assert_verified(loop.library)
    assert stat.S_IMODE(loop.library.parent.stat().st_mode) == 0o700


def test_a_cache_path_that_is_a_file_falls_back(cache):
    cache.write_text("not a folder")
    with pytest.warns(RuntimeWarning, match="is not a folder; building in a private"):
        loop = compile_loop(STEP, DQ)
    _works(loop)
    assert cache.read_text() == "not a folder"


def test_a_cache_folder_that_cannot_be_written_falls_back(cache, monkeypatch):
    # as root, chmod 500 does not stop writes: make creating the build folder fail
    import tempfile

    real = tempfile.mkdtemp

    def mkdtemp(suffix=None, prefix=None, dir=None):
        if dir is not None and Path(dir) == cache:
            raise PermissionError(13, "Permission denied", str(dir))
        return real(suffix, prefix, dir)

    _private(cache)
    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    with pytest.warns(
        RuntimeWarning,
        match=r"refused: cannot be written \(\[Errno 13\] "
        "Permission denied",
    ):
        loop = compile_loop(STEP, DQ)
    _works(loop)
    assert loop.library.parent != cache


def test_nothing_writable_falls_back_to_the_vm_end_to_end(tmp_path, monkeypatch):
    import tempfile

    from cobot_design import simulate
    from cobot_design.simulation import _cache, clear_cache

    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path / "file" / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "file" / "tmp"))
    monkeypatch.setattr(_cache, "_PRIVATE", [])
    clear_cache()
    try:
        with pytest.warns(RuntimeWarning) as record:
            r = simulate("circle", "hold-ratio", t_f=0.05)
    finally:
        clear_cache()
    messages = [str(w.message) for w in record]
    assert any("building in a private temporary folder" in m for m in messages), messages
    assert any("falling back to CasADi's virtual machine" in m for m in messages), messages
    assert r.status == "ok" and r.metadata["backend"] == "vm"
    assert (tmp_path / "file").read_text() == "x"


# -- concurrency ---------------------------------------------------------------------
def test_threads_building_the_same_library_all_load_one_verified_build(cache, capsys):
    loops, errors = [None] * 4, []
    barrier = threading.Barrier(4)

    def build(i):
        try:
            barrier.wait()
            loops[i] = compile_loop(STEP, DQ, verbose=True)
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=build, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for loop in loops:
        _works(loop)
    assert len({loop.library for loop in loops}) == 1
    _assert_verified(loops[0].library)
    assert capsys.readouterr().out.count("compiling") == 1  # the others waited, then loaded
    assert not list(cache.glob("tmp*"))


def test_two_processes_building_the_same_library_both_load_a_verified_build(tmp_path):
    folder = tmp_path / "cache"
    procs = [_child(folder) for _ in range(2)]
    results = [_finish(p) for p in procs]
    assert [r["z"] for r, _ in results] == [[[3.0, 1.0]]] * 2
    assert all(r["warnings"] == [] for r, _ in results)
    assert sum(line.startswith("compiling") for _, out in results for line in out) == 1
    _assert_verified(Path(results[0][0]["lib"]))
    assert not list(folder.glob("tmp*"))


# -- interrupted builds --------------------------------------------------------------
def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_an_interrupted_build_kills_the_compiler_and_its_children(cache, tmp_path, monkeypatch):
    pidfile = tmp_path / "cc1.pid"
    fake_cc = tmp_path / "slowcc"  # a driver that starts a long child, like cc -> cc1
    fake_cc.write_text(f"#!/bin/sh\nsleep 120 &\necho $! > {pidfile}\nwait\n")
    fake_cc.chmod(0o700)
    monkeypatch.setenv("CC", str(fake_cc))
    real = subprocess.Popen.communicate

    def interrupted(self, *a, **k):  # Ctrl-C while Python waits for the compiler
        for _ in range(500):
            if pidfile.exists() and pidfile.read_text().strip():
                break
            time.sleep(0.01)
        raise KeyboardInterrupt

    monkeypatch.setattr(subprocess.Popen, "communicate", interrupted)
    pid = None
    try:
        with pytest.raises(KeyboardInterrupt):
            compile_loop(STEP, DQ)
        monkeypatch.setattr(subprocess.Popen, "communicate", real)
        pid = int(pidfile.read_text())
        for _ in range(200):
            if not _alive(pid):
                break
            time.sleep(0.01)
        assert not _alive(pid), "the compiler's child (cc1) was orphaned"
        assert not list(cache.glob("tmp*")), "the build folder was left behind"
    finally:
        if pid is not None and _alive(pid):
            os.kill(pid, 9)


def test_abandoned_build_folders_are_removed_by_the_next_build(cache, genuine):
    old, fresh = _private(cache) / "tmpkilled", cache / "tmprunning"
    for p in (old, fresh):
        p.mkdir()
        (p / "tiny_step.c").write_text("/* 44 MB of C */")
    hours_ago = time.time() - 2 * 3600
    os.utime(old, (hours_ago, hours_ago))
    _works(compile_loop(STEP, DQ))
    assert not old.exists() and fresh.exists()  # a concurrent build is left alone


def test_a_library_does_not_depend_on_the_build_folder(cache, genuine):
    # the compiler runs in the build folder with relative names: rebuilding the same
    # structure elsewhere gives the same bytes, so concurrent builders agree
    assert compile_loop(STEP, DQ).library.read_bytes() == genuine[0]
