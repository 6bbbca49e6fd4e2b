"""Particle numbering: factory fills come cell by cell, and a mixed fill keeps its order.

The force pass splits the spheres into contiguous index blocks, one per thread; a sphere
with a lower-index neighbour in another block is *late* and takes the slower path
(``kernels_cpu.late_pairs``). These tests pin the numbering that keeps late spheres few.
"""

import numpy as np
import pytest

from soilbin.dem.clumps import reference_templates
from soilbin.dem.factory import FillRegionBox, cell_order, factory_fill
from soilbin.dem.model import DemModelBuilder
from soilbin.dem.neighbors import initial_slots, late_particles_for, rebuild
from soilbin.dem.state import NeighborList, history_width
from soilbin.errors import InputError
from soilbin.materials import ContactPair, Material

TEMPLATES = reference_templates()
BOX = FillRegionBox(lower=(0.0, 0.0, 0.0), upper=(0.1, 0.1, 0.1))


def _cell_keys(positions, cell):
    cells = np.floor((positions - positions.min(axis=0)) / cell).astype(np.int64)
    return cells[:, 2], cells[:, 1], cells[:, 0]


def test_cell_order_numbers_cells_bottom_up_then_y_then_x():
    rng = np.random.default_rng(3)
    x = rng.random((500, 3))
    order = cell_order(x, 0.1)
    assert sorted(order.tolist()) == list(range(500))
    z, y, xx = _cell_keys(x[order], 0.1)
    key = (z * 100 + y) * 100 + xx
    assert np.all(np.diff(key) >= 0)
    # stable: within a cell, the original order
    same = np.flatnonzero(np.diff(key) == 0)
    assert np.all(order[same] < order[same + 1])
    assert cell_order(np.zeros((0, 3)), 0.1).shape == (0,)


def test_factory_fill_comes_in_cell_order():
    fill = factory_fill(region=BOX, templates=TEMPLATES, fractions=(1, 1, 1),
                        solid_density=2600.0, seed=1)
    assert fill.count > 150
    r_max = max(float(t.sphere_radii.max()) for t in TEMPLATES)
    np.testing.assert_array_equal(cell_order(fill.positions, 2 * r_max),
                                  np.arange(fill.count))


def _model(fill, *, grouped):
    b = DemModelBuilder(normal_model="hscm")
    b.add_material(Material(name="soil", density=2600.0, shear_modulus=1e7,
                            poisson_ratio=0.3, yield_strength=2e6))
    b.set_contact_pair("soil", "soil", ContactPair(restitution=0.4, static_friction=0.5))
    if grouped:
        for k, template in enumerate(TEMPLATES):
            rows = fill.template_ids == k
            b.add_clumps(template=template, positions=fill.positions[rows],
                         orientations=fill.quaternions[rows], material="soil")
    else:
        b.add_clump_mix(templates=TEMPLATES, template_ids=fill.template_ids,
                        positions=fill.positions, orientations=fill.quaternions,
                        material="soil")
    return b.finalize()


def _late_fraction(model, state):
    skin = 0.5 * float(model.radius.min())
    empty = NeighborList.empty(model.particle_count, initial_slots(model.radius, skin), skin,
                               width=history_width(model))
    nb = rebuild(state.position, model.radius, empty, body=np.asarray(model.body))
    n = model.particle_count
    late = late_particles_for(nb, np.array([0, n // 2, n], np.int64))
    return late.particles.shape[0] / n


def test_mixed_clumps_keep_the_fill_order_and_the_same_particles():
    fill = factory_fill(region=BOX, templates=TEMPLATES, fractions=(1, 1, 1),
                        solid_density=2600.0, seed=2)
    mixed, mixed_state = _model(fill, grouped=False)
    grouped, grouped_state = _model(fill, grouped=True)
    np.testing.assert_array_equal(mixed_state.clump_position, fill.positions)
    # the same clumps, numbered differently: grouped order = stable sort by template
    perm = np.argsort(fill.template_ids, kind="stable")
    np.testing.assert_array_equal(grouped_state.clump_position, mixed_state.clump_position[perm])
    for name in ("clump_mass", "clump_inertia", "clump_template"):
        np.testing.assert_array_equal(getattr(grouped, name), getattr(mixed, name)[perm])
    # each clump's spheres: same radii, offsets and world positions (to the bit)
    for c_grouped, c_mixed in enumerate(perm):
        a = slice(*grouped.clump_sphere_start[c_grouped:c_grouped + 2])
        b = slice(*mixed.clump_sphere_start[c_mixed:c_mixed + 2])
        ia, ib = grouped.clump_sphere_index[a], mixed.clump_sphere_index[b]
        np.testing.assert_array_equal(grouped.radius[ia], mixed.radius[ib])
        np.testing.assert_array_equal(grouped.clump_body_offset[a], mixed.clump_body_offset[b])
        np.testing.assert_array_equal(grouped_state.position[ia], mixed_state.position[ib])
        assert len(set(mixed.body[ib].tolist())) == 1
    # the point of it: few late spheres when the fill's order is kept
    kept, by_template = _late_fraction(mixed, mixed_state), _late_fraction(grouped, grouped_state)
    print(f"late spheres with two blocks: {kept:.3f} in fill order, {by_template:.3f} "
          "grouped by template")
    assert kept < 0.15 and by_template > 3 * kept


def test_add_clump_mix_refuses_bad_template_ids():
    b = DemModelBuilder()
    b.add_material(Material(name="soil", density=2600.0, youngs_modulus=1e7,
                            poisson_ratio=0.3))
    with pytest.raises(InputError, match="template_ids"):
        b.add_clump_mix(templates=TEMPLATES, template_ids=[0, 3], positions=np.zeros((2, 3)),
                        material="soil")
    with pytest.raises(InputError, match="template_ids"):
        b.add_clump_mix(templates=TEMPLATES, template_ids=[0], positions=np.zeros((2, 3)),
                        material="soil")
    with pytest.raises(InputError, match="ClumpTemplate"):
        b.add_clump_mix(templates=["single"], template_ids=[0], positions=np.zeros((1, 3)),
                        material="soil")
