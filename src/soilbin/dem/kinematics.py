"""Prescribed motion of meshes, declared as data.

A mesh's vertices are given at their ``t = 0`` place. Its motion is one of the models
below (a TOML table with ``kind = ...``); :func:`pose_at` gives the rigid pose
``x(t) = R(t) X + d(t)`` of a material point ``X`` (its position at t = 0) and
:func:`velocity_at` the velocity of the material point that is at ``x`` at time ``t``:
``v = v_axis + omega x (x - c(t))``, with ``c(t)`` the moving point of the axis.

=====================  ========================================================
``fixed``              does not move
``translation``        moves at a constant velocity (from ``start_time``)
``rotation``           turns about a fixed axis through a point at a constant rate
``translation_rotation``  turns about an axis whose point moves at a constant
                       velocity (a rotary tiller moving forward while spinning)
``tilt``               turns about a fixed axis at a constant rate from
                       ``start_time`` until it reaches ``max_angle``, then stays
                       (the tilting plate of the slip test)
=====================  ========================================================

Angles are radians and rates rad/s (convert rpm with :func:`soilbin.units.rpm_to_rad_per_s`).
"""

from __future__ import annotations

import functools
import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator

import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)
from soilbin.config import ConfigModel, field
from soilbin.dem.kernel_args import readonly_view

from numba import njit  # noqa: E402  isort: skip

Vector = tuple[float, float, float]


def _unit(axis: Vector) -> Vector:
    n = math.sqrt(sum(a * a for a in axis))
    if not n > 0:
        raise ValueError(f"axis {axis} has zero length; give a direction")
    return (axis[0] / n, axis[1] / n, axis[2] / n)


class KinematicsFixed(ConfigModel):
    """A mesh that does not move."""

    kind: Literal["fixed"] = "fixed"


class KinematicsTranslation(ConfigModel):
    """Translation at a constant velocity, from ``start_time`` on (at rest before)."""

    kind: Literal["translation"] = "translation"
    velocity: Vector = field(..., unit="m/s", description="velocity of every point")
    start_time: float = field(0.0, unit="s", ge=0,
                              description="when the motion starts (at rest before)")


class KinematicsRotation(ConfigModel):
    """Rotation at a constant rate about a fixed axis through a point."""

    kind: Literal["rotation"] = "rotation"
    axis: Vector = field(..., description="axis direction (normalised; right-hand rule)")
    point: Vector = field((0.0, 0.0, 0.0), unit="m", description="a point of the axis")
    angular_speed: float = field(..., unit="rad/s", description="rotation rate")
    initial_angle: float = field(0.0, unit="rad", description="angle turned at t = 0")

    _normalise = field_validator("axis")(lambda cls, v: _unit(v))


class KinematicsTranslationRotation(ConfigModel):
    """Rotation at a constant rate about an axis that moves at a constant velocity."""

    kind: Literal["translation_rotation"] = "translation_rotation"
    velocity: Vector = field(..., unit="m/s", description="velocity of the axis")
    axis: Vector = field(..., description="axis direction (normalised; right-hand rule)")
    point: Vector = field((0.0, 0.0, 0.0), unit="m", description="axis point at t = 0")
    angular_speed: float = field(..., unit="rad/s", description="rotation rate")
    initial_angle: float = field(0.0, unit="rad", description="angle turned at t = 0")

    _normalise = field_validator("axis")(lambda cls, v: _unit(v))


class KinematicsTilt(ConfigModel):
    """Tilt about a fixed axis at a constant rate, from ``start_time`` up to ``max_angle``."""

    kind: Literal["tilt"] = "tilt"
    axis: Vector = field(..., description="tilt axis direction (normalised)")
    point: Vector = field((0.0, 0.0, 0.0), unit="m", description="a point of the axis")
    angular_speed: float = field(..., unit="rad/s", gt=0, description="tilt rate")
    max_angle: float = field(..., unit="rad", gt=0, le=math.pi, description="final angle")
    start_time: float = field(0.0, unit="s", ge=0, description="when the tilt starts")

    _normalise = field_validator("axis")(lambda cls, v: _unit(v))


MeshKinematics = Annotated[
    KinematicsFixed | KinematicsTranslation | KinematicsRotation
    | KinematicsTranslationRotation | KinematicsTilt,
    Field(discriminator="kind")]
"""Any mesh motion; pick the model by its ``kind`` key."""


class MeshMotion(ConfigModel):
    """A TOML table holding one motion: ``[motion]`` with ``kind = "..."``."""

    motion: MeshKinematics


IDENTITY_ROTATION = readonly_view(np.eye(3))
"""The rotation of every fixed or translating mesh (one shared read-only array) [-]: a
lifting cylinder takes its pose at every step, so no small arrays are made for it."""
ZERO_VECTOR = readonly_view(np.zeros(3))
"""A shared read-only zero vector (no translation, velocity or axis point) [m, m/s]."""


@functools.lru_cache(maxsize=256)
def _rodrigues_terms(axis: Vector) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """I, K (the cross-product matrix of the unit ``axis``) and K K, read-only: built
    once per axis, since a turning mesh is posed at every step (they cost 3 of the
    matrix's 4.4 us)."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return readonly_view(np.eye(3)), readonly_view(K), readonly_view(K @ K)


def _axis_angle_matrix(axis: Vector, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix of ``angle`` [rad] about the unit ``axis``."""
    eye, K, KK = _rodrigues_terms(tuple(axis))
    return eye + math.sin(angle) * K + (1 - math.cos(angle)) * KK


def _angle_and_rate(kin, time: float) -> tuple[float, float]:
    """Rotation angle [rad] and rate [rad/s] at ``time`` [s]."""
    if isinstance(kin, KinematicsTilt):
        if time <= kin.start_time:
            return 0.0, 0.0
        angle = kin.angular_speed * (time - kin.start_time)
        if angle >= kin.max_angle:
            return kin.max_angle, 0.0
        return angle, kin.angular_speed
    return kin.initial_angle + kin.angular_speed * time, kin.angular_speed


def pose_at(kinematics: MeshKinematics, *, time: float) -> tuple[np.ndarray, np.ndarray]:
    """Rigid pose of the mesh at ``time``: ``x = R X + d``.

    Parameters
    ----------
    kinematics : MeshKinematics
        The declared motion.
    time : float
        Simulation time [s].

    Returns
    -------
    rotation : ndarray of shape (3, 3)
        ``R(t)`` [-] (:data:`IDENTITY_ROTATION`, read-only, for a fixed or translating
        mesh).
    translation : ndarray of shape (3,)
        ``d(t)`` [m].
    """
    if isinstance(kinematics, KinematicsFixed):
        return IDENTITY_ROTATION, ZERO_VECTOR
    if isinstance(kinematics, KinematicsTranslation):
        moving = max(0.0, time - kinematics.start_time)
        return IDENTITY_ROTATION, np.asarray(kinematics.velocity, float) * moving
    angle, _ = _angle_and_rate(kinematics, time)
    R = _axis_angle_matrix(kinematics.axis, angle)
    p = np.asarray(kinematics.point, float)
    d = p - R @ p
    if isinstance(kinematics, KinematicsTranslationRotation):
        d = d + np.asarray(kinematics.velocity, float) * time
    return R, d


def rigid_motion_at(kinematics: MeshKinematics, *, time: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocity field of the mesh at ``time``: ``v(x) = v0 + omega x (x - c)``.

    Returns
    -------
    linear_velocity : ndarray of shape (3,)
        ``v0``, velocity of the axis point ``c`` [m/s].
    angular_velocity : ndarray of shape (3,)
        ``omega`` [rad/s].
    axis_point : ndarray of shape (3,)
        ``c(t)``, the current position of the axis point [m].
    """
    zero = ZERO_VECTOR
    if isinstance(kinematics, KinematicsFixed):
        return zero, zero, zero
    if isinstance(kinematics, KinematicsTranslation):
        if time < kinematics.start_time:
            return zero, zero, zero
        return np.asarray(kinematics.velocity, float), zero, zero
    _, rate = _angle_and_rate(kinematics, time)
    omega = rate * np.asarray(kinematics.axis, float)
    c = np.asarray(kinematics.point, float)
    v0 = zero
    if isinstance(kinematics, KinematicsTranslationRotation):
        v0 = np.asarray(kinematics.velocity, float)
        c = c + v0 * time
    return v0, omega, c


def velocity_at(kinematics: MeshKinematics, *, time: float, points: np.ndarray) -> np.ndarray:
    """Velocity of the mesh's material points that are at ``points`` at ``time``.

    Parameters
    ----------
    kinematics : MeshKinematics
        The declared motion.
    time : float
        Simulation time [s].
    points : ndarray of shape (n, 3) or (3,)
        Current world positions of the material points [m].

    Returns
    -------
    ndarray of the shape of ``points``
        Velocities [m/s].
    """
    v0, omega, c = rigid_motion_at(kinematics, time=time)
    x = np.asarray(points, float)
    return v0 + np.cross(omega, x - c)


@njit(error_model="numpy", cache=True)
def rigid_point_velocity(px, py, pz, vx, vy, vz, wx, wy, wz, cx, cy, cz):
    """Velocity ``v0 + omega x (p - c)`` of a point of a rigid body (scalar kernel form).

    Parameters
    ----------
    px, py, pz : float
        The point, world frame [m].
    vx, vy, vz : float
        Velocity of the reference point ``c`` [m/s].
    wx, wy, wz : float
        Angular velocity [rad/s].
    cx, cy, cz : float
        Reference point [m].
    """
    rx, ry, rz = px - cx, py - cy, pz - cz
    return vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx
