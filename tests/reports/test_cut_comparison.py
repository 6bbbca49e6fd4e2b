"""``soilbin.reports.cut_comparison`` and ``soilbin compare-cut`` on synthetic run folders.

The folders are written with the rooms' own writers and result classes
(:class:`soilbin.tillage.results.TillageSeries` + ``write_columns_csv`` for the DEM,
:class:`soilbin.sph.results.CutTimeSeries` / ``SphCutSummary`` + ``write_columns_csv`` and
``soilbin.sph.io`` for the SPH), so they have exactly the formats ``soilbin till`` and
``soilbin sph-cut`` write. The series are closed-form:

* DEM, sampled every 2 ms to 0.4 s (interval means): blade force
  ``(-(100 + 1000 t), 0, 50)`` N (t at the interval midpoint), soil torque about the axis
  ``(0, -(30 + 100 t), 0)`` N m (drive torque ``30 + 100 t``: forward rotation, omega > 0),
  drive power 20 W, traction power 5 W (blade work ``25 t`` J);
* SPH, sampled every 2.5 ms to 0.45 s: force ``(-2000 (t - 0.05)+, 0, 0)`` N, soil torque
  ``(0, -200 (t - 0.05)+, 0)`` N m (drive torque ``200 (t - 0.05)+``), blade work
  ``30 t`` J, plastic work ``12 t`` J, kinetic energy ``0.5 t`` J;
* layer mean speeds: hats ``P max(0, 1 - |t - 0.1| / 0.05)`` with peaks P
  (DEM 1.0 / 0.5 / 0.2, SPH 0.8 / 0.4 / 0.1 m/s); their knots are sample times of both.

The common time base is then ``0.002 + 0.0025 k`` s up to 0.397 s (the DEM's first sample,
the SPH's coarser interval, the DEM's last interval midpoint 0.399 s), which falls on
neither run's samples: linear (and the piecewise-linear hats) must come back exactly.
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from soilbin.errors import InputError
from soilbin.reports import cut_comparison as cc

DEM_DT, DEM_END = 0.002, 0.4
SPH_DT, SPH_END = 0.0025, 0.45
DEM_PEAKS = {"top": 1.0, "middle": 0.5, "deep": 0.2}
SPH_PEAKS = {"top": 0.8, "middle": 0.4, "deep": 0.1}
BASE = 0.002 + 0.0025 * np.arange(159)  # closed form of the common base (module doc)
# the CSVs hold 9 significant digits (both rooms write %.9g): relative 1e-7 is ample
REL = 1e-7


def hat(t, peak):
    return peak * np.maximum(0.0, 1.0 - np.abs(np.asarray(t) - 0.1) / 0.05)


def dem_force(t):
    t = np.asarray(t, float)
    return np.column_stack([-(100.0 + 1000.0 * t), np.zeros_like(t), np.full_like(t, 50.0)])


def sph_force(t):
    t = np.asarray(t, float)
    return np.column_stack([-2000.0 * np.maximum(t - 0.05, 0.0), np.zeros_like(t),
                            np.zeros_like(t)])


def dem_drive_torque(t):
    return 30.0 + 100.0 * np.asarray(t, float)


def sph_drive_torque(t):
    return 200.0 * np.maximum(np.asarray(t, float) - 0.05, 0.0)


def write_dem_folder(folder):
    """A ``soilbin till`` output folder, written by the tillage room's own writers."""
    from soilbin.tables import write_columns_csv
    from soilbin.tillage.results import TillageSeries

    series = TillageSeries(mesh_labels=["hub", "F00-L0"], omega=11.52)
    n = int(round(DEM_END / DEM_DT))
    energy = 0.0
    for k in range(1, n + 1):
        t = k * DEM_DT
        energy += 20.0 * DEM_DT
        series.time.append(t)
        series.interval.append(DEM_DT)
        f = dem_force([t - 0.5 * DEM_DT])[0]
        series.mesh_force.append(np.array([np.zeros(3), f]))
        series.mesh_torque.append(np.array(
            [np.zeros(3), [0.0, -dem_drive_torque(t - 0.5 * DEM_DT), 0.0]]))
        series.power.append(20.0)
        series.traction_power.append(5.0)
        series.energy.append(energy)
        series.axis.append(np.array([0.25 + 0.222 * t, 0.06, 0.295]))
        for layer, peak in DEM_PEAKS.items():
            series.layer_mean_speed[layer].append(float(hat(t, peak)))
            series.layer_max_speed[layer].append(float(hat(t, 2 * peak)))
            series.layer_mean_vx[layer].append(0.0)
            series.layer_mean_vz[layer].append(0.0)
            series.tracked_position[layer].append(np.zeros(3))
            series.tracked_speed[layer].append(float(hat(t, 1.5 * peak)))
    folder.mkdir(parents=True)
    write_columns_csv(folder / "timeseries.csv", series.columns())
    write_columns_csv(folder / "soil_motion.csv", series.soil_columns())
    # the keys of TillageSummary that the comparison reads (the rest are not used)
    (folder / "summary.json").write_text(json.dumps(
        {"particles": 8348, "steps": 9384, "simulated_s": DEM_END, "wall_s": 1.0}))
    return folder


def write_sph_folder(folder):
    """A ``soilbin sph-cut`` output folder, written by the SPH room's own writers."""
    from soilbin.sph import io
    from soilbin.sph.results import CutTimeSeries, SphCutSummary
    from soilbin.tables import write_columns_csv

    series = CutTimeSeries()
    for k in range(int(round(SPH_END / SPH_DT)) + 1):
        t = k * SPH_DT
        series.time.append(t)
        series.blade_force.append(sph_force([t])[0])
        series.blade_torque.append(np.array([0.0, -sph_drive_torque(t), 0.0]))
        series.kinetic_energy.append(0.5 * t)
        series.elastic_energy.append(0.1 * t)
        series.plastic_work.append(12.0 * t)
        series.blade_work.append(30.0 * t)
        series.total_energy.append(30.0 * t)
        series.lost_energy.append(0.0)
        for layer, peak in SPH_PEAKS.items():
            series.tracked_speed[layer].append(float(hat(t, 1.5 * peak)))
            series.layer_mean_speed[layer].append(float(hat(t, peak)))
            series.layer_max_speed[layer].append(float(hat(t, 2 * peak)))
    summary = SphCutSummary(blade_work_J=30 * SPH_END, plastic_work_J=12 * SPH_END,
                            kinetic_energy_J=0.0, elastic_energy_J=0.0,
                            total_energy_J=30 * SPH_END, energy_balance_residual=0.0,
                            mean_blade_force_N=0.0, peak_blade_force_N=0.0,
                            mean_blade_torque_Nm=0.0, particles=2400, steps=4079,
                            simulated_s=SPH_END, wall_s=2.0)
    folder.mkdir(parents=True)
    write_columns_csv(folder / "timeseries.csv", series.columns())
    io.write_json(folder / "summary.json", summary.as_dict())
    return folder


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return write_dem_folder(root / "dem"), write_sph_folder(root / "sph")


@pytest.fixture(scope="module")
def comparison(folders, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    return cc.compare_cut_folders(*folders, out_dir=out), out


def test_readers_give_the_closed_form_series(folders):
    dem, sph = cc.read_dem_run(folders[0]), cc.read_sph_run(folders[1])
    # DEM loads are interval means: placed at the interval midpoints
    np.testing.assert_allclose(dem.load_time, np.arange(1, 201) * DEM_DT - 0.5 * DEM_DT,
                               rtol=REL)
    np.testing.assert_allclose(dem.force, dem_force(dem.load_time), rtol=REL, atol=1e-9)
    # drive torque -sign(omega) T_y of the roller, at the interval midpoints
    np.testing.assert_allclose(dem.torque, dem_drive_torque(dem.load_time), rtol=REL)
    np.testing.assert_allclose(sph.torque, sph_drive_torque(sph.time), rtol=REL, atol=1e-9)
    # blade work = drive energy + traction work = (20 + 5) t
    np.testing.assert_allclose(dem.blade_work, 25.0 * dem.time, rtol=REL)
    np.testing.assert_allclose(dem.energies["drive_energy"], 20.0 * dem.time, rtol=REL)
    np.testing.assert_allclose(sph.force, sph_force(sph.time), rtol=REL, atol=1e-9)
    np.testing.assert_allclose(sph.energies["plastic_work"], 12.0 * sph.time, rtol=REL)
    assert dem.summary["particles"] == 8348 and sph.summary["particles"] == 2400


def test_common_time_base_closed_form(folders):
    dem, sph = cc.read_dem_run(folders[0]), cc.read_sph_run(folders[1])
    base = cc.common_time_base([dem, sph])
    np.testing.assert_allclose(base, BASE, rtol=0, atol=1e-12)


def test_linear_series_resampled_exactly(comparison):
    result, _ = comparison
    t = result.series["time_s"]
    dem, sph = result.series["DEM"], result.series["SPH"]
    np.testing.assert_allclose(dem["cutting_resistance_N"], 100.0 + 1000.0 * t, rtol=REL)
    np.testing.assert_allclose(dem["force_z_N"], 50.0, rtol=REL)
    np.testing.assert_allclose(dem["blade_work_J"], 25.0 * t, rtol=REL)
    np.testing.assert_allclose(dem["torque_Nm"], dem_drive_torque(t), rtol=REL)
    np.testing.assert_allclose(sph["torque_Nm"], sph_drive_torque(t), rtol=REL, atol=1e-6)
    np.testing.assert_allclose(sph["kinetic_energy_J"], 0.5 * t, rtol=REL)
    np.testing.assert_allclose(sph["blade_work_J"], 30.0 * t, rtol=REL)
    np.testing.assert_allclose(sph["plastic_work_J"], 12.0 * t, rtol=REL)
    # piecewise linear with knots on both runs' samples: exact as well
    np.testing.assert_allclose(sph["cutting_resistance_N"],
                               2000.0 * np.maximum(t - 0.05, 0.0), rtol=REL, atol=1e-6)
    for layer in cc.LAYERS:
        np.testing.assert_allclose(dem[f"{layer}_mean_speed_m_per_s"],
                                   hat(t, DEM_PEAKS[layer]), rtol=REL, atol=1e-9)
        np.testing.assert_allclose(sph[f"{layer}_mean_speed_m_per_s"],
                                   hat(t, SPH_PEAKS[layer]), rtol=REL, atol=1e-9)


def test_resample_of_a_linear_series_is_exact():
    time = np.sort(np.random.default_rng(3).uniform(0.0, 1.0, 40))
    base = np.linspace(time[0], time[-1], 77)
    values = np.column_stack([3.0 * time - 1.0, -0.5 * time])
    got = cc.resample(time, values, base)
    np.testing.assert_allclose(got, np.column_stack([3.0 * base - 1.0, -0.5 * base]),
                               rtol=1e-12, atol=1e-12)


def test_table_values(comparison):
    result, _ = comparison
    m = result.metrics
    t_end = BASE[-1]
    dem_mag = np.hypot(100.0 + 1000.0 * BASE, 50.0)
    assert m["peak_force_N"]["DEM"] == pytest.approx(np.hypot(100 + 1000 * t_end, 50), rel=REL)
    assert m["peak_force_N"]["SPH"] == pytest.approx(2000.0 * (t_end - 0.05), rel=REL)
    assert m["mean_force_N"]["DEM"] == pytest.approx(dem_mag.mean(), rel=REL)
    # SPH in contact from the first base sample above 1 % of the peak: 0.0545 s
    assert m["contact_start_s"]["SPH"] == pytest.approx(0.0545, abs=1e-12)
    assert m["contact_start_s"]["DEM"] == pytest.approx(BASE[0], abs=1e-12)
    # mean of 2000 (t - 0.05) over the arithmetic progression 0.0545 .. 0.397 s
    assert m["mean_cutting_resistance_N"]["SPH"] == pytest.approx(
        2000.0 * (0.5 * (0.0545 + t_end) - 0.05), rel=REL)
    assert m["blade_work_J"]["DEM"] == pytest.approx(25.0 * t_end, rel=REL)
    assert m["blade_work_J"]["SPH"] == pytest.approx(30.0 * t_end, rel=REL)
    assert m["blade_work_J"]["ratio"] == pytest.approx(25.0 / 30.0, rel=REL)
    assert m["drive_energy_end_J"]["DEM"] == pytest.approx(20.0 * t_end, rel=REL)
    assert m["plastic_work_end_J"]["SPH"] == pytest.approx(12.0 * t_end, rel=REL)
    assert m["kinetic_energy_end_J"]["SPH"] == pytest.approx(0.5 * t_end, rel=REL)
    assert m["kinetic_energy_peak_J"]["SPH"] == pytest.approx(0.5 * t_end, rel=REL)
    # in contact to the end of the base: the same peak here
    assert m["kinetic_energy_contact_peak_J"]["SPH"] == pytest.approx(0.5 * t_end, rel=REL)
    # what a method does not record is NaN, and so is its ratio (not a ratio of unlike
    # quantities such as DEM drive energy over SPH plastic work)
    for key, method in (("drive_energy_end_J", "SPH"), ("plastic_work_end_J", "DEM"),
                        ("kinetic_energy_end_J", "DEM"), ("kinetic_energy_peak_J", "DEM"),
                        ("kinetic_energy_contact_peak_J", "DEM")):
        assert np.isnan(m[key][method]) and np.isnan(m[key]["ratio"]), key
    # force components: DEM in contact over the whole base, SPH from 0.0545 s
    sph_contact = BASE[BASE >= 0.0545 - 1e-12]
    assert m["mean_vertical_force_N"]["DEM"] == pytest.approx(50.0, rel=REL)
    assert m["peak_vertical_force_N"]["DEM"] == pytest.approx(50.0, rel=REL)
    assert m["mean_vertical_force_N"]["SPH"] == pytest.approx(0.0, abs=1e-9)
    assert m["peak_cutting_resistance_N"]["DEM"] == pytest.approx(100 + 1000 * t_end, rel=REL)
    assert m["peak_lateral_force_N"]["DEM"] == pytest.approx(0.0, abs=1e-9)
    # drive torque: mean in contact and the extreme
    assert m["mean_torque_Nm"]["DEM"] == pytest.approx(dem_drive_torque(BASE).mean(), rel=REL)
    assert m["peak_torque_Nm"]["DEM"] == pytest.approx(dem_drive_torque(t_end), rel=REL)
    assert m["mean_torque_Nm"]["SPH"] == pytest.approx(
        sph_drive_torque(sph_contact).mean(), rel=REL)
    assert m["peak_torque_Nm"]["SPH"] == pytest.approx(sph_drive_torque(t_end), rel=REL)
    assert m["mean_torque_Nm"]["ratio"] == pytest.approx(
        dem_drive_torque(BASE).mean() / sph_drive_torque(sph_contact).mean(), rel=REL)
    for layer in cc.LAYERS:
        # the base sample nearest the hat's apex is 0.0995 s: 0.99 of the peak
        assert m[f"{layer}_peak_speed_m_per_s"]["DEM"] == pytest.approx(
            0.99 * DEM_PEAKS[layer], rel=REL)
        assert m[f"{layer}_peak_time_s"]["SPH"] == pytest.approx(0.0995, abs=1e-12)
        # at most 0.1 x peak from t = 0.145 s on: the first base sample is 0.147 s
        assert m[f"{layer}_decay_s"]["DEM"] == pytest.approx(0.147, abs=1e-12)
        assert m[f"{layer}_decay_s"]["SPH"] == pytest.approx(0.147, abs=1e-12)
        assert m[f"{layer}_peak_speed_m_per_s"]["ratio"] == pytest.approx(
            DEM_PEAKS[layer] / SPH_PEAKS[layer], rel=REL)


def test_kinetic_energy_peak_in_contact_only():
    # contact (|F| > 1 % of the peak) from 0.1 to 0.2 s; the kinetic energy peaks at 1 J in
    # contact and grows to 5 J afterwards (soil falling freely out of the box)
    base = np.linspace(0.0, 0.4, 41)
    force = np.where((base >= 0.1 - 1e-9) & (base <= 0.2 + 1e-9), 100.0, 0.0)
    ke = np.where(base <= 0.2 + 1e-9, np.minimum(base, 0.15) / 0.15, 5.0 * base / 0.4)
    cols = {"force_magnitude_N": force, "cutting_resistance_N": force, "force_y_N": 0 * base,
            "force_z_N": 0 * base, "torque_Nm": 0 * base, "blade_work_J": base,
            "kinetic_energy_J": ke}
    for k in cc.LAYERS:
        cols[f"{k}_mean_speed_m_per_s"] = 0 * base
    got = cc.run_figures(base, cols)
    assert got["contact_start_s"] == pytest.approx(0.1) and got["contact_end_s"] == \
        pytest.approx(0.2)
    assert got["kinetic_energy_contact_peak_J"] == pytest.approx(1.0, rel=1e-12)
    assert got["kinetic_energy_peak_J"] == pytest.approx(5.0, rel=1e-12)


def test_extreme_keeps_the_sign():
    assert cc._extreme(np.array([1.0, -3.0, 2.0])) == -3.0
    assert cc._extreme(np.array([1.0, -3.0, 4.0])) == 4.0


def test_decay_time_never_decays_is_nan():
    peak, at, decay = cc.decay_time(np.arange(4.0), np.array([0.0, 1.0, 0.9, 0.5]))
    assert (peak, at) == (1.0, 1.0) and np.isnan(decay)


def test_written_table_figure_and_json(comparison):
    result, out = comparison
    png = out / "cut_comparison.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert 0 < png.stat().st_size < 300_000
    rows = (out / "cut_comparison.csv").read_text().splitlines()
    assert rows[0] == "quantity,unit,DEM,SPH,ratio_DEM_SPH,description"
    assert len(rows) == 1 + len(cc.TABLE_ROWS)
    work = next(r for r in rows if r.startswith("blade_work_J,")).split(",")
    assert float(work[2]) == pytest.approx(25.0 * BASE[-1], rel=1e-6)
    assert "| blade work at the end | J |" in (out / "cut_comparison.md").read_text()
    # every table line has the 5 cells of the header: the |F| of a description is escaped
    table = [r for r in (out / "cut_comparison.md").read_text().splitlines()
             if r.startswith("|")]
    assert len(table) == 2 + len(cc.TABLE_ROWS)
    for line in table:
        assert len(line.replace("\\|", "").split("|")) == 7, line
    assert "| mean blade force in contact \\|F\\| | N |" in table[2]
    series = np.genfromtxt(out / "cut_comparison_timeseries.csv", delimiter=",", names=True)
    np.testing.assert_allclose(series["time_s"], BASE, atol=1e-9)
    data = json.loads((out / "cut_comparison.json").read_text())
    assert data["figure_png"] == str(png)
    assert data["time_base"]["samples"] == len(BASE)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "soilbin.cli", "compare-cut", *map(str, args)],
                          capture_output=True, text=True, env=dict(os.environ))


JSON_KEYS = ("dem_dir", "sph_dir", "time_base", "metrics", "runs", "figure_png", "table_csv",
             "table_md", "timeseries_csv", "summary_json")


def test_cli_json_keys(folders, tmp_path):
    proc = _cli(*folders, "--out", tmp_path / "o", "--json", "--no-plot")
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    for key in JSON_KEYS:
        assert key in record, key
    for key, _, _ in cc.TABLE_ROWS:
        assert set(record["metrics"][key]) >= {"DEM", "SPH", "ratio", "unit"}, key
    assert record["runs"]["DEM"]["particles"] == 8348
    assert record["runs"]["SPH"]["steps"] == 4079
    assert record["figure_png"] == ""
    assert os.path.isfile(record["table_csv"])


def test_missing_folder_is_named(tmp_path, folders):
    missing = tmp_path / "no-such-run"
    with pytest.raises(InputError, match="no-such-run.*does not exist"):
        cc.read_dem_run(missing)
    proc = _cli(missing, folders[1], "--out", tmp_path / "o")
    assert proc.returncode == 2
    assert "no-such-run" in proc.stderr and "Traceback" not in proc.stderr


def test_folder_without_its_files_is_named(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match=r"empty/timeseries\.csv.*missing"):
        cc.read_sph_run(empty)


def test_swapped_folders_are_refused(folders):
    with pytest.raises(InputError, match=r"sph/timeseries\.csv.*has no column"):
        cc.read_dem_run(folders[1])
    with pytest.raises(InputError, match=r"dem/timeseries\.csv.*has no column"):
        cc.read_sph_run(folders[0])


def test_run_mode_names_a_missing_scene(tmp_path):
    proc = _cli("--run", tmp_path / "nope_dem.toml", tmp_path / "nope_sph.toml",
                "--out", tmp_path / "o")
    assert proc.returncode == 2
    assert "nope_dem.toml" in proc.stderr


# -- the output folder, --interval, warnings and --run (review 2026-12-24) ----------------

def test_out_that_is_a_file_is_refused_at_once(folders, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    proc = _cli(*folders, "--out", afile)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"--out {afile}: is a file, not a folder" in proc.stderr
    assert afile.read_text() == "not a folder"


def test_rerun_removes_the_earlier_comparisons_files(folders, tmp_path):
    out = tmp_path / "o"
    assert _cli(*folders, "--out", out).returncode == 0
    assert (out / "cut_comparison.png").is_file()
    (out / "notes.txt").write_text("mine")
    proc = _cli(*folders, "--out", out, "--no-plot")
    assert proc.returncode == 0, proc.stderr
    assert not (out / "cut_comparison.png").exists()  # not left from the first run
    assert (out / "cut_comparison.csv").is_file() and (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("interval, message", [
    (0.0, "--interval = 0.0 s: must be a positive, finite number of seconds"),
    (-0.01, "--interval = -0.01 s: must be a positive, finite number of seconds"),
    (math.nan, "--interval = nan s: must be a positive, finite number of seconds"),
    (math.inf, "--interval = inf s: must be a positive, finite number of seconds"),
    (1.0, "--interval = 1 s: longer than the span the runs share (0.002 .. 0.399 s"),
    (1e-9, "--interval = 1e-09 s: 0.397 s would give 3.97e+08 samples, more than "
           "1,000,000; give at least 3.97e-07 s"),
])
def test_interval_refused_with_a_clear_message(folders, interval, message):
    dem, sph = cc.read_dem_run(folders[0]), cc.read_sph_run(folders[1])
    with pytest.raises(InputError) as exc:
        cc.common_time_base([dem, sph], interval=interval)
    assert message in str(exc.value)


def test_interval_on_the_command_line(folders, tmp_path):
    for value, text in (("inf", "must be a positive, finite number"),
                        ("0", "must be a positive, finite number"),
                        ("1e-9", "more than 1,000,000")):
        proc = _cli(*folders, "--out", tmp_path / "o", "--interval", value)
        assert proc.returncode == 2 and text in proc.stderr and "Traceback" not in proc.stderr
    proc = _cli(*folders, "--out", tmp_path / "o", "--interval", "0.01", "--json", "--no-plot")
    assert proc.returncode == 0, proc.stderr
    tb = json.loads(proc.stdout)["time_base"]
    assert tb["interval_s"] == pytest.approx(0.01) and tb["samples"] == 40


def _with_summary(folder, tmp_path, name, **update):
    import shutil

    copy = tmp_path / name
    shutil.copytree(folder, copy)
    data = json.loads((copy / "summary.json").read_text())
    data.update(update)
    (copy / "summary.json").write_text(json.dumps(data))
    return copy


def test_warnings_name_what_differs(folders, tmp_path):
    dem = _with_summary(folders[0], tmp_path, "dem", simulated_s=0.45,
                        forward_speed_m_per_h=800.0, rotation_rpm=120.0, depth_mm=100.0,
                        soil_bin={"surface_height_mm": 120.0})
    sph = tmp_path / "sph"
    write_sph_folder(sph)
    from soilbin.sph import io
    from soilbin.sph.scene import CutScene

    io.write_json(sph / "scene.json", CutScene().model_dump(mode="json"))
    result = cc.compare_cut_folders(dem, sph, out_dir=None)
    assert result.warnings == [
        "the runs differ in kinematics rotation_rpm: DEM 120 r/min, SPH 110 r/min",
        "the soil heights differ: DEM settled surface 120 mm, SPH block bin.height_mm = "
        "150 mm"]
    # the DEM folder's scene.json (till writes it): the bins' sizes are compared too
    from soilbin.tillage.scene import TillageScene

    dem_scene = TillageScene().model_dump(mode="json")
    dem_scene["bin"].update(length_mm=600.0, width_mm=150.0)
    dem_scene["roller"]["first_tip_angle_deg"] = -20.0  # as the SPH scene (tested below)
    (dem / "scene.json").write_text(json.dumps(dem_scene))
    result = cc.compare_cut_folders(dem, sph, out_dir=None)
    assert result.warnings[2:] == ["the bins differ in bin.width_mm: DEM 150 mm, SPH 200 mm"]
    # the synthetic pair as written: 0.4 s against 0.45 s
    plain = cc.compare_cut_folders(*folders, out_dir=None)
    assert plain.warnings == ["the runs simulate different durations: DEM 0.4 s, SPH 0.45 s "
                              "(only the shared span is compared)"]


def test_warns_when_a_blade_never_touched_the_soil(folders, tmp_path):
    sph = _with_summary(folders[1], tmp_path, "sph", blade_touched_soil=False,
                        simulated_s=DEM_END)
    proc = _cli(folders[0], sph, "--out", tmp_path / "o", "--no-plot")
    assert proc.returncode == 0, proc.stderr
    assert (f"soilbin compare-cut: warning: the SPH run's blade never touched the soil "
            f"({sph})") in proc.stderr
    assert "DEM run's blade" not in proc.stderr


def test_run_checks_the_sph_scene_before_the_dem_run(tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    dem_scene = os.path.join(root, "examples", "comparison", "single_blade_dem.toml")
    sph_scene = tmp_path / "fast.toml"
    sph_scene.write_text("[kinematics]\nrotation_rpm = 2000.0\n", encoding="utf-8")
    out = tmp_path / "o"
    proc = _cli("--run", dem_scene, sph_scene, "--out", out)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "kinematics.rotation_rpm = 2000 r/min" in proc.stderr
    assert not (out / "dem").exists()  # refused before the DEM run started


def test_run_keeps_the_progress_bars_on_a_terminal(monkeypatch, tmp_path):
    import argparse

    import soilbin.cli
    from soilbin.reports import cli as reports_cli

    calls = []
    monkeypatch.setattr(reports_cli, "_check_scenes", lambda args: None)
    monkeypatch.setattr(soilbin.cli, "main", lambda argv: calls.append(argv) or 0)
    args = argparse.Namespace(dem="d.toml", sph="s.toml", out=str(tmp_path), json=False)
    for tty in (True, False):
        monkeypatch.setattr(sys.stderr, "isatty", lambda tty=tty: tty)
        calls.clear()
        reports_cli._run_scenes(args)
        assert [argv[0] for argv in calls] == ["till", "sph-cut"]
        assert all(("--no-progress" in argv) is (not tty) for argv in calls), calls


# -- damaged tables and summaries (audit 2026-12-25) ---------------------------------------

def _copy(folder, tmp_path, name):
    import shutil

    copy = tmp_path / name
    shutil.copytree(folder, copy)
    return copy


def _set_cell(path, line, column, text):
    """Put ``text`` in ``column`` of 1-based ``line`` of a CSV (line 1: the header)."""
    lines = path.read_text().splitlines()
    j = lines[0].split(",").index(column)
    cells = lines[line - 1].split(",")
    cells[j] = text
    lines[line - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("which, column, value", [
    ("dem", "cutting_resistance_N", "nan"),
    ("dem", "torque_Nm", "inf"),
    ("sph", "blade_force_z_N", "nan"),
    ("sph", "layer_mean_speed_deep_m_per_s", "-inf"),
])
def test_non_finite_value_is_refused_naming_file_column_and_line(folders, tmp_path, which,
                                                                 column, value):
    folder = _copy(folders[0 if which == "dem" else 1], tmp_path, which)
    _set_cell(folder / "timeseries.csv", 6, column, value)
    read = cc.read_dem_run if which == "dem" else cc.read_sph_run
    with pytest.raises(InputError) as exc:
        read(folder)
    message = str(exc.value)
    assert f"{which}/timeseries.csv' line 6 (sample 5), column {column!r}: " \
           f"{float(value)} is not a finite number" in message
    assert "must be finite" in message


def test_non_finite_value_on_the_command_line_is_an_error_not_a_table(folders, tmp_path):
    dem = _copy(folders[0], tmp_path, "dem")
    _set_cell(dem / "soil_motion.csv", 9, "top_mean_speed_m_per_s", "nan")
    proc = _cli(dem, folders[1], "--out", tmp_path / "o", "--no-plot")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "soil_motion.csv' line 9 (sample 8), column 'top_mean_speed_m_per_s': nan" \
        in proc.stderr
    assert "| mean blade force" not in proc.stdout
    assert not (tmp_path / "o" / "cut_comparison.csv").exists()


@pytest.mark.parametrize("which", ["dem", "sph"])
def test_repeated_sample_time_is_refused_naming_the_file_and_line(folders, tmp_path, which):
    folder = _copy(folders[0 if which == "dem" else 1], tmp_path, which)
    path = folder / "timeseries.csv"
    lines = path.read_text().splitlines()
    lines[7] = lines[6]  # line 8 repeats line 7
    path.write_text("\n".join(lines) + "\n")
    read = cc.read_dem_run if which == "dem" else cc.read_sph_run
    with pytest.raises(InputError) as exc:
        read(folder)
    t = float(lines[6].split(",")[0])
    assert f"{which}/timeseries.csv' line 8 (sample 7): time_s = {t:.9g} s is not after " \
           f"the {t:.9g} s of line 7" in str(exc.value)
    assert "must increase" in str(exc.value)


@pytest.mark.parametrize("which, name, text, kind", [
    ("dem", "summary.json", "[1, 2]", "list"),
    ("sph", "summary.json", "\"done\"", "string"),
    ("sph", "scene.json", "3", "number"),
])
def test_summary_that_is_not_an_object_is_refused(folders, tmp_path, which, name, text, kind):
    folder = _copy(folders[0 if which == "dem" else 1], tmp_path, which)
    (folder / name).write_text(text)
    read = cc.read_dem_run if which == "dem" else cc.read_sph_run
    with pytest.raises(InputError, match=rf"{which}/{name}' holds a JSON {kind} where a JSON "
                       "object is expected"):
        read(folder)


def test_summary_list_on_the_command_line_is_an_error(folders, tmp_path):
    dem = _copy(folders[0], tmp_path, "dem")
    (dem / "summary.json").write_text("[1, 2]")
    proc = _cli(dem, folders[1], "--out", tmp_path / "o", "--no-plot")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "summary.json' holds a JSON list" in proc.stderr


def test_an_interrupted_till_run_is_refused(folders, tmp_path):
    """An interrupted till run writes a summary.json of its partial samples (interrupted:
    true, no means): its CSVs read fine, so before it was compared as if finished."""
    import json

    dem = _copy(folders[0], tmp_path, "dem")
    summary = json.loads((dem / "summary.json").read_text())
    summary.update(interrupted=True, interrupted_at_s=0.31)
    (dem / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(InputError, match=r"dem/summary.json': the `soilbin till` run was "
                       r"interrupted at t = 0.31 s; compare finished runs"):
        cc.read_dem_run(dem)


# -- blade, direction and start pose (audit 2026-12-25) -----------------------------------

def _matched_pair(folders, tmp_path, *, roller=None, placement=None, **summary):
    """The synthetic pair with the scenes as run: the SPH default scene and a DEM scene
    matched to it (bin, blade, start pose), then ``roller`` / ``placement`` / summary
    keys changed."""
    from soilbin.sph import io
    from soilbin.sph.scene import CutScene
    from soilbin.tillage.scene import TillageScene

    dem = _with_summary(folders[0], tmp_path, "dem", simulated_s=SPH_END, **summary)
    sph = _copy(folders[1], tmp_path, "sph")
    io.write_json(sph / "scene.json", CutScene().model_dump(mode="json"))
    scene = TillageScene().model_dump(mode="json")
    scene["bin"].update(length_mm=600.0, width_mm=200.0)
    scene["roller"].update({"layout": "single", "first_tip_angle_deg": -20.0, **(roller or {})})
    scene["placement"].update({"axis_start_x_mm": 250.0, **(placement or {})})
    (dem / "scene.json").write_text(json.dumps(scene))
    return dem, sph


def test_matched_scenes_give_no_warning(folders, tmp_path):
    # 340 deg is -20 deg; a DEM scene that leaves the axis start to `till` is not compared
    dem, sph = _matched_pair(folders, tmp_path, roller={"first_tip_angle_deg": 340.0},
                             placement={"axis_start_x_mm": None}, direction="forward",
                             blades=1, layout="single")
    assert cc.compare_cut_folders(dem, sph, out_dir=None).warnings == []


def test_warns_of_another_blade_reverse_rotation_and_start_pose(folders, tmp_path):
    dem, sph = _matched_pair(folders, tmp_path, roller={"blade": "IT225",
                                                        "first_tip_angle_deg": 0.0},
                             placement={"axis_start_x_mm": 260.0}, direction="reverse",
                             blades=4, layout="section")
    assert cc.compare_cut_folders(dem, sph, out_dir=None).warnings == [
        "the runs cut with different blades: DEM IT225 (roller.blade), SPH IT245 "
        "(blade.type): the comparison is not of one blade",
        "the DEM roller has 4 blades (layout 'section'), the SPH run one: the DEM loads are "
        "the whole roller's (use layout = \"single\")",
        "the DEM run turns in reverse (kinematics.direction = \"reverse\", up-cut), the SPH "
        "run forward (sph-cut always turns the blade forward, down-cut): the two cut "
        "differently",
        "the runs start the axis at different x: DEM placement.axis_start_x_mm = 260 mm, SPH "
        "kinematics.axis_start_x_mm = 250 mm",
        "the runs start the blade tip at different angles: DEM roller.first_tip_angle_deg = "
        "0 deg, SPH kinematics.tip_start_angle_deg = -20 deg"]


def test_reverse_rotation_warned_from_the_summary_alone(folders, tmp_path):
    # a DEM folder without scene.json (older till): the summary's direction is enough
    dem = _with_summary(folders[0], tmp_path, "dem", simulated_s=SPH_END, direction="reverse")
    warnings = cc.compare_cut_folders(dem, folders[1], out_dir=None).warnings
    assert len(warnings) == 1 and warnings[0].startswith("the DEM run turns in reverse")


def test_figure_title_names_the_runs_blades(folders, tmp_path, monkeypatch):
    import matplotlib.axes

    titles = []
    real = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(matplotlib.axes.Axes, "set_title",
                        lambda self, label, *a, **k: titles.append(label) or
                        real(self, label, *a, **k))
    dem, sph = _matched_pair(folders, tmp_path, roller={"blade": "IT225"}, blades=1)
    result = cc.compare_cut_folders(dem, sph, out_dir=None)
    cc.plot_comparison(result, tmp_path / "other.png")
    assert titles == ["DEM IT225 blade (solid), SPH IT245 blade (dashed)"]
    assert result.runs["DEM"]["blade"] == "IT225" and result.runs["SPH"]["blade"] == "IT245"
    same = cc.compare_cut_folders(*_matched_pair(folders, tmp_path / "b", blades=1),
                                  out_dir=None)
    assert cc.figure_title(same) == "Single IT245 blade, DEM (solid) and SPH (dashed)"
    roller = cc.compare_cut_folders(*_matched_pair(folders, tmp_path / "c", blades=4),
                                    out_dir=None)
    assert cc.figure_title(roller) == \
        "IT245 blade: DEM roller of 4 (solid), SPH one blade (dashed)"
    # folders without scene.json record no blade: no name is made up
    assert cc.figure_title(cc.compare_cut_folders(*folders, out_dir=None)) == \
        "DEM (solid) and SPH (dashed)"


# -- --run: folders, one file for both, empty scenes (audit 2026-12-25) --------------------

def _run_args(dem, sph, out):
    import argparse

    return argparse.Namespace(dem=str(dem), sph=str(sph), out=str(out), json=False)


@pytest.fixture
def no_runs(monkeypatch):
    """``soilbin.cli.main`` replaced: a scene that got past the checks would be recorded
    here instead of starting a real (default: 10-minute) run."""
    import soilbin.cli

    calls = []
    monkeypatch.setattr(soilbin.cli, "main", lambda argv: calls.append(argv) or 0)
    return calls


def test_run_with_two_folders_says_they_are_folders(folders, tmp_path, no_runs):
    from soilbin.reports import cli as reports_cli

    with pytest.raises(InputError) as exc:
        reports_cli._run_scenes(_run_args(*folders, tmp_path / "o"))
    assert f"--run: DEM_OUT_DIR {str(folders[0])!r} (the scene for `soilbin till`) is a " \
           "folder: with --run both arguments are scene .toml files; to compare the output " \
           "folders of earlier runs, leave out --run" in str(exc.value)
    assert "does not exist" not in str(exc.value) and no_runs == []


def test_run_refuses_one_file_for_both_scenes(tmp_path, no_runs):
    from soilbin.reports import cli as reports_cli

    scene = tmp_path / "afile"
    scene.write_text("")
    for other in (scene, tmp_path / "." / "afile"):
        with pytest.raises(InputError, match=r"--run: '.*afile' is given as both scenes"):
            reports_cli._run_scenes(_run_args(scene, other, tmp_path / "o"))
    assert no_runs == []


@pytest.mark.parametrize("which", ["dem", "sph"])
@pytest.mark.parametrize("text", ["", "\n  \n", "# nothing but a comment\n"])
def test_run_refuses_an_empty_scene_file(tmp_path, no_runs, which, text):
    from soilbin.reports import cli as reports_cli

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    scenes = {m: os.path.join(root, "examples", "comparison", f"single_blade_{m}.toml")
              for m in ("dem", "sph")}
    empty = tmp_path / "empty.toml"
    empty.write_text(text)
    scenes[which] = empty
    command = "till" if which == "dem" else "sph-cut"
    with pytest.raises(InputError, match=rf"--run: scene file '.*empty\.toml' for `soilbin "
                       rf"{command}` is empty \(no settings\)"):
        reports_cli._run_scenes(_run_args(scenes["dem"], scenes["sph"], tmp_path / "o"))
    assert no_runs == []


def test_run_with_folders_on_the_command_line(folders, tmp_path):
    proc = _cli(*folders, "--run", "--out", tmp_path / "o")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "is a folder: with --run both arguments are scene .toml files" in proc.stderr


# -- --interval before the runs, the earlier comparison kept, damaged cells (audit 2) -----

@pytest.mark.parametrize("interval", [-1.0, 0.0, math.nan, math.inf])
def test_run_refuses_a_bad_interval_before_either_scene_runs(monkeypatch, tmp_path, no_runs,
                                                            interval):
    import argparse

    from soilbin.reports import cli as reports_cli

    monkeypatch.setattr(reports_cli, "_check_scenes", lambda args: None)
    args = argparse.Namespace(dem="d.toml", sph="s.toml", out=str(tmp_path / "o"), json=False,
                              interval=interval, no_plot=True, run=True)
    with pytest.raises(InputError, match="must be a positive, finite number of seconds"):
        reports_cli._run(args)
    assert no_runs == []  # not after the two runs' minutes


def test_a_refused_comparison_keeps_the_earlier_one(folders, tmp_path):
    out = tmp_path / "o"
    cc.compare_cut_folders(*folders, out_dir=out, figure=False)
    before = (out / "cut_comparison.json").read_text()
    # longer than the shared span: refused once the runs are read
    with pytest.raises(InputError, match="longer than the span the runs share"):
        cc.compare_cut_folders(*folders, out_dir=out, interval=1.0, figure=False)
    assert (out / "cut_comparison.json").read_text() == before
    assert all((out / name).is_file() for name in cc.OUTPUT_FILES if not name.endswith(".png"))
    proc = _cli(*folders, "--out", out, "--interval", "0", "--no-plot")
    assert proc.returncode == 2 and (out / "cut_comparison.json").read_text() == before


@pytest.mark.parametrize("which", ["dem", "sph"])
@pytest.mark.parametrize("text", ["", "\n"])
def test_empty_timeseries_is_refused_saying_it_is_empty(folders, tmp_path, which, text):
    folder = _copy(folders[0 if which == "dem" else 1], tmp_path, which)
    (folder / "timeseries.csv").write_text(text)
    read = cc.read_dem_run if which == "dem" else cc.read_sph_run
    command = "till" if which == "dem" else "sph-cut"
    with pytest.raises(InputError) as exc:
        read(folder)
    assert f"{which}/timeseries.csv' is empty (no header line): it is not a `soilbin " \
           f"{command}` table" in str(exc.value)


@pytest.mark.parametrize("which, column, text", [
    ("dem", "cutting_resistance_N", ""),
    ("sph", "blade_force_z_N", "abc"),
])
def test_cell_that_is_not_a_number_is_refused_naming_line_and_column(folders, tmp_path,
                                                                     which, column, text):
    folder = _copy(folders[0 if which == "dem" else 1], tmp_path, which)
    _set_cell(folder / "timeseries.csv", 6, column, text)
    read = cc.read_dem_run if which == "dem" else cc.read_sph_run
    with pytest.raises(InputError) as exc:
        read(folder)
    assert f"{which}/timeseries.csv' line 6 (sample 5), column {column!r}: {text!r} is " \
           "not a number" in str(exc.value)


def test_row_of_the_wrong_length_is_refused_naming_the_line(folders, tmp_path):
    dem = _copy(folders[0], tmp_path, "dem")
    path = dem / "soil_motion.csv"
    lines = path.read_text().splitlines()
    width = len(lines[0].split(","))
    lines[3] = ",".join(lines[3].split(",")[:-1])  # line 4 lost its last cell
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError) as exc:
        cc.read_dem_run(dem)
    assert f"soil_motion.csv' line 4 (sample 3) has {width - 1} values, the header {width} " \
           "columns" in str(exc.value)


def test_a_scene_file_of_comments_only_is_seen_as_empty_with_a_byte_order_mark(tmp_path):
    # Windows editors write a UTF-8 BOM; read as plain UTF-8 it made the file undecodable
    # TOML, taken as "sets something", so the empty-scene refusal was skipped
    from soilbin.reports.cli import _has_settings

    scene = tmp_path / "scene.toml"
    scene.write_bytes("\ufeff# comments only\n".encode())
    assert not _has_settings(scene)
    scene.write_bytes("\ufeff[run]\nduration = 0.1\n".encode())
    assert _has_settings(scene)


def test_a_table_saved_with_a_byte_order_mark_reads_the_same(tmp_path):
    # a spreadsheet's "CSV UTF-8" starts with a BOM: read as plain UTF-8 the first header
    # became '\ufefftime_s', and the folder was called "not a soilbin till time series"
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text("time_s,force_N\n0.0,1.5\n0.1,2.5\n", encoding="utf-8")
    bom.write_text("time_s,force_N\n0.0,1.5\n0.1,2.5\n", encoding="utf-8-sig")
    from soilbin.tables import read_columns_csv

    a = read_columns_csv(plain)
    b = read_columns_csv(bom)
    assert list(b) == ["time_s", "force_N"] == list(a)
    np.testing.assert_array_equal(b["force_N"], [1.5, 2.5])
