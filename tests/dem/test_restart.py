"""A run restarted from a checkpoint continues exactly like the uninterrupted run."""

import dataclasses

import numpy as np
import pytest

from soilbin.dem.checkpoint import checkpoint_load, checkpoint_save
from soilbin.dem.clumps import template_three_sphere
from soilbin.dem.kinematics import KinematicsRotation
from soilbin.dem.meshes import mesh_box
from soilbin.dem.model import DemModelBuilder
from soilbin.dem.restart import state_load, state_save
from soilbin.dem.solver import SolverDEM
from soilbin.errors import InputError
from soilbin.materials import ContactPair, Material


def _scene(radius=0.005, restitution=0.4):
    """Spheres, clumps, plane walls and a rotating mesh paddle: every kind of history."""
    b = DemModelBuilder(normal_model="hscm", rolling_model="epsd")
    b.add_material(Material(name="soil", density=2600.0, shear_modulus=5e6, poisson_ratio=0.36,
                            yield_strength=2e6))
    b.set_contact_pair("soil", "soil", ContactPair(restitution=restitution,
                                                   static_friction=0.6, rolling_friction=0.08))
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(6), np.arange(3), indexing="ij"),
                    -1).reshape(-1, 3) * 0.0125 + [0.01, 0.01, 0.01]
    b.add_spheres(positions=grid, radii=radius, material="soil")
    b.add_clumps(template=template_three_sphere(), positions=grid[:18] + [0, 0, 0.05],
                 material="soil")
    for point, normal in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)),
                          ((0.08, 0, 0), (-1, 0, 0)), ((0, 0, 0), (0, 1, 0)),
                          ((0, 0.08, 0), (0, -1, 0))):
        b.add_wall_plane(point=point, normal=normal, material="soil")
    # the paddle in the gap between two rows of spheres (y 0.040 .. 0.0425 m): no overlap
    b.add_wall_mesh(mesh_box(lower=(0.02, 0.0405, 0.002), upper=(0.06, 0.042, 0.03)),
                    material="soil", motion=KinematicsRotation(axis=(0, 0, 1),
                                                               point=(0.04, 0.04, 0.0),
                                                               angular_speed=3.0))
    return b.finalize()


def test_restart_continues_bit_for_bit(tmp_path):
    model, state = _scene()
    solver = SolverDEM(model)
    solver.run(state, steps=1500)
    path = state_save(tmp_path / "run.ckpt.npz", model, state)
    solver.run(state, steps=1500)

    restored, meta = state_load(path, model)
    assert meta["step"] == 1500
    SolverDEM(model).run(restored, steps=1500)
    assert np.array_equal(restored.position, state.position)
    assert np.array_equal(restored.angular_velocity, state.angular_velocity)
    assert np.array_equal(restored.clump_quaternion, state.clump_quaternion)
    assert np.array_equal(restored.meshes.loads()[0][1], state.meshes.loads()[0][1])
    assert state.meshes.contact_count() > 0


def test_checkpoint_with_history_in_rows_still_loads_and_continues_bit_for_bit(tmp_path):
    """Checkpoints written before 2026-12-22 keep the contact history in rows
    (n, slots, width), lacking ``history_start`` and ``partner``."""
    model, state = _scene()
    solver = SolverDEM(model)
    solver.run(state, steps=1500)
    path = state_save(tmp_path / "run.ckpt.npz", model, state)
    arrays, meta = checkpoint_load(path)
    nb = state.neighbors
    arrays["nbr_history"] = nb.history_rows(nb.slots)
    start = nb.history_start.copy()  # (the run below may reuse nb's arrays)
    del arrays["nbr_history_start"], arrays["nbr_partner"]
    old = checkpoint_save(tmp_path / "old.ckpt.npz", arrays=arrays, metadata=meta)
    solver.run(state, steps=1500)

    restored, _ = state_load(old, model)
    assert np.array_equal(restored.neighbors.history_start, start)
    SolverDEM(model).run(restored, steps=1500)
    assert np.array_equal(restored.position, state.position)
    assert np.array_equal(restored.angular_velocity, state.angular_velocity)
    assert np.array_equal(restored.neighbors.history, state.neighbors.history)


def test_checkpoint_of_another_scene_is_refused(tmp_path):
    model, state = _scene()
    path = state_save(tmp_path / "run.ckpt.npz", model, state)
    b = DemModelBuilder()
    b.add_material(Material(name="soil", density=2600.0, youngs_modulus=1e7, poisson_ratio=0.3))
    b.set_contact_pair("soil", "soil", ContactPair(restitution=0.5, static_friction=0.5))
    b.add_spheres(positions=[[0, 0, 0]], radii=0.005, material="soil")
    other, _ = b.finalize()
    with pytest.raises(InputError, match="different scene"):
        state_load(path, other)


@pytest.mark.parametrize(("change", "named"), [
    ({"radius": 0.004}, "sphere radii differ"),
    ({"restitution": 0.9}, "contact-pair parameters differ"),
])
def test_checkpoint_of_the_same_counts_but_other_particles_or_pairs_is_refused(
        tmp_path, change, named):
    """Same counts and material names, other radii or restitution: refused, naming it."""
    model, state = _scene()
    path = state_save(tmp_path / "run.ckpt.npz", model, state)
    other, _ = _scene(**change)
    with pytest.raises(InputError, match=f"different scene: .*{named}"):
        state_load(path, other)
    again, _ = _scene()   # the same scene built again loads
    restored, _ = state_load(path, again)
    assert np.array_equal(restored.position, state.position)


def test_last_bit_differences_of_a_rebuilt_scene_still_load(tmp_path):
    """The digests compare 9 significant digits: another machine's last bits still load."""
    model, state = _scene()
    path = state_save(tmp_path / "run.ckpt.npz", model, state)
    nudged = dataclasses.replace(model, clump_inertia=model.clump_inertia * (1 + 1e-15))
    state_load(path, nudged)
    changed = dataclasses.replace(model, clump_inertia=model.clump_inertia * (1 + 1e-6))
    with pytest.raises(InputError, match="clump masses or inertias differ"):
        state_load(path, changed)


def test_checkpoint_without_digest_is_checked_on_counts_only(tmp_path):
    """Files written before 2026-12-25 (no digest) still load into a scene of the same
    counts and material names (a saved soil bin is also keyed by its configuration)."""
    model, state = _scene()
    arrays, meta = checkpoint_load(state_save(tmp_path / "run.ckpt.npz", model, state))
    del meta["model"]["digest"]
    old = checkpoint_save(tmp_path / "old.ckpt.npz", arrays=arrays, metadata=meta)
    restored, _ = state_load(old, model)
    assert np.array_equal(restored.position, state.position)
    meta["model"]["particles"] += 1
    checkpoint_save(old, arrays=arrays, metadata=meta)
    with pytest.raises(InputError, match=f"different scene: particles: checkpoint "
                                         f"{model.particle_count + 1}, this scene "
                                         f"{model.particle_count}"):
        state_load(old, model)


def test_checkpoint_that_is_not_a_state_is_refused(tmp_path):
    model, state = _scene()
    generic = checkpoint_save(tmp_path / "generic.npz", arrays={"x": np.zeros(3)},
                              metadata={"step": 0})
    with pytest.raises(InputError, match="not a soilbin DEM state checkpoint"):
        state_load(generic, model)
    arrays, meta = checkpoint_load(state_save(tmp_path / "run.ckpt.npz", model, state))
    del arrays["state_torque"]
    partial = checkpoint_save(tmp_path / "partial.npz", arrays=arrays, metadata=meta)
    with pytest.raises(InputError, match=r"not a soilbin DEM state checkpoint \(no state_torque"):
        state_load(partial, model)


def test_caller_metadata_is_kept_and_cannot_overwrite_the_state_keys(tmp_path):
    """A caller's ``metadata`` named like the checkpoint's own keys is refused, naming them
    (before: merged over them, so metadata={'step': 0} restarted the clock at step 0)."""
    model, state = _scene()
    SolverDEM(model).run(state, steps=3)
    path = state_save(tmp_path / "run.ckpt.npz", model, state, metadata={"label": "a"})
    assert state_load(path, model)[1]["label"] == "a"
    with pytest.raises(InputError, match=r"key\(s\) 'step', 'model' are the checkpoint's own"):
        state_save(tmp_path / "bad.ckpt.npz", model, state,
                   metadata={"label": "a", "step": 0, "model": {}})
    assert not (tmp_path / "bad.ckpt.npz").exists()
