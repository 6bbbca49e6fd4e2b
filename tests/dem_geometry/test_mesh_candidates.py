"""The CPU solver's mesh candidate lists: kept across Verlet builds, never missing a contact.

Spheres fly about at up to 2 m/s in a fixed open box (a mesh) with a turning paddle (a
second mesh). At every step each sphere's candidate list must hold every triangle whose
bounding box its own box (as wide as its diameter) overlaps at the current pose: the
triangles it could touch. The lists are gathered with slack (``soilbin.dem.geometry``), so
Verlet builds keep those of the paddle, near few spheres; the test checks that some
builds did, and that the spheres without candidates keep no contact key in either
history buffer.
"""

import numpy as np
import pytest

from soilbin.dem.geometry import (
    MESH_SLACK,
    REBUILD_SLACK,
    WIDE_REACH_FRACTION,
    MeshBody,
    MeshContactSet,
)
from soilbin.dem.kinematics import KinematicsRotation, KinematicsTranslation
from soilbin.dem.meshes import mesh_box, mesh_from_arrays, mesh_grid_candidates, mesh_plate
from soilbin.dem.model import DemModelBuilder
from soilbin.dem.solver import SolverDEM
from soilbin.materials import ContactPair, Material

R = 0.005  # sphere radius [m]


def _flying_spheres_in_a_box():
    rng = np.random.default_rng(7)
    b = DemModelBuilder(normal_model="hertz_mindlin")
    b.add_material(Material(name="m", density=2600.0, youngs_modulus=5e6, poisson_ratio=0.3))
    b.set_contact_pair("m", "m", ContactPair(restitution=0.5, static_friction=0.3))
    grid = np.arange(-0.035, 0.036, 0.014)
    centres = np.array([[x, y, z] for x in grid for y in grid for z in (0.02, 0.08)])
    directions = rng.normal(size=centres.shape)
    speeds = rng.uniform(0.5, 2.0, size=(len(centres), 1))  # [m/s]
    b.add_spheres(positions=centres, radii=R, material="m",
                  velocities=speeds * directions / np.linalg.norm(directions, axis=1)[:, None])
    b.add_wall_mesh(mesh_box(lower=(-0.05, -0.05, 0.0), upper=(0.05, 0.05, 0.1)),
                    material="m")
    plate = mesh_plate(size_x=0.06, size_y=0.03, cell_count_x=6, cell_count_y=3)
    paddle = mesh_from_arrays(vertices=plate.vertices + [0.0, 0.0, 0.05],
                              triangles=plate.triangles)  # turning about the vertical axis
    b.add_wall_mesh(paddle, material="m",
                    motion=KinematicsRotation(axis=(0, 0, 1), point=(0, 0, 0.05),
                                              angular_speed=4.0))
    b.set_domain((-0.06, -0.06, -0.01), (0.06, 0.06, 0.11))
    return b.finalize()


def _pairs(start, ids):
    """A CSR list's (sphere, triangle) pairs as one integer each."""
    sphere = np.repeat(np.arange(len(start) - 1), np.diff(start))
    return sphere * 1_000_000 + ids


def _touchable(body, pose, position, radius):
    """The (sphere, triangle) pairs whose bounding boxes overlap now (the sphere's as wide
    as its diameter)."""
    return _pairs(*mesh_grid_candidates(body.grid, centres=position, radii=radius, skin=0.0,
                                        rotation=pose[0], translation=pose[1]))


@pytest.mark.parametrize("integrator", ["verlet", "euler"])
def test_candidates_cover_every_touchable_triangle_across_verlet_builds(integrator):
    """(Euler evaluates the forces at the start of a step and rebuilds at its end.)"""
    model, state = _flying_spheres_in_a_box()
    solver = SolverDEM(model, dt=2e-5, integrator=integrator)
    kept_builds = touched = 0
    builds = None
    for _ in range(3000):
        lists_before = ([st.cand_ids for st in state.meshes.states()]
                        if state.meshes is not None else None)
        solver.step(state)
        meshes = state.meshes
        if builds is not None and state.neighbors.builds > builds:
            kept_builds += sum(st.cand_ids is ids for st, ids in
                               zip(meshes.states(), lists_before, strict=True))
        builds = state.neighbors.builds
        poses = meshes.poses_at(state.time)
        for body, st, pose in zip(meshes.meshes, meshes.states(), poses, strict=True):
            need = _touchable(body, pose, state.position, model.radius)
            missing = need[~np.isin(need, _pairs(st.cand_start, st.cand_ids))]
            assert len(missing) == 0, (
                f"t = {state.time:.5f} s: (sphere, triangle) {divmod(int(missing[0]), 1_000_000)}"
                f" within reach but not a candidate")
            bare = st.cand_start[1:] == st.cand_start[:-1]
            assert (st.key[bare] < 0).all() and (st.spare_key[bare] < 0).all()
        touched += meshes.contact_count()
    assert state.neighbors.builds > 20  # the spheres are fast: the list is rebuilt often
    assert kept_builds > 10  # and the slack let the meshes keep their candidates
    assert touched > 100  # the spheres do hit the box and the paddle


# -- the reach argument, driven by hand: a sphere over a plate rising at 1 m/s ------------
SKIN = 0.0025  # [m]
FAR = 19  # spheres far from the plate: it is near 1 of 20 and gathers wide
assert 1 / (1 + FAR) < WIDE_REACH_FRACTION


def _plate_below_one_sphere(far=FAR):
    """A contact set of one 0.1 m plate at z = t (t in s, z in m), the test sphere and
    ``far`` spheres 1 m above it."""
    plate = MeshBody.create(mesh_plate(size_x=0.1, size_y=0.1, cell_count_x=4,
                                       cell_count_y=4), material=0,
                            kinematics=KinematicsTranslation(velocity=(0.0, 0.0, 1.0)),
                            torque_point=None, reach=0.01)
    return MeshContactSet([plate], particle_count=1 + far, history_width=3)


def _update(meshes, z, *, built, time=0.0):
    """Update the candidates with the test sphere at height z [m], its Verlet list built
    at height ``built`` [m] (the far spheres at rest); return whether the plate is its
    candidate, and the list object."""
    n = meshes.states()[0].cand_start.shape[0] - 1
    position = np.zeros((n, 3))
    position[1:, 2] = 1.0
    at_build = position.copy()
    position[0, 2], at_build[0, 2] = z, built
    meshes.update_candidates(position, np.full(n, R), SKIN, time, position_at_build=at_build)
    st = meshes.states()[0]
    return bool(st.cand_start[1] > 0), st.cand_ids


def _reach(displacement):
    """A gather's reach from the sphere centre for a displacement D since the Verlet build
    [m]: radius, skin/2 for the sphere, MESH_SLACK skins for the mesh, and the slack."""
    return R + (0.5 + MESH_SLACK + REBUILD_SLACK) * SKIN + displacement


def test_a_gather_reaches_as_far_as_the_sphere_and_the_plate_may_move_before_the_next():
    """Gathered at D = skin/3 above its build point, the sphere may fall to skin/2 below
    that point before the next build (D + skin/2 in all), and the plate rise by just
    under MESH_SLACK skins before the next gather. A gather from where that motion just
    brings them into touch lists the plate, and it stays listed (no new gather) while
    they do; a little higher, it is gathered again. The reach is what the module says: a
    little farther, no candidate."""
    d = SKIN / 3.0
    drop, rise = d + 0.5 * SKIN, MESH_SLACK * SKIN * (1.0 - 1e-3)
    meshes = _plate_below_one_sphere()
    gathered = R + drop + rise
    hit, ids = _update(meshes, gathered, built=gathered - d)
    assert hit
    hit2, ids2 = _update(meshes, gathered - drop, built=gathered - d, time=rise)
    assert ids2 is ids and hit2
    # a little higher, the plate has risen beyond its slack: gathered again
    later = MESH_SLACK * SKIN * (1.0 + 1e-3)
    assert _update(meshes, gathered - drop, built=gathered - d, time=later)[1] is not ids
    for factor, listed in ((1 - 1e-9, True), (1 + 1e-9, False)):
        z = _reach(d) * factor
        assert _update(_plate_below_one_sphere(), z, built=z - d)[0] == listed


def test_a_verlet_build_keeps_the_candidates_within_the_slack_and_gathers_beyond():
    """At a Verlet build the candidates are kept while the sphere lies within its slack
    S = D + REBUILD_SLACK skins of where they were gathered: they still cover its next
    skin/2 of motion and the plate's rise. Beyond the slack the build gathers again."""
    d = SKIN / 3.0
    slack, rise = d + REBUILD_SLACK * SKIN, MESH_SLACK * SKIN * (1.0 - 1e-3)
    gathered = R + slack + 0.5 * SKIN + rise  # that motion may just bring a touch
    for beyond, expect_kept in ((-1e-6, True), (1e-6, False)):
        meshes = _plate_below_one_sphere()
        hit, ids = _update(meshes, gathered, built=gathered - d)
        assert hit
        rebuilt_at = gathered - slack * (1.0 + beyond)
        meshes.list_rebuilt = True
        hit2, ids2 = _update(meshes, rebuilt_at, built=rebuilt_at)
        assert (ids2 is ids) == expect_kept and hit2
        # skin/2 further down and the plate up by just under its limit: not gathered
        # again, and (gathered at ``gathered``) the list holds the plate
        assert _update(meshes, rebuilt_at - 0.5 * SKIN, built=rebuilt_at, time=rise)[1] is ids2


def test_a_mesh_near_most_spheres_reaches_only_skin_plus_displacement():
    """With the plate near its only sphere, gathers after the first reach narrow: the
    radius, the skin and the displacement D; the plate may move skin/2 between gathers,
    and a Verlet build gathers again unless every sphere lies within its D of where it
    was gathered."""
    d = SKIN / 3.0
    meshes = _plate_below_one_sphere(far=0)
    assert _update(meshes, R, built=R)[0]  # the first gather: nothing known, wide
    for factor, listed in ((1 - 1e-9, True), (1 + 1e-9, False)):
        meshes.gather_due = True
        z = (R + SKIN + d) * factor
        assert _update(meshes, z, built=z - d)[0] == listed
    for _ in range(2):  # after a gather without candidates, one wide again
        meshes.gather_due = True
        hit, ids = _update(meshes, R, built=R)
    assert hit and _update(meshes, R, built=R, time=0.49 * SKIN)[1] is ids
    later = _update(meshes, R, built=R, time=0.51 * SKIN)[1]
    assert later is not ids  # the plate rose more than skin/2: gathered again
    # a build 1 nm from where that gather found the sphere (D = 0): beyond its slack
    meshes.list_rebuilt = True
    assert _update(meshes, R + 1e-9, built=R + 1e-9, time=0.51 * SKIN)[1] is not later


def test_a_sphere_that_leaves_every_candidate_keeps_no_contact_key():
    """The mesh kernel visits only spheres with candidates, so a gather clears the keys
    of the spheres that lost theirs, in both history buffers."""
    meshes = _plate_below_one_sphere()
    assert _update(meshes, R, built=R)[0]
    st = meshes.states()[0]
    st.key[0, 0] = st.spare_key[0, 1] = 3  # as if touching triangle 3
    meshes.gather_due = True
    assert not _update(meshes, 1.0, built=1.0)[0]
    assert (st.key < 0).all() and (st.spare_key < 0).all()


def test_corner_check_keeps_a_nan_so_the_mesh_is_gathered_again():
    import math

    from soilbin.dem.geometry import _largest_distance

    a = np.zeros((8, 3))
    b = np.zeros((8, 3))
    b[3, 1] = 2.0
    assert _largest_distance(a, b) == 2.0
    b[5, 0] = np.nan  # a bad pose: "not distance < slack" must hold, forcing a gather
    assert math.isnan(_largest_distance(a, b))
