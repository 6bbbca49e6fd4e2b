"""From a photo array to the working image: greyscale, region of interest, scale, tilt.

The *working image* is the greyscale photo cropped to the region of interest, reduced by
an integer factor when it is larger than ``max_size_px``, rotated so that a given base
line is horizontal, and cut just below that base line. :class:`WorkingFrame` records
these steps so that a point of the working image can be mapped back to the photo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from soilbin.errors import InputError
from soilbin.imaging.options import ReposeImageOptions


@dataclass(frozen=True)
class WorkingFrame:
    """How the working image was cut and turned out of the photo.

    Attributes
    ----------
    photo_shape : tuple of int
        (rows, cols) of the photo as displayed [px].
    roi_px : tuple of int
        (col_min, row_min, col_max, row_max) of the photo region used [photo px].
    scale : int
        Photo pixels per working pixel (block-mean reduction factor) [-].
    tilt : float
        Angle by which the photo was turned counter-clockwise (as displayed) to make the
        base line horizontal [rad]; 0 without a base line.
    rotation_center : tuple of float
        (col, row) of the rotation centre, the base line midpoint [working px].
    base_row : float or None
        Row of the base line in the rotated working image [working px]; rows below it were
        removed. None without a base line.
    """

    photo_shape: tuple[int, int]
    roi_px: tuple[int, int, int, int]
    scale: int
    tilt: float = 0.0
    rotation_center: tuple[float, float] = (0.0, 0.0)
    base_row: float | None = None

    def to_photo(self, col: float, row: float) -> tuple[float, float]:
        """Map a working-image point (col, row) [working px] to the photo [photo px]."""
        cx, cy = self.rotation_center
        # undo the counter-clockwise rotation (as displayed, rows pointing down)
        c, s = math.cos(self.tilt), math.sin(self.tilt)
        dx, dy = col - cx, row - cy
        x = cx + c * dx - s * dy
        y = cy + s * dx + c * dy
        return ((x + 0.5) * self.scale - 0.5 + self.roi_px[0],
                (y + 0.5) * self.scale - 0.5 + self.roi_px[1])


def _over_white(colour: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Pixels composited over white by their alpha, in their own type and scale.

    A cut-out PNG (an opaque heap on a transparent background) often holds black under the
    transparent pixels: with alpha dropped, heap and background are alike and the photo
    is blank. Opaque pixels (alpha at full scale everywhere) are returned unchanged; alpha
    of a type without a known full scale (signed integers, floats outside [0, 1]) is
    ignored.
    """
    if np.issubdtype(alpha.dtype, np.unsignedinteger):
        full = float(np.iinfo(alpha.dtype).max)
    elif (np.issubdtype(alpha.dtype, np.floating) and np.all(np.isfinite(alpha))
          and float(alpha.min()) >= 0.0 and float(alpha.max()) <= 1.0):
        full = 1.0
    else:
        return colour
    if np.all(alpha == full):
        return colour
    weight = alpha.astype(np.float32) / np.float32(full)
    if colour.ndim == 3:
        weight = weight[:, :, None]
    blended = colour * weight + np.float32(full) * (1.0 - weight)
    if np.issubdtype(colour.dtype, np.integer):
        return np.rint(blended).astype(colour.dtype)
    return blended


def _image_array(image: np.ndarray) -> np.ndarray:
    """The pixel array of an image, alpha composited over white: (rows, cols) or
    (rows, cols, 3)."""
    array = np.asarray(image)
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    elif array.ndim == 3 and array.shape[2] == 2:
        array = _over_white(array[:, :, 0], array[:, :, 1])
    elif array.ndim == 3 and array.shape[2] == 4:
        array = _over_white(array[:, :, :3], array[:, :, 3])
    if array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] != 3):
        raise InputError(f"image of shape {array.shape}: expected (rows, cols) grey or "
                         "(rows, cols, 3|4) colour pixels")
    if min(array.shape[:2]) < 2:
        raise InputError(f"image of shape {array.shape}: too small to hold a heap")
    if array.dtype != bool and not np.issubdtype(array.dtype, np.number):
        raise InputError(f"image of dtype {array.dtype}: expected numeric pixel values")
    return array


def quantisation_step(image: np.ndarray) -> float:
    """Grey-level step of one count of an unsigned-integer image [grey level in 0..1].

    ``1 / 255`` for 8 bit, ``1 / 65535`` for 16 bit; 0 for floats, booleans and signed
    integers (no fixed step).

    Examples
    --------
    >>> quantisation_step(np.zeros((2, 2), np.uint8)) == 1 / 255
    True
    """
    dtype = np.asarray(image).dtype
    if np.issubdtype(dtype, np.unsignedinteger):
        return 1.0 / float(np.iinfo(dtype).max)
    return 0.0


def _value_range(array: np.ndarray) -> tuple[float, float]:
    """(offset, span) that map the pixel values of ``array`` onto [0, 1]."""
    if array.dtype == bool:
        return 0.0, 1.0
    if np.issubdtype(array.dtype, np.unsignedinteger):
        return 0.0, float(np.iinfo(array.dtype).max)
    if np.issubdtype(array.dtype, np.floating) and not np.all(np.isfinite(array)):
        raise InputError("image holds NaN or infinite pixel values")
    low, high = float(array.min()), float(array.max())
    if np.issubdtype(array.dtype, np.floating) and low >= 0.0 and high <= 1.0:
        return 0.0, 1.0
    return low, (high - low) if high > low else 1.0


def _luminance(values: np.ndarray) -> np.ndarray:
    """Grey level of (rows, cols) or (rows, cols, 3) values in [0, 1] (Rec. 709 weights)."""
    from skimage.color import rgb2gray

    values = values.astype(np.float64, copy=False)
    return rgb2gray(values) if values.ndim == 3 else values


def to_grey(image: np.ndarray) -> np.ndarray:
    """Greyscale float image in [0, 1] from any photo or rendered array.

    Parameters
    ----------
    image : ndarray of shape (rows, cols) or (rows, cols, channels)
        Boolean, unsigned-integer (8, 16 or 32 bit) or floating-point pixels; 1 (grey),
        2 (grey + alpha), 3 (RGB) or 4 (RGBA) channels. Pixels that are not opaque are
        composited over white by their alpha (unsigned integers: alpha of the type's
        maximum is opaque; floats: alpha in [0, 1]); other alpha is ignored.

    Returns
    -------
    ndarray of shape (rows, cols), float64
        Luminance in [0, 1] (``skimage.color.rgb2gray`` weights): unsigned integers are
        divided by their type's maximum (so a 16-bit photo keeps its full precision), floats
        already in [0, 1] are kept, and any other range (signed integers, floats outside
        [0, 1]) is stretched from its minimum to its maximum.

    Raises
    ------
    InputError
        If the array is not a 2-D grey or colour image, or holds NaN or infinity.
    """
    array = _image_array(image)
    offset, span = _value_range(array)
    return _luminance((array.astype(np.float64) - offset) / span)


def _crop_roi(grey: np.ndarray, roi_px: tuple[int, int, int, int] | None
              ) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    rows, cols = grey.shape[:2]
    if roi_px is None:
        return grey, (0, 0, cols, rows)
    c0, r0, c1, r1 = roi_px
    if c1 > cols or r1 > rows:
        raise InputError(f"roi_px = {roi_px} px reaches outside the photo of {cols} x {rows} "
                         "px (cols x rows)")
    if c1 - c0 < 16 or r1 - r0 < 16:
        raise InputError(f"roi_px = {roi_px} px is smaller than 16 x 16 px")
    return grey[r0:r1, c0:c1], (c0, r0, c1, r1)


def _reduce(array: np.ndarray, max_size_px: int) -> tuple[np.ndarray, int]:
    """Block mean by the smallest integer factor that brings the longer side to the limit.

    Done on the raw pixels, before greyscale conversion (both are linear, so the order does
    not matter), by adding the ``scale**2`` strided sub-images into a float32 sum: a 12-Mpx
    colour photo is never copied to float64 at full size (four times faster here than a
    reshaped ``mean``).
    """
    scale = max(1, math.ceil(max(array.shape[:2]) / max_size_px))
    if scale == 1:
        return array, 1
    rows, cols = array.shape[0] // scale, array.shape[1] // scale
    whole = array[:rows * scale, :cols * scale]
    total = np.zeros((rows, cols) + array.shape[2:], dtype=np.float32)
    for i in range(scale):
        for j in range(scale):
            total += whole[i::scale, j::scale]
    return total / np.float32(scale * scale), scale


def prepare_working_image(image: np.ndarray, *, options: ReposeImageOptions
                          ) -> tuple[np.ndarray, WorkingFrame]:
    """Greyscale, crop, reduce and level a photo for measuring.

    Parameters
    ----------
    image : ndarray of shape (rows, cols) or (rows, cols, channels)
        The photo as displayed (see :func:`to_grey` for the pixel types).
    options : ReposeImageOptions
        Uses ``roi_px``, ``max_size_px`` and ``base_line_px``.

    Returns
    -------
    grey : ndarray of shape (rows', cols'), float64
        The working image, luminance in [0, 1].
    frame : WorkingFrame
        How ``grey`` relates to the photo.

    Raises
    ------
    InputError
        If the region of interest or the base line do not fit the photo, or the reduction
        leaves fewer than 2 px on a side (a strip such as 3 x 5000 px).
    """
    from skimage.transform import rotate

    array = _image_array(image)
    offset, span = _value_range(array)
    photo_shape = array.shape[:2]
    array, roi = _crop_roi(array, options.roi_px)
    reduced, scale = _reduce(array, options.max_size_px)
    if min(reduced.shape[:2]) < 2:  # a long thin strip: nothing left to segment
        raise InputError(
            f"photo of {photo_shape[1]} x {photo_shape[0]} px (cols x rows)"
            + (f", region of interest {array.shape[1]} x {array.shape[0]} px"
               if options.roi_px is not None else "")
            + f", reduced by {scale} (max_size_px = {options.max_size_px}) to "
            f"{reduced.shape[1]} x {reduced.shape[0]} px: the working image needs at least "
            "2 px per side; crop the photo to the heap or raise max_size_px")
    array = reduced
    grey = _luminance((array.astype(np.float64) - offset) / span)
    if options.base_line_px is None:
        return grey, WorkingFrame(photo_shape=photo_shape, roi_px=roi, scale=scale)
    x1, y1, x2, y2 = options.base_line_px
    p1 = ((x1 - roi[0] + 0.5) / scale - 0.5, (y1 - roi[1] + 0.5) / scale - 0.5)
    p2 = ((x2 - roi[0] + 0.5) / scale - 0.5, (y2 - roi[1] + 0.5) / scale - 0.5)
    rows, cols = grey.shape
    for x, y in (p1, p2):
        if not (-0.5 <= x <= cols - 0.5 and -0.5 <= y <= rows - 0.5):
            raise InputError(f"base_line_px = {options.base_line_px} px: a point lies outside "
                             "the photo (or outside roi_px)")
    if p2[0] < p1[0]:
        p1, p2 = p2, p1
    tilt = math.atan2(p2[1] - p1[1], p2[0] - p1[0])
    center = (0.5 * (p1[0] + p2[0]), 0.5 * (p1[1] + p2[1]))
    if abs(tilt) > 1e-6:
        grey = rotate(grey, math.degrees(tilt), center=center, order=1, mode="edge",
                      preserve_range=True)
    base_row = center[1]
    keep = int(math.floor(base_row)) + 1
    if keep < 16:
        raise InputError(f"base_line_px = {options.base_line_px} px lies within 16 px of the "
                         "top of the photo: no room for a heap above it")
    grey = grey[:keep]
    return grey, WorkingFrame(photo_shape=photo_shape, roi_px=roi, scale=scale, tilt=tilt,
                              rotation_center=center, base_row=base_row)
