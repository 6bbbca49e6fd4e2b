"""A DEM run writes ParaView series of its spheres (with template ids) and posed meshes."""

import meshio
import numpy as np
import pytest

from soilbin.dem.clumps import template_two_sphere
from soilbin.dem.kinematics import KinematicsTranslation
from soilbin.dem.meshes import mesh_plate
from soilbin.dem.model import DemModelBuilder
from soilbin.dem.solver import SolverDEM
from soilbin.dem.vtk_output import StateVtkWriter
from soilbin.materials import ContactPair, Material


def test_writer_outputs_spheres_templates_and_moving_mesh(tmp_path):
    b = DemModelBuilder()
    b.add_material(Material(name="m", density=2500.0, youngs_modulus=1e7, poisson_ratio=0.3))
    b.set_contact_pair("m", "m", ContactPair(restitution=0.3, static_friction=0.5))
    b.add_spheres(positions=[[0.0, 0.0, 0.02]], radii=0.005, material="m")
    b.add_clumps(template=template_two_sphere(), positions=[[0.03, 0.0, 0.02]], material="m")
    b.add_wall_mesh(mesh_plate(size_x=0.2, size_y=0.2), material="m",
                    motion=KinematicsTranslation(velocity=(0.1, 0.0, 0.0)))
    model, state = b.finalize()
    writer = StateVtkWriter(model, tmp_path)
    writer(state)
    SolverDEM(model).run(state, steps=200, callback=writer, callback_every=100)
    frames = sorted(tmp_path.glob("particles_*.vtu"))
    assert len(frames) == 3 and (tmp_path / "particles.pvd").exists()
    last = meshio.read(frames[-1])
    assert np.array_equal(last.point_data["template_id"], [-1, 0, 0])
    np.testing.assert_allclose(last.points, state.position)
    plate = meshio.read(sorted(tmp_path.glob("plate_*.vtu"))[-1])
    # the plate moves at 0.1 m/s: its centre is at 0.1 t
    np.testing.assert_allclose(plate.points[:, 0].mean(), 0.1 * state.time, atol=1e-12)


def _area(face):
    """Area of a convex polygon given by its corners in order [m^2]."""
    return sum(0.5 * np.linalg.norm(np.cross(face[c] - face[0], face[c + 1] - face[0]))
               for c in range(1, len(face) - 1))


def test_plane_wall_faces_of_an_open_box_and_a_tilted_plane():
    from soilbin.dem.vtk_output import plane_wall_faces

    # an open unit box (floor and four sides) in the domain [-1, 2]^3: the floor is the
    # unit square, each side 1 m wide from the floor to the domain's top (2 m)
    points = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0]], float)
    normals = np.array([[0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float)
    faces = plane_wall_faces(points, normals, lo=(-1, -1, -1), hi=(2, 2, 2))
    assert [round(_area(f), 12) for f in faces] == [1.0, 2.0, 2.0, 2.0, 2.0]
    assert np.allclose(faces[0].min(axis=0), 0) and np.allclose(faces[0].max(axis=0), [1, 1, 0])
    # a diagonal plane through the unit domain's centre: a sqrt(2) x 1 rectangle
    n = np.array([[1.0, 1.0, 0.0]]) / np.sqrt(2.0)
    (face,) = plane_wall_faces(np.array([[0.5, 0.5, 0.5]]), n, lo=(0, 0, 0), hi=(1, 1, 1))
    assert _area(face) == pytest.approx(np.sqrt(2.0), rel=1e-12)
    # a wall that lies outside the domain has no face
    (none,) = plane_wall_faces(np.array([[0, 0, 5.0]]), np.array([[0, 0, 1.0]]), lo=(0, 0, 0),
                               hi=(1, 1, 1))
    assert len(none) == 0


def test_writer_outputs_the_plane_walls(tmp_path):
    from soilbin.benchcases.settling import build_settling

    model, state = build_settling(3)
    StateVtkWriter(model, tmp_path)(state)
    walls = meshio.read(tmp_path / "walls.vtu")
    index = walls.cell_data["wall_index"][0]
    assert sorted(set(index.tolist())) == list(range(model.wall_count))
    assert len(index) == 2 * model.wall_count  # every face a rectangle here: 2 triangles
    assert np.allclose(walls.cell_data["wall_normal"][0], model.wall_normal[index])
    # drawn around the particles, not up to the domain's far top (the blow-up limit)
    top = state.position[:, 2].max()
    assert walls.points[:, 2].max() < top + 0.2 * (top - state.position[:, 2].min())
    assert model.domain_hi[2] > top + 0.5


def test_walls_outside_the_scene_leave_no_unreadable_file(tmp_path):
    # a plane far above the particles has no face around them: no walls.vtu (a file of
    # no triangles would not read back), and the writer does not try again every frame
    b = DemModelBuilder()
    b.add_material(Material(name="m", density=2500.0, youngs_modulus=1e7, poisson_ratio=0.3))
    b.set_contact_pair("m", "m", ContactPair(restitution=0.3, static_friction=0.5))
    b.add_spheres(positions=[[0.0, 0.0, 0.02]], radii=0.005, material="m")
    b.add_wall_plane(point=(0.0, 0.0, 0.5), normal=(0.0, 0.0, -1.0), material="m")
    model, state = b.finalize()
    writer = StateVtkWriter(model, tmp_path)
    writer(state)
    writer(state)
    assert writer.walls is None and not (tmp_path / "walls.vtu").exists()
