"""Options of the angle-of-repose image measurement (STYLE rule 4).

One validated, frozen model, :class:`ReposeImageOptions`, carries every setting of the
pipeline with its unit and allowed range. The same model backs the Python functions, the
``soilbin repose-image`` command and its ``--options FILE.toml``.

Lengths here are image lengths in pixels (unit ``px``); they refer to the *working image*
(the photo after the optional region of interest and the down-scaling to at most
``max_size_px``), except ``roi_px`` and ``base_line_px``, which are given in the pixels of
the photo as displayed (after its EXIF orientation).
"""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import model_validator

from soilbin.config import ConfigModel, field

ThresholdMethod = Literal["otsu", "adaptive"]
Polarity = Literal["auto", "dark-heap", "light-heap"]
FitMethod = Literal["theil-sen", "ransac"]


class ReposeImageOptions(ConfigModel):
    """Settings of :func:`soilbin.imaging.measure_repose_angle`.

    The defaults suit a side photograph of a heap that fills a good part of the frame, with
    the heap's base at the bottom of the photo or on a plate visible below it. See
    ``docs/imaging.md`` for the reasons behind each default.

    Constructed directly (``ReposeImageOptions(toe_fraction=0.2)``), a misspelt key or a
    value out of range raises :class:`~soilbin.errors.InputError` (a ``ValueError``)
    naming the field, the value, the unit and the rule, as the command line does.
    """

    error_source: ClassVar[str] = "ReposeImageOptions"

    threshold: ThresholdMethod = field(
        "otsu", description="binarisation: 'otsu' (one global Otsu threshold) or 'adaptive' "
        "(skimage threshold_local, for strong uneven lighting)")
    adaptive_block_fraction: float = field(
        0.25, unit="-", gt=0.0, le=1.0,
        description="adaptive threshold only: local block size as a fraction of the smaller "
        "image side (rounded to an odd number of pixels)")
    polarity: Polarity = field(
        "auto", description="'dark-heap' (heap darker than the background), 'light-heap', or "
        "'auto' (the class that fills most of the top row of the image is the background)")
    denoise_sigma_px: float = field(
        1.0, unit="px", ge=0.0, le=20.0,
        description="standard deviation of the Gaussian denoising filter (0 = none)")
    opening_radius_px: int = field(
        2, unit="px", ge=0, le=50,
        description="radius of the disk of the morphological opening that removes specks "
        "and thin objects from the mask (0 = none)")
    canny_sigma_px: float = field(
        1.0, unit="px", gt=0.0, le=10.0,
        description="Gaussian sigma of the Canny edge detector run on the heap mask")
    toe_fraction: float = field(
        0.15, unit="-", ge=0.0, lt=1.0,
        description="fraction of the heap height above the base excluded from the fit (toe)")
    apex_fraction: float = field(
        0.20, unit="-", ge=0.0, lt=1.0,
        description="fraction of the heap height below the apex excluded from the fit "
        "(rounded apex)")
    fit_method: FitMethod = field(
        "theil-sen", description="robust line fit per flank: 'theil-sen' or 'ransac'")
    ransac_residual_px: float = field(
        3.0, unit="px", gt=0.0, le=100.0,
        description="RANSAC only: largest distance of an inlier from the line")
    ransac_seed: int = field(0, unit="-", ge=0, description="RANSAC only: random seed")
    min_points: int = field(
        30, unit="-", ge=3,
        description="fewest outline points a flank fit needs to be accepted")
    min_r2: float = field(
        0.95, unit="-", ge=0.0, le=1.0,
        description="smallest coefficient of determination R^2 a flank fit needs to be "
        "accepted")
    min_height_px: int = field(
        40, unit="px", ge=5,
        description="smallest heap height (working pixels) taken as a heap")
    min_contrast_to_noise: float = field(
        4.0, unit="-", ge=0.0,
        description="smallest ratio of heap/background contrast to the image noise level; "
        "below it the image counts as blank")
    max_size_px: int = field(
        1600, unit="px", ge=64,
        description="photos whose longer side exceeds this are reduced by an integer factor "
        "(block mean) before measuring; angles do not change under this scaling")
    roi_px: tuple[int, int, int, int] | None = field(
        None, unit="px",
        description="region of interest (col_min, row_min, col_max, row_max), half-open, in "
        "pixels of the photo as displayed")
    base_line_px: tuple[float, float, float, float] | None = field(
        None, unit="px",
        description="two points (x1, y1, x2, y2) = (col, row, col, row) on the heap's "
        "horizontal base line, in pixels of the photo as displayed: the photo is rotated so "
        "that this line is horizontal, and everything below it is ignored")
    px_per_mm: float | None = field(
        None, unit="px/mm", gt=0.0,
        description="image scale of the photo (pixels per millimetre), for the heap height "
        "and base width in mm")

    @model_validator(mode="after")
    def _check_consistency(self) -> ReposeImageOptions:
        if self.toe_fraction + self.apex_fraction > 0.9:
            raise ValueError(
                f"toe_fraction + apex_fraction = {self.toe_fraction + self.apex_fraction:g} "
                "leaves less than 10 % of the heap height to fit; it must be at most 0.9")
        if self.roi_px is not None:
            c0, r0, c1, r1 = self.roi_px
            if c0 < 0 or r0 < 0 or c1 <= c0 or r1 <= r0:
                raise ValueError(
                    f"roi_px = {self.roi_px} px must be (col_min, row_min, col_max, row_max) "
                    "with 0 <= col_min < col_max and 0 <= row_min < row_max")
        if self.base_line_px is not None:
            x1, y1, x2, y2 = self.base_line_px
            if abs(x2 - x1) < 1.0:
                raise ValueError(
                    f"base_line_px = {self.base_line_px} px: the two points must lie at least "
                    "1 px apart horizontally (the base line is roughly horizontal)")
            if abs(y2 - y1) > abs(x2 - x1):
                raise ValueError(
                    f"base_line_px = {self.base_line_px} px is tilted by more than 45 deg; "
                    "give two points on the horizontal base of the heap")
        return self
