"""Triangle meshes: the one-contact rule, primitives, loading, broad phase."""

import math

import numpy as np
import pytest

from soilbin.dem.meshes import (
    FEATURE_EDGE,
    FEATURE_FACE,
    FEATURE_VERTEX,
    mesh_box,
    mesh_cylinder,
    mesh_from_arrays,
    mesh_frustum,
    mesh_grid_build,
    mesh_grid_candidates,
    mesh_load,
    mesh_plate,
    sphere_mesh_contacts,
)
from soilbin.errors import InputError

R = 0.006          # sphere radius [m]
MASS = 2600 * 4 / 3 * math.pi * R ** 3
G = 9.81
STIFFNESS = 1e5    # linear spring for the force check [N/m]


def plate_positions(mesh):
    """Sphere positions over a plate: every vertex, every edge midpoint, every centroid,
    and random points."""
    v = mesh.vertices
    rng = np.random.default_rng(1)
    lo, hi = v.min(axis=0) * 0.95, v.max(axis=0) * 0.95
    random = np.column_stack([rng.uniform(lo[0], hi[0], 200), rng.uniform(lo[1], hi[1], 200),
                              np.zeros(200)])
    inner = np.all(np.abs(v[:, :2]) < np.abs(v[:, :2]).max(axis=0) - 1e-9, axis=1)
    mids = v[mesh.edge_vertices].mean(axis=1)
    return np.concatenate([v[inner], mids, v[mesh.triangles].mean(axis=1), random])


def test_flat_plate_of_200_triangles_gives_one_contact_everywhere():
    plate = mesh_plate(size_x=0.2, size_y=0.2, cell_count_x=10, cell_count_y=10)
    assert plate.triangle_count == 200
    overlap = MASS * G / STIFFNESS  # the static overlap of a linear spring under the weight
    kinds = set()
    for xy in plate_positions(plate):
        centre = np.array([xy[0], xy[1], R - overlap])
        c = sphere_mesh_contacts(centre=centre, radius=R, mesh=plate)
        assert len(c.overlaps) == 1, f"{len(c.overlaps)} contacts at {xy}"
        force = STIFFNESS * (c.overlaps[:, None] * c.normals).sum(axis=0)
        # exactly one contact with the plane's normal and overlap: the force equals the
        # weight to round-off; the tolerance is 1 %
        assert force[2] == pytest.approx(MASS * G, rel=1e-9)
        np.testing.assert_allclose(force[:2], 0.0, atol=1e-9 * MASS * G)
        kinds.add(int(c.kinds[0]))
    assert kinds == {FEATURE_FACE, FEATURE_EDGE, FEATURE_VERTEX}  # all three were exercised


def test_plate_triangles_each_report_alone_would_double_count():
    # the rule matters: at a vertex of the plate, 6 (or 3) triangles are in range
    plate = mesh_plate(size_x=0.2, size_y=0.2, cell_count_x=10, cell_count_y=10)
    inner = plate.vertices[np.argmin(np.linalg.norm(plate.vertices, axis=1))]
    d = np.linalg.norm(plate.vertices[plate.triangles].mean(axis=1) - inner, axis=1)
    near = np.sum(d < 0.02)
    assert near >= 3
    c = sphere_mesh_contacts(centre=inner + [0, 0, R * 0.99], radius=R, mesh=plate)
    assert len(c.overlaps) == 1 and c.kinds[0] == FEATURE_VERTEX


def test_plate_outer_edge_and_corner_normals_tilt():
    plate = mesh_plate(size_x=0.2, size_y=0.2, cell_count_x=10, cell_count_y=10)
    # sphere beside the outer edge x = 0.1, centre 3 mm out and 3 mm up
    c = sphere_mesh_contacts(centre=np.array([0.103, 0.005, 0.003]), radius=R, mesh=plate)
    assert len(c.overlaps) == 1 and c.kinds[0] == FEATURE_EDGE
    np.testing.assert_allclose(c.normals[0], [1 / math.sqrt(2), 0, 1 / math.sqrt(2)],
                               atol=1e-12)
    assert c.overlaps[0] == pytest.approx(R - 0.003 * math.sqrt(2), rel=1e-12)
    # beyond a corner
    c = sphere_mesh_contacts(centre=np.array([0.102, 0.102, 0.001]), radius=R, mesh=plate)
    assert len(c.overlaps) == 1 and c.kinds[0] == FEATURE_VERTEX
    np.testing.assert_allclose(c.points[0], [0.1, 0.1, 0.0], atol=1e-15)


def test_convex_ridge_gives_one_edge_contact_concave_valley_two_faces():
    # two triangles strips folded along the y axis at +-30 degrees
    s = math.sin(math.radians(30))
    co = math.cos(math.radians(30))
    for sign, expected in ((-1, 1), (1, 2)):   # ridge (roof) then valley (V)
        verts = np.array([[0, -0.05, 0], [0, 0.05, 0], [0.05 * co, -0.05, sign * 0.05 * s],
                          [0.05 * co, 0.05, sign * 0.05 * s], [-0.05 * co, -0.05, sign * 0.05 * s],
                          [-0.05 * co, 0.05, sign * 0.05 * s]])
        tris = np.array([[0, 2, 3], [0, 3, 1], [0, 1, 5], [0, 5, 4]])
        mesh = mesh_from_arrays(vertices=verts, triangles=tris)
        centre = np.array([0.0, 0.0, 0.0055 if sign < 0 else 0.0055 / co])
        c = sphere_mesh_contacts(centre=centre, radius=R, mesh=mesh)
        assert len(c.overlaps) == expected
        if expected == 1:   # the ridge line itself, normal straight up
            assert c.kinds[0] == FEATURE_EDGE
            np.testing.assert_allclose(c.normals[0], [0, 0, 1], atol=1e-12)
            assert c.overlaps[0] == pytest.approx(R - 0.0055, rel=1e-12)
        else:               # one face contact on each flank, normals along the face normals
            assert set(c.kinds.tolist()) == {FEATURE_FACE}
            np.testing.assert_allclose(sorted(c.normals[:, 0]), [-s, s], atol=1e-12)
            np.testing.assert_allclose(c.overlaps, R - 0.0055, rtol=1e-9)


def test_sphere_in_trough_corner_touches_three_walls():
    trough = mesh_box(lower=(0, 0, 0), upper=(0.3, 0.2, 0.1), open_top=True)
    assert trough.triangle_count == 10
    c = sphere_mesh_contacts(centre=np.array([0.005, 0.005, 0.005]), radius=R, mesh=trough)
    assert len(c.overlaps) == 3
    # one contact per wall, each along its wall normal (x, y and z)
    assert sorted(np.argmax(np.abs(c.normals), axis=1).tolist()) == [0, 1, 2]
    np.testing.assert_allclose(np.abs(c.normals).max(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(c.overlaps, 0.001, rtol=1e-9)
    # inward normals of the trough: the floor faces +z
    floor = np.abs(trough.triangle_normals[:, 2]) > 0.5
    assert np.all(trough.triangle_normals[floor, 2] > 0)


def test_closed_box_corner_from_outside_one_vertex_contact():
    box = mesh_box(lower=(0, 0, 0), upper=(0.1, 0.1, 0.1))
    assert box.is_closed and box.triangle_count == 12
    assert np.all(np.einsum("ij,ij->i", box.triangle_normals,
                            box.vertices[box.triangles].mean(axis=1) - 0.05) > 0)  # outward
    d = 0.003
    c = sphere_mesh_contacts(centre=np.array([-d, -d, -d]), radius=R, mesh=box)
    assert len(c.overlaps) == 1 and c.kinds[0] == FEATURE_VERTEX
    assert c.overlaps[0] == pytest.approx(R - d * math.sqrt(3), rel=1e-12)
    # above the middle of a face diagonal (shared by the face's two triangles)
    c = sphere_mesh_contacts(centre=np.array([0.05, 0.05, 0.104]), radius=R, mesh=box)
    assert len(c.overlaps) == 1
    np.testing.assert_allclose(c.normals[0], [0, 0, 1], atol=1e-12)


def test_cylinder_and_funnel_primitives():
    cyl = mesh_cylinder(radius=0.05, height=0.1, segment_count=64)
    assert cyl.triangle_count == 128 and not cyl.is_closed
    radial = np.linalg.norm(cyl.vertices[:, :2], axis=1)
    np.testing.assert_allclose(radial, 0.05)
    # inward normals
    mid = cyl.vertices[cyl.triangles].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", cyl.triangle_normals[:, :2], mid[:, :2]) < 0)
    # a sphere inside touching the middle of a facet: one contact; overlap against the
    # facet's distance from the axis (the apothem)
    apothem = 0.05 * math.cos(math.pi / 64)
    u = np.array([math.cos(math.pi / 64), math.sin(math.pi / 64), 0.0])
    c = sphere_mesh_contacts(centre=(apothem - 0.005) * u + [0, 0, 0.05], radius=R, mesh=cyl)
    assert len(c.overlaps) == 1
    assert c.overlaps[0] == pytest.approx(0.001, rel=1e-9)
    # on the line where two facets meet (a concave crease) the sphere touches both facets
    c = sphere_mesh_contacts(centre=np.array([0.05 - 0.0055, 0, 0.05]), radius=R, mesh=cyl)
    assert len(c.overlaps) == 2 and set(c.kinds.tolist()) == {FEATURE_FACE}
    funnel = mesh_frustum(radius_bottom=0.01, radius_top=0.05, height=0.08, segment_count=32)
    assert funnel.vertices[:, 2].max() == pytest.approx(0.08)
    np.testing.assert_allclose(np.linalg.norm(funnel.vertices[:32, :2], axis=1), 0.01)


def test_bad_arrays_and_primitives_are_input_errors():
    with pytest.raises(InputError, match="zero area"):
        mesh_from_arrays(vertices=np.zeros((3, 3)), triangles=[[0, 1, 2]])
    with pytest.raises(InputError, match="indices"):
        mesh_from_arrays(vertices=np.eye(3), triangles=[[0, 1, 5]])
    with pytest.raises(InputError, match="upper"):
        mesh_box(lower=(0, 0, 0), upper=(1, -1, 1))
    with pytest.raises(InputError, match="radii"):
        mesh_frustum(radius_bottom=0, radius_top=1, height=1)


def test_load_stl_and_obj_with_units(tmp_path):
    import trimesh

    box = trimesh.creation.box(extents=(100.0, 50.0, 20.0))   # in mm
    stl = tmp_path / "tool.stl"
    box.export(stl)
    mesh = mesh_load(stl, length_unit="mm")
    assert mesh.triangle_count == 12 and mesh.is_closed   # STL soup merged into topology
    np.testing.assert_allclose(np.ptp(mesh.vertices, axis=0), [0.1, 0.05, 0.02], rtol=1e-6)
    obj = tmp_path / "tool.obj"
    box.export(obj)
    assert mesh_load(obj, length_unit="m").vertices.max() == pytest.approx(50.0)


def test_load_errors(tmp_path):
    with pytest.raises(InputError, match="no such mesh file"):
        mesh_load(tmp_path / "none.stl", length_unit="mm")
    bad = tmp_path / "bad.stl"
    bad.write_bytes(b"\x00garbage" * 3)
    with pytest.raises(InputError, match="bad.stl"):
        mesh_load(bad, length_unit="mm")
    pts = tmp_path / "points.obj"
    pts.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(InputError, match="no triangles"):
        mesh_load(pts, length_unit="m")
    with pytest.raises(InputError, match="length_unit"):
        mesh_load(pts, length_unit="cm")
    other = tmp_path / "mesh.ply"
    other.write_text("ply\n")
    with pytest.raises(InputError, match=".stl or .obj"):
        mesh_load(other, length_unit="m")


def _ascii_stl(*triangles: str) -> str:
    facets = "".join("facet normal 0 0 1\nouter loop\n"
                     + "".join(f"vertex {v}\n" for v in t.split(","))
                     + "endloop\nendfacet\n" for t in triangles)
    return f"solid a\n{facets}endsolid a\n"


@pytest.mark.parametrize(("triangles", "says"), [
    (["0 0 0,1 0 0,2 0 0", "0 0 0,0 1 0,0 2 0"],
     "all 2 triangles are degenerate (zero area)"),
    (["0 0 0,1 0 nan,2 1 0", "0 0 0,1 0 0,0 1 0"],
     "non-finite coordinates (NaN or inf) in 1 of 2 triangles"),
    (["0 0 0,1 0 inf,2 1 0"], "non-finite coordinates (NaN or inf) in 1 of 1 triangles"),
])
def test_degenerate_or_non_finite_stl_says_so(tmp_path, triangles, says):
    """An STL of only degenerate triangles gave "need vertices of shape (nv, 3) and at
    least one triangle ...; got (0, 3) and (0, 3)"; a NaN coordinate gave "the file holds
    no triangles (a point cloud, lines or an empty file?)"."""
    path = tmp_path / "tool.stl"
    path.write_text(_ascii_stl(*triangles))
    with pytest.raises(InputError) as info:
        mesh_load(path, length_unit="m")
    assert str(info.value).startswith(f"{path}: {says}")


def test_degenerate_triangles_beside_good_ones_are_dropped(tmp_path):
    path = tmp_path / "tool.stl"
    path.write_text(_ascii_stl("0 0 0,1 0 0,0 1 0", "0 0 0,1 0 0,2 0 0"))
    assert mesh_load(path, length_unit="m").triangle_count == 1


def test_broad_phase_equals_brute_force_and_lists_each_triangle_once():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    mesh = mesh_from_arrays(vertices=sphere.vertices, triangles=sphere.faces)
    grid = mesh_grid_build(mesh, cell_size=0.015)
    rng = np.random.default_rng(2)
    n = 2000
    centres = rng.uniform(-0.12, 0.12, (n, 3))
    radii = rng.uniform(0.002, 0.008, n)
    skin = 0.001
    # a pose: the mesh turned and shifted
    angle = 0.7
    rot = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0],
                    [0, 0, 1]])
    trans = np.array([0.01, -0.02, 0.005])
    start, ids = mesh_grid_candidates(grid, centres=centres, radii=radii, skin=skin,
                                      rotation=rot, translation=trans)
    body = (centres - trans) @ rot   # R^T (x - d), row-wise
    tlo, thi = grid.triangle_lower, grid.triangle_upper
    for i in range(n):
        reach = radii[i] + skin
        brute = np.flatnonzero(np.all((thi >= body[i] - reach) & (tlo <= body[i] + reach),
                                      axis=1))
        got = ids[start[i]:start[i + 1]]
        assert len(got) == len(set(got.tolist())), "a triangle listed twice"
        assert sorted(got.tolist()) == brute.tolist()


def test_cutoff_rejects_only_triangles_beyond_it():
    """``triangle_closest_feature`` with a cutoff skips the edge tests only where the
    exact distance is above the cutoff, and otherwise returns the exact result."""
    from soilbin.dem.meshes import triangle_closest_feature

    rng = np.random.default_rng(4)
    m = mesh_from_arrays(vertices=rng.normal(size=(120, 3)),
                         triangles=np.arange(120).reshape(40, 3))
    skipped = 0
    for p in rng.normal(scale=1.5, size=(3000, 3)):
        tri = int(rng.integers(len(m.triangles)))
        exact = triangle_closest_feature(*p, m.vertices, m.triangles, m.triangle_edges,
                                         m.edge_vertices, tri)
        cutoff2 = float(rng.uniform(0.0, 2.0)) ** 2
        cut = triangle_closest_feature(*p, m.vertices, m.triangles, m.triangle_edges,
                                       m.edge_vertices, tri, cutoff2)
        if cut[0] == -1:
            skipped += 1
            assert exact[5] > cutoff2 and cut[5] <= exact[5] * (1 + 1e-12)
        else:
            assert cut == exact
    assert skipped > 300


def test_unmerged_coincident_vertices_are_merged_to_one_contact():
    """Two triangles of a plate given with their own copies of the diagonal's vertices (a
    triangle soup): merged, a sphere over the diagonal feels one contact, not two."""
    soup = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 1e-12], [0, 1, 0]],
                    float) * 0.1
    mesh = mesh_from_arrays(vertices=soup, triangles=np.array([[0, 1, 2], [3, 4, 5]]))
    assert mesh.vertex_count == 4
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3]])
    contacts = sphere_mesh_contacts(centre=np.array([0.05, 0.05, 0.004]), radius=0.005,
                                    mesh=mesh)
    assert len(contacts.overlaps) == 1 and contacts.kinds.tolist() == [FEATURE_EDGE]
    # a mesh without coincident vertices keeps them as given
    plate = mesh_plate(size_x=0.1, size_y=0.1, cell_count_x=3, cell_count_y=2)
    again = mesh_from_arrays(vertices=plate.vertices, triangles=plate.triangles)
    np.testing.assert_array_equal(again.vertices, plate.vertices)
    np.testing.assert_array_equal(again.triangles, plate.triangles)


def test_sphere_created_overlapping_a_mesh_is_refused():
    """As for plane walls: a sphere created 80 % of its radius into a fixed mesh plate is
    refused at finalize (before: accepted, and the run blew up at step 1054); one resting
    within the tolerance, or any with a looser ``overlap_tolerance``, is accepted."""
    from soilbin.dem.model import DemModelBuilder
    from soilbin.materials import ContactPair, Material

    def scene(z, motion=None):
        b = DemModelBuilder()
        b.add_material(Material(name="s", density=2600.0, shear_modulus=5e7,
                                poisson_ratio=0.3))
        b.set_contact_pair("s", "s", ContactPair(restitution=0.5, static_friction=0.3))
        b.add_spheres(positions=[[0.05, 0, 0.02], [0, 0, z]], radii=0.005, material="s")
        b.add_wall_mesh(mesh_plate(size_x=0.2, size_y=0.2, name="floor"), material="s",
                        motion=motion)
        return b

    with pytest.raises(InputError, match=r"sphere 1 overlaps mesh 0 \('floor'\) by 80 % of "
                                         r"its radius at the start \(allowed: 1 %\)"):
        scene(0.001).finalize()
    scene(0.00496).finalize()  # 0.8 %
    scene(0.001).finalize(overlap_tolerance=0.9)
    # a moving mesh (a tool started cut into a bed on purpose) only warns
    from soilbin.dem.kinematics import KinematicsTranslation

    with pytest.warns(UserWarning, match=r"sphere 1 overlaps mesh 0 \('floor'\) by 80 %.*"
                                         r"moving mesh starts cut into spheres"):
        scene(0.001, KinematicsTranslation(velocity=(0.0, 0.0, -0.1))).finalize()
