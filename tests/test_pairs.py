"""Saved pairs: replaced together, and refused when they are not one intact save."""

import json
import os
import tracemalloc
import zipfile

import numpy as np
import pytest

from cobot_design import _pairs
from cobot_design._pairs import check_arrays, load_pair, save_pair

ARRAYS = {
    "t": np.linspace(0.0, 1.0, 11),
    "q": np.ones((11, 2)),
    "flag": np.zeros(11, bool),
    "poles": np.array([1 + 2j, 3 - 1j]),
}


def _save(tmp_path, name="r", meta=None, arrays=None):
    npz, js = tmp_path / f"{name}.npz", tmp_path / f"{name}.json"
    save_pair(npz, js, meta or {"kind": "test", "t_f": 1.0}, arrays or ARRAYS)
    return npz, js


def test_round_trip_records_one_run_id_in_both_files(tmp_path):
    npz, js = _save(tmp_path)
    meta, arrays = load_pair(npz, js)
    assert meta["t_f"] == 1.0 and sorted(arrays) == sorted(ARRAYS)
    for k, v in ARRAYS.items():
        assert arrays[k].dtype == v.dtype and np.array_equal(arrays[k], v)
    assert zipfile.ZipFile(npz).comment.decode() == "cobot_design run_id=" + meta["run_id"]
    assert meta["arrays"]["q"] == {"shape": [11, 2], "dtype": "<f8"}
    assert not list(tmp_path.glob(".*"))  # no temporaries left


def test_mismatched_pair_is_refused_naming_both_files(tmp_path):
    npz_a, js_a = _save(tmp_path, "a")
    npz_b, js_b = _save(tmp_path, "b", meta={"kind": "test", "t_f": 2.0})
    os.replace(npz_a, npz_b)  # b.npz now holds run a's arrays
    with pytest.raises(ValueError, match="are not one saved result") as info:
        load_pair(npz_b, js_b)
    assert str(npz_b) in str(info.value) and str(js_b) in str(info.value)


def test_crash_between_the_two_renames_is_detected(tmp_path, monkeypatch):
    npz, js = _save(tmp_path, meta={"kind": "test", "t_f": 1.0})
    calls = []
    real_replace = os.replace

    def crash_on_second(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise KeyboardInterrupt  # the process dies between the renames
        real_replace(src, dst)

    monkeypatch.setattr(_pairs.os, "replace", crash_on_second)
    with pytest.raises(KeyboardInterrupt):
        save_pair(npz, js, {"kind": "test", "t_f": 2.0}, {"t": np.linspace(0, 2, 21)})
    monkeypatch.undo()
    assert not list(tmp_path.glob(".*"))  # the unrenamed temporary was removed
    with pytest.raises(ValueError, match="not one saved result"):
        load_pair(npz, js)  # new arrays, old metadata: refused, not mixed


def test_save_refuses_non_numeric_arrays(tmp_path):
    for bad in (np.array(["a", "b"]), np.array([{}, 1], dtype=object)):
        with pytest.raises(ValueError, match="must be numeric to be saved"):
            save_pair(tmp_path / "x.npz", tmp_path / "x.json", {}, {"a": bad})
    assert not list(tmp_path.iterdir())


def _rewrite_json(js, edit):
    meta = json.loads(js.read_text())
    edit(meta)
    meta["checksum"] = _pairs._checksum(meta)  # a consistent (malicious) edit
    js.write_text(json.dumps(meta))


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m.pop("run_id"), "no run id"),
        (lambda m: m["arrays"].pop("q"), r"holds \[.*'q.npy'.*\], the metadata lists"),
        (lambda m: m["arrays"]["q"].update(shape=[12, 2]), r"'q.npy' holds shape \(11, 2\)"),
        (lambda m: m["arrays"]["q"].update(dtype="<f4"), r"'q.npy' holds shape .* float64"),
        (lambda m: m["arrays"]["q"].update(dtype="|O"), r"dtype '\|O' is not numeric"),
        (lambda m: m["arrays"]["q"].update(dtype="<U3"), "is not numeric"),
        (lambda m: m["arrays"]["q"].update(shape=[-1]), "bad shape"),
        (lambda m: m["arrays"]["q"].update(shape=[2.5]), "bad shape"),
        (lambda m: m.update(arrays=[1]), "'arrays' must map"),
    ],
)
def test_metadata_inconsistent_with_the_archive_is_refused(tmp_path, edit, match):
    npz, js = _save(tmp_path)
    _rewrite_json(js, edit)
    with pytest.raises(ValueError, match=match):
        load_pair(npz, js)


def test_edited_or_non_object_json_is_refused(tmp_path):
    npz, js = _save(tmp_path)
    text = js.read_text()
    js.write_text(text.replace('"t_f": 1.0', '"t_f": 2.0'))
    with pytest.raises(ValueError, match="checksum mismatch"):
        load_pair(npz, js)
    for bad, match in (
        ("[1, 2]", "top level must be a JSON object, got list"),
        ("{", "not valid JSON"),
        ("[" * 100_000, "not valid JSON"),
    ):
        js.write_text(bad)
        with pytest.raises(ValueError, match=match):
            load_pair(npz, js)
    js.write_bytes(b"\xff{}")
    with pytest.raises(ValueError, match="not UTF-8"):
        load_pair(npz, js)


def test_truncated_or_corrupt_archive_is_refused_naming_it(tmp_path):
    npz, js = _save(tmp_path)
    data = npz.read_bytes()
    for cut in (0, 10, len(data) // 2, len(data) - 30):
        npz.write_bytes(data[:cut])
        with pytest.raises(ValueError, match=rf"^{npz}: not a valid \.npz"):
            load_pair(npz, js)
    # a flipped byte inside a member's compressed data fails its CRC (or inflation)
    info = zipfile.ZipFile(__import__("io").BytesIO(data)).getinfo("q.npy")
    at = info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2
    flipped = bytearray(data)
    flipped[at] ^= 0xFF
    npz.write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match=str(npz)):
        load_pair(npz, js)


def test_pickled_object_arrays_are_refused(tmp_path):
    """A member holding a pickled object array never reaches ``pickle``."""
    npz, js = _save(tmp_path, arrays={"a": np.zeros(3)})
    run_id = json.loads(js.read_text())["run_id"]
    with zipfile.ZipFile(npz, "w") as zf:
        with zf.open("a.npy", "w") as fh:
            np.lib.format.write_array(
                fh, np.array([os.system, "echo pwned"], dtype=object), allow_pickle=True
            )
        zf.comment = f"cobot_design run_id={run_id}".encode()
    with pytest.raises(ValueError, match=r"'a.npy' holds shape \(2,\) object"):
        load_pair(npz, js)
    _rewrite_json(js, lambda m: m["arrays"]["a"].update(dtype="|O", shape=[2]))
    with pytest.raises(ValueError, match="is not numeric"):
        load_pair(npz, js)


def _bomb(npz, js, shape, run_id_from):
    """A member whose .npy header claims ``shape`` float64 but holds only 64 bytes."""
    run_id = json.loads(run_id_from.read_text())["run_id"]
    with zipfile.ZipFile(npz, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open("a.npy", "w", force_zip64=True) as fh:
            header = {"descr": "<f8", "fortran_order": False, "shape": shape}
            np.lib.format.write_array_header_1_0(fh, header)
            fh.write(bytes(64))
        zf.comment = f"cobot_design run_id={run_id}".encode()


def test_files_that_would_expand_are_refused_without_allocating(tmp_path):
    # a listing of 300e6 float64 (2.4 GB): refused from the JSON, before opening the zip
    npz, js = _save(tmp_path, arrays={"a": np.zeros(8)})
    _rewrite_json(js, lambda m: m["arrays"]["a"].update(shape=[300_000_000]))
    _bomb(npz, js, (300_000_000,), js)
    tracemalloc.start()
    with pytest.raises(ValueError, match="take 2400000000 bytes, more than the limit"):
        load_pair(npz, js)
    # a header claiming 2.4 GB behind a listing of 8 entries: refused from the header
    _rewrite_json(js, lambda m: m["arrays"]["a"].update(shape=[8]))
    with pytest.raises(ValueError, match=r"'a.npy' holds shape \(300000000,\)"):
        load_pair(npz, js)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 5_000_000  # bytes: nothing near the 2.4 GB claimed was allocated


def test_real_compressible_array_beyond_the_cap_is_refused(tmp_path):
    npz, js = _save(tmp_path, arrays={"z": np.zeros(1_000_000)})  # 8 MB, ~8 kB on disk
    assert npz.stat().st_size < 50_000
    tracemalloc.start()
    with pytest.raises(ValueError, match="take 8000000 bytes, more than the limit of 1000000"):
        load_pair(npz, js, max_bytes=1_000_000)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1_000_000
    assert load_pair(npz, js)[1]["z"].shape == (1_000_000,)  # the default cap admits it


def test_member_declaring_more_bytes_than_listed_is_refused(tmp_path):
    npz, js = _save(tmp_path, arrays={"a": np.zeros(8)})
    run_id = json.loads(js.read_text())["run_id"]
    with zipfile.ZipFile(npz, "w") as zf:  # the right header, then 1 MB of extra data
        with zf.open("a.npy", "w") as fh:
            np.lib.format.write_array(fh, np.zeros(8))
            fh.write(bytes(1_000_000))
        zf.comment = f"cobot_design run_id={run_id}".encode()
    with pytest.raises(ValueError, match="declares 1000.* bytes uncompressed, more than the 64"):
        load_pair(npz, js)


def test_check_arrays_names_the_array():
    arrays = {"t": np.zeros(3), "q": np.zeros((3, 2)), "f": np.zeros(3, bool)}
    dims = check_arrays(arrays, {"t": ("n",), "q": ("n", "N"), "f": ("n",)}, bools=("f",))
    assert dims == {"n": 3, "N": 2}
    with pytest.raises(ValueError, match=r"array 'q' has shape \(3, 2\): axis 1 must be N = 3"):
        check_arrays(arrays, {"q": ("n", "N")}, dims={"N": 3})
    with pytest.raises(ValueError, match=r"array 't' must have kind 'b'"):
        check_arrays(arrays, {"t": ("n",)}, bools=("t",))
    with pytest.raises(ValueError, match="array 'x' is missing"):
        check_arrays(arrays, {"x": ("n",)})
    arrays["t"] = np.array([0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match="array 't' must be finite"):
        check_arrays(arrays, {"t": ("n",)}, finite=("t",))


def test_every_single_byte_corruption_is_refused_or_harmless(tmp_path):
    """Each byte of the archive flipped (two ways): a ValueError, or the same arrays.

    Found by tests/reliability: a flipped bit in deflated data raised ``zlib.error``.
    """
    arrays = {"q": np.arange(40.0).reshape(20, 2)}
    npz, js = _save(tmp_path, arrays=arrays)
    data = npz.read_bytes()
    outcomes = {"refused": 0, "intact": 0}
    for at in range(len(data)):
        for x in (0x01, 0xFF):
            bad = bytearray(data)
            bad[at] ^= x
            npz.write_bytes(bytes(bad))
            try:
                _, back = load_pair(npz, js)
            except ValueError:
                outcomes["refused"] += 1
                continue
            assert np.array_equal(back["q"], arrays["q"])  # e.g. a timestamp byte
            outcomes["intact"] += 1
    assert outcomes["refused"] > outcomes["intact"] > 0


def test_damaged_npy_header_is_refused_naming_the_file(tmp_path):
    """A header numpy's tokenizer cannot close (TokenError) is refused, not raised."""
    npz, js = _save(tmp_path)
    with zipfile.ZipFile(npz) as zf:
        members = {i.filename: zf.read(i) for i in zf.infolist()}
        comment = zf.comment
    header = b"{'descr': '<f8', 'fortran_order': False, 'shape': (11, 2"
    header += b" " * (64 - 10 - len(header) - 1) + b"\n"
    members["q.npy"] = b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header
    with zipfile.ZipFile(npz, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
        zf.comment = comment
    with pytest.raises(ValueError, match=rf"^{npz}"):
        load_pair(npz, js)
