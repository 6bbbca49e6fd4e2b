"""Overlay image of a measurement: what was fitted, visible at a glance.

:func:`render_overlay` draws, on the working image of a :class:`ReposeImageResult`:

- the heap mask outline (yellow),
- the fitted lines from the base to the apex height (green), the base (white dashes) and the
  fitting band limits (thin grey lines),
- on top, the outline points each flank fit used (left: red, right: blue): where they hide the
  green line, the line runs through them,
- the angles, R² and point counts, or the reason the photo was excluded (red).

It returns an array (a pure function); :func:`write_overlay` saves it as PNG.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from soilbin.imaging.linefit import FlankFit
from soilbin.imaging.measure import ReposeImageResult

_OUTLINE = (255, 220, 0)
_POINTS = {"left": (230, 40, 40), "right": (40, 110, 255)}
_LINE = (0, 220, 60)
_TEXT_OK = (0, 200, 60)
_TEXT_BAD = (255, 40, 40)


def _line_segment(fit: FlankFit, base_row: float, top_row: float
                  ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    (c0, r0), (dc, dr) = fit.line_point, fit.line_direction
    if not (math.isfinite(c0) and abs(dr) > 1e-12):
        return None
    at = [(c0 + (row - r0) * dc / dr, row) for row in (base_row, top_row)]
    return at[0], at[1]


def render_overlay(result: ReposeImageResult) -> np.ndarray:
    """Draw the measurement over its working image.

    Parameters
    ----------
    result : ReposeImageResult
        A result of :func:`~soilbin.imaging.measure.measure_repose_angle` (or of the photo
        or side-view variants).

    Returns
    -------
    ndarray of shape (rows, cols, 3), uint8
        RGB overlay at the size of the working image; taller by a band on top when the
        notes (angles, fits, reasons, wrapped to the width) would cover more than
        :data:`TEXT_SHARE_MAX` of the image.
    """
    from PIL import Image, ImageDraw, ImageFont
    from skimage.segmentation import find_boundaries

    grey = np.clip(result.working_image, 0.0, 1.0)
    rgb = np.repeat((grey * 255.0 + 0.5).astype(np.uint8)[..., None], 3, axis=2)
    if result.mask.any():
        rgb[find_boundaries(result.mask, mode="inner")] = _OUTLINE
    rows, cols = grey.shape
    image = Image.fromarray(rgb)
    draw = ImageDraw.Draw(image)
    width = max(1, round(min(rows, cols) / 300))
    profile = result.profile
    if profile is not None and not profile.reason:
        base, top = profile.base_row, profile.apex[1]
        for z in profile.band_px:
            draw.line([(0, base - z), (cols - 1, base - z)], fill=(150, 150, 150), width=1)
        for c in range(0, cols, 12):
            draw.line([(c, base), (min(cols - 1, c + 6), base)], fill=(255, 255, 255),
                      width=width)
        for fit in (result.left, result.right):
            segment = _line_segment(fit, base, top) if fit is not None else None
            if segment is not None:
                draw.line(list(segment), fill=_LINE, width=width)
    # the points go on top of the lines, a little wider than them, so both stay visible
    rgb = np.array(image)
    radius = width + 1
    for fit in (result.left, result.right):
        if fit is None:
            continue
        for c, r in np.rint(fit.points).astype(int):
            rgb[max(0, r - radius + 1):r + radius, max(0, c - radius + 1):c + radius] = \
                _POINTS[fit.side]
    image = Image.fromarray(rgb)
    draw = ImageDraw.Draw(image)
    font = ImageFont.load_default(size=max(11, rows // 40))
    lines = []
    for fit in (result.left, result.right):
        if fit is not None and math.isfinite(fit.angle):
            lines.append((f"{fit.side}: {fit.angle_deg:.2f} deg  R2 {fit.r2:.4f}  "
                          f"n {fit.point_count}", _TEXT_OK if fit.valid else _TEXT_BAD))
    if result.ok:
        lines.append((f"angle of repose {result.mean_deg:.2f} deg", _TEXT_OK))
    else:
        lines.append((f"excluded: {result.reason}".replace("²", "2"), _TEXT_BAD))
    lines += [(f"warning: {w}".replace("²", "2"), (255, 160, 0)) for w in result.warnings]
    # wrapped to the image's width; a small image gets a band above it for the notes
    # rather than having them over the heap
    wrapped = [(part, colour) for text, colour in lines
               for part in _wrap(draw, text, font, cols - 12)]
    step = int(font.size * 1.3)
    height = 8 + step * len(wrapped)
    if height > TEXT_SHARE_MAX * rows:
        canvas = Image.new("RGB", (cols, rows + height), (0, 0, 0))
        canvas.paste(image, (0, height))
        image, draw = canvas, ImageDraw.Draw(canvas)
    y = 4
    for text, colour in wrapped:
        draw.text((6, y), text, fill=colour, font=font, stroke_width=2, stroke_fill=(0, 0, 0))
        y += step
    return np.asarray(image)


TEXT_SHARE_MAX = 0.35
"""Largest share of the image's height the notes may cover before they move to a band
above it [-]."""


def _wrap(draw, text: str, font, width: float) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` [px] (a single word
    longer than that stays whole)."""
    lines, line = [], ""
    for word in text.split(" "):
        candidate = f"{line} {word}" if line else word
        if line and draw.textlength(candidate, font=font) > width:
            lines.append(line)
            line = word
        else:
            line = candidate
    return lines + [line]


def write_overlay(path: str | Path, result: ReposeImageResult) -> Path:
    """Render the overlay of ``result`` and save it as a PNG file at ``path`` (atomically).

    PNG compression level 1: an overlay is looked at, not archived, and level 6 took
    longer than the whole measurement.
    """
    from PIL import Image

    from soilbin.atomic import write_atomic

    overlay = render_overlay(result)
    return write_atomic(path, lambda p: Image.fromarray(overlay).save(p, format="PNG",
                                                                   compress_level=1))
