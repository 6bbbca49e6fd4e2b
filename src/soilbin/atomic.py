"""Atomic file writes: a crash while writing never leaves a half-written file.

The data goes to a temporary file in the same folder, is flushed to disk, and then
replaces the target in one ``os.replace`` (atomic on POSIX and Windows).
"""

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from soilbin.errors import InputError

# the process umask, read once (os.umask can only be read by setting it)
_UMASK = os.umask(0o022)
os.umask(_UMASK)
FILE_MODE = 0o666 & ~_UMASK
"""Permissions of a finished file: those of an ordinary ``open(path, "w")``, not the
owner-only 0600 of the temporary file (a report should be readable by colleagues)."""


def write_atomic(path: str | os.PathLike, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)`` to write a file, then move it onto ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Final location of the file. Its folder is created if needed.
    writer : callable
        Writes the complete file at the temporary path it is given.

    Returns
    -------
    Path
        The final path.

    Raises
    ------
    InputError
        ``path`` is a folder, or its folder cannot be made or written to.
    """
    path = Path(path)
    if path.is_dir():  # os.replace would fail only after all the work of ``writer``
        raise InputError(f"{path}: is a folder; give a file path to write")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"{path}: cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        writer(tmp_path)
        with open(tmp_path, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp_path, FILE_MODE)
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return write_atomic(path, lambda p: p.write_bytes(data))
