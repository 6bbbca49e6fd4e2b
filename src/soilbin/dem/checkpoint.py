"""Checkpoints: atomic save and verified load of a run's arrays and metadata.

A checkpoint is one ``.npz`` file holding the arrays of a state (positions, velocities,
quaternions, contact history, ...) and a JSON metadata record (step, time, seed, model
fingerprint) with the format version, a SHA-256 checksum over every array's name,
dtype, shape and bytes, and one over the metadata (files written before 2026-12-25 lack
the latter and load with their arrays checked). It is written through
:func:`soilbin.atomic.write_atomic`, so a crash while writing leaves the previous
checkpoint untouched; a load verifies the checksums, so a damaged file is refused with a
clear message instead of restarting from corrupt data. Arrays are stored bit for bit (no
compression loss), which a deterministic restart needs.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from soilbin.atomic import write_atomic
from soilbin.errors import InputError

CHECKPOINT_FORMAT_VERSION = 1
"""Version of the checkpoint layout; a load refuses other versions."""

_META_KEY = "__checkpoint_meta__"


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for key in sorted(arrays):
        a = np.ascontiguousarray(arrays[key])
        h.update(key.encode())
        h.update(str(a.dtype.str).encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _metadata_checksum(metadata) -> str:
    # of the record as read back (keys as strings), in a canonical order
    return hashlib.sha256(json.dumps(metadata, sort_keys=True).encode()).hexdigest()


def checkpoint_save(path: str | Path, *, arrays: dict[str, np.ndarray],
                    metadata: dict) -> Path:
    """Write a checkpoint atomically.

    Parameters
    ----------
    path : path-like
        Checkpoint file (conventionally ``.npz``).
    arrays : dict of str to ndarray
        The arrays to store, bit for bit (numeric or bool dtypes; no objects).
    metadata : dict
        JSON-serialisable record (step, time [s], seed, ...).

    Returns
    -------
    Path
        The written file.
    """
    clean = {}
    for key, value in arrays.items():
        a = np.asarray(value)
        if key == _META_KEY or a.dtype.hasobject:
            raise InputError(f"checkpoint array '{key}': reserved name or object dtype "
                             f"({a.dtype}); store numeric arrays only")
        clean[key] = a
    try:
        text = json.dumps(metadata)
        meta = json.dumps({"format_version": CHECKPOINT_FORMAT_VERSION,
                           "checksum": _checksum(clean),
                           "metadata_checksum": _metadata_checksum(json.loads(text)),
                           "metadata": metadata})
    except (TypeError, ValueError) as exc:
        raise InputError(f"checkpoint metadata is not JSON-serialisable ({exc})") from None
    payload = dict(clean)
    payload[_META_KEY] = np.frombuffer(meta.encode(), dtype=np.uint8)

    def writer(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **payload)

    return write_atomic(path, writer)


def checkpoint_load(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Read a checkpoint and verify its version and checksum.

    Returns
    -------
    arrays : dict of str to ndarray
    metadata : dict

    Raises
    ------
    InputError
        Missing file, not a checkpoint (an empty file, not an .npz archive, no or a
        malformed metadata record), another format version, or a checksum mismatch
        (arrays or metadata).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such checkpoint file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: not a soilbin checkpoint (empty file)")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (ValueError, zipfile.BadZipFile, EOFError):
        # numpy's own text would advise loading the file with allow_pickle (unsafe)
        raise InputError(f"{path}: not a soilbin checkpoint (not an .npz archive, or a "
                         "damaged one)") from None
    except OSError as exc:  # permissions, a device
        raise InputError(f"{path}: not a readable checkpoint "
                         f"({exc.strerror or exc})") from None
    raw = arrays.pop(_META_KEY, None)
    if raw is None:
        raise InputError(f"{path}: not a soilbin checkpoint (no metadata record)")
    try:
        meta = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a soilbin checkpoint (the metadata record is not "
                         f"JSON: {exc})") from None
    if not isinstance(meta, dict):
        raise InputError(f"{path}: not a soilbin checkpoint (the metadata record is a JSON "
                         f"{type(meta).__name__}, not an object)")
    if meta.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise InputError(f"{path}: checkpoint format version {meta.get('format_version')}; "
                         f"this soilbin reads version {CHECKPOINT_FORMAT_VERSION}")
    if not isinstance(meta.get("metadata"), dict):
        raise InputError(f"{path}: not a soilbin checkpoint (its metadata record holds no "
                         f"'metadata' object)")
    if _checksum(arrays) != meta.get("checksum"):
        raise InputError(f"{path}: checksum mismatch; the checkpoint is damaged")
    # files written before 2026-12-25 hold no metadata checksum: their arrays are checked
    if meta.get("metadata_checksum", _metadata_checksum(meta["metadata"])) != \
            _metadata_checksum(meta["metadata"]):
        raise InputError(f"{path}: metadata checksum mismatch; the checkpoint is damaged")
    return arrays, meta["metadata"]
