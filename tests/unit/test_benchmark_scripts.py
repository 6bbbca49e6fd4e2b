"""The benchmark scripts answer --help (and refuse bad arguments) without running."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(BENCHMARKS / script), *args],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("script, words", [
    ("mesh_cost.py", "[NX] [CELLS] [STEPS]"),  # crashed: int("--help")
    ("cuda_compile_check.py", "compile_ptx"),  # ignored the flag and ran the 76 s check
])
def test_help_prints_the_usage_and_runs_nothing(script, words):
    done = _run(script, "--help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: {script}") and words in done.stdout
    assert done.stderr == ""


def test_mesh_cost_refuses_a_bad_count_in_one_line():
    done = _run("mesh_cost.py", "0")
    assert done.returncode == 2
    assert done.stderr.splitlines()[-1] == "mesh_cost.py: error: argument NX: 0: must be at least 1"
