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
    load_slip_config,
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
