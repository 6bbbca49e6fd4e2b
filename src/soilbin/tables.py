"""Tables of named numeric columns as CSV files: one header row, then one row per sample.

Every time series and profile soilbin writes for a spreadsheet (tiller loads, SPH cut,
mesh loads) goes through :func:`write_columns_csv`: written atomically, 9 significant
digits (a float32 value and most float64 results survive the round trip), and ``-0.0``
written as ``0`` (a negated zero load would otherwise read as ``-0`` in a spreadsheet).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from soilbin.atomic import write_text_atomic

__all__ = ["read_columns_csv", "write_columns_csv"]


def write_columns_csv(path: str | Path, columns: dict[str, np.ndarray]) -> Path:
    """Write equal-length named columns as CSV, atomically; return the path.

    Parameters
    ----------
    path : path-like
        The CSV file; its folder is created if needed.
    columns : dict of str to array-like
        Column name (with its unit, e.g. ``"torque_Nm"``) to values, all of one length.
    """
    names = list(columns)
    arrays = [np.asarray(columns[n], float).ravel() for n in names]
    if len({a.size for a in arrays}) > 1:
        sizes = ", ".join(f"{n}: {a.size}" for n, a in zip(names, arrays, strict=True))
        raise ValueError(f"columns of unequal length ({sizes})")
    data = np.column_stack(arrays) + 0.0 if names else np.zeros((0, 0))  # + 0.0: no -0
    lines = [",".join(names)] + [",".join(f"{v:.9g}" for v in row) for row in data]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def read_columns_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a table written by :func:`write_columns_csv` back into named float columns."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        names = next(reader)
        data = np.array([[float(c) for c in row] for row in reader])
    if data.size == 0:
        return {k: np.zeros(0) for k in names}
    return {k: data[:, i] for i, k in enumerate(names)}
