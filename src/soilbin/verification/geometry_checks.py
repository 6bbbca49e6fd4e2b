"""Verification checks of the DEM geometry: clump mass properties, rigid rotation, meshes.

Each check is a zero-argument function returning :func:`soilbin.verification.compare`;
``soilbin verify`` runs them and the test suite asserts they pass.
"""

from __future__ import annotations

import math

import numpy as np

from soilbin.verification import CheckResult, compare, named

_R = 0.006     # sphere radius of reference template (b) [m]
_D = 0.004     # its centre distance [m]
_RHO = 2600.0  # solid density [kg/m^3]


def _two_sphere_exact() -> tuple[float, float, float]:
    """Closed-form volume and principal inertia (unit density) of two overlapping spheres.

    The union is two mirror copies of one sphere cut by the mid-plane; integrating discs
    ``rho^2 = r^2 - (x - d/2)^2`` over ``x in [0, d/2 + r]`` gives polynomials in x.
    """
    from numpy.polynomial import Polynomial as P

    a = _D / 2
    rho2 = _R * _R - P([-a, 1.0]) ** 2
    x = P([0.0, 1.0])

    def integral(p):
        q = p.integ()
        return q(a + _R) - q(0.0)

    v = 2 * integral(math.pi * rho2)
    ixx = 2 * integral(0.5 * math.pi * rho2 ** 2)
    iyy = 2 * integral(0.25 * math.pi * rho2 ** 2 + math.pi * rho2 * x ** 2)
    return v, ixx, iyy


@named("clump-two-sphere-mass")
def clump_two_sphere_mass() -> CheckResult:
    """Mass of reference template (b) from the union integral vs the sphere-cap formula."""
    from soilbin.dem.clumps import clump_mass_properties, template_two_sphere

    props = clump_mass_properties(template_two_sphere(), density=_RHO)
    v, _, _ = _two_sphere_exact()
    return compare("clump-two-sphere-mass", props.mass, _RHO * v, 0.005, unit="kg",
                   source="issue 3: two-sphere union within 0.5 %; sphere-cap closed form")


@named("clump-two-sphere-inertia")
def clump_two_sphere_inertia() -> CheckResult:
    """Largest principal moment of template (b) vs the sphere-cap closed form."""
    from soilbin.dem.clumps import clump_mass_properties, template_two_sphere

    props = clump_mass_properties(template_two_sphere(), density=_RHO)
    _, _, iyy = _two_sphere_exact()
    return compare("clump-two-sphere-inertia", props.principal_moments[2], _RHO * iyy, 0.005,
                   unit="kg m^2", source="issue 3: within 0.5 %; disc integration of the union")


@named("clump-single-sphere-inertia")
def clump_single_sphere_inertia() -> CheckResult:
    """Moment of inertia of template (a) vs 2/5 m r^2."""
    from soilbin.dem.clumps import clump_mass_properties, template_single_sphere

    props = clump_mass_properties(template_single_sphere(), density=_RHO)
    m = _RHO * 4 / 3 * math.pi * _R ** 3
    return compare("clump-single-sphere-inertia", props.principal_moments[0], 0.4 * m * _R ** 2,
                   1e-4, unit="kg m^2", source="solid sphere: I = 2/5 m r^2")


@named("clump-symmetric-top-precession")
def clump_symmetric_top_precession() -> CheckResult:
    """Torque-free symmetric top: space precession rate of the symmetry axis is |L| / I1."""
    from soilbin.dem.clumps import quat_rotate, rigid_free_rotation

    i1, i3 = 2.0, 1.0
    q = (1.0, 0.0, 0.0, 0.0)
    L = (i1 * 0.3, 0.0, i3 * 5.0)
    rate = math.sqrt(L[0] ** 2 + L[2] ** 2) / i1
    dt = 2 * math.pi / rate / 2000
    Lhat = np.array(L) / np.linalg.norm(L)
    e1 = np.cross(Lhat, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(Lhat, e1)
    phases = []
    for _ in range(4000):
        *q, lx, ly, lz = rigid_free_rotation(*q, *L, i1, i1, i3, dt)
        L = (lx, ly, lz)
        e3 = np.array(quat_rotate(*q, 0.0, 0.0, 1.0))
        phases.append(math.atan2(e3 @ e2, e3 @ e1))
    t = dt * (np.arange(len(phases)) + 1)
    measured = abs(np.polyfit(t, np.unwrap(phases), 1)[0])
    return compare("clump-symmetric-top-precession", measured, rate, 1e-4, unit="rad/s",
                   source="Euler's equations, torque-free symmetric top (Goldstein 5.6)")


@named("mesh-flat-plate-single-contact-force")
def mesh_flat_plate_single_contact_force() -> CheckResult:
    """A weighted sphere over a vertex of a 200-triangle plate: one contact, force = weight.

    The sphere sits on a vertex shared by six triangles (the worst case for double
    counting); a linear spring k at the static overlap m g / k must return m g.
    """
    from soilbin.dem.meshes import mesh_plate, sphere_mesh_contacts

    plate = mesh_plate(size_x=0.2, size_y=0.2, cell_count_x=10, cell_count_y=10)
    mass = _RHO * 4 / 3 * math.pi * _R ** 3
    k = 1e5
    centre = np.array([0.0, 0.0, _R - mass * 9.81 / k])   # (0, 0) is an inner vertex
    c = sphere_mesh_contacts(centre=centre, radius=_R, mesh=plate)
    force = float((k * c.overlaps * c.normals[:, 2]).sum())
    return compare("mesh-flat-plate-single-contact-force", force, mass * 9.81, 0.01, unit="N",
                   source="issue 3: normal force on a many-triangle plate equals the weight to 1 %")


@named("mesh-flat-plate-edge-contact-force")
def mesh_flat_plate_edge_contact_force() -> CheckResult:
    """As the vertex check, with the sphere over an interior edge shared by two triangles."""
    from soilbin.dem.meshes import mesh_plate, sphere_mesh_contacts

    plate = mesh_plate(size_x=0.2, size_y=0.2, cell_count_x=10, cell_count_y=10)
    mass = _RHO * 4 / 3 * math.pi * _R ** 3
    k = 1e5
    centre = np.array([0.01, 0.0, _R - mass * 9.81 / k])   # middle of the edge y = 0
    c = sphere_mesh_contacts(centre=centre, radius=_R, mesh=plate)
    force = float((k * c.overlaps * c.normals[:, 2]).sum())
    return compare("mesh-flat-plate-edge-contact-force", force, mass * 9.81, 0.01, unit="N",
                   source="issue 3: normal force on a many-triangle plate equals the weight to 1 %")


@named("mesh-tiller-trochoid")
def mesh_tiller_trochoid() -> CheckResult:
    """A blade tip of a tiller moving at v and spinning at w: x(t) = v t + R cos(w t)."""
    from soilbin.dem.kinematics import KinematicsTranslationRotation, pose_at

    v, w, r = 0.5, 2 * math.pi * 3.0, 0.25
    kin = KinematicsTranslationRotation(velocity=(v, 0, 0), axis=(0, 0, 1), angular_speed=w)
    t = 0.37
    R, d = pose_at(kin, time=t)
    x = (R @ np.array([r, 0.0, 0.0]) + d)[0]
    return compare("mesh-tiller-trochoid", x, v * t + r * math.cos(w * t), 1e-12,
                   relative=False, unit="m", source="trochoid of a point on a rolling axis")


CHECKS = (
    clump_two_sphere_mass,
    clump_two_sphere_inertia,
    clump_single_sphere_inertia,
    clump_symmetric_top_precession,
    mesh_flat_plate_single_contact_force,
    mesh_flat_plate_edge_contact_force,
    mesh_tiller_trochoid,
)
