"""Read-only scene arrays and the writeable owners the kernels get (dem/kernel_args.py)."""

import copy
import pickle

import numpy as np
import pytest

from soilbin.dem.kernel_args import KernelView, kernel_array, readonly_view
from soilbin.dem.model import DemModelBuilder
from soilbin.materials import ContactPair, Material


def test_readonly_view_is_read_only_and_its_owner_writeable():
    source = np.arange(6.0).reshape(2, 3)
    view = readonly_view(source)
    with pytest.raises(ValueError):
        view[0, 0] = 1.0
    owner = kernel_array(view)
    assert owner.flags.writeable and owner.flags.c_contiguous
    assert np.shares_memory(owner, view) and owner.shape == view.shape
    assert not np.shares_memory(view, source)  # a copy: the caller's array is untouched
    assert source.flags.writeable


def test_kernel_array_leaves_other_arrays_alone():
    plain = np.zeros(3)
    assert kernel_array(plain) is plain
    frozen = np.zeros(3)
    frozen.flags.writeable = False
    assert kernel_array(frozen) is frozen  # no writeable owner to hand out
    sliced = readonly_view(np.zeros(4))[1:]
    assert kernel_array(sliced) is sliced  # its base has another shape


def _model():
    b = DemModelBuilder()
    b.add_material(Material(name="m", density=2600.0, youngs_modulus=1e7, poisson_ratio=0.3))
    b.set_contact_pair("m", "m", ContactPair(restitution=0.5, static_friction=0.5))
    b.add_spheres(positions=[[0.0, 0.0, 0.01], [0.0, 0.0, 0.03]], radii=0.005, material="m")
    b.add_wall_plane(point=(0, 0, 0), normal=(0, 0, 1), material="m")
    return b.finalize()[0]


def test_kernel_view_of_a_model():
    model = _model()
    assert not model.radius.flags.writeable
    view = KernelView(model)
    assert view.radius.flags.writeable and np.shares_memory(view.radius, model.radius)
    assert view.pair_table.flags.writeable
    assert view.particle_count == model.particle_count == 2  # scalars pass through
    assert view.normal_model == model.normal_model
    with pytest.raises(AttributeError):
        view.no_such_field  # noqa: B018
    assert copy.deepcopy(view) is view
    again = pickle.loads(pickle.dumps(view))
    np.testing.assert_array_equal(again.radius, model.radius)
