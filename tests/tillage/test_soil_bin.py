"""The soil bin: bulk density, target density, strike-off, saved and reused, invalidated."""

import time
from pathlib import Path

import numpy as np
import pytest

from soilbin.config import validate
from soilbin.errors import InputError
from soilbin.tillage.soil_bin import (
    SoilBinConfig,
    bin_particle_size,
    bin_sample_box,
    load_soil_bin,
    prepare_soil_bin,
    resolve_calibrated,
    soil_bin_key,
)

ROOT = Path(__file__).resolve().parents[2]
FIELD_SCENE = ROOT / "examples" / "tillage" / "field_1100mh_120rpm.toml"


def test_bulk_density_is_mass_over_volume_of_the_sample_box(tiny_bin):
    b = tiny_bin
    assert not b.reused and b.settled, b.message
    # independently: every clump centre and mass straight from the state and the model
    lower, upper = (np.array(c) for c in bin_sample_box(b.config,
                                                        surface_height=b.surface_height))
    centres, masses = b.state.clump_position, b.model.clump_mass
    inside = np.all((centres >= lower) & (centres < upper), axis=1)
    expected = masses[inside].sum() / np.prod(upper - lower)
    print(f"bulk density {b.bulk_density:.6f}, independent {expected:.6f} kg/m^3")
    assert b.bulk_density == pytest.approx(expected, rel=1e-12)
    overall = masses.sum() / (b.config.length * b.config.width * b.surface_height)
    assert b.bulk_density_overall == pytest.approx(overall, rel=1e-12)
    assert b.solid_fraction == pytest.approx(b.bulk_density / b.grain_density, rel=1e-12)


def test_target_bulk_density_is_reached(tiny_bin):
    b = tiny_bin
    target = b.config.target_bulk_density
    # the grain density is scaled on the settled packing, then the bed settles again:
    # the re-settling moves the particles by far less than a size, 1 % is ample
    print(f"bulk density {b.bulk_density:.2f} kg/m^3, target {target}")
    assert b.bulk_density == pytest.approx(target, rel=0.01)
    assert b.grain_density != b.config.soil.density


def test_bed_is_struck_off_at_the_soil_height(tiny_bin):
    b = tiny_bin
    # every stage goes on from the one before: the bin's time and steps are the state's
    assert b.settle_steps == b.state.step > 0 and b.settle_time == b.state.time
    size = bin_particle_size(b.config)
    # strike-off removed every particle with its centre above the soil height; the
    # resettled surface (top of the highest sphere per column) lies within a size of it
    assert b.state.clump_position[:, 2].max() < b.config.soil_height + 0.5 * size
    assert abs(b.surface_height - b.config.soil_height) < size
    # nothing left the trough
    lo, hi = b.state.position.min(axis=0), b.state.position.max(axis=0)
    assert lo.min() > 0.0 and hi[0] < b.config.length and hi[1] < b.config.width


def test_strike_off_carries_motion_and_contact_history(tiny_scene):
    """Keeping every clump, the struck-off stage goes on bit for bit as the first stage
    would have (so motion, poses and history all carry over); striking off the top,
    the kept pairs keep their tangential springs."""
    from soilbin.tillage.soil_bin import _fill, _solver, bin_particle_builder, strike_off

    config = tiny_scene.bin
    fill = _fill(config)
    model1, state1 = bin_particle_builder(
        config, density=config.soil.density, template_ids=fill.template_ids,
        positions=fill.positions, quaternions=fill.quaternions,
        damping=config.settle_damping_ratio).finalize()
    solver1 = _solver(model1, config=config, device="cpu", threads=None)
    solver1.run(state1, steps=1500)
    everything = np.ones(model1.clump_mass.shape[0], bool)
    ids, damping = fill.template_ids, config.settle_damping_ratio
    model2, state2 = strike_off(config, model1, state1, template_ids=ids, keep=everything,
                                damping=damping)
    assert np.array_equal(model2.clump_template, model1.clump_template)
    solver1.run(state1, steps=300)
    _solver(model2, config=config, device="cpu", threads=None).run(state2, steps=300)
    assert np.array_equal(state2.position, state1.position)
    assert np.array_equal(state2.clump_momentum, state1.clump_momentum)
    assert state2.time == state1.time and state2.step == state1.step
    # strike off the upper half: the pairs between kept spheres keep their history
    z = state1.clump_position[:, 2]
    keep = z < np.median(z)
    model3, state3 = strike_off(config, model1, state1, template_ids=ids, keep=keep,
                                damping=damping)
    assert state3.neighbors.history.shape[0] > 0
    springs = np.linalg.norm(state3.neighbors.history[:, :3], axis=1)
    assert (springs > 0).sum() > 50
    assert state3.position.shape[0] == model3.particle_count


def test_saved_bin_is_reused_bit_for_bit(tiny_bin, bin_cache):
    assert tiny_bin.path is not None and tiny_bin.path.is_file()
    assert tiny_bin.path.with_suffix(".json").is_file()
    t0 = time.perf_counter()
    again = prepare_soil_bin(tiny_bin.config, cache_dir=bin_cache)
    elapsed = time.perf_counter() - t0
    assert again.reused and again.settle_steps == tiny_bin.settle_steps
    # loaded, not re-settled: a small fraction of the preparation time
    assert elapsed < 0.5 * tiny_bin.wall_s, (elapsed, tiny_bin.wall_s)
    np.testing.assert_array_equal(again.state.position, tiny_bin.state.position)
    np.testing.assert_array_equal(again.state.clump_quaternion,
                                  tiny_bin.state.clump_quaternion)
    np.testing.assert_array_equal(again.state.neighbors.history,
                                  tiny_bin.state.neighbors.history)
    assert again.bulk_density == tiny_bin.bulk_density


def test_changed_input_invalidates_the_saved_bin(tiny_bin, bin_cache):
    config = tiny_bin.config
    for update in ({"seed": 1}, {"soil_height_mm": 101.0},
                   {"soil_soil": config.soil_soil.model_copy(update={"static_friction": 0.5})},
                   {"target_bulk_density": 1300.0}):
        changed = config.model_copy(update=update)
        assert soil_bin_key(changed) != tiny_bin.key, update
        with pytest.raises(InputError, match="another configuration"):
            load_soil_bin(changed, path=tiny_bin.path)
    # the unchanged configuration, rebuilt from scratch, has the same key
    same = validate(SoilBinConfig, config.model_dump(mode="json"))
    assert soil_bin_key(same) == tiny_bin.key


def test_calibrated_file_replaces_the_pairs(tmp_path):
    from soilbin.calibration.export import write_calibrated

    write_calibrated(tmp_path, calibrated={"soil_soil": {"restitution": 0.45,
                                                         "rolling_friction": 0.1,
                                                         "static_friction": 0.55}},
                     campaign="t", provenance={}, notes=[])
    config = SoilBinConfig(calibrated_file="calibrated.toml")
    with pytest.raises(InputError, match="resolve"):
        soil_bin_key(config)
    resolved = resolve_calibrated(config, base=tmp_path)
    assert resolved.soil_soil.static_friction == 0.55 and resolved.calibrated_file == ""
    assert resolved.soil_tool == config.soil_tool
    assert soil_bin_key(resolved) != soil_bin_key(SoilBinConfig())
    with pytest.raises(InputError, match="no such"):
        resolve_calibrated(SoilBinConfig(calibrated_file="missing.toml"), base=tmp_path)


@pytest.mark.parametrize(("data", "words"), [
    ({"width_mm": -5}, ["width_mm", "-5", "mm", "greater than 0"]),
    ({"soil": {"name": "soil", "density": 2600, "poisson_ratio": 1250,
               "shear_modulus": 1e7, "yield_strength": 2e6}},
     ["soil.poisson_ratio", "1250", "less than 0.5"]),
    ({"target_bulk_density": 20.0}, ["target_bulk_density", "kg/m^3"]),
    ({"lenght_mm": 100.0}, ["unknown key 'lenght_mm'"]),
    ({"soil_height_mm": 10.0}, ["soil_height_mm", "particle sizes"]),
    ({"soil_height_mm": 400.0},
     ["soil_height_mm = 400.0 mm: must not exceed the trough's height_mm = 250.0 mm"]),
    # the solver names a step above half the critical one as a blow-up's likely cause
    ({"time_step_fraction": 1.0},
     ["time_step_fraction' = 1.0", "must be above 0 and at most 0.5"]),
    ({"time_step_fraction": 0.0}, ["time_step_fraction' = 0.0", "above 0 and at most 0.5"]),
])
def test_bad_bin_input_names_the_field(data, words):
    with pytest.raises(InputError) as info:
        validate(SoilBinConfig, data, source="scene.toml")
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_field_scene_with_soil_above_the_trough_is_refused():
    import tomllib

    from soilbin.tillage.scene import TillageScene

    data = tomllib.loads(FIELD_SCENE.read_text())
    assert validate(TillageScene, data).bin.soil_height_mm <= data["bin"]["height_mm"]
    data["bin"]["soil_height_mm"] = 400.0  # in the 250 mm trough
    with pytest.raises(InputError) as info:
        validate(TillageScene, data, source="field.toml")
    assert str(info.value) == ("field.toml: bin: soil_height_mm = 400.0 mm: must not exceed "
                               "the trough's height_mm = 250.0 mm")
    data["bin"]["soil_height_mm"] = data["bin"]["height_mm"]  # level with the rim: allowed
    validate(TillageScene, data)


def test_example_scenes_still_validate():
    from soilbin.tillage.scene import load_scene

    for path in (FIELD_SCENE, ROOT / "examples" / "comparison" / "single_blade_dem.toml"):
        scene, _ = load_scene(path)
        assert scene.bin.soil_height_mm <= scene.bin.height_mm
        assert 0.0 < scene.bin.time_step_fraction <= 0.5


@pytest.mark.parametrize(("overlap", "accepted"), [(0.0514, True), (0.08, True), (0.3, False)])
def test_rebuilt_bed_accepts_settled_contact_overlaps(overlap, accepted):
    # A bed settled under the HSCM keeps the plastic overlap of the fill's impacts: the
    # default field bin was refused at 5.14 % of r by the former 5 % limit (2026-12-17),
    # and a 6 mm sphere landing at ~2.4 m/s reaches ~8 % (SETTLED_OVERLAP_TOLERANCE).
    # A rebuild must accept these and still refuse a sphere pushed 30 % into another.
    from soilbin.labtests.config import ParticleMix
    from soilbin.tillage.soil_bin import SETTLED_OVERLAP_TOLERANCE, bin_particle_builder

    config = SoilBinConfig(mix=ParticleMix(templates=("single",), fractions=(1.0,)))
    r = 0.006
    gap = 2.0 * r - overlap * r
    positions = np.array([[0.5, 0.3, 0.1], [0.5 + gap, 0.3, 0.1]])
    builder = bin_particle_builder(config, density=2600.0, template_ids=np.zeros(2, int),
                                   positions=positions,
                                   quaternions=np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)))
    if accepted:
        model, _ = builder.finalize(overlap_tolerance=SETTLED_OVERLAP_TOLERANCE)
        assert model.particle_count == 2
    else:
        with pytest.raises(InputError, match="overlap"):
            builder.finalize(overlap_tolerance=SETTLED_OVERLAP_TOLERANCE)


class _WouldSettle(Exception):
    """Raised instead of filling a bin: the test only needs to know one would be made."""


def _refuse_to_settle(config):
    raise _WouldSettle


def test_a_damaged_saved_bin_is_prepared_afresh(tiny_bin, tmp_path, monkeypatch):
    # a cache entry is not the user's data: a damaged one is replaced, not an error
    import soilbin.tillage.soil_bin as soil_bin

    damaged = tmp_path / tiny_bin.path.name
    damaged.write_bytes(tiny_bin.path.read_bytes()[:1000])
    with pytest.raises(InputError):
        load_soil_bin(tiny_bin.config, path=damaged)
    monkeypatch.setattr(soil_bin, "_fill", _refuse_to_settle)
    with pytest.raises(_WouldSettle):
        prepare_soil_bin(tiny_bin.config, cache_dir=tmp_path)


def test_an_unwritable_cache_is_refused_before_settling(tiny_bin, tmp_path, monkeypatch):
    import soilbin.tillage.soil_bin as soil_bin

    monkeypatch.setattr(soil_bin, "_fill", _refuse_to_settle)
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(InputError, match=r"soil-bin cache folder .*a-file/bins: cannot write "
                       r"there .*--no-cache"):
        prepare_soil_bin(tiny_bin.config, cache_dir=blocker / "bins")
    with pytest.raises(InputError, match="is a file, not a folder"):
        prepare_soil_bin(tiny_bin.config, cache_dir=blocker)
