"""Small clump + mesh scenes: the fast paths give the same bits as the plain ones.

The scene is a small lab test: two- and three-sphere clumps falling into a mesh cylinder
that rises from a plane plate (HSCM with EPSD rolling: the widest contact history).
"""

import dataclasses
import hashlib

import numpy as np
import pytest

from soilbin.dem import kernels_cpu
from soilbin.dem.clumps import template_three_sphere, template_two_sphere
from soilbin.dem.kinematics import KinematicsTranslation
from soilbin.dem.meshes import mesh_cylinder, mesh_plate, sphere_mesh_contacts
from soilbin.dem.model import DemModelBuilder
from soilbin.dem.neighbors import late_particles_for
from soilbin.dem.solver import SolverDEM
from soilbin.dem.ticks import HAS_TICKS
from soilbin.materials import ContactPair, Material


def _materials(b):
    b.add_material(Material(name="soil", density=2600.0, shear_modulus=1e7,
                            poisson_ratio=0.36, yield_strength=2.14e6))
    b.add_material(Material(name="steel", density=7850.0, shear_modulus=79e9,
                            poisson_ratio=0.3, yield_strength=4.3e8))
    b.set_contact_pair("soil", "soil", ContactPair(restitution=0.402, static_friction=0.621,
                                                   rolling_friction=0.078))
    b.set_contact_pair("soil", "steel", ContactPair(restitution=0.508, static_friction=0.401,
                                                    rolling_friction=0.2))


LIFT = KinematicsTranslation(velocity=(0.0, 0.0, 0.05))


def _clump_scene(motion=LIFT):
    """24 clumps in a cylinder (radius 40 mm, rising by default) on a plate."""
    b = DemModelBuilder(normal_model="hscm", rolling_model="epsd")
    _materials(b)
    rng = np.random.default_rng(3)
    lattice = np.stack(np.meshgrid(np.arange(3), np.arange(3), np.arange(3), indexing="ij"),
                       -1).reshape(-1, 3)[:24]
    centres = (lattice - [1.0, 1.0, 0.0]) * 0.0195 + [0.0, 0.0, 0.0095]
    centres[:, :2] += rng.uniform(-2e-4, 2e-4, (24, 2))
    quats = rng.normal(size=(24, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    velocities = rng.normal(0.0, 0.3, (24, 3))
    for template, rows in ((template_two_sphere(), slice(0, 12)),
                           (template_three_sphere(), slice(12, 24))):
        b.add_clumps(template=template, positions=centres[rows], orientations=quats[rows],
                     velocities=velocities[rows], material="soil")
    b.add_wall_plane(point=(0, 0, 0), normal=(0, 0, 1), material="steel")
    b.add_wall_mesh(mesh_cylinder(radius=0.04, height=0.08, name="cylinder"),
                    material="steel", motion=motion)
    return b.finalize()


def _digest(state) -> str:
    h = hashlib.sha256()
    history = state.neighbors.history  # packed: the owned pairs only
    for a in [state.position, state.velocity, state.angular_velocity, state.force,
              state.torque, state.clump_quaternion, state.clump_momentum, state.wall_history,
              history, *state.meshes.arrays().values(),
              *[np.concatenate(pair) for pair in state.meshes.loads()]]:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _run(threads, *, blocks=None, steps=600, motion=LIFT):
    model, state = _clump_scene(motion)
    solver = SolverDEM(model, threads=threads)
    if blocks is not None:
        solver._blocks = blocks
    touched = 0
    for _ in range(steps // 50):
        solver.run(state, steps=50)
        touched = max(touched, state.meshes.contact_count())
    return _digest(state), touched, state


def test_clump_mesh_run_is_deterministic_and_independent_of_threads():
    first, touched, _ = _run(1)
    assert touched > 0, "the scene must exercise the mesh contacts"
    assert _run(1)[0] == first
    assert _run(2)[0] == first
    assert _run(2, blocks=5)[0] == first


def test_run_fuses_closing_kicks_with_the_same_bits_as_single_steps():
    """``run`` applies each step's closing half kick in the next step's pass; ``step``
    applies it at once. Both give the same bits, and a callback sees closed velocities."""
    fused, touched, _ = _run(2)
    assert touched > 0
    model, state = _clump_scene()
    solver = SolverDEM(model, threads=2)
    for _ in range(600):
        solver.step(state)
    assert _digest(state) == fused
    model, state = _clump_scene()
    seen = []
    SolverDEM(model, threads=2).run(state, steps=600, callback_every=200,
                                    callback=lambda st: seen.append(_digest(st)))
    assert seen[-1] == fused
    model, state = _clump_scene()
    solver = SolverDEM(model, threads=2)
    for _ in range(200):
        solver.step(state)
    assert seen[0] == _digest(state)


def test_run_fuses_closing_kicks_for_free_spheres_too():
    """The same for a bed of free spheres (the sphere kick, not the clump one)."""
    from soilbin.benchcases.settling import build_settling

    def arrays(st):
        return np.concatenate([st.position, st.velocity, st.angular_velocity, st.force])

    model, fused = build_settling(4, 4, nz=4)
    seen = []
    SolverDEM(model, dt=1.25e-4, skin=0.0025, threads=2).run(
        fused, steps=400, callback_every=150, callback=lambda st: seen.append(arrays(st)))
    model, single = build_settling(4, 4, nz=4)
    solver = SolverDEM(model, dt=1.25e-4, skin=0.0025, threads=2)
    for k in range(400):
        solver.step(single)
        if k + 1 == 150:
            assert np.array_equal(arrays(single), seen[0])
    assert np.array_equal(arrays(single), arrays(fused))
    assert single.coordination_number(model) > 0  # the bed is in contact


def test_fixed_mesh_shortcut_equals_a_mesh_moving_at_zero_speed():
    """A fixed mesh skips the pose and corner checks; a translation at zero velocity takes
    the full path with the same pose (identity, zero): the same bits."""
    fixed, touched, _ = _run(1, motion=None)
    assert touched > 0
    assert _run(1, motion=KinematicsTranslation(velocity=(0.0, 0.0, 0.0)))[0] == fixed


def test_mesh_load_total_equals_numpy_sum_of_chunks():
    model, state = _clump_scene()
    solver = SolverDEM(model, threads=1)
    loaded = 0
    for _ in range(12):
        solver.run(state, steps=50)
        for st, (force, torque) in zip(state.meshes._state, state.meshes.loads(),
                                       strict=True):
            assert np.array_equal(np.concatenate([force, torque]), st.load.sum(axis=0))
            loaded += bool(np.any(force != 0.0))
    assert loaded > 0


def test_kick_drift_returns_the_chunk_maxima():
    _, _, state = _run(1, steps=100)
    rng = np.random.default_rng(0)
    n = state.position.shape[0]
    out = np.zeros((kernels_cpu.REDUCTION_CHUNKS, 4))
    got = kernels_cpu.kick_drift(state.position.copy(), state.velocity.copy(),
                                 state.angular_velocity.copy(), rng.normal(size=(n, 3)),
                                 rng.normal(size=(n, 3)), np.ones(n), np.ones(n), 0.0, 1e-3, 1e-3,
                                 state.neighbors.position_at_build, np.full(3, -1.0),
                                 np.full(3, 1.0), out)
    assert tuple(got) == tuple(out.max(axis=0))


@pytest.mark.parametrize("relative", [1e-3, 1e-7, 1e-12, 0.0])
def test_plane_early_out_keeps_every_contact(relative):
    """Spheres at a plane distance just inside and just outside r: the force pass finds
    exactly the contacts of the reference narrow phase (which has no early out)."""
    plate = mesh_plate(size_x=0.1, size_y=0.1, cell_count_x=4, cell_count_y=4)
    r = 0.005
    rng = np.random.default_rng(1)
    grid = np.stack(np.meshgrid(np.arange(4), np.arange(5), indexing="ij"), -1).reshape(-1, 2)
    xy = (grid - [1.5, 2.0]) * 0.02 + rng.uniform(-0.004, 0.004, (20, 2))
    sign = np.where(np.arange(20) % 2 == 0, -1.0, 1.0)
    z = r * (1.0 + sign * relative)
    z[::5] = r * 0.999  # some clearly touching
    centres = np.column_stack([xy, z])
    b = DemModelBuilder(normal_model="hscm", rolling_model="epsd")
    _materials(b)
    b.add_spheres(positions=np.column_stack([xy, z + 0.2]), radii=r,
                  material="soil")
    b.add_wall_mesh(plate, material="steel")
    model, state = b.finalize()
    state.position[:] = centres
    state.neighbors = None
    solver = SolverDEM(model, threads=1)
    solver._ensure_neighbors(state)
    solver._forces(state, 0.0)
    expected = sum(len(sphere_mesh_contacts(centre=c, radius=r, mesh=plate).overlaps)
                   for c in centres)
    assert expected > 0
    assert state.meshes.contact_count() == expected


def test_force_pass_gives_the_same_bits_for_any_contiguous_blocks():
    """The work-balanced block cut changes only the schedule: random cuts, same bits."""
    from soilbin.benchcases.settling import build_settling

    model, state = build_settling(5, 5, nz=6)
    solver = SolverDEM(model, dt=1.25e-4, skin=0.0025, threads=1)
    solver.run(state, steps=500)
    n = model.particle_count
    nb = state.neighbors
    rng = np.random.default_rng(5)

    def forces(block_start, nb=nb):
        force, torque = np.zeros((n, 3)), np.zeros((n, 3))
        history, wall_history = nb.history.copy(), state.wall_history.copy()
        wall_near = np.zeros(n, np.int64)
        kernels_cpu.near_walls(nb.position_at_build, model.radius, nb.skin, model.wall_point,
                               model.wall_normal, wall_history, wall_near)
        late = late_particles_for(nb, block_start)
        # late: a lower-index neighbour before the particle's block (checked by the minimum,
        # not by the sorted row the kernel relies on)
        expected = np.zeros(n, bool)
        for lo, hi in zip(block_start[1:-1], block_start[2:], strict=True):
            for i in range(lo, hi):
                lower = nb.index[i, nb.owned[i]:nb.count[i]]
                expected[i] = lower.size > 0 and lower.min() < lo
        assert np.array_equal(late.flag.astype(bool), expected)
        assert late.particles.shape[0] == expected.sum()
        kernels_cpu.force_pass(model.normal_model, model.rolling_model, history.shape[1])(
            state.position, state.velocity, state.angular_velocity, model.radius, model.mass,
            model.inertia, model.gravity_mass, model.material, model.pair_table,
            nb.history_start, nb.partner, history, model.wall_point, model.wall_normal,
            model.wall_velocity, model.wall_material, wall_history, model.gravity,
            model.no_pull, solver.dt, block_start, late.flag, late.slot, late.particles,
            late.start, late.buffer, np.zeros((n, 6)), wall_near, force, torque,
            np.zeros(block_start.shape[0] - 1, np.int64))
        # the late buffer is left all +0.0 for the next call
        assert not late.buffer.any() and not np.signbit(late.buffer).any()
        return force, torque, history, wall_history

    reference = forces(np.array([0, n], np.int64))
    touching = kernels_cpu.count_contacts(state.position, model.radius, nb.index, nb.count)
    assert touching > n, "the bed must be in contact"
    for blocks in (2, 3, 6):
        cuts = np.sort(rng.integers(0, n + 1, blocks - 1))
        block_start = np.concatenate([[0], cuts, [n]]).astype(np.int64)
        got = forces(block_start)
        # bytes, not values: a -0.0 for a +0.0 would count
        assert all(a.tobytes() == b.tobytes() for a, b in zip(got, reference, strict=True)), cuts
    balanced = np.zeros(4, np.int64)
    kernels_cpu.force_blocks(state.position, model.radius, nb.index, nb.count, nb.owned, 3,
                             np.array([0, n], np.int64), np.zeros(n, np.uint8),
                             np.zeros(1, np.int64), np.ones(n), balanced)
    assert balanced[0] == 0 and balanced[-1] == n and np.all(np.diff(balanced) >= 0)
    assert all(a.tobytes() == b.tobytes()
               for a, b in zip(forces(balanced), reference, strict=True))
    # a list whose lower-index slots are not sorted (as the GPU build leaves them): every
    # late particle is still found (forces() checks them by the minimum), so no thread
    # writes another block's sphere
    unsorted = dataclasses.replace(nb, index=nb.index.copy())
    for i in range(n):
        unsorted.index[i, nb.owned[i]:nb.count[i]] = nb.index[i, nb.owned[i]:nb.count[i]][::-1]
    forces(block_start, unsorted)


def test_force_blocks_follow_the_measured_block_times():
    """The first half of the particles costs three times as much as the estimate says:
    fed the blocks' times, the cuts converge to the time-balanced cut, n/3."""
    n = 3000
    position = np.zeros((n, 3))
    position[:, 0] = np.arange(n) * 1e-2  # apart: no contacts, no neighbours
    radius = np.full(n, 1e-3)
    slots = np.zeros((n, 4), np.int32)
    none = np.zeros(n, np.int32)
    cost = np.where(np.arange(n) < n // 2, 3.0, 1.0)  # ticks per particle and pass

    def cut_after(old_start, old_ticks, scale):
        start = np.zeros(3, np.int64)
        kernels_cpu.force_blocks(position, radius, slots, none, none, 2, old_start,
                                 np.zeros(n, np.uint8), old_ticks, scale, start)
        return start

    def ticks_of(start):
        return np.array([cost[start[b]:start[b + 1]].sum() * 1000 for b in range(2)],
                        np.int64)

    # the first cut, or no ticks in a block: the estimate alone (equal counts)
    scale = np.ones(n)
    start = cut_after(np.array([0, n], np.int64), np.zeros(1, np.int64), scale)
    assert abs(start[1] - n // 2) <= 1 and np.all(scale == 1.0)
    assert np.array_equal(cut_after(start, np.array([5, 0], np.int64), scale), start)
    # ticks for another particle count: ignored
    assert np.array_equal(
        cut_after(np.array([0, 10, n - 1], np.int64), np.array([9, 1], np.int64), scale),
        start)
    assert np.all(scale == 1.0)
    cuts = []
    for _ in range(12):
        start = cut_after(start, ticks_of(start), scale)
        cuts.append(int(start[1]))
    # damped: the first step goes part of the way; then the cut settles at n/3
    assert n // 3 < cuts[0] < n // 2, cuts
    times = ticks_of(start)
    assert times.max() / times.mean() < 1.02, (cuts, times)
    assert abs(cuts[-1] - n // 3) < 0.02 * n, cuts
    # the corrections stay within MAX_BLOCK_CORRECTION of 1, however wild the ticks
    for _ in range(20):
        cut_after(start, np.array([10**12, 1], np.int64), scale)
    limit = kernels_cpu.MAX_BLOCK_CORRECTION
    assert scale.max() <= limit and scale.min() >= 1 / limit


@pytest.mark.skipif(not HAS_TICKS, reason="no tick counter on this machine")
def test_force_pass_times_its_blocks():
    """Two threads: each block of every force pass adds its ticks."""
    from soilbin.benchcases.settling import build_settling

    model, state = build_settling(6, 6, nz=6)
    solver = SolverDEM(model, dt=1.25e-4, skin=0.0025, threads=2)
    solver.run(state, steps=50)
    assert solver._block_ticks.shape == (2,) and np.all(solver._block_ticks > 0)


def test_force_pass_kernels_go_into_the_cache():
    """A new force-pass kernel (as in a new process) loads from Numba's cache: one over
    inner njit functions was compiled again by every process (11-17 s each), so the
    helpers are module functions."""
    from soilbin.benchcases.settling import SKIN, TIME_STEP, build_settling

    model, state = build_settling(3)
    for _ in range(2):  # the first may compile and save; the second must load
        kernels_cpu._compile_force_pass.cache_clear()
        solver = SolverDEM(model, dt=TIME_STEP, skin=SKIN, threads=1)
        solver.run(state, steps=2)
    stats = solver._force_pass.stats
    assert sum(stats.cache_hits.values()) == 1 and not sum(stats.cache_misses.values())
