"""File names made from user-given names (meshes, responses, factors), safe in a folder.

Light on purpose (no numba, no numpy): the DOE pictures and the DEM's VTK series both use
it, and importing :mod:`soilbin.dem` would pull in numba.
"""

from __future__ import annotations

import re

# ASCII only: a non-ASCII letter may be stored in another normal form (macOS NFD), refused
# by some file systems or archives, or mangled by a shell's locale
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def file_safe_name(name: str) -> str:
    """``name`` as a file name: each run of characters other than ASCII letters, digits,
    ``.``, ``_`` and ``-`` (path separators, spaces, non-ASCII letters) becomes one ``_``,
    and leading dots are dropped (no hidden files, no ``..``), so ``"torque/power"`` gives
    ``torque_power`` and ``"../../evil"`` ``_.._evil``; empty stays empty."""
    return _UNSAFE.sub("_", name).lstrip(".")
