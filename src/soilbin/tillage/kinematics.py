"""Kinematics of a rotary tiller roller: forward travel plus rotation about the roller axis.

Conventions (the same as the SPH room, :mod:`soilbin.sph.scene`, so DEM and SPH scenes
can be compared):

* world frame: ``x`` = direction of travel, ``y`` = across the bin (along the roller
  axis), ``z`` = up;
* the roller axis is parallel to ``+y``; it moves at ``(v, 0, 0)``, ``v > 0``;
* blade frame: the rotation axis is the ``y`` axis through the origin (as in
  :mod:`soilbin.tillage.blades`);
* the signed angular velocity is ``omega * e_y`` (right-hand rule about ``+y``):
  ``omega > 0`` for **forward** rotation, ``omega < 0`` for **reverse** rotation.

Forward rotation (the usual rotary tillage, "down-cut"; the reference study's
"counter-clockwise (forward) rotation") turns the roller like the tractor's wheels
rolling forward: a blade ahead of the axis moves *down* into the soil and a blade below
the axis moves *backwards* (towards ``-x``) relative to the axis. A rotation by
``+theta`` about ``+y`` lowers the polar angle ``atan2(z, x)`` of a point by ``theta``,
so the polar angle of a blade point, measured in the x-z plane from ``+x`` (ahead of the
axis) towards ``+z`` (up), is

    alpha(t) = alpha_0 - omega t.

Seen from the ``+y`` side (looking towards ``-y``, ``z`` up: travel to the left of the
viewer) forward rotation is counter-clockwise; seen from the ``-y`` side (travel to the
right) it is clockwise, like a wheel rolling to the right. The study's
"counter-clockwise" therefore corresponds to a view with travel to the left.

The path of a point at radius ``R`` is the trochoid (closed form, :func:`tip_path`)::

    x(t) = x_0 + v t + R cos(alpha_0 - omega t)
    z(t) = z_0 + R sin(alpha_0 - omega t)

with the kinematic ratio ``lambda = |omega| R / v`` (> 1 for a rotary tiller: the tip
moves backwards at the bottom of its path, so the blade cuts rather than rolls) and the
bite length (the forward advance of the roller between two successive blades of one
flange, same side) ``S = 60 v / (z n)`` (v [m/s], z blades per flange and side, n
[r/min]).
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import model_validator

from soilbin.config import ConfigModel, field
from soilbin.errors import InputError
from soilbin.units import km_per_h_to_m_per_s, m_per_h_to_m_per_s, mm_to_m, rpm_to_rad_per_s

ROLLER_AXIS = (0.0, 1.0, 0.0)
"""Direction of the roller axis in the world and blade frames [-]."""


class TillerKinematics(ConfigModel):
    """Prescribed motion of a rotary tiller roller, in user units.

    Construct it directly (``TillerKinematics(rotation_rpm=120)``) or from a TOML table
    with :func:`soilbin.config.validate`; both raise :class:`~soilbin.errors.InputError`
    naming the field, the value, its unit and the allowed range.

    The forward speed is given either in m/h (``forward_speed_m_per_h``, default 800 m/h,
    the study's simulation; the field test ran at 1100 m/h) or in km/h
    (``forward_speed_km_per_h``); giving km/h overrides the m/h default, giving both
    with different values is refused.

    Examples
    --------
    >>> kin = TillerKinematics()
    >>> round(kin.forward_speed_m_per_s, 4), round(kin.angular_velocity_rad_per_s, 3)
    (0.2222, 11.519)
    >>> TillerKinematics(forward_speed_km_per_h=1.1).forward_speed_m_per_h
    1100.0
    >>> TillerKinematics(direction="reverse").angular_velocity_rad_per_s < 0
    True
    """

    forward_speed_m_per_h: float = field(
        800.0, unit="m/h", gt=0, le=20000,
        description="forward (travel) speed of the roller axis along +x")
    forward_speed_km_per_h: float | None = field(
        None, unit="km/h", gt=0, le=20,
        description="the forward speed in km/h instead (overrides the m/h default)")
    rotation_rpm: float = field(110.0, unit="r/min", gt=0, le=1000,
                                description="rotation speed of the roller (magnitude)")
    direction: Literal["forward", "reverse"] = field(
        "forward", description="forward: down-cut (omega > 0 about +y); reverse: up-cut")
    depth_mm: float = field(100.0, unit="mm", gt=0, le=500,
                            description="tillage depth: soil surface to the lowest blade tip")

    error_source: ClassVar[str] = "tiller kinematics"

    @model_validator(mode="after")
    def _speeds_agree(self):
        kmh = self.forward_speed_km_per_h
        if kmh is None:
            return self
        mh = 1000.0 * kmh
        if "forward_speed_m_per_h" in self.model_fields_set:
            if not math.isclose(mh, self.forward_speed_m_per_h, rel_tol=1e-9):
                raise ValueError(f"forward_speed_m_per_h = {self.forward_speed_m_per_h} m/h "
                                 f"and forward_speed_km_per_h = {kmh} km/h disagree; "
                                 "give one of them")
        object.__setattr__(self, "forward_speed_m_per_h", mh)
        return self

    # -- SI views ------------------------------------------------------------------
    @property
    def forward_speed_m_per_s(self) -> float:
        """Forward speed ``v`` of the axis along +x [m/s]."""
        if self.forward_speed_km_per_h is not None:
            return km_per_h_to_m_per_s(self.forward_speed_km_per_h)
        return m_per_h_to_m_per_s(self.forward_speed_m_per_h)

    @property
    def rotation_speed_rad_per_s(self) -> float:
        """Magnitude ``|omega|`` of the angular velocity [rad/s]."""
        return rpm_to_rad_per_s(self.rotation_rpm)

    @property
    def rotation_sign(self) -> float:
        """+1 for forward (down-cut) rotation, -1 for reverse [-]."""
        return 1.0 if self.direction == "forward" else -1.0

    @property
    def angular_velocity_rad_per_s(self) -> float:
        """Signed angular velocity about +y: ``omega > 0`` forward, ``< 0`` reverse [rad/s]."""
        return self.rotation_sign * self.rotation_speed_rad_per_s

    @property
    def depth(self) -> float:
        """Tillage depth [m]."""
        return mm_to_m(self.depth_mm)

    @property
    def period(self) -> float:
        """Time of one revolution, ``60 / n`` [s]."""
        return 60.0 / self.rotation_rpm

    def kinematic_ratio(self, rotary_radius: float) -> float:
        """Kinematic ratio ``lambda = |omega| R / v`` [-] for the rotary radius ``R`` [m]."""
        return kinematic_ratio(self, rotary_radius=rotary_radius)


def kinematic_ratio(kin: TillerKinematics, *, rotary_radius: float) -> float:
    """Kinematic ratio ``lambda = |omega| R / v`` [-].

    Parameters
    ----------
    kin : TillerKinematics
        The motion.
    rotary_radius : float
        Radius ``R`` of the blade tip [m].
    """
    if not rotary_radius > 0:
        raise InputError(f"rotary_radius = {rotary_radius} m: must be > 0")
    return kin.rotation_speed_rad_per_s * rotary_radius / kin.forward_speed_m_per_s


def bite_length(forward_speed_m_per_s: float, rotation_rpm: float,
                blades_per_side: int) -> float:
    """Bite (tilling pitch) ``S = 60 v / (z n)`` [m].

    The distance the roller advances between two successive blades of one flange (and
    one side) passing the same angular position.

    Parameters
    ----------
    forward_speed_m_per_s : float
        Forward speed ``v`` [m/s].
    rotation_rpm : float
        Rotation speed ``n`` [r/min].
    blades_per_side : int
        ``z``, blades per flange **and side** (``RollerConfig.blades_per_side``, half of
        ``blades_per_flange``), evenly spaced in angle [-].

    Examples
    --------
    >>> round(bite_length(800 / 3600, 110, 2), 5)
    0.06061
    """
    if not forward_speed_m_per_s > 0:
        raise InputError(f"forward_speed_m_per_s = {forward_speed_m_per_s} m/s: must be > 0")
    if not rotation_rpm > 0:
        raise InputError(f"rotation_rpm = {rotation_rpm} r/min: must be > 0")
    if int(blades_per_side) != blades_per_side or blades_per_side < 1:
        raise InputError(f"blades_per_side = {blades_per_side}: must be an integer >= 1 "
                         "(blades per flange and side)")
    return 60.0 * forward_speed_m_per_s / (int(blades_per_side) * rotation_rpm)


def axis_position(kin: TillerKinematics, axis_start, time) -> np.ndarray:
    """Position of the roller axis point at ``time``: ``axis_start + v t e_x``.

    Parameters
    ----------
    kin : TillerKinematics
        The motion.
    axis_start : sequence of 3 floats
        The axis point at t = 0 [m].
    time : float or ndarray of shape (n,)
        Time [s].

    Returns
    -------
    ndarray of shape (3,) or (n, 3)
        The axis point [m].
    """
    c0 = np.asarray(axis_start, float).reshape(3)
    t = np.asarray(time, float)
    return c0 + np.multiply.outer(t, np.array([kin.forward_speed_m_per_s, 0.0, 0.0]))


def tip_path(kin: TillerKinematics, *, rotary_radius: float, axis_start,
             tip_start_angle: float, times, tip_lateral: float = 0.0) -> np.ndarray:
    """Closed-form trochoid of a point at radius ``R`` of the roller.

    ``x = x0 + v t + R cos(a0 - omega t)``, ``y = y0 + tip_lateral``,
    ``z = z0 + R sin(a0 - omega t)``, with ``omega`` signed (module docstring).

    Parameters
    ----------
    kin : TillerKinematics
        The motion.
    rotary_radius : float
        Distance ``R`` of the point from the axis [m].
    axis_start : sequence of 3 floats
        The axis point ``(x0, y0, z0)`` at t = 0 [m].
    tip_start_angle : float
        Polar angle ``a0`` of the point at t = 0, from +x towards +z [rad]
        (0: level with the axis, ahead of it; -pi/2: straight below).
    times : ndarray of shape (n,)
        Times [s].
    tip_lateral : float
        Offset of the point along the axis (blade-frame y) [m].

    Returns
    -------
    ndarray of shape (n, 3)
        Positions [m].
    """
    t = np.atleast_1d(np.asarray(times, float))
    c = axis_position(kin, axis_start, t)
    a = tip_start_angle - kin.angular_velocity_rad_per_s * t
    return np.column_stack([c[:, 0] + rotary_radius * np.cos(a),
                            c[:, 1] + tip_lateral + 0.0 * t,
                            c[:, 2] + rotary_radius * np.sin(a)])


def initial_angle_for(point, tip_start_angle: float) -> float:
    """Rotation angle at t = 0 [rad] that puts a blade-frame ``point`` at ``tip_start_angle``.

    Parameters
    ----------
    point : sequence of 3 floats
        A point of the mesh in the blade frame (axis y through the origin) [m].
    tip_start_angle : float
        Wanted polar angle ``atan2(z, x)`` of that point at t = 0 [rad].

    Returns
    -------
    float
        ``initial_angle`` for :func:`roller_motion` [rad]: a rotation by ``+theta`` about
        +y lowers the polar angle by ``theta``.
    """
    p = np.asarray(point, float).reshape(3)
    return float(math.atan2(p[2], p[0]) - tip_start_angle)


def roller_motion(kin: TillerKinematics, *, axis_start, initial_angle: float = 0.0):
    """The DEM mesh motion of the roller: translation at ``v e_x`` + rotation about +y.

    The returned :class:`soilbin.dem.kinematics.KinematicsTranslationRotation` is what
    :meth:`soilbin.dem.model.DemModelBuilder.add_wall_mesh` takes as ``motion``. Its pose
    is ``x(t) = R(theta0 + omega t) (X - c0) + c0 + v t e_x``: ``X`` is the mesh vertex at
    its **world place before the initial rotation**, i.e. the blade-frame vertex shifted
    by ``axis_start`` (see :func:`mesh_at_axis`), and ``initial_angle`` turns it about
    the axis to its start position.

    Parameters
    ----------
    kin : TillerKinematics
        The motion.
    axis_start : sequence of 3 floats
        The axis point ``c0`` at t = 0 [m].
    initial_angle : float
        Rotation ``theta0`` about +y applied at t = 0 [rad] (:func:`initial_angle_for`).

    Returns
    -------
    soilbin.dem.kinematics.KinematicsTranslationRotation
    """
    from soilbin.dem.kinematics import KinematicsTranslationRotation

    c0 = tuple(float(a) for a in np.asarray(axis_start, float).reshape(3))
    return KinematicsTranslationRotation(
        velocity=(kin.forward_speed_m_per_s, 0.0, 0.0), axis=ROLLER_AXIS, point=c0,
        angular_speed=kin.angular_velocity_rad_per_s, initial_angle=float(initial_angle))


def mesh_at_axis(mesh, axis_start, *, name: str | None = None):
    """A blade-frame mesh (trimesh or TriangleMesh) shifted to ``axis_start``, as TriangleMesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh or soilbin.dem.meshes.TriangleMesh
        Mesh in the blade frame (rotation axis = y through the origin) [m].
    axis_start : sequence of 3 floats
        Axis point at t = 0 [m].
    name : str, optional
        Name of the returned mesh.

    Returns
    -------
    soilbin.dem.meshes.TriangleMesh
        Vertices ``X + axis_start`` [m], the body frame of :func:`roller_motion`.
    """
    from soilbin.dem.meshes import TriangleMesh, mesh_from_arrays

    if isinstance(mesh, TriangleMesh):
        verts, tris, default = mesh.vertices, mesh.triangles, mesh.name
    else:
        verts, tris = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
        default = str(getattr(mesh, "metadata", {}).get("name", "blade"))
    shifted = np.asarray(verts, float) + np.asarray(axis_start, float).reshape(1, 3)
    return mesh_from_arrays(vertices=shifted, triangles=tris, name=name or default)
