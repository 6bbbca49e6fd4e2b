"""Verification checks of the image-measurement room (``CHECKS``).

Each check renders a synthetic heap whose flank angles are known
(:mod:`soilbin.imaging.synthetic`), measures it with the same functions as a photo, and
compares the measured angle with the rendered truth. ``soilbin verify`` runs them when this
module is listed in :data:`soilbin.verification.CHECK_MODULES`; the test suite asserts that
every one passes.

Tolerances:

* Photos: 0.5 deg, the accuracy the image measurement must reach (issue 4, "error within
  0.5 deg of truth"). Measured errors over the synthetic validation set stay below 0.25 deg
  (``docs/validation.md``), so a pass is not a near miss.
* The noise-free binary silhouette of a cone: 0.1 deg. Only the pixel staircase of the
  outline remains; a line fitted to ~200 staircase points of a 30 deg edge scatters by a
  few hundredths of a degree.

The truth of a straight flank is its nominal angle; for a curved flank it is the
least-squares line of the exact rendered profile over the fitting band
(:meth:`~soilbin.imaging.synthetic.SyntheticPhoto.fitted_angle_deg`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from soilbin.verification import CheckResult, compare, named

__all__ = ["CHECKS"]

PHOTO_TOL_DEG = 0.5
SILHOUETTE_TOL_DEG = 0.1
_SOURCE = "synthetic heap rendered at a known angle (soilbin.imaging.synthetic)"


def _measure(**spec):
    from soilbin.imaging.measure import measure_repose_angle
    from soilbin.imaging.options import ReposeImageOptions
    from soilbin.imaging.synthetic import SyntheticHeap, render_heap_photo

    base_line = spec.pop("use_base_line", False)
    photo = render_heap_photo(SyntheticHeap(**spec))
    options = ReposeImageOptions(base_line_px=photo.base_line_px if base_line else None)
    return photo, measure_repose_angle(photo.image, options=options), options


@named("image-synthetic-cone-35deg")
def check_cone_35deg() -> CheckResult:
    """Mean angle of a 35 deg cone (dark on light, plate, ruler, disc, noise, blur, gradient)."""
    _, result, _ = _measure(left_angle_deg=35.0, right_angle_deg=35.0, seed=1)
    return compare("image-synthetic-cone-35deg", result.mean_deg, 35.0, PHOTO_TOL_DEG,
                   relative=False, unit="deg", source=_SOURCE)


@lru_cache(maxsize=1)
def _asymmetric_result():
    return _measure(left_angle_deg=30.0, right_angle_deg=40.0, seed=2)[1]


def _asymmetric(side: str) -> CheckResult:
    result = _asymmetric_result()
    measured = result.left_deg if side == "left" else result.right_deg
    expected = 30.0 if side == "left" else 40.0
    return compare(f"image-asymmetric-30-40deg-{side}", measured, expected, PHOTO_TOL_DEG,
                   relative=False, unit="deg", source=_SOURCE)


@named("image-asymmetric-30-40deg-left")
def check_asymmetric_left() -> CheckResult:
    """Left flank of a heap rising at 30 deg on the left and 40 deg on the right."""
    return _asymmetric("left")


@named("image-asymmetric-30-40deg-right")
def check_asymmetric_right() -> CheckResult:
    """Right flank of the same asymmetric heap."""
    return _asymmetric("right")


@named("image-light-heap-16bit-45deg")
def check_light_heap_16bit() -> CheckResult:
    """A light 45 deg heap on a dark background, 16-bit greyscale (automatic polarity)."""
    _, result, _ = _measure(left_angle_deg=45.0, right_angle_deg=45.0, polarity="light-heap",
                            bit_depth=16, colour=False, seed=3)
    return compare("image-light-heap-16bit-45deg", result.mean_deg, 45.0, PHOTO_TOL_DEG,
                   relative=False, unit="deg", source=_SOURCE)


@named("image-concave-flank-25deg")
def check_concave_flank() -> CheckResult:
    """A 25 deg heap with concave flanks (bow 3 % of the flank length), strong texture."""
    photo, result, options = _measure(left_angle_deg=25.0, right_angle_deg=25.0,
                                      curvature=-0.03, texture_std=0.08, seed=4)
    truth = 0.5 * sum(photo.fitted_angle_deg(side=side, toe_fraction=options.toe_fraction,
                                             apex_fraction=options.apex_fraction)
                      for side in ("left", "right"))
    return compare("image-concave-flank-25deg", result.mean_deg, truth, PHOTO_TOL_DEG,
                   relative=False, unit="deg", source=_SOURCE + ", fitted-band truth")


@named("image-tilt-corrected-35deg")
def check_tilt_corrected() -> CheckResult:
    """A 35 deg cone photographed with a 4 deg camera roll, levelled by its base line."""
    _, result, _ = _measure(left_angle_deg=35.0, right_angle_deg=35.0, tilt_deg=4.0,
                            use_base_line=True, seed=5)
    worst = max(abs(result.left_deg - 35.0), abs(result.right_deg - 35.0))
    return compare("image-tilt-corrected-35deg", worst, 0.0, PHOTO_TOL_DEG,
                   relative=False, unit="deg",
                   source=_SOURCE + "; measured = error of the worse flank")


@named("image-side-view-silhouette-30deg")
def check_side_view_silhouette() -> CheckResult:
    """A binary side-view silhouette of a 30 deg cone (the virtual test's input)."""
    from soilbin.imaging.measure import measure_repose_side_view

    rows, cols = np.mgrid[0:320, 0:640]
    height = (319.5 - rows)  # height of each pixel centre above the base [px]
    cone = height < math.tan(math.radians(30.0)) * (300.0 - np.abs(cols + 0.5 - 320.0))
    result = measure_repose_side_view(cone)
    return compare("image-side-view-silhouette-30deg", result.mean_deg, 30.0,
                   SILHOUETTE_TOL_DEG, relative=False, unit="deg",
                   source="closed-form cone silhouette")


CHECKS = [check_cone_35deg, check_asymmetric_left, check_asymmetric_right,
          check_light_heap_16bit, check_concave_flank, check_tilt_corrected,
          check_side_view_silhouette]
