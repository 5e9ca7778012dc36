"""Saved results as a ``.npz`` + ``.json`` pair: replaced together, loaded with checks.

Every saved result (:class:`~cobot_design.SimulationResult` and the analysis results)
is two files side by side: ``NAME.npz`` (the arrays) and ``NAME.json`` (the rest).

Writing (:func:`save_pair`)
    Both files are written in full to hidden temporary names in the destination
    folder and flushed to disk, then renamed over ``NAME.npz`` and ``NAME.json``, the
    arrays first. A fresh random *run id* (128 bits) is recorded in both: in the JSON
    (``"run_id"``) and as the zip archive's comment of the ``.npz``. A crash between
    the two renames leaves a new ``.npz`` beside the old ``.json``: their run ids
    differ, and loading refuses the pair. The JSON also lists every array's shape and
    dtype (``"arrays"``) and ends with a SHA-256 ``"checksum"`` of its own content (the
    canonical JSON of everything else), so an edited or corrupted ``.json`` is refused
    as the ``.npz`` is by its CRCs.

Loading (:func:`load_pair`), before any array is read
    - both files are regular files; the JSON is UTF-8, at most :data:`MAX_META_BYTES`,
      its top level is an object and its checksum matches;
    - the run ids agree;
    - the archive holds exactly the arrays the JSON lists, each member's ``.npy``
      header (read from the zip stream, a few hundred bytes) declares the listed shape
      and dtype, the dtype is numeric (bool, integer, real or complex: no object,
      string or structured dtype, so nothing can unpickle) and the member's declared
      uncompressed size fits it;
    - the listed arrays together fit :data:`MAX_RESULT_BYTES` (or ``max_bytes``), so a
      small file that would expand to gigabytes is refused without allocating;
    - then each member is read with exactly its declared size (a bigger stream is
      refused) and its CRC is checked; a truncated or corrupt archive is refused.

Every refusal is a ``ValueError`` naming the file(s). What the arrays must satisfy
beyond this (shapes consistent with each other, finite values) is checked by each
result type.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import secrets
import tempfile
import tokenize
import zipfile
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._io import new_file_mode, read_text_file

__all__ = ["MAX_RESULT_BYTES", "MAX_META_BYTES", "save_pair", "load_pair", "check_arrays"]

#: Largest total size of the arrays of one saved result, bytes (1 GiB: a 30 s run at
#: 1 kHz is about 12 MB). :func:`load_pair` takes a ``max_bytes`` to change it.
MAX_RESULT_BYTES = 1 << 30
#: Largest ``.json`` of a saved result, bytes.
MAX_META_BYTES = 64 << 20
#: Bytes an ``.npy`` header may take beyond the data (numpy pads it to 64 bytes; the
#: format allows up to 65535 + 12).
_NPY_HEADER_MAX = 65_547
_COMMENT = "cobot_design run_id="
_NUMERIC = "biufc"


def _tmp(path: Path) -> Path:
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, new_file_mode())  # an ordinary file's mode, not mkstemp's 0600
    finally:
        os.close(fd)
    return Path(name)


def _fsync(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _write_npz(path: Path, arrays: dict[str, np.ndarray], run_id: str) -> None:
    # deflate level 1: float logs barely compress (8.2 MB to 6.12 MB for a 30 s run,
    # level 6's 6.10 MB) and level 6 cost 0.25 s of CPU per save against 0.17 s
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, arr in arrays.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, arr, allow_pickle=False)
        zf.comment = (_COMMENT + run_id).encode("ascii")


def _manifest(arrays: dict[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for name, value in arrays.items():
        arr = np.asarray(value)
        if arr.dtype.kind not in _NUMERIC or arr.dtype.fields is not None:
            raise ValueError(f"array {name!r} must be numeric to be saved, got dtype {arr.dtype}")
        out[name] = arr
    return out


def save_pair(
    npz: str | os.PathLike[str],
    js: str | os.PathLike[str],
    meta: dict[str, Any],
    arrays: dict[str, Any],
    *,
    json_default: Callable[[Any], Any] | None = None,
) -> str:
    """Write ``arrays`` to ``npz`` and ``meta`` to ``js``, replacing both together.

    Parameters
    ----------
    npz, js : path-like
        The two files; their folder is created if needed.
    meta : dict of str to Any
        JSON-serialisable metadata; ``"run_id"`` and ``"arrays"`` are added.
    arrays : dict of str to array_like
        Numeric arrays (bool, integer, real or complex).
    json_default : callable, optional
        ``default`` of :func:`json.dumps`, for values JSON does not know.

    Returns
    -------
    str
        The run id recorded in both files.

    Raises
    ------
    ValueError
        A non-numeric array.
    """
    npz, js = Path(npz), Path(js)
    arrays = _manifest(arrays)
    run_id = secrets.token_hex(16)
    doc = {
        **meta,
        "run_id": run_id,
        "arrays": {k: {"shape": list(a.shape), "dtype": a.dtype.str} for k, a in arrays.items()},
    }
    plain = json.loads(json.dumps(doc, default=json_default))  # as a loader will see it
    plain["checksum"] = _checksum(plain)
    text = json.dumps(plain, indent=2, sort_keys=True) + "\n"
    npz.parent.mkdir(parents=True, exist_ok=True)
    js.parent.mkdir(parents=True, exist_ok=True)
    tmps: list[Path] = []
    try:
        tmps.append(_tmp(npz))
        _write_npz(tmps[0], arrays, run_id)
        _fsync(tmps[0])
        tmps.append(_tmp(js))
        tmps[1].write_text(text, encoding="utf-8")
        _fsync(tmps[1])
        os.replace(tmps[0], npz)  # a crash from here on leaves mismatched run ids
        os.replace(tmps[1], js)
    except BaseException:
        for t in tmps:
            t.unlink(missing_ok=True)
        raise
    return run_id


def _checksum(doc: dict[str, Any]) -> str:
    rest = {k: v for k, v in doc.items() if k != "checksum"}
    canonical = json.dumps(rest, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return "sha256:" + hashlib.sha256(canonical.encode("ascii")).hexdigest()


def _read_meta(js: Path) -> dict[str, Any]:
    text = read_text_file(js, "result file", MAX_META_BYTES)
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{js}: not valid JSON: {exc}") from None
    except (RecursionError, ValueError) as exc:  # deep nesting, huge integers
        raise ValueError(f"{js}: not valid JSON: {type(exc).__name__}") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{js}: top level must be a JSON object, got {type(meta).__name__}")
    return meta


def _expected(js: Path, meta: dict[str, Any]) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    listed = meta.get("arrays")
    if not isinstance(listed, dict):
        raise ValueError(f"{js}: 'arrays' must map array names to shape and dtype")
    out = {}
    for name, spec in listed.items():
        shape = spec.get("shape") if isinstance(spec, dict) else None
        dtype_text = spec.get("dtype") if isinstance(spec, dict) else None
        if (
            not isinstance(shape, list)
            or len(shape) > 8
            or not all(type(d) is int and d >= 0 for d in shape)
        ):
            raise ValueError(f"{js}: array {name!r}: bad shape {shape!r}")
        try:
            dtype = np.dtype(dtype_text) if isinstance(dtype_text, str) else None
        except (TypeError, ValueError, SyntaxError):
            dtype = None
        if dtype is None or dtype.kind not in _NUMERIC or dtype.fields is not None:
            raise ValueError(f"{js}: array {name!r}: dtype {dtype_text!r} is not numeric")
        out[name] = (tuple(shape), dtype)
    return out


def _read_member(
    zf: zipfile.ZipFile, member: str, shape: tuple[int, ...], dtype: np.dtype, where: str
) -> np.ndarray:
    nbytes = math.prod(shape) * dtype.itemsize
    info = zf.getinfo(member)
    if info.file_size > nbytes + _NPY_HEADER_MAX:
        raise ValueError(
            f"{where}: member {member!r} declares {info.file_size} bytes uncompressed, more "
            f"than the {nbytes} bytes of its listed shape {shape} ({dtype})"
        )
    with zf.open(member) as fh:
        try:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                got_shape, fortran, got_dtype = np.lib.format.read_array_header_1_0(fh)
            elif version in ((2, 0), (3, 0)):
                got_shape, fortran, got_dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unknown .npy version {version}")
        # numpy parses the header with ast and tokenize: a damaged one raises either
        except (ValueError, TypeError, SyntaxError, tokenize.TokenError) as exc:
            raise ValueError(f"{where}: member {member!r}: not a .npy array: {exc}") from None
        if tuple(got_shape) != shape or got_dtype != dtype:
            raise ValueError(
                f"{where}: member {member!r} holds shape {tuple(got_shape)} {got_dtype}, the "
                f"metadata lists {shape} {dtype}"
            )
        data = fh.read(nbytes + 1)  # reading to the end checks the CRC
    if len(data) != nbytes:
        raise ValueError(
            f"{where}: member {member!r} has {len(data)} bytes of data, expected {nbytes}"
        )
    arr = np.frombuffer(data, dtype=dtype)
    return arr.reshape(shape, order="F" if fortran else "C")


def load_pair(
    npz: str | os.PathLike[str],
    js: str | os.PathLike[str],
    *,
    max_bytes: int | None = None,
    check_meta: Callable[[dict[str, Any]], None] | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a pair written by :func:`save_pair`, refusing anything inconsistent.

    Parameters
    ----------
    npz, js : path-like
        The two files.
    max_bytes : int, optional
        Largest total size of the arrays, bytes; :data:`MAX_RESULT_BYTES` by default.
    check_meta : callable, optional
        Called with the metadata before anything else is checked (the kind of result,
        its format version); raises ``ValueError`` to refuse it.

    Returns
    -------
    meta : dict of str to Any
        The metadata (with ``"run_id"`` and ``"arrays"``).
    arrays : dict of str to numpy.ndarray
        The arrays, read-only.

    Raises
    ------
    ValueError
        Missing or special files, malformed or non-object JSON, mismatched run ids,
        arrays other than listed, non-numeric dtypes, sizes beyond ``max_bytes``, a
        truncated or corrupt archive: naming the file(s) (see the module notes).
    """
    npz, js = Path(npz), Path(js)
    cap = MAX_RESULT_BYTES if max_bytes is None else int(max_bytes)
    for f in (npz, js):
        if not f.exists():
            raise ValueError(
                f"result file {str(f)!r} does not exist: no such file (a saved result is a "
                ".npz and a .json pair)"
            )
        if not f.is_file():
            raise ValueError(f"{f}: not a regular file")
    meta = _read_meta(js)
    if check_meta is not None:
        check_meta(meta)
    if meta.get("checksum") != _checksum(meta):
        raise ValueError(f"{js}: checksum mismatch: the file was edited or corrupted")
    run_id = meta.get("run_id")
    if not isinstance(run_id, str) or not run_id:
        raise ValueError(f"{js}: no run id (written by an older cobot_design? save it again)")
    expected = _expected(js, meta)
    total = sum(math.prod(s) * d.itemsize for s, d in expected.values())
    if total > cap:
        raise ValueError(
            f"{js}: the arrays listed take {total} bytes, more than the limit of {cap} bytes"
        )
    try:
        with zipfile.ZipFile(npz) as zf:
            comment = zf.comment.decode("ascii", "replace")
            if (
                comment
                and comment != _COMMENT + run_id
                and (_COMMENT + run_id).startswith(comment)
            ):
                raise ValueError(f"{npz}: not a valid .npz (truncated: its run id is cut short)")
            if comment != _COMMENT + run_id:
                other = comment.removeprefix(_COMMENT) if comment.startswith(_COMMENT) else None
                raise ValueError(
                    f"{npz} and {js} are not one saved result: the arrays belong to run "
                    f"{other!r}, the metadata to run {run_id!r} (a save interrupted between "
                    f"the two files, or files of different runs)"
                )
            members = sorted(zf.namelist())
            want = sorted(k + ".npy" for k in expected)
            if members != want:
                raise ValueError(f"{npz}: holds {members}, the metadata lists {want}")
            arrays = {
                k: _read_member(zf, k + ".npy", s, d, str(npz)) for k, (s, d) in expected.items()
            }
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError) as exc:
        raise ValueError(f"{npz}: not a valid .npz (truncated or corrupt?): {exc}") from None
    except (NotImplementedError, RuntimeError) as exc:  # compression method, encryption
        raise ValueError(f"{npz}: unsupported archive: {exc}") from None
    return meta, arrays


def check_arrays(
    arrays: dict[str, np.ndarray],
    shapes: Mapping[str, tuple[str | int, ...]],
    *,
    dims: dict[str, int] | None = None,
    finite: tuple[str, ...] = (),
    bools: tuple[str, ...] = (),
    complex_ok: tuple[str, ...] = (),
) -> dict[str, int]:
    """Check loaded arrays against symbolic shapes, kinds and finiteness.

    Parameters
    ----------
    arrays : dict of str to numpy.ndarray
        What was loaded.
    shapes : dict of str to tuple
        Required shape of each array; a string dimension (``"n"``) must be the same
        wherever it appears, an int is a fixed length. Arrays not listed are not
        checked here.
    dims : dict of str to int, optional
        Dimensions known beforehand (the number of links from the metadata).
    finite : tuple of str
        Arrays every entry of which must be finite.
    bools : tuple of str
        Arrays of booleans; every other listed array must be integer or real (or, if
        in ``complex_ok``, complex).
    complex_ok : tuple of str
        Arrays that may be complex.

    Returns
    -------
    dict of str to int
        Every symbolic dimension's value.

    Raises
    ------
    ValueError
        A missing array, a wrong kind, an inconsistent shape or a non-finite entry,
        naming the array.
    """
    dims = dict(dims or {})
    for name, spec in shapes.items():
        if name not in arrays:
            raise ValueError(f"array {name!r} is missing")
        arr = arrays[name]
        kinds = "b" if name in bools else "iufc" if name in complex_ok else "iuf"
        if arr.dtype.kind not in kinds:
            raise ValueError(f"array {name!r} must have kind {kinds!r}, got dtype {arr.dtype}")
        if arr.ndim != len(spec):
            raise ValueError(f"array {name!r} must have {len(spec)} dimensions, got {arr.shape}")
        for axis, (d, got) in enumerate(zip(spec, arr.shape, strict=True)):
            want = dims.setdefault(d, got) if isinstance(d, str) else d
            if got != want:
                what = f"{d} = {want}" if isinstance(d, str) else str(want)
                raise ValueError(
                    f"array {name!r} has shape {arr.shape}: axis {axis} must be {what}"
                )
    for name in finite:
        if not np.isfinite(arrays[name]).all():
            raise ValueError(f"array {name!r} must be finite, it holds NaN or inf")
    return dims
