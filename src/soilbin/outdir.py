"""Output folders, made and checked writable before the work that fills them.

A run that learns only at its end that it cannot write there loses its results (a
settled soil bin, hours of tillage). Every command that writes a folder calls
:func:`prepare_output_dir` on it first, and :func:`remove_previous_outputs` to clear
what an earlier run into the same folder left there.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from soilbin.errors import InputError


def prepare_output_dir(path: str | Path, *, what: str,
                       hint: str = "choose a folder you can write to") -> Path:
    """Create the folder ``path`` if needed and check that files can be written in it.

    Parameters
    ----------
    path : path-like
        The output folder.
    what : str
        How the user named it, for the message (e.g. ``"--out"``, ``"campaign folder"``).
    hint : str
        What to do instead, ending the message of an unwritable folder.

    Raises
    ------
    InputError
        ``path`` is empty, is a file, or the folder cannot be created or written to.
    """
    if str(path) == "":  # Path("") is ".": --out "" would write (and clear) the cwd
        raise InputError(f"{what}: empty path; give a folder (\".\" for the current one)")
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{what} {path}: is a file, not a folder; give a folder path")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".soilbin-write-check-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot write there ({exc.strerror or exc}); "
                         f"{hint}") from None
    return path


def remove_previous_outputs(folder: str | Path, *, names: Iterable[str] = (),
                            patterns: Iterable[str] = ()) -> None:
    """Remove an earlier run's outputs from ``folder``: a folder never mixes two runs.

    Parameters
    ----------
    folder : path-like
        The output folder (may not exist yet).
    names : iterable of str
        Files the run writes, relative to ``folder`` (e.g. ``"summary.json"``).
    patterns : iterable of str
        Glob patterns relative to ``folder`` (e.g. ``"vtk/*.vtu"``) for numbered series.

    Only these are removed: anything else the user keeps in the folder stays.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return
    stale = [folder / name for name in names]
    for pattern in patterns:
        stale.extend(folder.glob(pattern))
    for path in stale:
        if not path.is_dir():
            path.unlink(missing_ok=True)


def check_output_file(path: str | Path, *, what: str, purpose: str,
                      writable: bool = False) -> Path:
    """Refuse an output file path that cannot be written, before the work that fills it.

    An earlier file of that name is left as it is.

    Parameters
    ----------
    path : path-like
        The file to be written.
    what : str
        How the user named it, for the message (e.g. ``"--csv"``).
    purpose : str
        What the file holds, for the message (e.g. ``"the CSV table"``).
    writable : bool
        Also create the file's folder and check that a file can be made in it
        (:func:`prepare_output_dir`).

    Raises
    ------
    InputError
        ``path`` is a folder, or a file stands where one of its folders should be;
        (``writable``) its folder cannot be made or written to.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path}: is a folder; give a file path for {purpose}")
    for place in path.parents:
        if place.exists() and not place.is_dir():
            raise InputError(f"{what} {path}: {place} is a file, not a folder")
    if writable:
        prepare_output_dir(path.absolute().parent, what=what)
    return path
