"""The blade keeps the soil out: the tiny default sph-cut scene through its first bite.

With the penalty rule's stiffness alone (``soft_scale = 0``) the same 0.12 s had soil
centres inside the 8 mm blade (up to 4 at a sampled step), overlaps up to 14 mm
(r_c = 10 mm) and soil slung off at 10 m/s, three times the tip speed; each assertion
below failed then (measured 2026-12-24). With the soft constraint but the contact's
normal damping ratio at 0.1 (until 2026-12-24) soil struck by the blade bounced off it,
up to 4.66 m/s against the tip's 3.06 m/s; the speed assertions fail with it.
"""

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from soilbin.config import validate
from soilbin.dem.factory import _winding_inside  # the fills' inside test
from soilbin.sph.blade_contact import DAMPING_RATIO, BladeContact
from soilbin.sph.scene import CutScene, build_cut, scaled_scene
from soilbin.tillage.blades import flat_blade
from soilbin.units import m_per_h_to_m_per_s, rpm_to_rad_per_s


def test_no_soil_enters_the_blade_and_none_is_slung_off():
    text = resources.files("soilbin.sph").joinpath("data", "default_scene.toml")
    scene = scaled_scene(validate(CutScene, tomllib.loads(text.read_text("utf-8")),
                                  source="default"), scale="tiny")
    setup = build_cut(scene)
    solver, state, blade = setup.solver, setup.state, setup.blade
    tri = blade.vertices[blade.faces]
    kin = scene.kinematics
    tip_radius = float(np.hypot(blade.vertices[:, 0], blade.vertices[:, 2]).max())
    tip_speed = (rpm_to_rad_per_s(kin.rotation_rpm) * tip_radius
                 + m_per_h_to_m_per_s(kin.forward_speed_m_per_h))  # 3.06 m/s
    soil = setup.model.kind == 0
    solver.start(state)
    overlap, fastest, fastest_touching, inside, touching = 0.0, 0.0, 0.0, 0, 0
    while state.time < 0.12:
        x_contact = state.x.copy()  # where the step's contact saw the soil
        solver.step(state)
        force = np.linalg.norm(solver._acc_contact, axis=1)
        near = np.flatnonzero(force > 0.0)
        if near.size:  # r_c - d for a centre outside (none inside, checked below)
            d = np.linalg.norm(x_contact[near] - blade._point[near], axis=1)
            overlap = max(overlap, float(blade.contact_radius - d.min()))
        speed = np.linalg.norm(state.v, axis=1)
        fastest = max(fastest, float(speed[soil].max()))
        if (force > 0.0).any():
            fastest_touching = max(fastest_touching, float(speed[force > 0.0].max()))
        if state.step % 10 == 0:
            touching += near.size
            if near.size:
                rot, centre = blade.pose(state.time)
                local = (state.x[near] - centre) @ rot
                inside = max(inside, int(_winding_inside(local, tri).sum()))
    assert touching > 500  # the blade did bite (about 1 000 sampled contacts)
    assert inside == 0
    # the overlap r_c - d stays well under the contact radius (2.35 mm of 10 mm measured;
    # 2.98 mm with the damping ratio 0.1)
    assert overlap < 0.5 * blade.contact_radius
    # no soil the blade touches moves faster than the blade's fastest point (2.59 m/s
    # measured; 4.66 m/s with the damping ratio 0.1 used until 2026-12-24: rebounds)
    assert fastest_touching < tip_speed
    # nor does any soil by much (3.36 m/s measured, one particle squeezed out for two
    # steps; 4.66 m/s, 51 particles over the tip speed, with the damping ratio 0.1)
    assert fastest < 1.25 * tip_speed


def _struck_particle_speed(damping_ratio=None):
    """Speed [m/s] at which a soil particle at rest leaves a flat blade that strikes it
    face-on at 1 m/s (contact only: no soil around it, no gravity)."""
    dx, speed, m = 0.02, 1.0, 0.01  # the tiny scene's spacing and particle mass
    mesh = flat_blade(width=0.2, length=0.2, thickness=0.008, rake_angle=math.pi / 2)
    extra = {} if damping_ratio is None else {"damping_ratio": damping_ratio}
    blade = BladeContact(vertices=mesh.vertices, faces=mesh.faces, centre=(0, 0, 0),
                         velocity=(speed, 0, 0), axis=(0, 1, 0), angular_speed=0.0,
                         initial_angle=0.0, spacing=dx, mass=m, bulk_modulus=0.83e6, dim=3,
                         time_step=1.5e-4, **extra)
    # just ahead of the front face (x = 0), out of reach
    x = np.array([[0.5 * dx + 0.002, 0.0, 0.1]])
    v, f = np.zeros((1, 3)), np.zeros((1, 3))
    kind, mass = np.zeros(1, np.int8), np.full(1, m)
    dt, t, touched = blade.time_step_limit(), 0.0, False
    for _ in range(20_000):
        blade.contact_forces(x=x, v=v, mass=mass, kind=kind, time=t, dt=dt, out=f)
        if f.any():
            touched = True
        elif touched:
            break
        v += f / m * dt
        x += v * dt
        t += dt
    assert touched and not f.any()  # struck, and let go
    return float(v[0, 0]) / speed


def test_struck_soil_does_not_bounce_off_the_blade():
    """A particle struck by the blade leaves it at (1 + e) times the blade speed. With
    the damping ratio 0.1 used until 2026-12-24, e = 0.74 (1.74 measured here): the soil
    of the tiny default scene then bounced off the blade face at up to 2.6 m/s and 51
    particles outran the blade's fastest point (up to 4.66 m/s against 3.06). Critical
    damping, the default now, gives e = 0.14."""
    assert BladeContact.__init__.__kwdefaults__["damping_ratio"] == DAMPING_RATIO == 1.0
    assert CutScene().contact.damping_ratio == DAMPING_RATIO
    out = _struck_particle_speed()
    assert 1.0 < out < 1.2
    assert _struck_particle_speed(0.1) > 1.7  # the old rebound, for contrast


def test_the_scene_damping_ratio_reaches_the_blade():
    scene = CutScene.model_validate({"contact": {"damping_ratio": 0.3}})
    setup = build_cut(scaled_scene(scene, scale="tiny"))
    assert setup.blade.damping_ratio == 0.3
    # the tiny 150 mm bin in 20 mm cells is built 160 mm high: the surface, the blade's
    # depth, the layers and the initial stress all count from that top (they counted
    # from 150 mm, 10 mm under the top row's top, before 2026-12-25)
    assert setup.surface == pytest.approx(0.16)
    verts = setup.blade.vertices
    tip_radius = float(np.hypot(verts[:, 0], verts[:, 2]).max())
    assert setup.blade.centre0[2] == pytest.approx(0.16 - 0.1 + tip_radius)
    soil = setup.model.kind == 0
    z = setup.state.x[:, 2]
    top = soil & np.isclose(z, z[soil].max())
    assert z[soil].max() == pytest.approx(0.15)
    assert setup.state.stress[top, 2] == pytest.approx(-1250.0 * 9.81 * 0.01)
    assert all(mask.any() for mask in setup.layer_masks.values())
