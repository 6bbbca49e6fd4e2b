"""Materials in the wrong unit (GPa or MPa for Pa, g/cm^3 for kg/m^3) are refused with a hint."""

import pytest

from soilbin.errors import InputError
from soilbin.labtests.config import load_slip_config
from soilbin.materials import MIN_DENSITY, MIN_MODULUS, Material

STEEL = {"name": "steel", "density": 7850.0, "poisson_ratio": 0.3}


@pytest.mark.parametrize("change, line", [
    ({"shear_modulus": 79.0}, "field 'shear_modulus' = 79.0 Pa: below 1e4 Pa, the least "
     "allowed: did you mean 79 GPa = 7.9e10 Pa, or 79 MPa = 7.9e7 Pa?"),
    ({"youngs_modulus": 210}, "field 'youngs_modulus' = 210 Pa: below 1e4 Pa, the least "
     "allowed: did you mean 210 GPa = 2.1e11 Pa, or 210 MPa = 2.1e8 Pa?"),
    ({"youngs_modulus": 2.1e11, "density": 7.85}, "field 'density' = 7.85 kg/m^3: below "
     "100 kg/m^3, the least allowed: did you mean 7.85 g/cm^3 = 7850 kg/m^3?"),
])
def test_a_value_in_the_wrong_unit_is_refused_with_the_unit_meant(change, line):
    with pytest.raises(InputError) as info:
        Material(**{**STEEL, **change})
    assert str(info.value) == f"Material: {line}"


def test_the_smallest_values_in_use_pass():
    # the softest DEM soil (5e6 Pa), a rigid wall (1e30 Pa), the bounds themselves
    for modulus in (MIN_MODULUS, 5e6, 1e30):
        assert Material(**STEEL, youngs_modulus=modulus).youngs == modulus
        assert Material(**STEEL, shear_modulus=modulus).shear == modulus
    assert Material(**{**STEEL, "density": MIN_DENSITY}, youngs_modulus=5e6).density == 100


def test_a_toml_material_in_gpa_names_its_table(tmp_path):
    path = tmp_path / "slip.toml"
    path.write_text('[plate_material]\nname = "steel"\ndensity = 7850.0\n'
                    'poisson_ratio = 0.3\nshear_modulus = 79.0\n', encoding="utf-8")
    with pytest.raises(InputError, match=r"field 'plate_material.shear_modulus' = 79.0 Pa: "
                       r"below 1e4 Pa, the least allowed: did you mean 79 GPa"):
        load_slip_config(path)
