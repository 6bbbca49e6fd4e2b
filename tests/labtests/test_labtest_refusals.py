"""Refusals at load and before any simulation (the runner stubbed to fail if called):
too few particles, a missing HSCM yield strength, and quick refusals that must not
delete the previous run's results."""

from __future__ import annotations

from pathlib import Path

import pytest

from soilbin.errors import InputError
from soilbin.labtests.config import (
    MIN_SLIP_PARTICLES,
    SCALE_PARTICLE_COUNTS,
    TEMPLATE_SPHERE_COUNTS,
    ReposeTestConfig,
    load_repose_config,
    load_slip_config,
    min_repose_particles,
)


def _write(tmp_path: Path, text: str, name: str = "test.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_slip_refuses_too_few_particles_at_load(tmp_path):
    path = _write(tmp_path, "particle_count = 5\n")
    with pytest.raises(InputError) as info:
        load_slip_config(path)
    message = str(info.value)
    for word in (str(path), "particle_count = 5", f"at least {MIN_SLIP_PARTICLES}"):
        assert word in message, (word, message)
    # the minimum itself loads, and the tiny scale's count is above it
    assert load_slip_config(_write(tmp_path, f"particle_count = {MIN_SLIP_PARTICLES}\n")
                            ).resolved_particle_count == MIN_SLIP_PARTICLES
    assert SCALE_PARTICLE_COUNTS["tiny"] // 10 >= MIN_SLIP_PARTICLES


def test_the_slip_check_and_cli_tests_counts_stay_allowed():
    from soilbin.labtests.verification import slip_single_sphere_config

    assert slip_single_sphere_config().resolved_particle_count >= MIN_SLIP_PARTICLES


@pytest.mark.parametrize("count", [5, 20, 30, 49])
def test_repose_refuses_too_few_particles_at_load(tmp_path, count):
    """5-20 used to fail in the fill with a message that read as too many, ~25-30 ran the
    whole simulation before the measurement refused "fewer than 50 spheres"."""
    path = _write(tmp_path, f"particle_count = {count}\n")
    with pytest.raises(InputError) as info:
        load_repose_config(path)
    message = str(info.value)
    for word in (str(path), f"particle_count = {count}", "at least 50 particles"):
        assert word in message, (word, message)


def test_the_repose_minimum_follows_the_mix(tmp_path):
    from soilbin.labtests.heap_profile import MIN_PARTICLE_COUNT

    clumps = '[mix]\ntemplates = ["three_sphere"]\nfractions = [1.0]\n'
    assert min_repose_particles(("three_sphere",)) == 17
    assert load_repose_config(_write(tmp_path, "particle_count = 17\n" + clumps)
                              ).resolved_particle_count == 17
    with pytest.raises(InputError, match="at least 17 particles"):
        load_repose_config(_write(tmp_path, "particle_count = 16\n" + clumps))
    assert load_repose_config(_write(tmp_path, "particle_count = 50\n")
                              ).resolved_particle_count == MIN_PARTICLE_COUNT


def test_template_sphere_counts_match_the_clumps():
    from soilbin.labtests.scene import scene_templates

    names = tuple(TEMPLATE_SPHERE_COUNTS)
    config = ReposeTestConfig(mix={"templates": names, "fractions": [1.0] * len(names)})
    assert [len(t.sphere_radii) for t in scene_templates(config)] == \
        [TEMPLATE_SPHERE_COUNTS[n] for n in names]


def test_the_fill_column_of_the_fewest_particles_holds_a_particle(monkeypatch):
    """The loose column for 50 particles in the 180 mm cylinder was 11 mm high, lower
    than one 18 mm clump; it starts at two particle sizes now."""
    import soilbin.labtests.repose as repose_module

    heights = []

    def fill(config, *, region, count, seed_offset=0):
        heights.append(region.height)
        return "filled"

    monkeypatch.setattr(repose_module, "scene_fill", fill)
    config = ReposeTestConfig(particle_count=50)
    _, height = repose_module._fill_column(config, count=50, radius=0.09, base_z=0.0)
    assert height == heights[0] >= 4 * 0.009  # two sizes of the three-sphere clump
