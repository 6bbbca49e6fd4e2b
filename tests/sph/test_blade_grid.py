"""The blade's triangle grid: the NumPy build equals the former pure-Python loop, and an
absurd grid (a blade in the wrong unit) is refused instead of hanging."""

import math

import numpy as np
import pytest

from soilbin.errors import InputError
from soilbin.sph.blade_contact import BladeContact
from soilbin.tillage.blades import flat_blade, rotary_blade


def _loop_grid(tri, search, cell):
    """The grid build as it was (pure Python, one cell at a time): the reference."""
    tri = tri.reshape(-1, 3, 3)
    lo = tri.min(axis=(0, 1)) - search - cell
    hi = tri.max(axis=(0, 1)) + search + cell
    n = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
    lists = {}
    tlo = np.floor((tri.min(axis=1) - search - lo) / cell).astype(np.int64)
    thi = np.floor((tri.max(axis=1) + search - lo) / cell).astype(np.int64)
    for t in range(len(tri)):
        for k2 in range(tlo[t, 2], thi[t, 2] + 1):
            for k1 in range(tlo[t, 1], thi[t, 1] + 1):
                for k0 in range(tlo[t, 0], thi[t, 0] + 1):
                    lists.setdefault(int((k2 * n[1] + k1) * n[0] + k0), []).append(t)
    counts = np.zeros(int(n.prod()) + 1, dtype=np.int64)
    for c, ts in lists.items():
        counts[c + 1] = len(ts)
    start = np.cumsum(counts)
    flat = np.empty(int(start[-1]), dtype=np.int64)
    for c, ts in lists.items():
        flat[start[c]:start[c] + len(ts)] = ts
    return lo, n, start, flat


def _contact(mesh, spacing):
    return BladeContact(vertices=mesh.vertices, faces=mesh.faces, centre=(0, 0, 0),
                        velocity=(0, 0, 0), axis=(0, 1, 0), angular_speed=0.0,
                        initial_angle=0.0, spacing=spacing, mass=0.1, bulk_modulus=1e6,
                        dim=3, time_step=1e-4)


@pytest.mark.parametrize("mesh, spacing", [
    (rotary_blade("IT245"), 0.01),
    (rotary_blade("IT225", segment_length=0.002), 0.004),
    # 12 large triangles over many cells: boxes of many shapes
    (flat_blade(width=0.2, length=0.1, thickness=0.01, rake_angle=math.radians(60)), 0.007),
])
def test_grid_equals_the_loop_build(mesh, spacing):
    blade = _contact(mesh, spacing)
    lo, n, start, flat = _loop_grid(blade.geometry_arrays()["tri"], blade.reach, spacing)
    g = blade.geometry_arrays()
    np.testing.assert_array_equal(g["grid_lo"], lo)
    np.testing.assert_array_equal(g["grid_n"], n)
    np.testing.assert_array_equal(g["cell_start"], start)
    np.testing.assert_array_equal(g["cell_tris"], flat)
    assert g["cell_tris"].dtype == np.int64 and g["cell_start"].dtype == np.int64


def test_a_blade_in_the_wrong_unit_is_refused_not_built():
    # the IT245 read as metres from a millimetre file: 256 m long; at 20 mm cells the
    # former loop visited ~1e11 cells (it hung)
    mesh = rotary_blade("IT245")
    mesh.apply_scale(1000.0)
    with pytest.raises(InputError, match="length unit"):
        _contact(mesh, 0.02)


@pytest.mark.parametrize(("kw", "message"), [
    ({"penalty_factor": math.nan}, "penalty_factor = nan: must be > 0"),
    ({"friction_decay": -10.0}, "friction_decay = -10.0 s/m: must be >= 0"),
    ({"friction_decay": math.nan}, "friction_decay = nan s/m: must be >= 0"),
    ({"mass": -1.0}, "mass = -1.0 kg: must be > 0"),  # was a math domain error
    ({"spacing": 0.0}, "spacing = 0.0 m: must be > 0"),  # was a contact grid of 3e14 cells
    ({"bulk_modulus": math.nan}, "bulk_modulus = nan Pa: must be > 0"),
    ({"dim": 1}, "dim = 1: must be 2 or 3")])
def test_blade_contact_parameters_out_of_range_are_refused(kw, message):
    mesh = flat_blade(width=0.2, length=0.2, thickness=0.008, rake_angle=math.pi / 2)
    base = dict(vertices=mesh.vertices, faces=mesh.faces, centre=(0, 0, 0),
                velocity=(1, 0, 0), axis=(0, 1, 0), angular_speed=0.0, initial_angle=0.0,
                spacing=0.02, mass=0.01, bulk_modulus=0.83e6, dim=3, time_step=1.5e-4)
    with pytest.raises(InputError) as exc:
        BladeContact(**(base | kw))
    assert str(exc.value).startswith(message)
