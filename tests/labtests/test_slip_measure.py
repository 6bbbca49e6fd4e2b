"""Sliding angle from synthetic tilting-plate trajectories with known release angles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from soilbin.errors import InputError, SimulationError
from soilbin.labtests.slip_measure import (
    SlideNotReachedError,
    measure_slip_angle,
    positions_in_plate_frame,
    slide_fraction_curve,
    tilt_rotations,
)

RADIUS = 0.006


def synthetic_slip(*, release_deg: np.ndarray, angles_deg: np.ndarray, speed: float = 2.0,
                   seed: int = 0) -> np.ndarray:
    """Plate-frame positions: each particle rests (rocking by < 0.3 r in plane, 2 r
    normal to the plate) until the plate passes its release angle, then slides down the
    plate (-x) at ``speed`` [m per rad of tilt]."""
    rng = np.random.default_rng(seed)
    n = release_deg.size
    start = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.05, 0.05, n),
                             np.full(n, RADIUS)])
    positions = np.repeat(start[None], angles_deg.size, axis=0)
    positions[..., :2] += rng.uniform(-0.2 * RADIUS, 0.2 * RADIUS, positions[..., :2].shape)
    positions[1:, :, 2] += rng.uniform(0.0, 2.0 * RADIUS, positions[1:, :, 2].shape)
    past = np.radians(np.maximum(angles_deg[:, None] - release_deg[None, :], 0.0))
    positions[..., 0] -= speed * past
    return positions


def test_uniform_release_recovers_the_angle():
    # 2000 particles released uniformly between 20 and 30 deg: 30 % have gone at 23 deg.
    # With 2 m/rad a particle passes the 6 mm threshold 0.17 deg after its release.
    release = np.linspace(20.0, 30.0, 2000)
    angles = np.arange(0.0, 40.0, 0.5)
    positions = synthetic_slip(release_deg=release, angles_deg=angles)
    result = measure_slip_angle(plate_angles=np.radians(angles), positions_plate=positions,
                                particle_radii=np.full(release.size, RADIUS))
    expected = 23.0 + math.degrees(RADIUS / 2.0)
    # the fraction curve is linear in the angle here, so interpolating between 0.5 deg
    # frames is exact up to the 1/2000 steps of the count (0.005 deg) and the in-plane
    # rocking of up to 0.3 r that shifts a crossing by up to 0.3 r / 2 m/rad = 0.05 deg
    assert abs(result.angle_deg - expected) < 0.06, (result.angle_deg, expected)
    assert result.slide_threshold == RADIUS
    assert np.all(np.diff(result.fractions) >= 0)
    assert result.fractions[0] == 0.0 and result.fractions[-1] == 1.0
    # rocking within 0.3 r and lifting by 2 r normal to the plate is not sliding
    assert np.all(result.fractions[angles < 20.0] == 0.0)


def test_single_release_angle_within_one_frame():
    # all particles slide at atan(0.4) = 21.80 deg (a single-sphere friction law): the
    # measured angle lies inside the frame interval that contains it. None has moved at
    # 21 deg, all have gone past the threshold at 22 deg (50 m/rad x 0.2 deg = 0.17 m), so
    # the fraction curve jumps 0 -> 1 there and the 0.3 crossing interpolates to 21.3
    mu = 0.4
    release = np.full(300, math.degrees(math.atan(mu)))
    angles = np.arange(0.0, 35.0, 1.0)
    positions = synthetic_slip(release_deg=release, angles_deg=angles, speed=50.0)
    result = measure_slip_angle(plate_angles=np.radians(angles), positions_plate=positions,
                                slide_threshold=RADIUS)
    assert math.floor(release[0]) <= result.angle_deg <= math.ceil(release[0])
    assert result.angle_deg == pytest.approx(21.3, abs=1e-9)
    assert result.friction_coefficient == pytest.approx(math.tan(result.angle))


def test_custom_fraction():
    release = np.linspace(10.0, 30.0, 1000)
    angles = np.arange(0.0, 40.0, 0.25)
    positions = synthetic_slip(release_deg=release, angles_deg=angles, speed=100.0)
    result = measure_slip_angle(plate_angles=np.radians(angles), positions_plate=positions,
                                slide_threshold=RADIUS, slide_fraction=0.5)
    # half released at 20 deg, plus the 0.003 deg lag of 100 m/rad; 1/1000 count steps
    # (0.02 deg) and 0.3 r rocking (0.001 deg) -> 0.03 deg
    assert abs(result.angle_deg - 20.0) < 0.03


def test_world_frame_positions_carried_by_the_plate():
    # particles fixed on the plate (never sliding) seen in the world frame move with it;
    # in the plate frame they do not slide. Then half of them slide at 25 deg.
    angles = np.radians(np.arange(0.0, 40.0, 0.5))
    rotation = tilt_rotations(plate_angles=angles, axis=(0.0, 1.0, 0.0))
    pivot = np.array([0.3, 0.0, 0.1])
    release = np.concatenate([np.full(50, 25.0), np.full(50, 90.0)])
    plate_positions = synthetic_slip(release_deg=release, angles_deg=np.degrees(angles),
                                     speed=10.0)
    world = pivot + np.einsum("fij,fnj->fni", rotation, plate_positions)
    # in the world the plate's rotation alone moves most particles (all but those near
    # the pivot axis) by more than the threshold, half of which would wrongly count
    assert slide_fraction_curve(positions_plate=world, slide_threshold=RADIUS)[-1] > 0.9
    back = positions_in_plate_frame(positions=world, plate_origin=pivot,
                                    plate_rotation=rotation)
    assert np.allclose(back, plate_positions, atol=1e-12)
    result = measure_slip_angle(plate_angles=angles, positions_plate=back,
                                slide_threshold=RADIUS, slide_fraction=0.3)
    assert result.fractions[-1] == pytest.approx(0.5)
    # all of the first half go between 25.0 and 25.5 deg (10 m/rad: 0.03 deg lag)
    assert 25.0 < result.angle_deg < 25.5


def test_never_reached_reports_maximum_and_final_angle():
    release = np.concatenate([np.full(20, 15.0), np.full(80, 80.0)])
    angles = np.arange(0.0, 40.5, 0.5)
    positions = synthetic_slip(release_deg=release, angles_deg=angles)
    with pytest.raises(SlideNotReachedError, match=r"at most 0\.2 .* 40 deg") as info:
        measure_slip_angle(plate_angles=np.radians(angles), positions_plate=positions,
                           slide_threshold=RADIUS)
    assert info.value.max_fraction == pytest.approx(0.2)
    assert info.value.final_angle == pytest.approx(math.radians(40.0))
    assert isinstance(info.value, SimulationError)


def test_bad_inputs():
    angles = np.radians(np.arange(0.0, 10.0, 1.0))
    positions = np.zeros((10, 5, 3))
    with pytest.raises(InputError, match="decrease"):
        measure_slip_angle(plate_angles=angles[::-1], positions_plate=positions,
                           slide_threshold=RADIUS)
    with pytest.raises(InputError, match="one angle"):
        measure_slip_angle(plate_angles=angles[:5], positions_plate=positions,
                           slide_threshold=RADIUS)
    with pytest.raises(InputError, match="slide_fraction"):
        measure_slip_angle(plate_angles=angles, positions_plate=positions,
                           slide_threshold=RADIUS, slide_fraction=1.5)
    with pytest.raises(InputError, match="particle_radii"):
        measure_slip_angle(plate_angles=angles, positions_plate=positions)
    with pytest.raises(InputError, match="slide_threshold"):
        measure_slip_angle(plate_angles=angles, positions_plate=positions,
                           slide_threshold=-1.0)


def test_input_angles_not_frozen():
    # the caller's array stays writable (the result holds a copy)
    angles = np.radians(np.arange(0.0, 40.0, 1.0))
    positions = synthetic_slip(release_deg=np.full(10, 20.0), angles_deg=np.degrees(angles))
    measure_slip_angle(plate_angles=angles, positions_plate=positions, slide_threshold=RADIUS)
    angles[0] = 0.0
