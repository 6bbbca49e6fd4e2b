"""[bin.soil] / [bin.tool_material]: a material the default HSCM cannot use is refused at
load, naming the table (it failed later, in the DEM model, naming neither it nor the file)."""

from __future__ import annotations

import pytest

from soilbin.cli import main
from soilbin.errors import InputError

MATERIAL = 'name = "{name}"\ndensity = {density}\npoisson_ratio = 0.3\nshear_modulus = 1e7\n'


def _scene(tmp_path, table: str, *, extra: str = "", bin_keys: str = "") -> str:
    name, density = ("soil", 2600.0) if table == "soil" else ("steel", 7850.0)
    path = tmp_path / "scene.toml"
    path.write_text(f"[bin]\n{bin_keys}\n[bin.{table}]\n"
                    + MATERIAL.format(name=name, density=density) + extra, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("table", ["soil", "tool_material"])
def test_a_material_without_yield_strength_is_refused_at_load(tmp_path, capsys, table):
    from soilbin.tillage.scene import load_scene

    path = _scene(tmp_path, table)
    with pytest.raises(InputError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}: bin: bin.{table}.yield_strength")
    assert f"add yield_strength to [bin.{table}]" in message and "hscm" in message
    assert main(["till", path, "--estimate"]) == 2
    err = capsys.readouterr().err
    assert f"bin.{table}.yield_strength" in err and path in err
    assert "Traceback" not in err and "required by the hysteretic spring model" not in err


@pytest.mark.parametrize("table", ["soil", "tool_material"])
def test_with_a_yield_strength_or_hertz_mindlin_it_loads(tmp_path, table):
    from soilbin.tillage.scene import load_scene

    scene, _ = load_scene(_scene(tmp_path, table, extra="yield_strength = 2.14e6\n"))
    assert getattr(scene.bin, table).yield_strength == 2.14e6
    scene, _ = load_scene(_scene(tmp_path, table, bin_keys='normal_model = "hertz_mindlin"'))
    assert getattr(scene.bin, table).yield_strength is None


@pytest.mark.parametrize("seed", ["4294967296", "99999999999999999999"])
def test_a_fill_seed_above_32_bits_is_refused_at_load(tmp_path, seed):
    # numba's generator keeps the low 32 bits: 2**32 filled as seed 0 did, and a seed
    # above int64 failed deep in numba
    from soilbin.tillage.scene import load_scene

    path = _scene(tmp_path, "soil", extra="yield_strength = 2.14e6\n",
                  bin_keys=f"seed = {seed}")
    with pytest.raises(InputError, match=rf"field 'bin.seed' = {seed}: .*less than or equal "
                       "to 4294967295"):
        load_scene(path)
    scene, _ = load_scene(_scene(tmp_path, "soil", extra="yield_strength = 2.14e6\n",
                                 bin_keys="seed = 4294967295"))
    assert scene.bin.seed == 2**32 - 1
