"""The tune checkpoint's signature: a key outside ``--out``, one HMAC per field and one over all.

What it protects against (the threat model). ``checkpoint.json`` lies in ``--out``, and
``--resume`` replays the objective values it records without simulating them; a value
forged *worse* than the truth, on a design that never becomes the incumbent, is never
re-simulated and steers the resumed search (CMA-ES ranks by it, the coordinate search
moves by it). The checkpoint's SHA-256 ``checksum`` detects damage (a truncated copy, a
hand edit), not a deliberate edit: whoever edits the file can recompute it. So every
checkpoint is also signed with HMAC-SHA-256 (RFC 2104) under a key that is *not* in
``--out``: 32 random bytes in the user's state folder
(``$XDG_STATE_HOME/cobot_design/checkpoint.key``, by default
``~/.local/state/cobot_design/checkpoint.key``; :data:`KEY_ENV` names another file),
created on the first ``tune`` (mode 600, never through a symbolic link) and refused if
another user owns it or others may read or write it.

- Detected and refused (one line naming the checkpoint and the field): any edit by whoever
  cannot read the key file (another user writing a shared ``--out``, a checkpoint copied
  or downloaded from elsewhere, a tool that rewrites the JSON and recomputes the
  checksum), fields added, removed or moved, and fields taken from several checkpoints
  (each is signed alone, to name it, and the whole body once, so a mix is refused too).
- Not detected: an edit by the same user (or code running as them), who can read the
  key; nothing but re-simulating every recorded value (the cost of a fresh run) could
  detect that. What a resumed run *reports* is still always simulated: a recorded value
  that would become the incumbent is re-simulated before it is believed
  (:mod:`cobot_design.tuning._resume`).
- A checkpoint written under another key (another user or machine, a deleted key file)
  is refused like an edited one: start afresh, or point :data:`KEY_ENV` at the key it
  was written with.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["KEY_ENV", "key_path", "load_key", "sign", "verify"]

#: Environment variable naming the key file (default: the user's state folder).
KEY_ENV = "COBOT_DESIGN_CHECKPOINT_KEY"
#: Fields that hold the signatures and the checksum, not signed themselves.
_UNSIGNED = ("checksum", "signatures", "signature")
#: Levels below ``states[s]`` signed one by one (``states['s'].iterations[3].f``).
_DEPTH = 3

_KEYS: dict[tuple[str, int, int], bytes] = {}


def key_path() -> Path:
    """The key file: ``$COBOT_DESIGN_CHECKPOINT_KEY``, else the user's state folder.

    Returns
    -------
    pathlib.Path
    """
    env = os.environ.get(KEY_ENV, "")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "cobot_design" / "checkpoint.key"


def _create(path: Path) -> None:
    """Write a new key beside ``path`` and link it into place (another run's wins)."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    fd = os.open(tmp, flags, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="ascii") as fh:
            fh.write(secrets.token_hex(32) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        with contextlib.suppress(FileExistsError):  # two first runs at once: one key
            os.link(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _read(path: Path) -> bytes:
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    fd = os.open(path, flags)
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"checkpoint key {path}: not a regular file")
        if st.st_uid != os.getuid() or st.st_mode & 0o077:
            raise ValueError(
                f"checkpoint key {path}: must be yours and readable by you only (mode 600), "
                f"got mode {stat.S_IMODE(st.st_mode):o}, owner uid {st.st_uid}"
            )
        text = fh.read(200).decode("ascii", "replace").strip()
        key = _KEYS.get((str(path), st.st_ino, st.st_mtime_ns))
        if key is not None:
            return key
    if len(text) != 64 or any(c not in "0123456789abcdef" for c in text):
        raise ValueError(f"checkpoint key {path}: not 64 hexadecimal digits (damaged?)")
    key = bytes.fromhex(text)
    _KEYS[(str(path), st.st_ino, st.st_mtime_ns)] = key
    return key


def load_key(create: bool = True) -> bytes:
    """The checkpoint key, created on first use (module notes).

    Parameters
    ----------
    create : bool
        Create the key file when it does not exist (a ``tune`` run); ``--resume`` of a
        checkpoint reads an existing one only.

    Returns
    -------
    bytes
        32 bytes.

    Raises
    ------
    ValueError
        A key file that is not a regular file of yours (mode 600), a damaged one, a
        missing one when ``create`` is false, or one that cannot be created: naming it.
    """
    path = key_path()
    try:
        return _read(path)
    except FileNotFoundError:
        if not create:
            raise ValueError(
                f"no checkpoint key {path} (the checkpoint was signed with a key of another "
                f"user or machine; {KEY_ENV} names another key file)"
            ) from None
    except OSError as exc:  # a symbolic link (ELOOP), no permission
        raise ValueError(f"checkpoint key {path}: {exc.strerror or exc}") from None
    try:
        _create(path)
        return _read(path)
    except OSError as exc:
        raise ValueError(
            f"cannot create the checkpoint key {path}: {exc.strerror or exc} "
            f"(set {KEY_ENV} to a file in a writable folder)"
        ) from None


def _canonical(value: Any) -> bytes:
    return json.dumps(value, sort_keys=True, allow_nan=False, separators=(",", ":")).encode()


def _leaves(value: Any, path: str, depth: int) -> Iterator[tuple[str, Any]]:
    if depth < _DEPTH and isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{path}.{k}", depth + 1)
    elif depth < _DEPTH and isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{path}[{i}]", depth + 1)
    else:
        yield path, value


def _fields(body: dict[str, Any]) -> Iterator[tuple[str, Any]]:
    """Every signed field: the top-level ones, and under ``states`` three levels down."""
    for k, v in body.items():
        if k in _UNSIGNED:
            continue
        if k == "states" and isinstance(v, dict):
            for s, state in v.items():
                yield from _leaves(state, f"states[{s!r}]", 0)
        else:
            yield k, v


def _mac(key: bytes, name: str, value: Any) -> str:
    msg = name.encode() + b"\0" + _canonical(value)
    return hmac.new(key, msg, hashlib.sha256).hexdigest()


def _whole(body: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in body.items() if k not in _UNSIGNED}


def sign(body: dict[str, Any], key: bytes) -> dict[str, Any]:
    """The checkpoint with its ``signatures`` (one per field) and ``signature`` (all).

    Parameters
    ----------
    body : dict
        The checkpoint's content as JSON reads it back.
    key : bytes
        :func:`load_key`.

    Returns
    -------
    dict
        ``body`` with the two fields added (a new dict).
    """
    signed = _whole(body)
    signed["signatures"] = {name: _mac(key, name, v) for name, v in _fields(signed)}
    signed["signature"] = _mac(key, "", _whole(signed))
    return signed


def verify(body: dict[str, Any], key: bytes, file: str | os.PathLike[str]) -> None:
    """Refuse a checkpoint whose fields do not carry this key's signatures.

    Parameters
    ----------
    body : dict
        The checkpoint read back.
    key : bytes
        :func:`load_key`.
    file : path-like
        The checkpoint, for messages.

    Raises
    ------
    ValueError
        One line naming the file and the first field that does not match (or is new,
        or was removed), or saying that its fields come from several checkpoints.
    """
    sigs = body.get("signatures")
    where = f"{file}: "
    if not isinstance(sigs, dict) or not isinstance(body.get("signature"), str):
        raise ValueError(f"{where}field 'signatures' is missing: the checkpoint is not signed")
    seen = set()
    for name, value in _fields(body):
        got = sigs.get(name)
        if not isinstance(got, str):
            raise ValueError(f"{where}field {name} has no signature: it was added after the write")
        if not hmac.compare_digest(got, _mac(key, name, value)):
            raise ValueError(
                f"{where}field {name} does not match its signature (key {key_path()}): it "
                f"was edited after it was written, or signed with another user's or "
                f"machine's key; start afresh in another folder"
            )
        seen.add(name)
    gone = sorted(set(sigs) - seen)
    if gone:
        raise ValueError(f"{where}field {gone[0]} was removed after the checkpoint was written")
    if not hmac.compare_digest(body["signature"], _mac(key, "", _whole(body))):
        raise ValueError(
            f"{where}field 'signature' does not match: its fields come from several "
            f"checkpoints; start afresh in another folder"
        )
