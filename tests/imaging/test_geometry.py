"""Geometry: line fits on closed-form points, tilt correction, region of interest, scale."""

import math

import numpy as np
import pytest

from soilbin.imaging import (
    ReposeImageOptions,
    SyntheticHeap,
    measure_repose_angle,
    render_heap_photo,
)
from soilbin.imaging.linefit import fit_flank
from soilbin.imaging.measure import ASYMMETRY_WARNING_DEG
from soilbin.imaging.overlay import render_overlay
from soilbin.imaging.preprocess import WorkingFrame

TOL_DEG = 0.5  # the accuracy requirement


def _flank_points(angle_deg, *, side, n=200, base_row=500.0, noise=0.0, seed=0):
    """(col, row) points on a line rising at angle_deg towards the apex from (100, base)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 300.0, n)
    sign = 1.0 if side == "left" else -1.0
    cols = 400.0 + sign * (t * math.cos(math.radians(angle_deg)) - 300.0)
    rows = base_row - t * math.sin(math.radians(angle_deg))
    return np.column_stack([cols, rows + rng.normal(0.0, noise, n)])


@pytest.mark.parametrize("method", ["theil-sen", "ransac"])
@pytest.mark.parametrize("angle, side", [(20.0, "left"), (35.0, "right"), (70.0, "left")])
def test_fit_of_exact_points_gives_the_angle(method, angle, side):
    fit = fit_flank(_flank_points(angle, side=side), side=side, base_row=500.0, method=method,
                    min_points=30, min_r2=0.95)
    assert fit.valid, fit.reason
    # exact points: the only error is floating-point round-off
    assert abs(fit.angle_deg - angle) < 1e-6
    assert fit.r2 > 1 - 1e-9 and fit.point_count == 200


def test_fit_of_a_pixel_staircase_does_not_snap_to_the_lattice():
    # The column tops of a rasterised 45.3 deg edge: most pairwise slopes are exactly 1, so
    # the bare Theil-Sen median is pulled towards 45 deg (45.20 here); the least-squares
    # refit of its inliers is not (45.26; the staircase itself limits it to ~0.05 deg).
    from scipy.stats import theilslopes

    cols = np.arange(100.0, 300.0)
    rows = np.floor(500.0 - (cols - 100.0) * math.tan(math.radians(45.3)))
    bare = math.degrees(math.atan(theilslopes(500.0 - rows, cols)[0]))
    assert abs(bare - 45.3) > 0.08  # the snapping this test is about
    fit = fit_flank(np.column_stack([cols, rows]), side="left", base_row=500.0,
                    method="theil-sen", min_points=30, min_r2=0.95)
    assert abs(fit.angle_deg - 45.3) < 0.06, fit.angle_deg


def test_theil_sen_ignores_a_quarter_of_outliers():
    points = _flank_points(30.0, side="left", noise=0.3, seed=1)
    rng = np.random.default_rng(2)
    bad = rng.choice(len(points), 50, replace=False)
    points[bad, 1] -= rng.uniform(10, 60, 50)  # specks above the flank
    fit = fit_flank(points, side="left", base_row=500.0, method="theil-sen", min_points=30,
                    min_r2=0.0)
    # 25 % outliers move the median of pairwise slopes by well under a degree here
    assert abs(fit.angle_deg - 30.0) < 0.5


def test_ransac_ignores_outliers_and_reports_inliers():
    points = _flank_points(40.0, side="right", noise=0.3, seed=3)
    points[::5, 1] -= 40.0  # every fifth point far off the line
    fit = fit_flank(points, side="right", base_row=500.0, method="ransac", min_points=30,
                    min_r2=0.95, ransac_residual_px=3.0)
    assert abs(fit.angle_deg - 40.0) < 0.2
    assert fit.point_count == 160  # the 40 outliers are not used


def test_too_few_points_and_falling_flank_are_invalid():
    few = fit_flank(_flank_points(30.0, side="left", n=10), side="left", base_row=500.0,
                    method="theil-sen", min_points=30, min_r2=0.95)
    assert not few.valid and "only 10 outline points" in few.reason
    falling = fit_flank(_flank_points(30.0, side="right"), side="left", base_row=500.0,
                        method="theil-sen", min_points=30, min_r2=0.95)
    assert not falling.valid and "does not rise" in falling.reason


def test_r2_of_noisy_line_matches_its_definition():
    points = _flank_points(30.0, side="left", noise=2.0, seed=4)
    fit = fit_flank(points, side="left", base_row=500.0, method="theil-sen", min_points=3,
                    min_r2=0.0)
    used = fit.points  # the inliers: Theil-Sen drops points beyond 3 robust sigma
    assert len(used) == fit.point_count and len(used) > 0.97 * len(points)
    x, z = used[:, 0], 500.0 - used[:, 1]
    c0, r0 = fit.line_point
    z_fit = (500.0 - r0) + math.tan(fit.angle) * (x - c0)
    expected = 1 - np.sum((z - z_fit) ** 2) / np.sum((z - z.mean()) ** 2)
    assert fit.r2 == pytest.approx(expected, rel=1e-12)
    # heights span 150 px (sd 43 px) against 2 px noise: R² close to 1 - (2/43)^2 = 0.998
    assert 0.99 < fit.r2 < 0.9995


@pytest.mark.parametrize("tilt", [3.0, -5.0])
def test_base_line_corrects_camera_tilt(tilt):
    photo = render_heap_photo(SyntheticHeap(left_angle_deg=30.0, right_angle_deg=40.0,
                                            tilt_deg=tilt, seed=8))
    levelled = measure_repose_angle(photo.image,
                                    options=ReposeImageOptions(base_line_px=photo.base_line_px))
    assert levelled.ok, levelled.reason
    assert abs(levelled.left_deg - 30.0) <= TOL_DEG
    assert abs(levelled.right_deg - 40.0) <= TOL_DEG
    assert levelled.frame.tilt == pytest.approx(math.radians(tilt), abs=1e-9)
    raw = measure_repose_angle(photo.image)
    # without the base line the tilt goes into the flanks (or spoils the fit)
    assert not raw.ok or abs(raw.left_deg - 30.0) > 2.0


def test_working_frame_maps_back_to_the_photo():
    frame = WorkingFrame(photo_shape=(900, 1200), roi_px=(100, 50, 1100, 850), scale=2,
                         tilt=math.radians(4.0), rotation_center=(250.0, 380.0),
                         base_row=380.0)
    # the rotation centre maps to itself (then scale and offset)
    assert frame.to_photo(250.0, 380.0) == pytest.approx((100 + 250.5 * 2 - 0.5,
                                                          50 + 380.5 * 2 - 0.5))
    # a point 100 px right of the centre in the levelled image lies 100 px along the
    # tilted base line in the photo (before scaling)
    x, y = frame.to_photo(350.0, 380.0)
    cx, cy = frame.to_photo(250.0, 380.0)
    assert math.degrees(math.atan2(y - cy, x - cx)) == pytest.approx(4.0)
    assert math.hypot(x - cx, y - cy) == pytest.approx(200.0)


def test_apex_is_reported_in_photo_pixels_with_a_tilt():
    photo = render_heap_photo(SyntheticHeap(tilt_deg=4.0, seed=3))
    result = measure_repose_angle(photo.image,
                                  options=ReposeImageOptions(base_line_px=photo.base_line_px))
    # the apex of the upright scene, turned with the camera about the image centre
    rows, cols = photo.image.shape[:2]
    cx, cy = (cols - 1) / 2, (rows - 1) / 2
    ax, ay = 400.0 - 0.5, photo.base_y - photo.height_px - 0.5
    a = math.radians(4.0)
    expected = (cx + (ax - cx) * math.cos(a) - (ay - cy) * math.sin(a),
                cy + (ax - cx) * math.sin(a) + (ay - cy) * math.cos(a))
    # within 3 px: the rounded apex is flat over a few pixels, its row to about 1 px
    assert math.dist(result.apex_px, expected) < 3.0


def test_region_of_interest_excludes_a_post_on_the_plate():
    photo = render_heap_photo(SyntheticHeap(left_angle_deg=35.0, right_angle_deg=35.0,
                                            center_fraction=0.45, seed=12))
    image = photo.image.copy()
    image[150:540, 730:760] = image[400, 360]  # a tall dark post standing on the plate
    spoiled = measure_repose_angle(image)
    assert not spoiled.ok or abs(spoiled.right_deg - 35.0) > TOL_DEG
    roi = ReposeImageOptions(roi_px=(0, 0, 700, 600))
    result = measure_repose_angle(image, options=roi)
    assert result.ok, result.reason
    assert abs(result.mean_deg - 35.0) <= TOL_DEG
    # the apex is reported in photo pixels (the ROI starts at 0, 0 here: same numbers)
    assert abs(result.apex_px[0] - 0.45 * 800) < 3


def test_region_of_interest_offsets_are_undone():
    photo = render_heap_photo(SyntheticHeap(seed=13))
    full = measure_repose_angle(photo.image)
    cropped = measure_repose_angle(photo.image,
                                   options=ReposeImageOptions(roi_px=(40, 30, 780, 600)))
    assert math.dist(full.apex_px, cropped.apex_px) < 1.5
    assert abs(full.mean_deg - cropped.mean_deg) < 0.1


def test_scale_gives_height_and_base_width_in_mm():
    photo = render_heap_photo(SyntheticHeap(left_angle_deg=35.0, right_angle_deg=35.0,
                                            seed=14))
    result = measure_repose_angle(photo.image, options=ReposeImageOptions(px_per_mm=4.0))
    summary = result.summary()
    # height to 2 px (pixel-centre convention, blur and threshold), i.e. 0.5 mm at 4 px/mm
    assert summary["height_mm"] == pytest.approx(photo.height_px / 4.0, abs=0.5)
    # base width: the outline lies about a pixel outside the heap, which moves each fitted
    # line out by ~1 / sin(35 deg) px at the base, so allow 5 px = 1.25 mm
    assert summary["base_width_mm"] == pytest.approx(photo.base_width_px / 4.0, abs=1.25)
    assert result.height == pytest.approx(summary["height_mm"] * 1e-3)


def test_overlay_marks_points_lines_and_outline():
    photo = render_heap_photo(SyntheticHeap(seed=15))
    result = measure_repose_angle(photo.image)
    overlay = render_overlay(result)
    assert overlay.shape == photo.image.shape[:2] + (3,) and overlay.dtype == np.uint8
    for colour in [(230, 40, 40), (40, 110, 255), (255, 220, 0), (0, 220, 60)]:
        assert np.all(overlay == colour, axis=2).sum() > 50, colour
    blank = render_overlay(measure_repose_angle(np.full((100, 120), 0.5)))
    # a small blank image: its refusal reason goes to a band above it
    assert blank.shape[1:] == (120, 3) and blank.shape[0] > 100


def test_overlay_notes_fit_a_small_image():
    # a small, flat "heap": its reason text is wrapped to the width and, being too tall
    # for the image, goes to a band above it; the image itself is kept unchanged below
    image = np.full((60, 200), 0.9)
    image[45:, :] = 0.1
    result = measure_repose_angle(image)
    overlay = render_overlay(result)
    assert overlay.shape[1] == 200 and overlay.shape[0] > 60
    band = overlay.shape[0] - 60
    assert np.any(overlay[:band] != 0)  # the notes are drawn in the band
    plain = render_overlay(measure_repose_angle(np.full((600, 800), 0.5)))
    assert plain.shape == (600, 800, 3)  # a large image keeps its size


def test_tilted_photo_is_measured_with_an_asymmetry_warning():
    # R² does not show the tilt: the photo is accepted, so a warning must say it
    photo = render_heap_photo(SyntheticHeap(tilt_deg=4.0))
    result = measure_repose_angle(photo.image)
    assert result.ok, result.reason
    assert abs(result.left_deg - result.right_deg) > ASYMMETRY_WARNING_DEG
    tilt = [w for w in result.warnings if w.startswith("the flanks differ by")]
    assert len(tilt) == 1 and "--base-line" in tilt[0], result.warnings
    levelled = measure_repose_angle(photo.image,
                                    options=ReposeImageOptions(base_line_px=photo.base_line_px))
    assert levelled.ok and not levelled.warnings, levelled.warnings
    # an ordinary heap, flanks within a fraction of a degree, gets no warning
    assert measure_repose_angle(render_heap_photo(SyntheticHeap()).image).warnings == ()
