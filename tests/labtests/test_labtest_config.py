"""Lab-test configuration: the example files load, bad values are refused by name."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pydantic import ValidationError

from soilbin.config import validate
from soilbin.errors import InputError
from soilbin.labtests.config import (
    SCALE_PARTICLE_COUNTS,
    ReposeTestConfig,
    SlipTestConfig,
    load_repose_config,
    load_slip_config,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "labtests"


def test_cylinder_example():
    config = load_repose_config(EXAMPLES / "repose_cylinder.toml")
    assert config.setup == "lifting_cylinder"
    assert config.cylinder.lift_speed == pytest.approx(0.05)
    assert config.cylinder.inner_diameter == pytest.approx(0.18)
    assert config.soil_soil.static_friction == 0.621
    assert config.soil_plate.rolling_friction == 0.200
    assert config.plate_material.shear == 79.0e9
    assert config.settle.displacement_threshold == pytest.approx(5e-4)
    assert config.resolved_particle_count == SCALE_PARTICLE_COUNTS["default"]
    # the file writes out the defaults: it must equal the default model
    assert config == ReposeTestConfig()


def test_funnel_example():
    config = load_repose_config(EXAMPLES / "repose_funnel.toml")
    assert config.setup == "funnel"
    assert config.funnel.outlet_diameter == pytest.approx(0.07)
    assert config.settle.max_time == 30.0
    assert config.seed == 1


def test_slip_example():
    config = load_slip_config(EXAMPLES / "slip.toml")
    assert config.tilt_speed == pytest.approx(math.radians(5.0))
    assert config.max_angle == pytest.approx(math.radians(45.0))
    assert config.slide_fraction == 0.30
    assert config.plate_length == pytest.approx(0.3)
    assert config.resolved_particle_count == SCALE_PARTICLE_COUNTS["default"] // 10
    assert config.soil_plate.static_friction == 0.401


def test_defaults_physical():
    config = ReposeTestConfig()
    # a particle density of grain, giving a loose bulk density near the measured 1250
    assert 2500.0 <= config.soil.density <= 2700.0
    assert config.soil.poisson_ratio == 0.36
    assert 1e6 <= config.soil.shear <= 1e8
    assert config.soil.yield_strength is not None  # the HSCM needs it
    assert ReposeTestConfig(scale="tiny").resolved_particle_count == 300
    assert ReposeTestConfig(particle_count=123).resolved_particle_count == 123


def test_heap_floor_follows_the_scale():
    # the tiny scale's 300-particle heap falls ~2.6-2.8 diameters: under the calibration
    # floor of 3, so tiny lowers it to 2; an explicit floor or count keeps its own
    assert ReposeTestConfig().resolved_min_heap_diameters == 3.0
    assert ReposeTestConfig(scale="tiny").resolved_min_heap_diameters == 2.0
    assert ReposeTestConfig(scale="tiny",
                            particle_count=300).resolved_min_heap_diameters == 3.0
    assert ReposeTestConfig(scale="tiny",
                            min_heap_diameters=2.5).resolved_min_heap_diameters == 2.5
    with pytest.raises(InputError, match="ReposeTestConfig: field 'min_heap_diameters' = 1.0"):
        ReposeTestConfig(min_heap_diameters=1.0)


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("loader, text, words", [
    (load_repose_config,
     '[soil]\nname = "soil"\ndensity = 2600.0\npoisson_ratio = 210.0\nshear_modulus = 1e7\n'
     'yield_strength = 2e6\n', ["soil.poisson_ratio", "210", "0.5"]),
    (load_repose_config, 'sector_cuont = 8\n', ["unknown key", "sector_cuont"]),
    (load_repose_config, '[cylinder]\nlift_speed_mm_per_s = -5.0\n',
     ["cylinder.lift_speed_mm_per_s", "-5", "mm/s", "greater than 0"]),
    (load_slip_config, 'tilt_speed_deg_per_s = -1.0\n',
     ["tilt_speed_deg_per_s", "deg/s", "greater than 0"]),
    (load_slip_config, 'max_angle_deg = 95.0\n', ["max_angle_deg", "95", "deg"]),
    (load_repose_config, 'setup = "hopper"\n', ["setup", "hopper"]),
    (load_repose_config, '[mix]\ntemplates = ["single", "peanut"]\nfractions = [1.0, 1.0]\n',
     ["mix.templates", "peanut"]),
    (load_repose_config, '[mix]\ntemplates = ["single"]\nfractions = [1.0, 1.0]\n',
     ["1 templates but 2 fractions"]),
    (load_repose_config, 'toe_fraction = 0.5\napex_fraction = 0.5\n', ["toe_fraction"]),
    (load_repose_config, '[soil_plate]\nrestitution = 1.5\nstatic_friction = 0.4\n',
     ["soil_plate.restitution", "1.5"]),
    (load_slip_config, '[settle]\nhold_time = 30.0\n', ["max_time"]),
])
def test_bad_values_name_the_field(tmp_path, loader, text, words):
    with pytest.raises(InputError) as info:
        loader(_write(tmp_path, text))
    message = str(info.value)
    for word in words:
        assert word in message, (word, message)


def test_missing_file():
    with pytest.raises(InputError, match="no such configuration file"):
        load_slip_config(EXAMPLES / "nope.toml")


def test_frozen_and_plate_wider_than_cylinder():
    config = ReposeTestConfig()
    with pytest.raises(ValidationError):  # frozen
        config.seed = 3  # type: ignore[misc]
    with pytest.raises(InputError, match="plate_diameter_mm"):
        validate(ReposeTestConfig, {"plate_diameter_mm": 100.0})
    with pytest.raises(InputError, match="share the name"):
        validate(SlipTestConfig, {"plate_material": {"name": "soil", "density": 7850.0,
                                                     "poisson_ratio": 0.3,
                                                     "youngs_modulus": 2e11}})
