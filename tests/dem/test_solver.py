"""The DEM solver: determinism, neighbour history, time step and blow-up handling, input errors."""

import dataclasses

import numpy as np
import pytest

from soilbin.benchcases.settling import build_settling
from soilbin.dem import kernels_cpu
from soilbin.dem.kernels_cpu import bounding_box
from soilbin.dem.model import DemModelBuilder
from soilbin.dem.neighbors import grid_for, rebuild
from soilbin.dem.solver import SolverDEM
from soilbin.dem.state import NeighborList
from soilbin.errors import InputError, SimulationError
from soilbin.materials import ContactPair, Material


def _run_settling(nx, steps, threads, *, state=None, model=None):
    if model is None:
        model, state = build_settling(nx, nx, nz=6)
    solver = SolverDEM(model, dt=1.25e-4, skin=0.0025, threads=threads)
    solver.run(state, steps=steps)
    return model, state


def test_same_input_gives_bitwise_same_result():
    _, a = _run_settling(6, 600, 2)
    _, b = _run_settling(6, 600, 2)
    assert np.array_equal(a.position, b.position)
    assert np.array_equal(a.angular_velocity, b.angular_velocity)


def test_result_does_not_depend_on_thread_count():
    _, a = _run_settling(6, 600, 1)
    _, b = _run_settling(6, 600, 2)
    assert np.array_equal(a.position, b.position)
    assert np.array_equal(a.velocity, b.velocity)


@pytest.mark.parametrize("blocks", [3, 7])
def test_result_does_not_depend_on_force_blocks(blocks):
    """More blocks than threads: more late particles, the same bits."""
    _, a = _run_settling(6, 400, 1)
    model, state = build_settling(6, 6, nz=6)
    solver = SolverDEM(model, dt=1.25e-4, skin=0.0025, threads=2)
    solver._blocks = blocks
    solver.run(state, steps=400)
    assert solver._late.flag.any(), "some particles should have been late"
    assert np.array_equal(a.position, state.position)
    assert np.array_equal(a.velocity, state.velocity)
    assert np.array_equal(a.force, state.force)


def test_contact_history_survives_rebuild_bit_for_bit():
    model, state = _run_settling(6, 1500, 2)
    old = state.neighbors
    # a pair's history is kept by its owner (the lower index), packed in slot order
    pairs_before = {(i, int(old.index[i, s])): old.history[old.history_start[i] + s].copy()
                    for i in range(model.particle_count) for s in range(old.owned[i])}
    # move every particle a little so the list changes order, then rebuild
    shifted = state.position + 1e-4
    fresh = rebuild(shifted, model.radius, old)
    assert fresh.builds == old.builds + 1
    carried = 0
    for i in range(model.particle_count):
        assert np.all(fresh.index[i, :fresh.owned[i]] > i)
        assert np.all(fresh.index[i, fresh.owned[i]:fresh.count[i]] < i)
        # the force pass sums the reactions of lower-index neighbours in slot order
        assert np.all(np.diff(fresh.index[i, fresh.owned[i]:fresh.count[i]]) > 0)
        for s in range(fresh.owned[i]):
            key = (i, int(fresh.index[i, s]))
            if key in pairs_before:
                assert np.array_equal(fresh.history[fresh.history_start[i] + s],
                                      pairs_before[key])
                carried += np.any(pairs_before[key] != 0)
    assert carried > 100, "the settled bed should have many contacts with history"


def test_bounding_box_is_numpys():
    """The build's grid corner and extent: NumPy's min and max, bit for bit."""
    rng = np.random.default_rng(2)
    for position in (rng.normal(size=(1000, 3)), rng.normal(size=(1, 3)),
                     np.vstack([[-1e9, 1e9, 0.0], rng.normal(size=(50, 3))])):
        lo, hi = bounding_box(position)
        assert np.array_equal(lo, position.min(axis=0))
        assert np.array_equal(hi, position.max(axis=0))
    lo, cell_size, dims = grid_for(position, 0.3)
    assert np.array_equal(lo, position.min(axis=0) - 1e-9)
    cells = np.floor((position - lo) / cell_size)
    assert np.all(cells >= 0) and np.all(cells.max(axis=0) <= dims)


def test_mirror_slots_point_back():
    """The map the GPU driver gets with a CPU list: every lower-index slot points at the
    slot where its neighbour owns the pair."""
    model, state = _run_settling(5, 300, 2)
    nb = state.neighbors
    mirror = np.full(nb.index.shape, 7, np.int32)
    kernels_cpu.mirror_slots(nb.index, nb.count, nb.owned, mirror)
    checked = 0
    for i in range(model.particle_count):
        assert np.all(mirror[i, :nb.owned[i]] == -1)
        for s in range(nb.owned[i], nb.count[i]):
            j = nb.index[i, s]
            assert j < i and nb.index[j, mirror[i, s]] == i
            assert kernels_cpu.owner_slot(nb.index, nb.owned, j, i) == mirror[i, s]
            checked += 1
    assert checked > 300  # 350 spheres settling: 365 lower-index pairs at step 300


def _angular_momentum(model, state):
    """Total angular momentum about the origin, sum of x × m v + I omega [kg m^2/s]."""
    orbital = np.cross(state.position, model.mass[:, None] * state.velocity).sum(axis=0)
    return orbital + (model.inertia[:, None] * state.angular_velocity).sum(axis=0)


def test_momentum_is_conserved_between_particles():
    """Without gravity and walls, contact forces and torques cancel in pairs: total linear
    and angular momentum are constant."""
    b = DemModelBuilder(gravity=(0.0, 0.0, 0.0), rolling_model="constant_torque")
    b.add_material(Material(name="m", density=2500.0, youngs_modulus=1e7, poisson_ratio=0.3))
    b.set_contact_pair("m", "m", ContactPair(restitution=0.5, static_friction=0.5,
                                             rolling_friction=0.05))
    rng = np.random.default_rng(1)
    grid = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3) * 0.0105
    b.add_spheres(positions=grid, radii=0.005, material="m",
                  velocities=rng.normal(size=grid.shape) * 0.3)
    model, state = b.finalize()
    v0 = state.velocity.copy()
    p0 = (model.mass[:, None] * state.velocity).sum(axis=0)
    l0 = _angular_momentum(model, state)
    energy0 = state.kinetic_energy(model)
    SolverDEM(model).run(state, steps=2000)
    # the spheres did collide: most velocities changed, friction spun them up and the
    # collisions (restitution 0.5) took energy (2026-12: 120 of 125 changed, 0.0188 -> 0.0087 J)
    changed = int(np.sum(np.any(np.abs(state.velocity - v0) > 1e-9, axis=1)))
    assert changed >= 100, f"only {changed} of 125 spheres collided"
    assert np.abs(state.angular_velocity).max() > 1.0
    assert state.kinetic_energy(model) < 0.8 * energy0
    p1 = (model.mass[:, None] * state.velocity).sum(axis=0)
    # round-off only: each pair force enters both particles with opposite sign
    np.testing.assert_allclose(p1, p0, atol=1e-12)
    # and so do the pair's torques about the origin (force on the centre line's contact
    # point, rolling torque opposite): seen 2e-14 of |L| = 3e-4; the spins' own sum of
    # |I omega| is 2e-5 per axis, so a torque lost or of the wrong sign shows at once
    np.testing.assert_allclose(_angular_momentum(model, state), l0, rtol=0,
                               atol=1e-10 * np.abs(l0).max())


def _one_sphere_builder(**kwargs):
    b = DemModelBuilder(**kwargs)
    b.add_material(Material(name="soil", density=1250.0, youngs_modulus=1e7, poisson_ratio=0.3,
                            yield_strength=2e6))
    b.set_contact_pair("soil", "soil", ContactPair(restitution=0.5, static_friction=0.5))
    return b


def test_time_step_above_stable_limit_is_refused_with_the_limit():
    b = _one_sphere_builder()
    b.add_spheres(positions=[[0, 0, 0.01]], radii=0.005, material="soil")
    model, _ = b.finalize()
    # Hertz-Mindlin: the Rayleigh time by hand, G = E / (2 (1 + nu))
    shear = 1e7 / (2 * (1 + 0.3))
    t_r = np.pi * 0.005 * np.sqrt(1250.0 / shear) / (0.1631 * 0.3 + 0.8766)
    solver = SolverDEM(model)
    assert solver.critical_dt.law == "rayleigh"
    assert solver.critical_dt.seconds == pytest.approx(t_r, rel=1e-12)
    # the refusal is at the limit itself, not some multiple of it
    assert SolverDEM(model, dt=0.99 * t_r).dt == 0.99 * t_r
    with pytest.raises(InputError, match=r"exceeds the stable limit .* s \(Rayleigh"):
        SolverDEM(model, dt=1.01 * t_r)


def test_hscm_time_step_respects_the_unloading_stiffness():
    b = _one_sphere_builder(normal_model="hscm")
    b.add_spheres(positions=[[0, 0, 0.01]], radii=0.005, material="soil")
    model, _ = b.finalize()
    solver = SolverDEM(model)
    k2 = 5 * 0.005 * 2e6 / 0.5**2
    assert solver.critical_dt.law == "hscm"
    assert solver.critical_dt.seconds == pytest.approx(2 * np.sqrt(model.mass[0] / k2))
    assert solver.dt == pytest.approx(0.2 * solver.critical_dt.seconds)


def test_hscm_needs_yield_strength():
    b = DemModelBuilder(normal_model="hscm")
    with pytest.raises(InputError, match="yield_strength"):
        b.add_material(Material(name="steel", density=7850.0, youngs_modulus=2.1e11,
                                poisson_ratio=0.3))


@pytest.mark.parametrize("field,value,needle", [
    ("poisson_ratio", 210.0, "less than 0.5"),
    ("poisson_ratio", -0.1, "greater than or equal to 0"),
    ("density", 0.0, "greater than or equal to 100"),
    ("youngs_modulus", -5.0, "greater than or equal to 10000"),
])
def test_nonsense_material_is_refused(field, value, needle):
    from soilbin.config import validate

    data = dict(name="x", density=2500.0, youngs_modulus=1e7, poisson_ratio=0.3)
    data[field] = value
    with pytest.raises(InputError) as info:
        validate(Material, data)
    assert field in str(info.value) and needle in str(info.value)


@pytest.mark.parametrize("field,value", [("restitution", 0.0), ("restitution", 1.2),
                                         ("static_friction", -0.1)])
def test_nonsense_contact_pair_is_refused(field, value):
    from soilbin.config import validate

    data = dict(restitution=0.5, static_friction=0.5)
    data[field] = value
    with pytest.raises(InputError, match=field):
        validate(ContactPair, data)


def test_empty_scene_is_refused():
    with pytest.raises(InputError, match="no particles"):
        _one_sphere_builder().finalize()


def test_missing_contact_pair_is_named():
    b = _one_sphere_builder()
    b.add_material(Material(name="steel", density=7850.0, youngs_modulus=2.1e11,
                            poisson_ratio=0.3))
    b.add_spheres(positions=[[0, 0, 0.01]], radii=0.005, material="soil")
    b.add_wall_plane(point=(0, 0, 0), normal=(0, 0, 1), material="steel")
    with pytest.raises(InputError, match="'soil' and 'steel'"):
        b.finalize()


def test_overlapping_initial_particles_are_refused():
    b = _one_sphere_builder()
    b.add_spheres(positions=[[0, 0, 0], [0.009, 0, 0]], radii=0.005, material="soil")
    with pytest.raises(InputError, match="spheres 0 and 1 overlap by 20 %"):
        b.finalize()


def test_blow_up_names_particle_time_and_cause():
    """A sphere created deep inside a wall is flung out: the run stops with a diagnostic."""
    b = _one_sphere_builder()
    b.add_spheres(positions=[[0, 0, 0.001]], radii=0.005, material="soil")
    b.add_wall_plane(point=(0, 0, 0), normal=(0, 0, 1), material="soil")
    model, state = b.finalize(overlap_tolerance=1.0)
    with pytest.raises(SimulationError) as info:
        SolverDEM(model, speed_limit=5.0).run(state, steps=5000)
    message = str(info.value)
    assert "particle 0" in message and "t = " in message and "Likely cause" in message


def _pairs_history(nb):
    """{(i, j): history} of every owned pair of the list ``nb``."""
    return {(i, int(nb.index[i, s])): nb.history[nb.history_start[i] + s]
            for i in range(nb.owned.shape[0]) for s in range(nb.owned[i])}


def test_owned_pairs_are_packed_in_slot_order_and_carried_when_rows_grow():
    """The packed entries of row i are its owned slots in order (``history_start``,
    ``partner``); a build whose rows own many more pairs (a skin four times wider) carries
    every surviving pair's history bit for bit and starts the new ones at zero; the row
    layout of the GPU driver and older checkpoints converts both ways unchanged."""
    model, state = _run_settling(6, 1500, 1)
    old = state.neighbors
    for nb in (old, rebuild(state.position, model.radius,
                            dataclasses.replace(old, skin=4 * old.skin))):
        assert nb.history_start[0] == 0
        assert np.array_equal(np.diff(nb.history_start), nb.owned)
        assert nb.partner.shape[0] == nb.history.shape[0] == nb.history_start[-1]
        for i in range(model.particle_count):
            first, last = nb.history_start[i], nb.history_start[i + 1]
            assert np.array_equal(nb.partner[first:last], nb.index[i, :nb.owned[i]])
    wide = nb
    assert wide.owned.max() > old.owned.max() and wide.slots > old.slots
    before, after = _pairs_history(old), _pairs_history(wide)
    carried = 0
    for pair, history in after.items():
        if pair in before:
            assert np.array_equal(history, before[pair])
            carried += np.any(history != 0)
        else:
            assert not np.any(history)
    assert carried > 100
    rows = old.history_rows(old.slots)
    assert rows.shape == (model.particle_count, old.slots, old.width)
    back = NeighborList.from_rows(index=old.index, count=old.count, owned=old.owned,
                                  history=rows,
                                  position_at_build=old.position_at_build, skin=old.skin)
    for name in ("history_start", "partner", "history"):
        assert np.array_equal(getattr(back, name), getattr(old, name)), name


def test_subset_keeps_the_kept_pairs_with_their_history():
    """A strike-off's list: the kept spheres renumbered in order, each row the kept part
    of the old row in its old order (owned pairs first, touching ones first among them,
    the rest ascending), and every kept pair's history bit for bit."""
    model, state = _run_settling(6, 1500, 1)
    old = state.neighbors
    keep = np.random.default_rng(4).random(model.particle_count) < 0.7
    sub = old.subset(keep)
    number = np.cumsum(keep) - 1
    for new, i in enumerate(np.flatnonzero(keep)):
        row = old.index[i, :old.count[i]]
        assert sub.index[new, :sub.count[new]].tolist() == number[row[keep[row]]].tolist()
        assert sub.owned[new] == keep[old.index[i, :old.owned[i]]].sum()
    assert np.array_equal(np.diff(sub.history_start), sub.owned)
    assert np.array_equal(sub.position_at_build, old.position_at_build[keep])
    before = _pairs_history(old)
    want = {(int(number[i]), int(number[j])): h for (i, j), h in before.items()
            if keep[i] and keep[j]}
    got = _pairs_history(sub)
    assert got.keys() == want.keys()
    assert all(np.array_equal(got[k], want[k]) for k in want)
    assert sum(np.any(h != 0) for h in got.values()) > 50
    everything = old.subset(np.ones(model.particle_count, bool))
    for name in ("count", "owned", "history_start", "partner", "history"):
        assert np.array_equal(getattr(everything, name), getattr(old, name)), name
    listed = np.arange(old.slots)[None, :] < old.count[:, None]  # the rest is unused
    assert np.array_equal(everything.index[listed], old.index[listed])


def test_rows_list_their_touching_owned_pairs_first():
    """The build orders each row's owned pairs: touching (at the build) before the rest,
    so that the force pass's touching test is predictable; every pair within reach is
    still listed once."""
    model, state = _run_settling(6, 1500, 1)
    nb = rebuild(state.position, model.radius, state.neighbors)
    x, r = state.position, model.radius
    rows_with_both = 0
    for i in range(model.particle_count):
        owned = nb.index[i, :nb.owned[i]]
        touching = np.linalg.norm(x[owned] - x[i], axis=1) < r[i] + r[owned]
        # no separated pair before a touching one
        assert not np.any(~touching[:-1] & touching[1:]), (i, touching)
        rows_with_both += touching.any() and not touching.all()
        # and every pair within reach is listed once
        higher = np.arange(i + 1, model.particle_count)
        reach = np.linalg.norm(x[higher] - x[i], axis=1) < r[i] + r[higher] + nb.skin
        assert sorted(owned.tolist()) == higher[reach].tolist()
    assert rows_with_both > 50, "the settled bed should have rows that both touch and not"


def test_a_state_of_other_laws_is_refused_with_its_history_width():
    """The force pass reads as many history columns as its laws need, unchecked: the solver
    refuses a state whose history has another width, instead of reading past it."""
    from soilbin.dem.contact.rolling import ROLLING_EPSD

    model, state = _run_settling(3, 5, 1)
    other = dataclasses.replace(model, rolling_model=ROLLING_EPSD)
    with pytest.raises(InputError, match=r"contact history of 3 columns .* need 7"):
        SolverDEM(other, dt=1.25e-4, skin=0.0025, threads=1).step(state)


@pytest.mark.parametrize("restart", [False, True])
def test_solver_with_a_wider_skin_rebuilds_the_list_it_is_given(restart, tmp_path):
    """A state whose list was built with a narrow skin (a first solver, a loaded restart)
    run by a solver with a wider skin: the list is rebuilt with the wider skin, so two
    approaching spheres still find each other and rebound (before: passed through)."""
    from soilbin.dem.restart import state_load, state_save

    b = _one_sphere_builder(gravity=(0.0, 0.0, 0.0))
    b.add_spheres(positions=[[0, 0, 0], [0.013, 0, 0]], radii=0.005, material="soil",
                  velocities=[[1, 0, 0], [-1, 0, 0]])
    model, state = b.finalize()
    first = SolverDEM(model)  # default skin: 2.5 mm, the 3 mm gap is not in the list
    first.step(state)
    assert state.neighbors.count[0] == 0
    if restart:
        state_save(tmp_path / "narrow.npz", model, state)
        state, _ = state_load(tmp_path / "narrow.npz", model)
        assert state.neighbors.skin == first.skin
    wide = SolverDEM(model, skin=0.02, dt=first.dt)
    wide.run(state, steps=int(0.006 / first.dt))
    assert state.neighbors.skin == 0.02
    assert state.velocity[0, 0] < 0 < state.velocity[1, 0]  # rebounded
    assert state.position[0, 0] < state.position[1, 0]


def test_rolling_friction_without_a_rolling_model_is_warned_about():
    """rolling_model = "none" ignores a pair's rolling friction: finalize says so, naming
    the pair, the value and the models to choose from."""
    b = DemModelBuilder()
    b.add_material(Material(name="soil", density=1250.0, youngs_modulus=1e7,
                            poisson_ratio=0.3))
    b.set_contact_pair("soil", "soil", ContactPair(restitution=0.5, static_friction=0.5,
                                                   rolling_friction=0.2))
    b.add_spheres(positions=[[0, 0, 0.01]], radii=0.005, material="soil")
    with pytest.warns(UserWarning, match=r"'soil'-'soil': rolling_friction = 0.2 is ignored "
                                         r"with rolling_model = 'none'; choose one of "
                                         r"constant_torque, epsd"):
        b.finalize()
