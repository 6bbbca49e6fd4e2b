"""The sph-cut scene configuration and command line."""

import json
import subprocess
import sys

import numpy as np
import pytest

from soilbin.config import validate
from soilbin.errors import InputError
from soilbin.sph.scene import CutScene, build_cut, scaled_scene


def test_parser_imports_nothing_heavy():
    code = ("import sys, argparse; from soilbin.sph import cli; "
            "p = argparse.ArgumentParser(); cli.register(p.add_subparsers()); "
            "heavy = [m for m in ('numba', 'matplotlib', 'skimage', 'statsmodels', 'scipy', "
            "'trimesh', 'meshio') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_scene_rejects_bad_values_with_field_value_and_unit():
    with pytest.raises(InputError) as exc:
        validate(CutScene, {"soil": {"poisson_ratio": 210.0}})
    assert "soil.poisson_ratio" in str(exc.value) and "210" in str(exc.value)
    with pytest.raises(InputError, match="unknown key 'kinematics.speed'"):
        validate(CutScene, {"kinematics": {"speed": 1.0}})
    with pytest.raises(InputError, match="depth_mm"):
        build_cut(validate(CutScene, {"kinematics": {"depth_mm": 400.0}}))
    with pytest.raises(InputError, match="ahyp"):
        build_cut(validate(CutScene, {"soil": {"ahyp": 1e5}}))


def test_units_converted_at_the_edge():
    scene = scaled_scene(CutScene(), scale="tiny")
    setup = build_cut(scene)
    blade = setup.blade
    assert blade.velocity[0] == pytest.approx(800.0 / 3600.0)  # 800 m/h
    assert blade.angular_speed == pytest.approx(110.0 * 2 * np.pi / 60.0)  # 110 r/min
    # tip reaches the working depth below the surface: axis height = H - d + R_tip
    # (the tiny 150 mm bin is built 160 mm high in 20 mm cells: its surface)
    assert setup.surface - setup.depth == pytest.approx(0.06)
    tip_lowest = blade.centre0[2] - np.max(np.hypot(blade.vertices[:, 0],
                                                    blade.vertices[:, 2]))
    assert tip_lowest == pytest.approx(setup.surface - setup.depth, abs=1e-12)


def test_sph_cut_tiny_runs_and_reports(tmp_path):
    scene = tmp_path / "scene.toml"
    # the tiny scale with a shorter run: the blade enters the soil at ~0.025 s
    scene.write_text("[run]\nduration = 0.1\nvtk_interval = 0.05\n", encoding="utf-8")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "soilbin.cli", "sph-cut", str(scene),
                           "--scale", "tiny", "--json", "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    for key in ("blade_work_J", "plastic_work_J", "kinetic_energy_J", "mean_blade_force_N",
                "particles", "wall_s", "timeseries_csv", "pvd_particles", "pvd_blade"):
        assert key in data
    assert data["blade_work_J"] > 0 and data["plastic_work_J"] > 0
    assert data["mean_blade_force_N"] > 0
    assert data["energy_balance_residual"] < 0.1
    assert data["energy_balance_reference"] == "blade work"
    assert data["energy_balance_scale_J"] == pytest.approx(data["blade_work_J"])
    # the blade enters at ~0.025 s: in contact from then on, at the 5 ms samples
    assert data["blade_touched_soil"] is True and data["contact_warning"] == ""
    assert 0.02 <= data["first_contact_s"] <= 0.035
    assert data["samples"] == 21 and 0 < data["contact_samples"] < data["samples"]
    # the layer speeds beside the blade's fastest point: the soil is not slung off
    # (deep 3.85 m/s at 0.09 s with the contact damping ratio 0.1, a rebound off the
    # blade). Since the tiny bin's depths count from its built 160 mm top (2026-12-25)
    # the top layer, rows 10 and 30 mm deep where the blade leaves the soil, peaks at
    # 3.16 m/s (1.03 times the tip speed) at one 5 ms sample; the bound is that of
    # test_no_soil_enters_the_blade_and_none_is_slung_off, 1.25 times
    assert data["blade_tip_speed_m_per_s"] == pytest.approx(3.06, abs=0.005)
    peaks = data["layer_peak_speed_m_per_s"]
    assert set(peaks) == {"top", "middle", "deep"}
    assert 0.5 < max(peaks.values()) < 1.25 * data["blade_tip_speed_m_per_s"]
    assert (out / "sph_cut.png").read_bytes()[:4] == b"\x89PNG"
    from soilbin.tables import read_columns_csv as read_csv

    cols = read_csv(data["timeseries_csv"])
    assert cols["time_s"][-1] == pytest.approx(0.1, abs=0.006)
    assert np.all(np.diff(cols["plastic_work_J"]) >= -1e-12)  # dissipation only grows
    import meshio

    mesh = meshio.read(out / "vtk" / "particles_00001.vtu")
    assert {"stress", "plastic_strain", "velocity"} <= set(mesh.point_data)
    assert (out / "vtk" / "particles.pvd").read_text().count("<DataSet") >= 2
    # the scene as run, after the tiny scale and the file's shorter run
    ran = json.loads((out / "scene.json").read_text())
    assert ran["run"]["duration"] == 0.1 and ran["bin"]["spacing_mm"] == 20.0


def test_cli_reports_input_errors_without_traceback(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text("[soil]\nfriction_angle_deg = 95.0\n", encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "soilbin.cli", "sph-cut", str(scene)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "friction_angle_deg" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_device_cuda_without_a_gpu_is_a_clear_error(tmp_path):
    from soilbin.dem.solver_cuda import cuda_available

    if cuda_available():
        pytest.skip("a CUDA GPU is present")
    proc = subprocess.run([sys.executable, "-m", "soilbin.cli", "sph-cut", "--scale", "tiny",
                           "--device", "cuda", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "no CUDA GPU found" in proc.stderr and "--device cpu" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_example_single_blade_cut_runs():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[2] / "examples" / "sph" / "single_blade_cut.py"
    spec = importlib.util.spec_from_file_location("single_blade_cut", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    # 0.06 s: the blade enters the soil at about 0.025 s; the example asserts its sanity
    summary = module.main(0.06)
    assert summary["plastic_work_J"] > 0


def _stl_scene(tmp_path, *, unit, body=""):
    from soilbin.tillage.blades import rotary_blade

    mesh = rotary_blade("IT245")
    mesh.apply_scale(1000.0)
    mesh.export(tmp_path / "blade.stl")
    return validate(CutScene, {"blade": {"type": "stl", "stl_path": "blade.stl",
                                         "stl_unit": unit}})


def test_stl_blade_in_the_wrong_unit_is_refused_at_once(tmp_path):
    # millimetres read as metres: a 256 m blade, whose contact grid once hung the run
    scene = tmp_path / "scene.toml"
    _stl_scene(tmp_path, unit="m")
    scene.write_text('[blade]\ntype = "stl"\nstl_path = "blade.stl"\nstl_unit = "m"\n',
                     encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "soilbin.cli", "sph-cut", str(scene),
                           "--scale", "tiny", "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "blade.stl" in proc.stderr
    assert "looks like millimetres; set blade.stl_unit = 'mm'" in proc.stderr


def test_stl_blade_that_cannot_cut_is_refused_by_name(tmp_path):
    scene = _stl_scene(tmp_path, unit="mm")
    setup = build_cut(scaled_scene(scene, scale="tiny"), base=tmp_path)
    assert np.hypot(setup.blade.vertices[:, 0], setup.blade.vertices[:, 2]).max() == \
        pytest.approx(0.2463, abs=1e-4)
    aside = scene.model_copy(update={"blade": scene.blade.model_copy(
        update={"lateral_offset_mm": 400.0})})
    with pytest.raises(InputError, match=r"spans y = 396 .. 455 mm, outside the bin "
                       r"\(0 .. 200.0 mm\): it would never touch the soil"):
        build_cut(scaled_scene(aside, scale="tiny"), base=tmp_path)
    deep = scene.model_copy(update={"kinematics": scene.kinematics.model_copy(
        update={"depth_mm": 140.0})})
    short = flat_blade_stl(tmp_path / "short.stl")
    small = deep.model_copy(update={"blade": deep.blade.model_copy(
        update={"stl_path": str(short)})})
    with pytest.raises(InputError, match=r"short.stl: tip radius 100.\d mm is not larger "
                       r"than the depth kinematics.depth_mm = 140.0 mm"):
        build_cut(scaled_scene(small, scale="tiny"), base=tmp_path)


def flat_blade_stl(path):
    """A 100 mm plate in the blade frame (tip radius about 100 mm), as an STL in mm."""
    import math

    from soilbin.tillage.blades import flat_blade

    mesh = flat_blade(width=0.05, length=0.1, thickness=0.005, rake_angle=math.pi / 2)
    mesh.apply_scale(1000.0)
    mesh.export(path)
    return path
