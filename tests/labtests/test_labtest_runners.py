"""Scene runners of the virtual lab tests: slip verification, a small repose run, the CLI.

Sizes: the repose run is the example with 500 particles (a 105 mm cylinder lifted at
50 mm/s, ``repose_sweep_config``; measured 2026-12-25: 25.1 deg, heap 55 mm, 35 s wall
with one Numba thread, the same angle with two; 23.5 deg, heap 57 mm on 2026-12-12).
These sizes are kept under ``SOILBIN_TEST_SCALE=reduced``: they give a heap at the
measurement's 3-diameter floor (the tiny scale, 300 particles, lowers the floor to 2
diameters to form one; tests/labtests/test_labtest_funnel_scale.py runs the tiny funnel).
"""

from __future__ import annotations

import json
import math

import pytest

from soilbin.dem.kinematics import KinematicsTranslation, pose_at, rigid_motion_at


def test_translation_start_time():
    kin = KinematicsTranslation(velocity=(0.0, 0.0, 0.05), start_time=1.0)
    _, d = pose_at(kin, time=0.5)
    assert d.tolist() == [0.0, 0.0, 0.0]
    v, _, _ = rigid_motion_at(kin, time=0.5)
    assert v.tolist() == [0.0, 0.0, 0.0]
    _, d = pose_at(kin, time=3.0)
    assert d[2] == pytest.approx(0.1)
    v, _, _ = rigid_motion_at(kin, time=3.0)
    assert v[2] == pytest.approx(0.05)


def test_slip_single_spheres_reproduce_tan_mu():
    from soilbin.labtests.verification import CHECKS

    result = CHECKS[0]()
    assert result.passed, result.describe()


@pytest.mark.slow
def test_repose_small_lifting_cylinder(tmp_path):
    from pathlib import Path

    from soilbin.labtests.config import load_repose_config
    from soilbin.labtests.repose import run_repose_test
    from soilbin.labtests.verification import repose_sweep_config

    example = Path(__file__).resolve().parents[2] / "examples" / "labtests"
    config = repose_sweep_config(load_repose_config(example / "repose_cylinder.toml"),
                                 particle_count=500)
    result = run_repose_test(config, out_dir=tmp_path)
    record = result.as_json()
    print(record)
    assert result.settled, result.message
    # deterministic (25.09 deg with 1 and 2 threads), but a 500-particle heap moves with
    # any change of the physics: 23.5 deg on 2026-12-12. Its 8 sectors spread 4.9 deg (the
    # mean known to ~1.7), so 25 +- 3 deg; the study's 35.7 deg needs a full-size heap.
    assert 22.0 < record["angle_deg"] < 28.0, record["angle_deg"]
    assert record["heap_height_mm"] > 30.0
    assert (tmp_path / "heap_profile.csv").exists()
    assert (tmp_path / "heap.vtu").exists()
    for key in ("angle_deg", "angle_image_deg", "spread_deg", "settled", "message"):
        assert key in record


def test_refused_heap_is_written_for_paraview(tmp_path, monkeypatch):
    """A heap the measurement refuses (here a flat layer) still leaves ``heap.vtu``, and
    the error names it, so the user can look at what settled."""
    import meshio
    import numpy as np

    import soilbin.labtests.repose as repose_module
    from soilbin.errors import SimulationError
    from soilbin.labtests.config import ReposeTestConfig
    from soilbin.labtests.scene import SettleOutcome

    r = 0.006
    grid = np.arange(-0.06, 0.0601, 2 * r)
    x, y = np.meshgrid(grid, grid)
    centres = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, r)])  # one layer
    flat = repose_module._Heap(centres=centres, radii=np.full(len(centres), r),
                               particle_count=len(centres),
                               outcome=SettleOutcome(True, 1.0, 1.0, ""), simulated_time=1.0,
                               message="")
    monkeypatch.setattr(repose_module, "_lifting_cylinder", lambda config, **kwargs: flat)
    with pytest.raises(SimulationError, match="cannot be measured.*heap.vtu"):
        repose_module.run_repose_test(ReposeTestConfig(), out_dir=tmp_path / "out")
    grid_read = meshio.read(tmp_path / "out" / "heap.vtu")
    assert np.allclose(grid_read.points, centres)
    assert np.allclose(grid_read.point_data["radius"], r)
    assert set(grid_read.point_data) == {"radius"}  # no placeholder fields


def test_cli_slip_json(tmp_path, capsys):
    from soilbin.cli import main

    path = tmp_path / "slip.toml"
    path.write_text('particle_count = 10\nplate_length_mm = 200.0\nplate_width_mm = 150.0\n'
                    'max_angle_deg = 40.0\ntilt_speed_deg_per_s = 10.0\n'
                    '[settle]\nhold_time = 0.2\nmax_time = 3.0\n')
    status = main(["labtest", "slip", str(path), "--json", "--out", str(tmp_path / "out")])
    record = json.loads(capsys.readouterr().out)
    print({k: v for k, v in record.items() if k != "fraction_curve"})
    # the run is deterministic: 3 of the 10 spheres slid by 13.91 deg (2026-12, 1 and 2
    # threads alike), 7 of 10 by 40 deg. The 0.5 deg band (two 0.25 deg frames) allows
    # round-off of another thread count or CPU, not a change of the physics or the measure.
    assert status == 0
    assert record["reached"] is True
    assert record["angle_deg"] == pytest.approx(13.91, abs=0.5)
    assert record["max_fraction"] == pytest.approx(0.7)
    assert record["friction_coefficient"] == pytest.approx(
        math.tan(math.radians(record["angle_deg"])), rel=1e-12)
    assert set(record["fraction_curve"]) == {"plate_angle_deg", "fraction"}
    assert record["particle_count"] == 10
    assert (tmp_path / "out" / "slip_fraction_curve.csv").exists()


@pytest.mark.parametrize(("labtest", "key", "ok"), [("repose", "settled", True),
                                                    ("repose", "settled", False),
                                                    ("slip", "reached", True),
                                                    ("slip", "reached", False)])
def test_cli_json_exit_status(tmp_path, capsys, monkeypatch, labtest, key, ok):
    """--json keeps the exit status of the text output: 1 when the heap did not settle
    or the slide fraction was never reached (docs/labtests.md, CLI)."""
    import soilbin.labtests.config as config_module
    import soilbin.labtests.repose as repose_module
    import soilbin.labtests.slip as slip_module
    from soilbin.cli import main

    class _Result:
        def as_json(self):
            return {key: ok, "angle_deg": 30.0 if ok else None}

    class _Config:
        def model_copy(self, update):
            return self

    monkeypatch.setattr(config_module, f"load_{labtest}_config", lambda path: _Config())
    runner = "run_repose_test" if labtest == "repose" else "run_slip_test"
    module = repose_module if labtest == "repose" else slip_module
    monkeypatch.setattr(module, runner, lambda config, **kwargs: _Result())
    monkeypatch.setattr(module, f"check_{labtest}_inputs", lambda config: [])  # no warnings
    status = main(["labtest", labtest, str(tmp_path / "unused.toml"), "--json"])
    record = json.loads(capsys.readouterr().out)
    assert record[key] is ok
    assert status == (0 if ok else 1), (labtest, key, ok, status)


def test_cli_repose_text_says_na_for_a_spread_over_one_sector(tmp_path, capsys,
                                                              monkeypatch):
    """spread_deg is null when fewer than two sectors were fitted (it was 0.0)."""
    import soilbin.labtests.config as config_module
    import soilbin.labtests.repose as repose_module
    from soilbin.cli import main

    record = {"setup": "lifting_cylinder", "angle_deg": 30.0, "angle_image_deg": None,
              "image_status": "excluded", "spread_deg": None, "heap_height_mm": 50.0,
              "base_radius_mm": 80.0, "particle_count": 300, "simulated_time_s": 2.0,
              "wall_time_s": 5.0, "settled": True, "message": ""}

    class _Result:
        def as_json(self):
            return record

    class _Config:
        def model_copy(self, update):
            return self

    monkeypatch.setattr(config_module, "load_repose_config", lambda path: _Config())
    monkeypatch.setattr(repose_module, "run_repose_test", lambda config, **kw: _Result())
    monkeypatch.setattr(repose_module, "check_repose_inputs", lambda config: [])
    assert main(["labtest", "repose", str(tmp_path / "unused.toml")]) == 0
    assert "(spread n/a over sectors)" in capsys.readouterr().out


def test_slip_tray_keeps_what_falls_off_the_plate_in_the_domain():
    # a sphere thrown along the catch plane at 3 m/s, without rolling resistance, would
    # roll out of the domain (a blow-up); the tray's walls send it back
    import numpy as np

    from soilbin.dem.factory import FillRegionBox
    from soilbin.dem.kinematics import KinematicsFixed
    from soilbin.labtests import slip
    from soilbin.labtests.config import SlipTestConfig
    from soilbin.labtests.scene import scene_fill, scene_solver

    config = SlipTestConfig(scale="tiny", rolling_model="none", mix={"templates": ["single"],
                                                                     "fractions": [1.0]})
    length, width = slip.slip_plate_size(config)
    fill = scene_fill(config, region=FillRegionBox(lower=(-0.05, -0.05, 0.001),
                                                   upper=(0.05, 0.05, 0.03)), count=1)
    model, state = slip._build_stage(config, fill=fill, length=length, width=width,
                                     motion=KinematicsFixed(), fixed_rotation=False)
    floor = -(length + 0.05)
    # the single-sphere template is a clump of one sphere: its pose drives the sphere
    assert model.clump_count == 1
    state.clump_position[0] = (0.0, 0.0, floor + model.radius[0])
    state.clump_velocity[0] = (-3.0, 1.0, 0.0)
    state.position[0] = state.clump_position[0]
    solver = scene_solver(model)
    reach = 0.5 * length + slip.TRAY_GAP
    assert model.domain_lo[0] > -reach - 3.0 * 1.5  # 1.5 s at 3 m/s would leave it
    lowest_x = 0.0
    for _ in range(30):
        solver.run(state, steps=int(0.05 / solver.dt))
        lowest_x = min(lowest_x, float(state.clump_position[0, 0]))
    assert lowest_x > -reach - 1e-3   # turned back at the wall
    assert lowest_x < -reach + 0.05   # after reaching it
    assert np.all(np.abs(state.clump_position[0, :2]) <= [reach, 0.5 * width + slip.TRAY_GAP])


def test_cli_device_cuda_without_a_gpu_is_a_clear_error(tmp_path, capsys):
    """``--device cuda`` reaches the DEM solver; without a GPU the command stops with the
    DeviceError's message (exit 2), no traceback. A wrong device names the field."""
    from soilbin.cli import main
    from soilbin.config import validate
    from soilbin.dem.solver_cuda import cuda_available
    from soilbin.errors import InputError
    from soilbin.labtests.config import SlipTestConfig

    if cuda_available():
        pytest.skip("a CUDA GPU is present")
    path = tmp_path / "slip.toml"
    path.write_text('particle_count = 10\nplate_length_mm = 200.0\nplate_width_mm = 150.0\n'
                    '[settle]\nhold_time = 0.2\nmax_time = 3.0\n')
    status = main(["labtest", "slip", str(path), "--device", "cuda"])
    err = capsys.readouterr().err
    assert status == 2
    assert "no CUDA GPU found" in err and "--device cpu" in err and "Traceback" not in err
    with pytest.raises(InputError, match="device"):
        validate(SlipTestConfig, {"device": "gpu"}, source="slip.toml")
