"""The SPH CUDA drivers against the CPU drivers, through Numba's CUDA simulator.

As for the DEM (``tests/dem_cuda``), the simulator must be on before Numba is first
imported, so each CUDA run happens in a subprocess (``scenes.py`` with
``NUMBA_ENABLE_CUDASIM=1``) and the CPU run here. The simulator runs every GPU thread as
a Python thread, so the scenes are tiny (100 and 558 particles, 12 steps).
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from soilbin.errors import DeviceError, InputError

HERE = Path(__file__).parent
SCENES = HERE / "scenes.py"

# Round-off: both paths run the same arithmetic on the same neighbour rows, so the
# particle arrays agree exactly under the simulator; the sums over the soil (ledger,
# blade force) are reduced in a tree instead of in index order (about 1e-16 relative).
# On a GPU, FMA contraction adds round-off of the same order per operation; over a few
# tens of steps of a tiny scene that stays far below 1e-9 relative.
RTOL = 1e-9


def _scenes():
    spec = importlib.util.spec_from_file_location("sph_cuda_scenes", SCENES)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _simulated(scene: str, steps: int, tmp_path: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["NUMBA_ENABLE_CUDASIM"] = "1"
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, str(SCENES), scene, str(steps),
                           str(tmp_path / "cuda.npz"), "--device", "cuda"],
                          env=env, capture_output=True, text=True, timeout=600)


def _close(name: str, got: np.ndarray, want: np.ndarray) -> None:
    assert got.shape == want.shape, f"{name}: shape {got.shape} != {want.shape}"
    scale = float(np.max(np.abs(want))) if want.size else 0.0
    err = float(np.max(np.abs(got - want))) if want.size else 0.0
    print(f"{name}: max |cuda - cpu| = {err:.3g} (scale {scale:.3g}, rtol {RTOL:g})")
    assert err <= RTOL * scale + 1e-300, (
        f"{name}: max |cuda - cpu| = {err:.3g}, allowed {RTOL:g} x {scale:.3g}")


needs_simulator = pytest.mark.skipif(importlib.util.find_spec("numba.cuda") is None,
                                     reason="numba.cuda (numba-cuda) is not installed")


@needs_simulator
@pytest.mark.parametrize("scene", ["blade_2d", "blade_3d"])
def test_sph_cuda_matches_cpu_to_round_off(scene, tmp_path):
    steps = 12
    proc = _simulated(scene, steps, tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with np.load(tmp_path / "cuda.npz") as data:
        got = {k: data[k] for k in data.files}
    want = _scenes().run_scene(scene, steps, "cpu")
    assert set(got) == set(want)
    # the scenes exercise what they claim: blade contact, plasticity, viscosity, and in
    # 3D soil lost over the bin's bound (with its energy) and a rebuild without it
    assert np.linalg.norm(want["blade_force"]) > 0.0
    assert want["ledger_plastic_work"][0] > 0.0
    assert want["ledger_viscous_work"][0] != 0.0
    if scene == "blade_3d":
        assert want["lost_count"][0] > 0 and want["ledger_lost_energy"][0] > 0.0
    np.testing.assert_array_equal(got["kind"], want["kind"])
    np.testing.assert_array_equal(got["lost_count"], want["lost_count"])
    np.testing.assert_array_equal(got["builds"], want["builds"])
    for name in sorted(set(want) - {"kind", "lost_count", "builds"}):
        _close(name, got[name], want[name])


@needs_simulator
def test_sph_cuda_stops_a_runaway_particle_with_the_cpu_message(tmp_path):
    proc = _simulated("runaway_2d", 3, tmp_path)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "SimulationError" in proc.stdout
    assert "more than half the elastic wave speed" in proc.stdout
    assert "particle" in proc.stdout and "blowing up" in proc.stdout


def test_sph_cuda_without_a_gpu_names_the_cpu_option():
    from soilbin.dem.solver_cuda import cuda_available
    from soilbin.sph.solver_cuda import SolverSPHCuda

    if cuda_available():
        pytest.skip("a CUDA GPU is present")
    model, _, blade = _scenes().build_scene("blade_2d")
    with pytest.raises(DeviceError, match="--device cpu"):
        SolverSPHCuda(model=model, blade=blade)


def test_sph_cuda_refuses_a_periodic_model():
    from dataclasses import replace

    from soilbin.sph.solver_cuda import SolverSPHCuda

    model, _, _ = _scenes().build_scene("blade_2d")
    with pytest.raises(InputError, match="periodic"):
        SolverSPHCuda(model=replace(model, periodic_length=0.1))


@needs_simulator
def test_sph_cut_command_on_the_simulator_matches_the_cpu(tmp_path):
    """``soilbin sph-cut --device cuda`` end to end (scene, run loop, samples, VTK, JSON):
    a coarse bin for a few steps; the summaries agree and both write the same files."""
    import json

    scene = tmp_path / "scene.toml"
    scene.write_text("[bin]\nspacing_mm = 40.0\n[run]\nduration = 0.0015\n"
                     "sample_interval = 0.0005\nvtk_interval = 0.0005\n", "utf-8")
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    summaries = {}
    for device in ("cpu", "cuda"):
        run_env = dict(env, NUMBA_ENABLE_CUDASIM="1") if device == "cuda" else env
        out = tmp_path / device
        proc = subprocess.run([sys.executable, "-m", "soilbin.cli", "sph-cut", str(scene),
                               "--device", device, "--out", str(out), "--json"],
                              env=run_env, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        summaries[device] = json.loads(proc.stdout)
        assert (out / "timeseries.csv").is_file()
        assert sorted(p.name for p in (out / "vtk").iterdir()) == sorted(
            p.name for p in (tmp_path / "cpu" / "vtk").iterdir())
    cpu, gpu = summaries["cpu"], summaries["cuda"]
    assert gpu["steps"] == cpu["steps"] > 0
    for key in ("kinetic_energy_J", "elastic_energy_J", "total_energy_J", "simulated_s",
                "energy_balance_residual"):
        _close(key, np.array(gpu[key]), np.array(cpu[key]))
    # the samples were taken from synced device arrays, not from the stale initial ones
    cpu_csv = np.genfromtxt(tmp_path / "cpu" / "timeseries.csv", delimiter=",", names=True)
    gpu_csv = np.genfromtxt(tmp_path / "cuda" / "timeseries.csv", delimiter=",", names=True)
    assert cpu_csv.dtype.names == gpu_csv.dtype.names
    for name in cpu_csv.dtype.names:
        _close(name, gpu_csv[name], cpu_csv[name])
    assert np.ptp(cpu_csv["kinetic_energy_J"]) > 0.0


@needs_simulator
def test_sph_cuda_given_another_state_copies_the_first_one_back(tmp_path):
    """The device holds one state at a time; stepping another one first copies the
    previous state's arrays back to the host, so that state equals the CPU's."""
    code = (f"import sys; sys.path.insert(0, {str(HERE)!r})\n"
            "import numpy as np, scenes\n"
            "from soilbin.sph.solver import SolverSPH\n"
            "from soilbin.sph.solver_cuda import SolverSPHCuda\n"
            "model, a, blade = scenes.build_scene('blade_2d')\n"
            "b, ref = a.copy(), a.copy()\n"
            "gpu = SolverSPHCuda(model=model, blade=blade)\n"
            "gpu.start(a)\n"
            "for _ in range(3):\n"
            "    gpu.step(a)\n"
            "gpu.step(b)\n"
            "cpu = SolverSPH(model=model, blade=blade)\n"
            "cpu.start(ref)\n"
            "for _ in range(3):\n"
            "    cpu.step(ref)\n"
            "same = all(np.array_equal(getattr(a, k), getattr(ref, k))\n"
            "           for k in ('x', 'v', 'rho', 'stress', 'plastic_strain'))\n"
            "print('SYNCED' if same and not np.array_equal(a.x, b.x) else 'STALE')\n")
    env = dict(os.environ)
    env["NUMBA_ENABLE_CUDASIM"] = "1"
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "SYNCED" in proc.stdout, proc.stdout


RESUME = """
import sys
from pathlib import Path
import numpy as np
from soilbin.config import validate
from soilbin.sph.cutting import CutInterrupted, run_cut
from soilbin.sph.scene import CutScene, build_cut
from soilbin.tables import read_columns_csv
out = Path(sys.argv[1])
scene = validate(CutScene, {"bin": {"spacing_mm": 40.0}, "run": {
    "duration": 0.0015, "sample_interval": 0.0005, "vtk_interval": 0.0005}})
ref, _ = run_cut(build_cut(scene, device="cuda"), scene=scene, out_dir=out / "ref")
setup = build_cut(scene, device="cuda")
step, n = setup.solver.step, {"k": 0}
def stepping(state, dt=None):
    n["k"] += 1
    if n["k"] == ref.steps // 2 + 1:
        raise KeyboardInterrupt
    return step(state, dt)
setup.solver.step = stepping
try:
    run_cut(setup, scene=scene, out_dir=out / "res")
except CutInterrupted:
    print("STOPPED")
got, _ = run_cut(build_cut(scene, device="cuda"), scene=scene, out_dir=out / "res")
a = read_columns_csv(out / "ref" / "timeseries.csv")
b = read_columns_csv(out / "res" / "timeseries.csv")
assert a.keys() == b.keys() and got.steps == ref.steps
worst = max(float(np.max(np.abs(b[k] - a[k]))) / (float(np.max(np.abs(a[k]))) or 1.0)
            for k in a)
print(f"WORST {worst:.3g}")
"""


@needs_simulator
def test_sph_cut_on_the_simulator_resumes_from_its_checkpoint(tmp_path):
    """A CUDA ``sph-cut`` stopped by Ctrl-C resumes on the device (its rows built afresh
    there): the finished time series is the unstopped run's (to round-off)."""
    env = dict(os.environ)
    env["NUMBA_ENABLE_CUDASIM"] = "1"
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.run([sys.executable, "-c", RESUME, str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "STOPPED" in proc.stdout and "resuming from t = " in proc.stderr
    worst = float(proc.stdout.split("WORST ")[1])
    assert worst <= RTOL, proc.stdout
