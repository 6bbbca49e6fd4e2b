"""``soilbin till --estimate`` counts the settling to the caps of the scene's bin, an upper
bound (review 2026-12-25: it assumed 2.5 s whatever the scene allowed).

Cheap: the one settle here runs 0.2 s of simulated time of the tiny bin on purpose.
"""

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIELD_SCENE = ROOT / "examples" / "tillage" / "field_1100mh_120rpm.toml"


def _estimate(capsys, *args):
    from soilbin.cli import main

    assert main(["till", *map(str, args), "--estimate", "--json", "--no-cache"]) == 0
    return json.loads(capsys.readouterr().out)


def test_estimate_counts_the_settling_to_the_scenes_caps(tmp_path, capsys):
    # the field scene caps the settling at 1.2 s (fill) + 0.4 s + 0.4 s (re-settles)
    record = _estimate(capsys, FIELD_SCENE)
    assert record["settle_simulated_s"] == pytest.approx(2.0, abs=3 * 0.05 + 1e-9)
    assert record["settle_simulated_s"] >= 2.0 - 1e-6
    assert record["settle"].startswith("at most") and "upper bound" in record["settle"]
    assert "fill 1.2 s + struck off 0.4 s + at target density 0.4 s" in record["settle"]
    # a longer cap is counted: not a fixed settling time
    text = FIELD_SCENE.read_text(encoding="utf-8")
    assert "max_time = 1.2" in text
    longer = tmp_path / "longer.toml"
    longer.write_text(text.replace("max_time = 1.2", "max_time = 2.2", 1), encoding="utf-8")
    more = _estimate(capsys, longer)
    assert more["settle_simulated_s"] == pytest.approx(record["settle_simulated_s"] + 1.0,
                                                       abs=0.05 + 1e-9)
    assert more["settle_steps"] > record["settle_steps"]
    assert more["run_steps"] == record["run_steps"]
    # without a target density there is no third stage
    plain = tmp_path / "plain.toml"
    plain.write_text(text.replace("target_bulk_density = 1250.0", "", 1), encoding="utf-8")
    two = _estimate(capsys, plain)
    assert two["settle_simulated_s"] == pytest.approx(1.6, abs=2 * 0.05 + 1e-9)
    assert "at target density" not in two["settle"]


def test_estimated_settle_steps_are_those_of_a_bin_that_runs_to_its_caps(tiny_scene):
    """A bed that never meets the criteria runs every stage to its cap: the steps the
    estimate counts are then exactly those the preparation takes."""
    from soilbin.tillage.estimate import estimate_run
    from soilbin.tillage.soil_bin import prepare_soil_bin

    config = tiny_scene.bin.model_copy(update={
        "settle": tiny_scene.bin.settle.model_copy(update={
            "kinetic_energy_per_particle": 1e-30, "max_time": 0.12}),
        "resettle_max_time": 0.07, "target_bulk_density": None})
    record = estimate_run(tiny_scene.model_copy(update={"bin": config}), rate=8e6)
    prepared = prepare_soil_bin(config, cache_dir=None)
    assert not prepared.settled
    assert record["settle_steps"] == prepared.settle_steps > 0
    assert record["settle_simulated_s"] == pytest.approx(prepared.settle_time, rel=1e-9)


def test_estimate_reads_mass_fractions_as_the_fill_draws_them(tmp_path, capsys):
    # A mix by mass with mass shares = count shares x template volume is the same mix as
    # the one by count: the same particles and spheres (review 2026-12-25: the spheres
    # per particle read mass shares as count shares).
    from soilbin.dem.clumps import clump_mass_properties
    from soilbin.tillage.scene import load_scene
    from soilbin.tillage.soil_bin import bin_templates

    count_shares = (0.5, 0.3, 0.2)
    scene, _ = load_scene(FIELD_SCENE)
    volumes = [clump_mass_properties(t).volume for t in bin_templates(scene.bin)]
    mass_shares = [c * v for c, v in zip(count_shares, volumes, strict=True)]
    text = FIELD_SCENE.read_text(encoding="utf-8")
    assert "[bin.mix]" not in text and "\n[bin]\n" in text
    records = {}
    for basis, shares in (("count", count_shares), ("mass", mass_shares)):
        path = tmp_path / f"{basis}.toml"
        path.write_text(text + f"\n[bin.mix]\nfractions = {list(shares)}\n"
                        f"fraction_basis = \"{basis}\"\n", encoding="utf-8")
        records[basis] = _estimate(capsys, path)
    assert records["mass"]["particles"] == records["count"]["particles"]
    assert records["mass"]["spheres"] == records["count"]["spheres"]
    # the shares differ from an even mix: the check has something to tell apart
    assert records["count"]["spheres"] != round(records["count"]["particles"] * 2.0)


def test_estimate_matches_the_field_bin_as_prepared(capsys):
    # docs/validation.md, "Rotary tiller (DEM): field comparison": the default-scale bin
    # kept 14,979 particles and ran at 5.62e-5 s; at the fill's 0.52 the estimate said
    # 14,099 particles (6 % low) and 5.92e-5 s (5 % high)
    import math

    from soilbin.tillage.scene import load_scene
    from soilbin.tillage.soil_bin import (
        SETTLED_SOLID_FRACTION_GUESS,
        estimated_particle_count,
        fill_particle_count,
    )

    record = _estimate(capsys, FIELD_SCENE)
    assert record["particles"] == pytest.approx(14979, rel=0.01)
    assert record["time_step_s"] == pytest.approx(5.62e-5, rel=0.01)
    # the fill itself is unchanged: it still places (1 + overfill) x the count at 0.52
    config = load_scene(FIELD_SCENE)[0].bin
    assert SETTLED_SOLID_FRACTION_GUESS == 0.52
    assert fill_particle_count(config) == math.ceil(
        estimated_particle_count(config, solid_fraction=0.52) * (1.0 + config.overfill))
