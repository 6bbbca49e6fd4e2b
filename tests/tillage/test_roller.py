"""Roller geometry: counts, helical phases, left/right mirror blades, radii, widths, closure."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from soilbin.dem.kinematics import pose_at
from soilbin.errors import InputError
from soilbin.tillage.kinematics import TillerKinematics, roller_motion
from soilbin.tillage.roller import RollerConfig, build_roller


@pytest.fixture(scope="module")
def full_roller():
    return build_roller()


def _rot_y(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_default_roller_counts_and_width(full_roller):
    cfg = full_roller.config
    assert full_roller.blade_count == cfg.flange_count * cfg.blades_per_flange == 40
    # the 1GQK-125 has a 1.25 m working width: 10 flanges x 125 mm
    assert full_roller.zone_width == pytest.approx(1.25, abs=1e-12)
    # the outermost blades reach 65.3 mm beside their flange, 2.8 mm beyond the zone
    # edge (s / 2 = 62.5 mm) on each side: the blade extent is 1.25 m within 1 %
    assert full_roller.working_width == pytest.approx(1.25, rel=0.01)
    assert full_roller.working_width >= full_roller.zone_width
    labels = [b.label for b in full_roller.blades]
    assert len(set(labels)) == len(labels)


def test_tip_radius_is_the_rotary_radius(full_roller):
    assert full_roller.rotary_radius == pytest.approx(0.245, abs=1e-12)
    for b in full_roller.blades:
        v = b.mesh.vertices
        r = np.hypot(v[:, 0], v[:, 2]).max()
        # seated to 1e-7 m; the brief's tolerance is 1 mm
        assert r == pytest.approx(0.245, abs=1e-3), (b.label, r)
        assert np.hypot(b.tip[0], b.tip[2]) == pytest.approx(r, abs=1e-15)
        # no blade vertex inside the shaft
        assert np.hypot(v[:, 0], v[:, 2]).min() > 0.0445


def test_helical_phase_angles(full_roller):
    cfg = full_roller.config
    step = 2 * math.pi / cfg.blades_per_flange
    delta = cfg.phase_angle
    assert delta == pytest.approx(math.radians(9.0), rel=1e-14)
    for b in full_roller.blades:
        j = int(b.label[-1])
        expected = -b.flange * delta - j * step
        diff = (b.tip_angle - expected + math.pi) % (2 * math.pi) - math.pi
        assert abs(diff) < 1e-9, (b.label, math.degrees(b.tip_angle))
    # the helix spreads the 40 tips evenly around the shaft: one every 9 deg
    angles = np.sort(np.mod([b.tip_angle for b in full_roller.blades], 2 * math.pi))
    gaps = np.diff(np.append(angles, angles[0] + 2 * math.pi))
    np.testing.assert_allclose(gaps, math.radians(9.0), atol=1e-9)
    # an explicit phase angle is used as given
    other = build_roller(RollerConfig(layout="section", section_flange_count=2,
                                      phase_angle_deg=30.0))
    a, b = other.blades[0], other.blades[other.config.blades_per_flange]
    assert b.flange == a.flange + 1
    assert (a.tip_angle - b.tip_angle) % (2 * math.pi) == pytest.approx(math.radians(30),
                                                                         abs=1e-9)


def test_left_right_alternate_and_mirror(full_roller):
    per = full_roller.config.blades_per_flange
    step = 2 * math.pi / per
    for k in range(full_roller.config.flange_count):
        on_flange = [b for b in full_roller.blades if b.flange == k]
        assert [b.side for b in on_flange] == ["left", "right"] * (per // 2)
        for b in on_flange:
            y = b.mesh.vertices[:, 1] - b.flange_y
            # a left blade lies wholly on the +y side of its flange, a right one on -y
            assert (y.min() > 0) if b.side == "left" else (y.max() < 0), b.label
    # the right blade is the mirror of the left one: turn R1 forward by one step back to
    # L0's angle and reflect it in the flange plane -> L0's vertices
    left, right = full_roller.blades[0], full_roller.blades[1]
    turned = right.mesh.vertices @ _rot_y(-step).T
    turned[:, 1] = 2 * right.flange_y - turned[:, 1]
    np.testing.assert_allclose(turned, left.mesh.vertices, atol=1e-12)
    # and the mirror keeps its surface outward (positive enclosed volume)
    import trimesh

    for b in (left, right):
        tm = trimesh.Trimesh(b.mesh.vertices, b.mesh.triangles, process=False)
        assert tm.volume > 0


@pytest.mark.parametrize("count", [1, 2, 3])
def test_section_tips_within_the_section_width(count):
    roller = build_roller(RollerConfig(layout="section", section_flange_count=count))
    assert roller.blade_count == 4 * count
    assert roller.zone_width == pytest.approx(count * 0.125, abs=1e-12)
    half = 0.5 * roller.zone_width
    for b in roller.blades:
        assert abs(b.tip[1]) <= half, (b.label, b.tip[1], half)
    # the section is centred and keeps the middle flanges (with their phases)
    assert sum(b.flange_y for b in roller.blades) == pytest.approx(0.0, abs=1e-12)
    first = (10 - count) // 2
    assert sorted({b.flange for b in roller.blades}) == list(range(first, first + count))


def test_single_blade_on_its_holder():
    roller = build_roller(RollerConfig(layout="single"))
    assert roller.blade_count == 1 and roller.blades[0].side == "left"
    assert roller.hub.is_closed and roller.blades[0].mesh.is_closed
    # the shaft spans the blade's lateral extent
    assert roller.hub.vertices[:, 1].max() >= roller.blade_y_range[1] - 1e-12


def test_meshes_are_watertight(full_roller):
    assert full_roller.hub.is_closed
    assert all(b.mesh.is_closed for b in full_roller.blades)
    placed = full_roller.meshes_at((0.3, 0.0, 0.2))
    assert [name for name, _ in placed][:2] == ["hub", "F00-L0"]
    np.testing.assert_allclose(placed[1][1].vertices,
                               full_roller.blades[0].mesh.vertices + [0.3, 0.0, 0.2])


def test_roller_bite_measured_between_same_side_blades(full_roller):
    """Two left blades of one flange, moved by the DEM motion, cross a depth one bite apart."""
    kin = TillerKinematics(forward_speed_m_per_h=800.0, rotation_rpm=110.0, depth_mm=100.0)
    axis = np.array([0.0, 0.0, 0.245 - kin.depth])  # soil surface at z = 0
    motion = roller_motion(kin, axis_start=axis)
    level = -0.5 * kin.depth
    w = kin.angular_velocity_rad_per_s
    xs = []
    for b in (full_roller.blades[0], full_roller.blades[2]):  # F00-L0 and F00-L2
        X = b.tip + axis

        def height(t, X=X):
            R, d = pose_at(motion, time=t)
            return float((R @ X + d)[2]) - level

        a = b.tip_angle % (2 * math.pi)          # polar angle at t = 0, in [0, 2 pi)
        t0 = a / w                               # the tip passes angle 0 (front)
        t = brentq(height, t0, t0 + 0.5 * math.pi / w, xtol=1e-14)
        R, d = pose_at(motion, time=t)
        xs.append(float((R @ X + d)[0]))
    # z = 2 blades per side: S = 60 * 0.2222 / (2 * 110) = 60.6 mm; the roots are exact
    # to ~1e-13 m, so 1e-9 m is round-off only
    assert abs(xs[1] - xs[0]) == pytest.approx(full_roller.bite_length(kin), abs=1e-9)
    assert full_roller.bite_length(kin) == pytest.approx(60 * (800 / 3600) / (2 * 110),
                                                         rel=1e-14)


def test_bad_roller_input():
    for data, word in [({"blades_per_flange": 3}, "blades_per_flange"),
                       ({"flange_count": 0}, "flange_count"),
                       ({"flange_spacing_mm": -1.0}, "flange_spacing_mm"),
                       ({"layout": "section", "section_flange_count": 11},
                        "section_flange_count"),
                       ({"blade": "IT999"}, "blade"),
                       ({"flanges": 3}, "flanges")]:
        with pytest.raises(InputError, match=word):
            RollerConfig(**data)
    with pytest.raises(InputError, match="shaft_radius_mm"):
        build_roller(RollerConfig(shaft_radius_mm=98.0, layout="single"))


def _parametric_stl(path, name="IT245"):
    """The parametric blade (unseated, as built) written as an STL in millimetres."""
    from soilbin.tillage.blades import rotary_blade

    mesh = rotary_blade(name)
    mesh.apply_scale(1000.0)
    mesh.export(path)
    return path


def test_stl_blade_on_the_roller_is_the_parametric_blade_less_its_seating(tmp_path):
    """The IT245 written as an STL gives the same roller but for the seating: the code
    moves the parametric blade 1.3 mm in its plane to the nominal 245 mm, the STL is
    taken as drawn (tip radius 246.3 mm), so each STL blade is its parametric twin
    shifted rigidly by that amount (turned with the blade)."""
    stl = _parametric_stl(tmp_path / "it245.stl")
    section = {"layout": "section", "section_flange_count": 2}
    coded = build_roller(RollerConfig(**section))
    drawn = build_roller(RollerConfig(blade="stl", blade_stl_path=str(stl), **section))
    assert drawn.rotary_radius == pytest.approx(0.2463268, abs=1e-6)  # as drawn
    assert coded.rotary_radius == 0.245
    assert [(b.label, b.side) for b in drawn.blades] == [(b.label, b.side)
                                                         for b in coded.blades]
    assert drawn.blade_y_range == pytest.approx(coded.blade_y_range, abs=1e-6)
    for a, b in zip(coded.blades, drawn.blades, strict=True):
        assert b.mesh.is_closed and b.mesh.triangle_count == a.mesh.triangle_count
        assert np.hypot(b.tip[0], b.tip[2]) == pytest.approx(drawn.rotary_radius, abs=1e-9)
        assert b.tip_angle == pytest.approx(a.tip_angle, abs=1e-5)
        # vertex order differs (STL soup merged on reading): match by nearest vertex
        shift = b.mesh.vertices.mean(axis=0) - a.mesh.vertices.mean(axis=0)
        gap = np.linalg.norm(b.mesh.vertices[:, None, :] - (a.mesh.vertices + shift)[None],
                             axis=2).min(axis=1)
        assert gap.max() < 1e-6  # a rigid shift, to the STL's float32 precision
        assert abs(shift[1]) < 1e-9 and np.linalg.norm(shift) == pytest.approx(1.33e-3,
                                                                               abs=0.05e-3)


def test_stl_blade_input_errors(tmp_path):
    with pytest.raises(InputError, match="blade_stl_path"):
        RollerConfig(blade="stl")
    with pytest.raises(InputError, match="set blade = 'stl'"):
        RollerConfig(blade_stl_path="blade.stl")
    stl = _parametric_stl(tmp_path / "it245.stl")
    with pytest.raises(InputError, match=r"it245.stl.*looks like millimetres; set "
                       r"roller.blade_stl_unit = 'mm'"):
        build_roller(RollerConfig(blade="stl", blade_stl_path=str(stl), blade_stl_unit="m",
                                  layout="single"))
