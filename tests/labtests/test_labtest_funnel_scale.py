"""The funnel at the tiny and full scales: its heights scale, its diameters do not.

Before 2026-12-24 the funnel was never scaled: ``--scale tiny`` poured its 300 particles
from the 150 mm outlet written for the default heap of ~110 mm, and the heap came out flat
and was refused after the whole run (seed 1, the example's: the surface fell 19.7 mm, under
the tiny floor of 2 diameters, 24 mm). Now the cone height and the outlet's height above
the plate scale by ``setup_length_factor`` (0.46) at tiny; the outlet and top diameters
stay (the particles do not scale; a 50 mm outlet arched). Measured with the example (Table
6, 300 particles, 2026-12-24, docs/labtests.md): seeds 0-4 all measured, 17.3-22.8 deg from
the particles, heaps 46-52 mm high; the funnel scaled but for its outlet (top 93 mm, outlet
70 mm) was refused for seeds 0-2.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import soilbin.labtests.repose as repose_module
from soilbin.labtests.config import load_repose_config
from soilbin.labtests.scene import setup_length_factor

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "labtests" / "repose_funnel.toml"


def _funnel_config(**update):
    return load_repose_config(EXAMPLE).model_copy(update=update)


def test_tiny_funnel_scales_its_heights_and_keeps_its_diameters():
    config = _funnel_config(scale="tiny")
    factor = setup_length_factor(scale="tiny", particle_count=None)
    assert factor == pytest.approx(0.1 ** (1 / 3))
    funnel = repose_module.scaled_funnel(config)
    assert funnel.cone_height_mm == pytest.approx(150.0 * factor)  # 69.6 mm
    assert funnel.outlet_height_mm == pytest.approx(150.0 * factor)
    assert funnel.outlet_diameter_mm == config.funnel.outlet_diameter_mm == 70.0
    assert funnel.top_diameter_mm == config.funnel.top_diameter_mm == 200.0


def test_full_funnel_scales_its_heights_and_its_plate():
    # 2026-12-25: as written (150 mm) the full heap of 12000 (170-223 mm estimated) would
    # reach the outlet and choke the pour, and overrun the 500 mm plate (~340 mm radius)
    config = _funnel_config(scale="full")
    factor = setup_length_factor(scale="full", particle_count=None)
    assert factor == pytest.approx(4 ** (1 / 3))
    funnel = repose_module.scaled_funnel(config)
    assert funnel.cone_height_mm == pytest.approx(150.0 * factor)  # 238 mm
    assert funnel.outlet_height_mm == pytest.approx(150.0 * factor)
    assert funnel.outlet_diameter_mm == 70.0 and funnel.top_diameter_mm == 200.0
    assert funnel.outlet_height > repose_module.funnel_heap_height(config, angle_deg=35.0)
    assert repose_module.funnel_plate_factor(config) == pytest.approx(factor)
    # the tiny heap keeps the plate as written (never shrunk)
    assert repose_module.funnel_plate_factor(_funnel_config(scale="tiny")) == 1.0
    assert repose_module.funnel_plate_factor(_funnel_config(scale="default")) == 1.0


@pytest.mark.parametrize("update", [{"scale": "default"},
                                    {"scale": "full", "particle_count": 12000},
                                    {"scale": "tiny", "particle_count": 300},
                                    {"scale": "default", "particle_count": 500}])
def test_other_scales_and_explicit_counts_use_the_funnel_as_written(update):
    """The calibration runs at default: the same object, so the same floats."""
    config = _funnel_config(**update)
    assert repose_module.scaled_funnel(config) is config.funnel


class _Built(Exception):
    pass


def _built_funnel(monkeypatch, config) -> dict:
    """The frustum and hopper the funnel run builds for ``config``, without simulating."""
    import soilbin.dem.meshes as meshes

    made: dict = {}

    def recorder(maker):
        def make(**kwargs):
            made[kwargs["name"]] = kwargs
            return maker(**kwargs)
        return make

    monkeypatch.setattr(meshes, "mesh_frustum", recorder(meshes.mesh_frustum))
    monkeypatch.setattr(meshes, "mesh_cylinder", recorder(meshes.mesh_cylinder))

    def stop(solver, state, **kwargs):
        made["lowest_sphere_bottom"] = float((state.position[:, 2]
                                              - solver.model.radius).min())
        raise _Built

    monkeypatch.setattr(repose_module, "run_until_settled", stop)
    with pytest.raises(_Built):
        repose_module._funnel(config, progress=False, time_step=None)
    return made


def test_the_tiny_funnel_run_builds_the_scaled_funnel(monkeypatch):
    factor = setup_length_factor(scale="tiny", particle_count=None)
    made = _built_funnel(monkeypatch, _funnel_config(scale="tiny"))
    frustum, hopper = made["funnel"], made["hopper"]
    assert frustum["base_z"] == pytest.approx(0.150 * factor)  # was 0.150
    assert frustum["height"] == pytest.approx(0.150 * factor)
    assert frustum["radius_bottom"] == pytest.approx(0.035)
    assert frustum["radius_top"] == pytest.approx(0.100)
    assert hopper["base_z"] == pytest.approx(0.300 * factor)
    # the charge starts in the hopper, above the scaled funnel's top
    assert made["lowest_sphere_bottom"] > 0.300 * factor


def test_the_default_funnel_run_builds_the_funnel_as_written(monkeypatch):
    made = _built_funnel(monkeypatch, _funnel_config(scale="default"))
    assert made["funnel"]["base_z"] == pytest.approx(0.150)
    assert made["funnel"]["height"] == pytest.approx(0.150)
    assert made["hopper"]["base_z"] == pytest.approx(0.300)


def test_repose_help_no_longer_says_the_funnel_cannot_form_a_tiny_heap(capsys):
    from soilbin.cli import main

    with pytest.raises(SystemExit):
        main(["labtest", "repose", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "only the lifting cylinder forms a heap" not in text
    assert "the funnel only in height" in text



def test_a_flat_tiny_funnel_heap_no_longer_blames_the_unscaled_funnel(monkeypatch):
    """A tiny heap that falls short of the floor is refused with a hint to try another
    seed or the default scale, no longer with "the funnel is not scaled"."""
    import numpy as np

    from soilbin.errors import SimulationError
    from soilbin.labtests.scene import SettleOutcome

    radius = 0.006
    grid = np.arange(-0.08, 0.08, 2 * radius)
    x, y = (a.ravel() for a in np.meshgrid(grid, grid))
    layer = np.column_stack([x, y, np.full(x.shape, radius)])  # one flat layer
    heap = repose_module._Heap(centres=layer, radii=np.full(len(layer), radius),
                               particle_count=len(layer),
                               outcome=SettleOutcome(True, 1.0, 1.0, ""), simulated_time=1.0,
                               message="")
    monkeypatch.setattr(repose_module, "_funnel", lambda config, **kw: heap)
    with pytest.raises(SimulationError) as caught:
        repose_module.run_repose_test(_funnel_config(scale="tiny"))
    text = str(caught.value)
    assert "repose test (funnel): the heap cannot be measured" in text
    assert "not scaled" not in text
    assert "try another seed, or scale default" in text


def test_a_blocked_funnel_is_named_first_without_the_seed_hint(monkeypatch):
    """A blocked funnel with 4 spheres on the plate was refused as "4 spheres: a heap
    needs at least 50. At scale tiny the heap of 300 particles ... try another seed", the
    blockage last. The set-up, not the seed, is the cause: it leads, and no seed hint."""
    import numpy as np

    from soilbin.errors import SimulationError
    from soilbin.labtests.scene import SettleOutcome

    radius = 0.006
    few = np.column_stack([np.arange(4) * 2 * radius, np.zeros(4), np.full(4, radius)])
    heap = repose_module._Heap(
        centres=few, radii=np.full(4, radius), particle_count=4,
        outcome=SettleOutcome(False, float("nan"), 1.55, "not settled by 1.55 s"),
        simulated_time=1.55, message="the funnel is blocked: 562 spheres are still above "
        "the outlet (outlet diameter 30 mm); not settled by 1.55 s", cleared=False)
    monkeypatch.setattr(repose_module, "_funnel", lambda config, **kw: heap)
    with pytest.raises(SimulationError) as caught:
        repose_module.run_repose_test(_funnel_config(scale="tiny"))
    text = str(caught.value)
    assert text.startswith("repose test (funnel): the funnel is blocked: 562 spheres"), text
    assert "the heap cannot be measured: 4 spheres" in text
    assert "try another seed" not in text


def test_a_blocked_funnels_particle_count_leaves_out_the_held_particles(monkeypatch):
    """particle_count counted every clump, those still in the funnel too."""
    import numpy as np

    from soilbin.labtests.scene import SettleOutcome, particle_count

    seen = {}

    def half_through(solver, state, **kwargs):  # the lower-numbered half left the funnel
        body = np.asarray(solver.model.body)
        out = body < np.median(body)
        state.position[out, 2] = 0.01
        seen.update(total=particle_count(solver.model), out=np.unique(body[out]).size)
        return SettleOutcome(False, float("nan"), 1.5, "not settled by 1.5 s")

    monkeypatch.setattr(repose_module, "run_until_settled", half_through)
    heap = repose_module._funnel(_funnel_config(scale="tiny"), progress=False, time_step=None)
    assert not heap.cleared and heap.message.startswith("the funnel is blocked")
    assert 0 < seen["out"] < seen["total"]
    assert heap.particle_count == seen["out"]


@pytest.mark.slow
def test_tiny_funnel_forms_a_measurable_heap():
    """The pipeline check itself: ``--scale tiny`` on the funnel example measures a heap
    (seed 1, 2026-12-24: 19.6 deg, heap 51 mm, settled at 1.8 s simulated; on the shared
    2-core VM 8-17 s wall with NUMBA_NUM_THREADS=1, 1-2.5 min with two Numba threads at load
    average 4-5). Before the fix it was refused as flat after the whole run."""
    config = _funnel_config(scale="tiny")
    result = repose_module.run_repose_test(config)
    record = result.as_json()
    print(record)
    assert result.settled, result.message
    assert record["particle_count"] == 300
    # a pipeline check, not a value to trust, but a heap like the others: seeds 0-4 gave
    # 17.3-22.8 deg (seed 1: 19.6 on 2026-12-24 and 12-25), so seed 1 outside 16-24 deg
    # is a different heap, not seed-to-seed scatter
    assert 16.0 < record["angle_deg"] < 24.0, record["angle_deg"]
    assert record["heap_height_mm"] > 36.0  # 3 diameters; the floor at tiny is 2 (24 mm)
