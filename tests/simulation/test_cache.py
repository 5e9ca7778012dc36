"""The cache policy of simulation._cache: which folders and files are trusted."""

import hashlib
import os
import stat
import time
from pathlib import Path

import pytest

from cobot_design.simulation import _cache
from cobot_design.simulation._cache import CacheRefused, open_cache_dir, publish, verify

ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
as_root = pytest.mark.skipif(not ROOT, reason="changing a file's owner needs root")


def _mode(p: Path) -> int:
    return stat.S_IMODE(os.lstat(p).st_mode)


@pytest.fixture
def umask0():
    old = os.umask(0)
    try:
        yield
    finally:
        os.umask(old)


# -- where the cache is ------------------------------------------------------------------
def test_cache_dir_resolution(monkeypatch, tmp_path):
    monkeypatch.setenv("COBOT_DESIGN_CACHE", str(tmp_path / "c"))
    assert _cache.cache_dir() == tmp_path / "c"
    monkeypatch.delenv("COBOT_DESIGN_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert _cache.cache_dir() == tmp_path / "x" / "cobot_design"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/xdg")  # ignored, as XDG says
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert _cache.cache_dir() == tmp_path / "home" / ".cache" / "cobot_design"


def test_a_relative_cache_folder_is_refused(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(CacheRefused, match="'rel/cache' is a relative path"):
        open_cache_dir(Path("rel/cache"))
    assert not (tmp_path / "rel").exists()


# -- folders -----------------------------------------------------------------------------
def test_missing_folders_are_created_0700_whatever_the_umask(tmp_path, umask0):
    folder = open_cache_dir(tmp_path / "a" / "b" / "c")
    assert folder == tmp_path / "a" / "b" / "c"
    for p in (tmp_path / "a", tmp_path / "a" / "b", folder):
        assert _mode(p) == 0o700, p


def test_a_shared_sticky_folder_is_refused_but_a_private_subfolder_is_fine(tmp_path):
    shared = tmp_path / "tmp"
    shared.mkdir()
    shared.chmod(0o1777)  # like /tmp
    with pytest.raises(CacheRefused, match="writable by group or others .mode 1777"):
        open_cache_dir(shared)
    mine = open_cache_dir(shared / "mine")
    assert _mode(mine) == 0o700


@pytest.mark.parametrize("mode", [0o777, 0o775, 0o757])
def test_a_folder_writable_by_others_is_refused(tmp_path, mode):
    folder = tmp_path / "c"
    folder.mkdir()
    folder.chmod(mode)
    with pytest.raises(CacheRefused, match="writable by group or others"):
        open_cache_dir(folder)


def test_creating_into_a_non_sticky_world_writable_parent_is_refused(tmp_path):
    parent = tmp_path / "open"
    parent.mkdir()
    parent.chmod(0o777)  # anyone could rename our folder away and put theirs there
    with pytest.raises(CacheRefused, match="not sticky"):
        open_cache_dir(parent / "cache")
    assert not (parent / "cache").exists()


def test_a_file_is_not_a_folder(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(CacheRefused, match="is not a folder"):
        open_cache_dir(tmp_path / "f")
    with pytest.raises(CacheRefused, match="is not a folder"):
        open_cache_dir(tmp_path / "f" / "cache")


def test_a_symlink_to_a_shared_folder_is_refused(tmp_path):
    shared = tmp_path / "tmp"
    shared.mkdir()
    shared.chmod(0o1777)
    (tmp_path / "link").symlink_to(shared)
    with pytest.raises(CacheRefused, match="writable by group or others"):
        open_cache_dir(tmp_path / "link")


@as_root
def test_a_folder_of_another_user_is_refused(tmp_path):
    folder = tmp_path / "theirs"
    folder.mkdir(mode=0o700)
    os.chown(folder, 12345, 12345)
    with pytest.raises(CacheRefused, match="owned by uid 12345"):
        open_cache_dir(folder)
    parent = tmp_path / "their_parent"
    parent.mkdir(mode=0o755)
    os.chown(parent, 12345, 12345)
    with pytest.raises(CacheRefused, match="owned by uid 12345, not by this user or root"):
        open_cache_dir(parent / "cache")


# -- libraries and their records --------------------------------------------------------
@pytest.fixture
def library(tmp_path):
    """A published 'library' (any bytes: verification does not load it)."""
    folder = open_cache_dir(tmp_path / "cache")
    build = folder / "tmpbuild"
    build.mkdir()
    (build / "lib_x.so").write_bytes(b"\x7fELF" + bytes(range(256)) * 10)
    publish(build / "lib_x.so", folder / "lib_x.so")
    return folder / "lib_x.so"


def test_publish_writes_the_record_and_private_modes_whatever_the_umask(tmp_path, umask0):
    folder = open_cache_dir(tmp_path / "cache")
    (folder / "b").mkdir()
    (folder / "b" / "l.so").write_bytes(b"abc")
    os.chmod(folder / "b" / "l.so", 0o777)  # as a compiler under umask 000 leaves it
    publish(folder / "b" / "l.so", folder / "l.so")
    rec = (folder / "l.so.sha256").read_text()
    assert rec == f"{hashlib.sha256(b'abc').hexdigest()}  l.so\n"
    assert _mode(folder / "l.so") == 0o700 and _mode(folder / "l.so.sha256") == 0o600
    assert os.listdir(folder / "b") == []
    verify(folder / "l.so")


def test_a_published_library_verifies(library):
    verify(library)


def test_a_library_without_record_is_refused(library):
    (library.parent / "lib_x.so.sha256").unlink()
    with pytest.raises(CacheRefused, match="no digest record"):
        verify(library)


def test_a_missing_library_is_refused(library):
    library.unlink()
    with pytest.raises(CacheRefused, match="no library"):
        verify(library)


@pytest.mark.parametrize(
    "damage, reason",
    [
        (lambda b: b[: len(b) // 2], "digest mismatch"),
        (lambda b: b[:-1] + bytes([b[-1] ^ 1]), "digest mismatch"),
        (lambda b: b"", "is 0 bytes"),
        (lambda b: b"garbage" * 100, "digest mismatch"),
    ],
    ids=["truncated", "one-bit", "empty", "garbage"],
)
def test_a_damaged_library_is_refused(library, damage, reason):
    library.write_bytes(damage(library.read_bytes()))
    with pytest.raises(CacheRefused, match=reason):
        verify(library)


@pytest.mark.parametrize(
    "text", ["", "abc", "0" * 64 + "  other.so\n", "é" * 70, "x" * 5000], ids=str.__len__
)
def test_a_malformed_record_is_refused(library, text):
    (library.parent / "lib_x.so.sha256").write_text(text)
    with pytest.raises(CacheRefused, match="record"):
        verify(library)


@pytest.mark.parametrize("which", ["lib_x.so", "lib_x.so.sha256"])
def test_files_writable_by_others_are_refused(library, which):
    os.chmod(library.parent / which, 0o666)
    with pytest.raises(CacheRefused, match="writable by group or others"):
        verify(library)


def test_a_symlinked_library_is_refused(library, tmp_path):
    real = tmp_path / "elsewhere.so"
    real.write_bytes(library.read_bytes())
    real.chmod(0o700)
    library.unlink()
    library.symlink_to(real)
    with pytest.raises(CacheRefused, match="cannot open the library"):
        verify(library)


@as_root
@pytest.mark.parametrize("which", ["lib_x.so", "lib_x.so.sha256"])
def test_files_of_another_user_are_refused(library, which):
    os.chown(library.parent / which, 12345, 12345)
    with pytest.raises(CacheRefused, match="owned by uid 12345"):
        verify(library)


def test_an_oversized_library_is_refused(library, monkeypatch):
    monkeypatch.setattr(_cache, "MAX_LIBRARY_BYTES", 100)
    with pytest.raises(CacheRefused, match="expected 1 to 100"):
        verify(library)


# -- clean-up ----------------------------------------------------------------------------
def test_only_old_build_folders_are_removed(tmp_path):
    folder = open_cache_dir(tmp_path / "cache")
    old, new, keep = folder / "tmpold", folder / "tmpnew", folder / "other"
    for p in (old, new, keep):
        p.mkdir()
        (p / "x.c").write_text("int x;")
    hour_ago = time.time() - _cache.STALE_BUILD_S - 60
    for p in (old, keep):
        os.utime(p, (hour_ago, hour_ago))
    assert _cache.remove_stale_builds(folder) == [old]
    assert not old.exists() and new.exists() and keep.exists()


def test_a_build_folder_is_removed_on_any_exception(tmp_path):
    folder = open_cache_dir(tmp_path / "cache")
    with pytest.raises(KeyboardInterrupt), _cache.build_folder(folder) as tmp:
        assert _mode(tmp) == 0o700 and tmp.name.startswith("tmp")
        (tmp / "half.c").write_text("int")
        raise KeyboardInterrupt
    assert list(folder.iterdir()) == []


def test_the_private_folder_is_0700_and_reused():
    a, b = _cache.private_dir(), _cache.private_dir()
    assert a == b and _mode(a) == 0o700
