"""benchmarks/gpu_bench.py at its smallest sizes, through Numba's CUDA simulator.

The simulator must be on before Numba is first imported, so each run is a subprocess
(as in ``test_cuda_simulator.py``). The runs check that every row reaches the JSON with
finite positive timings, and that a run cut off after its first case keeps that row.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "gpu_bench.py"
# the smallest case of each kind: 56 spheres, a 960-particle SPH bin, one or two steps
TINY = ["--sizes", "2", "--steps", "2", "--blade-steps", "1", "--blade-cpu-steps", "1",
        "--sph-spacings", "50", "--sph-steps", "1", "--sph-cpu-steps", "1"]
TIMINGS = ("setup_s", "wall_s", "host_transfer_s", "particle_steps_per_s",
           "particle_steps_per_s_gross")


def _env() -> dict:
    env = dict(os.environ)
    env["NUMBA_ENABLE_CUDASIM"] = "1"
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _run(args: list[str], tmp_path: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], env=_env(), cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout)


def _positive(row: dict, key: str) -> None:
    value = row[key]
    assert isinstance(value, float) and math.isfinite(value) and value > 0, (
        f"{row['case']} {key} = {value!r}")


def test_tiny_run_writes_every_row(tmp_path):
    out = tmp_path / "bench.json"
    proc = _run([str(SCRIPT), *TINY, "--json", str(out)], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(out.read_text())
    assert data["complete"] is True
    assert [row["case"] for row in data["rows"]] == ["settling", "soilbin_blade", "sph_cut"]
    for row in data["rows"]:
        for key in TIMINGS:
            _positive(row, key)
        # the net rate leaves out host+transfer, so it is at least the gross one
        assert row["particle_steps_per_s"] >= row["particle_steps_per_s_gross"]
    for row in data["rows"][1:]:
        _positive(row, "cpu_particle_steps_per_s")
    # each row is printed as it is measured, with the JSON written after it
    assert proc.stdout.count("rows in") == 3, proc.stdout


def test_cut_off_run_keeps_the_finished_rows(tmp_path):
    """The blade case raises (as an out-of-memory or a time limit would cut it off): the
    settling row measured before it is already in the JSON."""
    out = tmp_path / "bench.json"
    code = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location('gpu_bench', {str(SCRIPT)!r})\n"
        "bench = importlib.util.module_from_spec(spec)\n"
        "spec.loader.exec_module(bench)\n"
        "def cut_off(*args):\n"
        "    raise MemoryError('cut off')\n"
        "bench.run_blade_case = cut_off\n"
        f"sys.exit(bench.main({[*TINY, '--json', str(out)]!r}))\n")
    proc = _run(["-c", code], tmp_path)
    assert proc.returncode != 0 and "cut off" in proc.stderr, proc.stdout + proc.stderr
    data = json.loads(out.read_text())
    assert data["complete"] is False
    assert [row["case"] for row in data["rows"]] == ["settling"]
    for key in TIMINGS:
        _positive(data["rows"][0], key)


def test_bad_count_is_one_line(tmp_path):
    proc = _run([str(SCRIPT), "--blade-steps", "0"], tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "gpu_bench: --blade-steps 0: must be a whole number >= 1"


@pytest.mark.slow
def test_check_passes_at_one_step(tmp_path):
    """``--check`` end to end (30 s to 100 s under the simulator on a busy 2-core machine:
    the mesh and SPH scenes take at least 10 steps)."""
    proc = _run([str(SCRIPT), "--check", "--check-steps", "1"], tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "check: PASS" in proc.stdout


def test_unwritable_json_is_refused_before_the_cases(tmp_path):
    proc = _run([str(SCRIPT), "--sizes", "2", "--steps", "2", "--blade-sizes",
                 "--sph-spacings", "--json", str(tmp_path)], tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip() == (f"gpu_bench: --json {tmp_path}: is a folder; give a file "
                                   "path to write")
    assert "settling" not in proc.stdout.split("compiled")[-1]
