"""Scene mistakes are refused before the soil bin is settled (review 2026-12-24).

No test here settles a bin: ``prepare_soil_bin`` is replaced by a function that fails
if it is called, so a check that comes too late fails the test at once.
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIELD_SCENE = ROOT / "examples" / "tillage" / "field_1100mh_120rpm.toml"
DEM_SCENE = ROOT / "examples" / "comparison" / "single_blade_dem.toml"
SPH_SCENE = ROOT / "examples" / "comparison" / "single_blade_sph.toml"


class SettlingStarted(Exception):
    """Raised by the stand-in for prepare_soil_bin."""


@pytest.fixture
def no_settling(monkeypatch):
    """prepare_soil_bin replaced by one that fails: the test fails if settling starts."""
    import soilbin.tillage.soil_bin as soil_bin

    def refuse(*args, **kwargs):
        raise SettlingStarted("prepare_soil_bin was called: the check came after settling")

    monkeypatch.setattr(soil_bin, "prepare_soil_bin", refuse)


def _scene(tmp_path, old, new, name="scene.toml", source=FIELD_SCENE):
    text = source.read_text(encoding="utf-8")
    assert old in text, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def _stl(tmp_path, scale=1000.0):
    from soilbin.tillage.blades import rotary_blade

    (tmp_path / "cad").mkdir(exist_ok=True)
    mesh = rotary_blade("IT245")
    mesh.apply_scale(scale)
    mesh.export(tmp_path / "cad" / "blade.stl")


BAD_SCENES = {
    "bin too short": (("length_mm = 950.0", "length_mm = 500.0"), "is too short"),
    "missing STL": (('blade = "IT245"', 'blade = "stl"\nblade_stl_path = "cad/none.stl"'),
                    "none.stl"),
    "mm STL declared as m": (('blade = "IT245"', 'blade = "stl"\nblade_stl_path = '
                              '"cad/blade.stl"\nblade_stl_unit = "m"'),
                             "set roller.blade_stl_unit = 'mm'"),
}


@pytest.mark.parametrize("case", sorted(BAD_SCENES))
def test_till_refuses_a_bad_scene_before_settling(case, tmp_path, no_settling, capsys):
    from soilbin.cli import main

    (old, new), message = BAD_SCENES[case]
    _stl(tmp_path)
    scene = _scene(tmp_path, old, new)
    status = main(["till", str(scene), "--no-cache", "--out", str(tmp_path / "out"),
                   "--no-progress"])
    err = capsys.readouterr().err
    assert status == 2, err
    assert message in err
    assert not (tmp_path / "out").exists()  # refused before anything was made


def test_a_failed_run_leaves_no_earlier_summary(tmp_path, monkeypatch, capsys):
    # the scene is sound; the settling fails: the earlier run's files must be gone
    import soilbin.tillage.soil_bin as soil_bin
    from soilbin.cli import main
    from soilbin.errors import InputError

    out = tmp_path / "out"
    (out / "vtk").mkdir(parents=True)
    for name in ("summary.json", "scene.json", "timeseries.csv", "vtk/particles.pvd"):
        (out / name).write_text("an earlier run", encoding="utf-8")
    (out / "notes.txt").write_text("the user's own", encoding="utf-8")
    calls = []

    def fail(*args, **kwargs):
        calls.append(sorted(p.name for p in out.iterdir()))
        raise InputError("stand-in: the settling failed")

    monkeypatch.setattr(soil_bin, "prepare_soil_bin", fail)
    status = main(["till", str(FIELD_SCENE), "--scale", "tiny", "--no-cache", "--out",
                   str(out), "--no-progress"])
    assert status == 2 and "stand-in: the settling failed" in capsys.readouterr().err
    assert calls == [["notes.txt", "vtk"]]  # cleared before the settling started
    assert not (out / "vtk" / "particles.pvd").exists()


def test_compare_cut_run_checks_the_dem_roller_and_travel(tmp_path, no_settling):
    import argparse

    from soilbin.errors import InputError
    from soilbin.reports.cli import _check_scenes

    dem = _scene(tmp_path, "length_mm = 600.0", "length_mm = 400.0", source=DEM_SCENE)
    args = argparse.Namespace(dem=str(dem), sph=str(SPH_SCENE), out=str(tmp_path / "o"),
                              json=False, run=True)
    with pytest.raises(InputError, match="bin.length_mm = 400.0 mm is too short"):
        _check_scenes(args)


def test_estimate_and_run_check_the_same_way(tmp_path, capsys):
    # --estimate refused it before; it still does, with the same message
    from soilbin.cli import main

    scene = _scene(tmp_path, "length_mm = 950.0", "length_mm = 500.0")
    assert main(["till", str(scene), "--estimate", "--json"]) == 2
    assert "bin.length_mm = 500.0 mm is too short" in capsys.readouterr().err


# -- a partial table keeps the scene's defaults ------------------------------------------

@pytest.mark.parametrize("table, expected", [
    ("", (1100.0, 120.0, "forward", 100.0)),
    ("[kinematics]\ndepth_mm = 80\n", (1100.0, 120.0, "forward", 80.0)),
    ("[kinematics]\nrotation_rpm = 100\n", (1100.0, 100.0, "forward", 100.0)),
    ("[kinematics]\nforward_speed_km_per_h = 0.9\n", (900.0, 120.0, "forward", 100.0)),
    ("[kinematics]\ndirection = \"reverse\"\n", (1100.0, 120.0, "reverse", 100.0)),
])
def test_a_partial_kinematics_table_keeps_the_scene_defaults(table, expected, tmp_path):
    from soilbin.tillage.scene import load_scene

    path = tmp_path / "scene.toml"
    path.write_text(table, encoding="utf-8")
    kin = load_scene(path)[0].kinematics
    assert (kin.forward_speed_m_per_h, kin.rotation_rpm, kin.direction,
            kin.depth_mm) == expected


def test_the_examples_keep_their_kinematics():
    from soilbin.tillage.kinematics import TillerKinematics
    from soilbin.tillage.scene import load_scene, scaled_scene

    for path, expected in ((FIELD_SCENE, (1100.0, 120.0, 100.0)),
                           (DEM_SCENE, (800.0, 110.0, 100.0))):
        for scale in ("default", "full"):
            kin = scaled_scene(load_scene(path)[0], scale=scale).kinematics
            assert (kin.forward_speed_m_per_h, kin.rotation_rpm, kin.depth_mm) == expected
    # the class alone keeps the study's simulation speeds
    kin = TillerKinematics()
    assert (kin.forward_speed_m_per_h, kin.rotation_rpm) == (800.0, 110.0)
