"""Rotary tiller kinematics: units, the trochoid of a DEM-moved blade, bite length, signs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from soilbin.config import validate
from soilbin.dem.kinematics import pose_at, rigid_motion_at, velocity_at
from soilbin.errors import InputError
from soilbin.tillage.blades import rotary_blade
from soilbin.tillage.kinematics import (
    TillerKinematics,
    axis_position,
    bite_length,
    initial_angle_for,
    kinematic_ratio,
    mesh_at_axis,
    roller_motion,
    tip_path,
)


def _tip_vertex(mesh) -> np.ndarray:
    v = np.asarray(mesh.vertices, float)
    return v[int(np.argmax(np.hypot(v[:, 0], v[:, 2])))]


def test_unit_conversions():
    kin = TillerKinematics()
    # 800 m/h = 800 / 3600 m/s; 110 r/min = 110 * 2 pi / 60 rad/s (exact by definition)
    assert kin.forward_speed_m_per_s == pytest.approx(800.0 / 3600.0, rel=1e-15)
    assert kin.angular_velocity_rad_per_s == pytest.approx(110.0 * 2.0 * math.pi / 60.0,
                                                           rel=1e-15)
    assert kin.depth == pytest.approx(0.1, rel=1e-15)
    assert kin.period == pytest.approx(60.0 / 110.0, rel=1e-15)
    field_test = TillerKinematics(forward_speed_km_per_h=1.1, rotation_rpm=120)
    assert field_test.forward_speed_m_per_s == pytest.approx(1100.0 / 3600.0, rel=1e-14)
    assert field_test.forward_speed_m_per_h == pytest.approx(1100.0, rel=1e-14)
    # same speed given both ways is accepted
    both = TillerKinematics(forward_speed_m_per_h=1100.0, forward_speed_km_per_h=1.1)
    assert both.forward_speed_m_per_s == pytest.approx(1100.0 / 3600.0, rel=1e-14)
    # lambda = omega R / v = 11.519 * 0.245 / 0.2222 = 12.70 for IT245 at 800 m/h, 110 r/min
    lam = kinematic_ratio(kin, rotary_radius=0.245)
    assert lam == pytest.approx((110 * 2 * math.pi / 60) * 0.245 / (800 / 3600), rel=1e-14)
    assert kin.kinematic_ratio(0.245) == lam


def test_bad_input_names_the_field():
    cases = [({"rotation_rpm": -5.0}, "rotation_rpm"),
             ({"forward_speed_m_per_h": 1e9}, "forward_speed_m_per_h"),
             ({"forward_speed_km_per_h": 1e9}, "forward_speed_km_per_h"),
             ({"direction": "sideways"}, "direction"),
             ({"depth_mm": 0.0}, "depth_mm"),
             ({"rotaton_rpm": 110.0}, "rotaton_rpm"),
             ({"forward_speed_m_per_h": 800.0, "forward_speed_km_per_h": 1.1},
              "disagree")]
    for data, word in cases:
        with pytest.raises(InputError, match=word):
            TillerKinematics(**data)
        with pytest.raises(InputError, match=word):
            validate(TillerKinematics, data)
    with pytest.raises(InputError, match="r/min"):  # the unit is in the message
        TillerKinematics(rotation_rpm=-5.0)
    with pytest.raises(InputError, match="blades_per_side = 0"):
        bite_length(0.2, 110.0, 0)
    with pytest.raises(InputError, match="rotation_rpm"):
        bite_length(0.2, -1.0, 2)


@pytest.mark.parametrize("direction", ["forward", "reverse"])
def test_dem_moved_blade_tip_follows_the_trochoid(direction):
    blade = rotary_blade("IT245")
    kin = TillerKinematics(direction=direction, rotation_rpm=110.0)
    tip = _tip_vertex(blade)
    radius = float(np.hypot(tip[0], tip[2]))
    axis_start = np.array([0.25, 0.07, 0.195])
    a0 = math.radians(-20.0)
    motion = roller_motion(kin, axis_start=axis_start, initial_angle=initial_angle_for(tip, a0))
    mesh = mesh_at_axis(blade, axis_start)
    k = int(np.argmin(np.linalg.norm(mesh.vertices - (tip + axis_start), axis=1)))
    X = mesh.vertices[k]
    times = np.linspace(0.0, 1.3, 263)
    moved = np.array([pose_at(motion, time=t)[0] @ X + pose_at(motion, time=t)[1]
                      for t in times])
    expected = tip_path(kin, rotary_radius=radius, axis_start=axis_start,
                        tip_start_angle=a0, times=times, tip_lateral=float(tip[1]))
    # two evaluations of the same rigid motion (Rodrigues matrix vs cos/sin of the polar
    # angle): they agree to round-off, a few ulp of the 0.5 m coordinates
    np.testing.assert_allclose(moved, expected, rtol=0, atol=1e-12)
    # and the axis moves with the roller
    np.testing.assert_allclose(rigid_motion_at(motion, time=0.7)[2],
                               axis_position(kin, axis_start, 0.7), atol=1e-15)


def test_forward_is_down_cut_and_reverse_is_up_cut():
    kin_f, kin_r = TillerKinematics(), TillerKinematics(direction="reverse")
    v, w, R = kin_f.forward_speed_m_per_s, kin_f.rotation_speed_rad_per_s, 0.245
    c0 = (0.0, 0.0, 0.3)
    front = np.array([[R, 0.0, 0.3]])    # tip level with the axis, ahead of it
    bottom = np.array([[0.0, 0.0, 0.3 - R]])
    mf, mr = roller_motion(kin_f, axis_start=c0), roller_motion(kin_r, axis_start=c0)
    # forward: the blade ahead of the axis moves down into the soil (down-cut) and the
    # tip at the bottom moves backwards at v - omega R < 0 (lambda > 1)
    vf_front = velocity_at(mf, time=0.0, points=front)[0]
    vf_bottom = velocity_at(mf, time=0.0, points=bottom)[0]
    assert vf_front[2] == pytest.approx(-w * R, rel=1e-14)
    assert vf_bottom[0] == pytest.approx(v - w * R, rel=1e-14) and vf_bottom[0] < 0
    # reverse: the front blade moves up (up-cut), the bottom tip forwards at v + omega R
    vr_front = velocity_at(mr, time=0.0, points=front)[0]
    vr_bottom = velocity_at(mr, time=0.0, points=bottom)[0]
    assert vr_front[2] == pytest.approx(+w * R, rel=1e-14)
    assert vr_bottom[0] == pytest.approx(v + w * R, rel=1e-14)
    assert kin_f.angular_velocity_rad_per_s > 0 > kin_r.angular_velocity_rad_per_s
    # the closed form agrees: polar angle decreases for forward rotation
    p = tip_path(kin_f, rotary_radius=R, axis_start=c0, tip_start_angle=0.0, times=[1e-3])
    assert p[0, 2] < 0.3


def test_same_convention_as_the_sph_blade():
    """The SPH room's blade (sph.scene.build_cut) and the DEM roller motion coincide."""
    from soilbin.sph.blade_contact import BladeContact
    from soilbin.sph.scene import KinematicsSection
    from soilbin.units import deg_to_rad, m_per_h_to_m_per_s, rpm_to_rad_per_s

    blade = rotary_blade("IT245")
    verts = np.asarray(blade.vertices, float)
    tip = _tip_vertex(blade)
    sk = KinematicsSection()
    # the two lines of sph.scene.build_cut that set the SPH blade's rotation
    theta0 = math.atan2(tip[2], tip[0]) - deg_to_rad(sk.tip_start_angle_deg)
    centre = np.array([0.25, 0.07, 0.195])
    sph = BladeContact(vertices=verts, faces=np.asarray(blade.faces), centre=centre,
                       velocity=(m_per_h_to_m_per_s(sk.forward_speed_m_per_h), 0, 0),
                       axis=(0.0, 1.0, 0.0), angular_speed=rpm_to_rad_per_s(sk.rotation_rpm),
                       initial_angle=theta0, spacing=0.01, mass=1e-3, bulk_modulus=1e6, dim=3,
                       time_step=1e-4)
    kin = TillerKinematics(forward_speed_m_per_h=sk.forward_speed_m_per_h,
                           rotation_rpm=sk.rotation_rpm, direction="forward",
                           depth_mm=sk.depth_mm)
    motion = roller_motion(kin, axis_start=centre, initial_angle=initial_angle_for(
        tip, math.radians(sk.tip_start_angle_deg)))
    X = verts + centre
    for t in (0.0, 0.1, 0.37, 0.9):
        R, d = pose_at(motion, time=t)
        np.testing.assert_allclose(X @ R.T + d, sph.world_vertices(t), rtol=0, atol=1e-12)


@pytest.mark.parametrize("blades_per_side", [2, 3])
def test_bite_length_measured_between_successive_blades(blades_per_side):
    """x-distance between where two successive blades of a flange cross one depth."""
    blade = rotary_blade("IT245")
    tip = _tip_vertex(blade)
    radius = float(np.hypot(tip[0], tip[2]))
    kin = TillerKinematics(forward_speed_m_per_h=1100.0, rotation_rpm=120.0, depth_mm=120.0)
    surface = 0.0
    axis_start = np.array([0.0, 0.0, surface - kin.depth + radius])
    level = surface - 0.5 * kin.depth  # half the tillage depth
    a0 = math.radians(10.0)             # first blade above the level, ahead of the axis
    X = tip + axis_start

    def crossing_x(phase: float) -> float:
        """x where the blade at ``phase`` behind the first goes down through ``level``."""
        motion = roller_motion(kin, axis_start=axis_start,
                               initial_angle=initial_angle_for(tip, a0 + phase))

        def height(t):
            R, d = pose_at(motion, time=t)
            return float((R @ X + d)[2]) - level

        # entry: the tip is at polar angle a0 + phase - omega t; it crosses the level on
        # the way down between angle 0 (above the level) and -pi/2 (below it)
        w = kin.angular_velocity_rad_per_s
        t_lo, t_hi = (a0 + phase) / w, (a0 + phase + 0.5 * math.pi) / w
        t = brentq(height, t_lo, t_hi, xtol=1e-14)
        R, d = pose_at(motion, time=t)
        return float((R @ X + d)[0])

    step = 2.0 * math.pi / blades_per_side  # successive blades of one side of a flange
    x1, x2 = crossing_x(0.0), crossing_x(step)
    expected = bite_length(kin.forward_speed_m_per_s, kin.rotation_rpm,
                           blades_per_side=blades_per_side)
    # the root is found to 1e-14 s; the tip moves at most (v + omega R) ~ 3.4 m/s, so the
    # crossings are known to ~1e-13 m; 1e-9 m leaves room for round-off of the pose
    assert x2 - x1 == pytest.approx(expected, abs=1e-9), (x2 - x1, expected)
    # hand value: 60 * 0.30556 / (z * 120) = 0.15278 / z m
    assert expected == pytest.approx(60.0 * (1100 / 3600) / (blades_per_side * 120.0),
                                     rel=1e-14)
    # one full revolution later the same blade crosses z bites further on
    x_rev = crossing_x(2.0 * math.pi)
    assert x_rev - x1 == pytest.approx(blades_per_side * expected, abs=1e-9)


@pytest.mark.parametrize("direction", ["forward", "reverse"])
def test_forward_rotation_is_counter_clockwise_seen_from_the_plus_y_side(direction):
    # the module docstring: forward looks counter-clockwise from +y (travel to the
    # viewer's left), clockwise from -y; screen right = view direction x up
    kin = TillerKinematics(direction=direction)
    t = np.linspace(0.0, kin.period, 401)
    p = tip_path(kin, rotary_radius=0.245, axis_start=(0.0, 0.0, 0.0), tip_start_angle=0.0,
                 times=t)
    p[:, 0] -= kin.forward_speed_m_per_s * t  # the turning alone, without the travel
    sign = 1.0 if direction == "forward" else -1.0
    up = np.array([0.0, 0.0, 1.0])
    for looking, travel, ccw in (((0.0, -1.0, 0.0), -1.0, sign), ((0.0, 1.0, 0.0), 1.0, -sign)):
        right = np.cross(looking, up)
        assert right[0] == travel  # +y side: travel (+x) to the left; -y side: to the right
        u, w = p @ right, p @ up
        area = 0.5 * np.sum(u[:-1] * w[1:] - u[1:] * w[:-1])  # > 0: counter-clockwise
        assert np.sign(area) == ccw and abs(area) == pytest.approx(math.pi * 0.245**2,
                                                                    rel=1e-3)
