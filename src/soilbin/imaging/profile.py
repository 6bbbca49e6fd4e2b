"""The heap's upper outline, its apex, and the outline points of each flank to be fitted.

Canny edges of the heap mask (``skimage.feature.canny`` on the mask) give the boundary.
The *upper outline* is the union of two samplings of that boundary:

- the topmost edge pixel of every column (dense where a flank is shallow), and
- the outermost edge pixel of every row, left of the apex for the left flank and right of
  it for the right flank (dense where a flank is steep).

The *base* is the lowest point of the upper outline at the *foot* of a flank (where the
outline, walking outwards from the apex, stops descending): the bottom of the working image
for a heap standing on the frame, or the top of a plate when one is visible below the heap.
A flank whose outline still descends where it leaves the frame is *cut*; its foot does not
count, and if both are cut the base is the bottom of the image (with a warning). The
*apex* is the highest point (the median column of the outline within 1 % of the height of
the top, so a flat or rounded top gives its middle). The heap height ``h`` is the distance
from the base to the apex. A flank keeps the outline points whose height above the base
lies in ``[toe_fraction * h, (1 - apex_fraction) * h]``, away from the image border.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

BORDER_MARGIN_PX = 3
"""Outline points this close to the left, right or bottom image border are not used [px]."""

CUT_WARNING_FRACTION = 0.03
"""A heap touching a side of the frame higher than this fraction of its height gets a
warning (its toe, or more, is cut off) [-]."""


@dataclass(frozen=True)
class HeapProfile:
    """The upper outline of a heap and the points of its two flanks.

    Attributes
    ----------
    outline : ndarray of shape (n, 2)
        (col, row) of every upper-outline pixel [working px].
    base_row : float
        Row of the base [working px].
    apex : tuple of float
        (col, row) of the apex [working px].
    height_px : float
        Heap height, base row minus apex row [working px].
    left_points, right_points : ndarray of shape (m, 2)
        (col, row) of the outline points of each flank inside the fitting band
        [working px].
    band_px : tuple of float
        Lowest and highest height above the base of the fitting band [working px].
    warnings : tuple of str
        Soft problems other than a cut flank (a base hidden on both sides).
    cut_flanks : tuple of (str, float, bool)
        ``(side, cut, band_cut)`` for each flank that leaves the frame while still
        descending, higher than :data:`CUT_WARNING_FRACTION` of the height: ``cut`` is the
        height above the base where it leaves [fraction of ``height_px``], ``band_cut``
        whether that is inside the fitting band (else only the toe is cut). Its warning
        (:func:`cut_flank_warning`) depends on whether the flank could still be fitted.
    reason : str
        Empty when a profile was found; otherwise why the photo is excluded.
    """

    outline: np.ndarray
    base_row: float
    apex: tuple[float, float]
    height_px: float
    left_points: np.ndarray
    right_points: np.ndarray
    band_px: tuple[float, float]
    warnings: tuple[str, ...] = field(default=())
    reason: str = ""
    cut_flanks: tuple[tuple[str, float, bool], ...] = field(default=())


def cut_flank_warning(side: str, cut: float, band_cut: bool, *, fitted: bool) -> str:
    """The warning of a flank cut by a side of the frame (see ``HeapProfile.cut_flanks``).

    ``fitted``: whether the flank's visible part gave a valid fit; only then does the
    warning say so.

    Examples
    --------
    >>> cut_flank_warning("left", 0.6, True, fitted=True)[:58]
    'heap cut by the left frame edge up to 60 % of its height: '
    >>> cut_flank_warning("left", 0.6, True, fitted=True).endswith("fitted on its visible part")
    True
    >>> cut_flank_warning("left", 0.6, True, fitted=False).endswith("could not be fitted (see "
    ...                                                             "the reason)")
    True
    """
    part = "its fitting band is" if band_cut else "its toe is"
    head = (f"heap cut by the {side} frame edge up to {100 * cut:.0f} % of its height: "
            f"{part} partly outside the image; ")
    if fitted:
        return head + f"the {side} flank is fitted on its visible part"
    return head + "its visible part could not be fitted (see the reason)"


def _empty_profile(reason: str, *, warnings: tuple[str, ...] = ()) -> HeapProfile:
    none = np.zeros((0, 2))
    nan = math.nan
    return HeapProfile(none, nan, (nan, nan), nan, none, none, (nan, nan), warnings, reason)


def _first_true(rows_by_cols: np.ndarray) -> np.ndarray:
    """Index of the first True along axis 1 of a 2-D bool array (-1 where none)."""
    found = rows_by_cols.any(axis=1)
    index = np.argmax(rows_by_cols, axis=1)
    return np.where(found, index, -1)


def _foot(top_cols: np.ndarray, top_rows: np.ndarray, apex_col: float, apex_row: float, *,
          side: str, cols: int) -> tuple[float, bool]:
    """Lowest outline row on one side of the apex, and whether it lies at the frame edge.

    Walking from the apex outwards, the foot is the first column where the outline comes
    within ``max(1.5 px, 1 % of the drop)`` of its lowest row on that side: the toe of the
    heap, or the frame edge when the flank is still descending there (a cut heap). A plate
    that runs flat out of the frame has its foot at the toe, not at the edge.
    """
    on_side = top_cols < apex_col if side == "left" else top_cols > apex_col
    c, r = top_cols[on_side], top_rows[on_side]
    if c.size == 0:
        return math.nan, True
    order = np.argsort(-c) if side == "left" else np.argsort(c)
    c, r = c[order], r[order]
    lowest = float(r.max())
    tolerance = max(1.5, 0.01 * (lowest - apex_row))
    foot_col = c[int(np.flatnonzero(r >= lowest - tolerance)[0])]
    zone = BORDER_MARGIN_PX + 5
    at_border = foot_col <= zone if side == "left" else foot_col >= cols - 1 - zone
    return lowest, bool(at_border)


def extract_profile(mask: np.ndarray, *, canny_sigma_px: float, toe_fraction: float,
                    apex_fraction: float, min_height_px: float) -> HeapProfile:
    """Upper outline, apex, and flank points of a heap mask.

    Parameters
    ----------
    mask : ndarray of shape (rows, cols), bool
        The heap (base at the bottom row), for example from
        :func:`~soilbin.imaging.segmentation.segment_heap`.
    canny_sigma_px : float
        Gaussian sigma of the Canny detector [px].
    toe_fraction, apex_fraction : float
        Fractions of the heap height left out of the fit at the toe and below the apex [-].
    min_height_px : float
        A smaller heap is no heap [px].

    Returns
    -------
    HeapProfile
        With ``reason`` set when the apex is cut off by the frame or the heap is too low.
        A heap whose top lies at a side edge (one flank leaves the frame above its fitting
        band, or is not in the frame) keeps its outline and flank points with the reason,
        so the visible flank can still be fitted and shown.
    """
    from skimage.feature import canny

    rows, cols = mask.shape
    if rows < 8 or cols < 8:
        return _empty_profile(f"no heap: the image of {cols} x {rows} px is too small")
    if mask[0].any():
        return _empty_profile("apex cut off: the heap touches the top edge of the image "
                              "(or of the region of interest)")
    occupied_rows = np.flatnonzero(mask.any(axis=1))
    occupied_cols = np.flatnonzero(mask.any(axis=0))
    pad = int(math.ceil(4 * canny_sigma_px)) + 2
    r0 = max(0, occupied_rows[0] - pad)
    c0, c1 = max(0, occupied_cols[0] - pad), min(cols, occupied_cols[-1] + pad + 1)
    edges = np.zeros_like(mask)
    edges[r0:, c0:c1] = canny(mask[r0:, c0:c1].astype(np.float64), sigma=canny_sigma_px)
    edges[:, :BORDER_MARGIN_PX] = False
    edges[:, cols - BORDER_MARGIN_PX:] = False
    edges[rows - BORDER_MARGIN_PX:] = False
    if not edges.any():
        return _empty_profile("no heap: the heap region has no usable outline (it fills the "
                              "frame or lies only along its border)")

    col_top = _first_true(edges.T)
    top_cols = np.flatnonzero(col_top >= 0)
    top_rows = col_top[top_cols].astype(np.float64)
    apex_row = float(top_rows.min())
    apex_col = float(np.median(top_cols[top_rows <= apex_row + 1.0]))
    feet = {side: _foot(top_cols, top_rows, apex_col, apex_row, side=side, cols=cols)
            for side in ("left", "right")}
    visible = [row for row, cut in feet.values() if not cut]
    warnings = []
    if visible:
        base_row = max(visible)
    else:
        base_row = rows - 1.0
        warnings.append("base not visible: the heap runs out of both sides of the frame; "
                        "its height is measured from the bottom of the image (give a base "
                        "line or a region of interest to set the base)")
    if base_row >= rows - BORDER_MARGIN_PX - 2:
        base_row = rows - 1.0  # the outline runs into the bottom of the frame: the base
    height = base_row - apex_row
    if height < min_height_px:
        return _empty_profile(f"no heap: the region on the base is only {height:.0f} px high "
                              f"(at least {min_height_px:g} px needed)")
    near_top = top_cols[top_rows <= apex_row + max(1.0, 0.01 * height)]
    apex_col = float(np.median(near_top))
    if apex_col < BORDER_MARGIN_PX + 1 or apex_col > cols - BORDER_MARGIN_PX - 2:
        return _empty_profile("apex cut off: the highest point of the heap lies at a side edge "
                              "of the image (or of the region of interest)")

    low, high = toe_fraction * height, (1.0 - apex_fraction) * height
    # A flank that leaves the frame above its fitting band (or is not in the frame at all)
    # has its top at the side edge: nothing of it can be fitted. The outline and the other
    # flank's points are kept, so the other flank is still fitted and shown.
    reason, apex_cut_side = "", None
    for side in ("left", "right"):
        foot_row, at_border = feet[side]
        if not at_border or (math.isfinite(foot_row) and base_row - foot_row < high):
            continue
        where = ("apex cut off: the top of the heap lies at a side edge of the image (or of "
                 "the region of interest): ")
        if not math.isfinite(foot_row):
            reason = where + f"there is no {side} flank inside the frame"
        else:
            reason = (where + f"the {side} flank leaves the frame at "
                      f"{100 * (base_row - foot_row) / height:.0f} % of the heap height, "
                      f"above its fitting band ({100 * toe_fraction:.0f}-"
                      f"{100 * high / height:.0f} %)")
        apex_cut_side = side
        break

    split = int(math.floor(apex_col))
    left_first = _first_true(edges[:, : split + 1])
    right_last_rev = _first_true(edges[:, split + 1:][:, ::-1])
    outline = np.zeros_like(edges)
    outline[col_top[top_cols], top_cols] = True
    row_ids = np.arange(rows)
    has_left = left_first >= 0
    outline[row_ids[has_left], left_first[has_left]] = True
    has_right = right_last_rev >= 0
    outline[row_ids[has_right], cols - 1 - right_last_rev[has_right]] = True
    outline_rows, outline_cols = np.nonzero(outline)
    points = np.column_stack([outline_cols, outline_rows]).astype(np.float64)

    z = base_row - points[:, 1]
    in_band = (z >= low) & (z <= high)
    left = points[in_band & (points[:, 0] < apex_col)]
    right = points[in_band & (points[:, 0] > apex_col)]

    cut_flanks = []
    for side in ("left", "right"):
        foot_row, at_border = feet[side]
        cut = base_row - foot_row if at_border else -math.inf
        if side != apex_cut_side and cut > max(3.0, CUT_WARNING_FRACTION * height):
            cut_flanks.append((side, cut / height, bool(cut >= low)))
    return HeapProfile(points, base_row, (apex_col, apex_row), height, left, right,
                       (low, high), tuple(warnings), reason, tuple(cut_flanks))
