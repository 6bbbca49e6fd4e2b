"""End to end with the real DEM lab tests (slow): the built-in default campaign at
``--scale tiny``, the issue's pipeline test (both Box-Behnken designs of 15 runs, 300-particle
heaps and 30-particle slip layers, 3 + 3 verification runs; about 2.5 min on 2 cores).
"""

from __future__ import annotations

import importlib.util
import json

import pytest

from soilbin.cli import main

pytestmark = pytest.mark.slow

RUNNERS = all(importlib.util.find_spec(m) is not None
              for m in ("soilbin.labtests.repose", "soilbin.labtests.slip"))


@pytest.mark.skipif(not RUNNERS, reason="the DEM lab-test runners are not installed")
def test_end_to_end_with_the_dem_lab_tests(tmp_path, capsys):
    out = tmp_path / "campaign"
    status = main(["calibrate", "--default", "--scale", "tiny", "--out", str(out),
                   "--workers", "2", "--no-progress", "--json"])
    assert status == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["runs"] == {"done": 15 + 15 + 3 + 3}
    for pair in summary["calibrated"].values():
        assert set(pair) == {"restitution", "rolling_friction", "static_friction"}
    for v in summary["verification"].values():
        assert set(v) >= {"mean_deg", "sd_deg", "target_deg", "error_percent"}
        assert v["count"] == 3 and v["failed"] == 0
    assert all(n >= 1 for n in summary["solutions_count"].values())
    assert (out / "report" / "report.html").exists()
    assert "heap_side_view.png" in (out / "report" / "report.html").read_text()
