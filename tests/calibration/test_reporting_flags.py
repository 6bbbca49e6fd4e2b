"""What an engineer reads: unreachable targets, model warnings, strict JSON, run counts.

One stand-in campaign (a test double, not physics) with two tests on the repose surface:
``far`` asks for 75 deg, above the surface's ~62 deg maximum in the design region, and
``noisy`` drowns the surface in 20 deg of noise, so that its model is not significant.
Each calibrates its own contact pair (a campaign refuses two tests on one pair); the
stand-in's surface does not depend on the pair.
"""

from __future__ import annotations

import contextlib
import io
import json
import tomllib
import warnings

import numpy as np
import pytest

from soilbin.cli import main

CAMPAIGN = """
name = "flags-test"
scale = "tiny"
seed = 3
verification_repeats = 2
[[test]]
id = "far"
test = "analytic_standin"
[test.target]
value_deg = 75.0
[test.settings]
surface = "repose"
noise_sd_deg = 0.5
{factors}
[[test]]
id = "noisy"
test = "analytic_standin"
pair = "soil_plate"
[test.target]
value_deg = 34.98
[test.settings]
surface = "repose"
noise_sd_deg = 20.0
{factors}
"""


def _no_nan(name: str):
    raise ValueError(f"bare {name} in a JSON file")


@pytest.fixture(scope="module")
def flagged(tmp_path_factory, standin_factors):
    """The campaign run through ``soilbin calibrate``: (folder, stdout)."""
    root = tmp_path_factory.mktemp("flags")
    path = root / "campaign.toml"
    path.write_text(CAMPAIGN.format(factors=standin_factors), encoding="utf-8")
    out = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        assert main(["calibrate", str(path), "--out", str(root / "c"), "--workers", "2",
                     "--no-progress"]) == 0
    return root / "c", out.getvalue()


def test_unreachable_target_is_said_on_console_files_and_report_top(flagged):
    folder, stdout = flagged
    analysis = json.loads((folder / "analysis" / "far.json").read_text(encoding="utf-8"))
    assert analysis["target_set"]["size"] == 0 and analysis["target_reachable"] is False
    best = analysis["best_predicted_deg"]
    assert 50.0 < best < 70.0    # the surface's maximum, not the 75 deg asked for
    sentence = (f"target 75.00 deg not reachable in the design region (best predicted "
                f"{best:.2f} deg); the parameters are the closest point, not a calibration")
    assert f"WARNING: far: {sentence}" in stdout
    # calibrated.toml says it in its header, and stays a file a lab-test configuration
    # reads directly (only the pair tables are data)
    text = (folder / "calibrated.toml").read_text(encoding="utf-8")
    assert "# target far (soil_soil): 75 deg, NOT reachable" in text
    assert "# target noisy (soil_plate): 34.98 deg, reachable" in text
    assert set(tomllib.loads(text)) == {"soil_soil", "soil_plate"}
    from soilbin.config import validate
    from soilbin.labtests.config import ReposeTestConfig

    lab = validate(ReposeTestConfig, tomllib.loads(text), source="calibrated.toml")
    assert lab.soil_soil.static_friction == pytest.approx(
        tomllib.loads(text)["soil_soil"]["static_friction"])
    record = json.loads((folder / "calibrated.json").read_text(encoding="utf-8"))
    assert set(record["calibrated"]) == {"soil_soil", "soil_plate"}
    assert record["targets"]["far"]["target_reachable"] is False
    assert record["targets"]["far"]["note"] == sentence
    # the report says it at the top, before the first test's section
    page = (folder / "report" / "report.html").read_text(encoding="utf-8")
    assert -1 < page.index(sentence) < page.index("<h2>Test ")


def test_model_warnings_are_recorded_printed_and_reported(flagged):
    folder, stdout = flagged
    noisy = json.loads((folder / "analysis" / "noisy.json").read_text(encoding="utf-8"))
    assert any(w.startswith("the model is not significant") for w in noisy["warnings"])
    assert any("not identified by this design" in w for w in noisy["warnings"])
    far = json.loads((folder / "analysis" / "far.json").read_text(encoding="utf-8"))
    assert far["warnings"] == []    # a clean fit warns of nothing
    # printed under the test's verification line
    lines = stdout.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("verification noisy:"))
    assert lines[at + 1].startswith("warning: noisy: the model is not significant")
    page = (folder / "report" / "report.html").read_text(encoding="utf-8")
    section = page[page.index("<h2>Test 'noisy'"):]
    assert "<li class='warn'>the model is not significant" in section
    assert page.index("noisy: ") < page.index("<h2>Test ")    # the short line at the top


def test_analysis_and_calibrated_json_are_strict(flagged):
    folder, _ = flagged
    for path in [*sorted((folder / "analysis").glob("*.json")), folder / "calibrated.json"]:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_nan)
        assert data
    far = json.loads((folder / "analysis" / "far.json").read_text(encoding="utf-8"))
    assert far["target_set"]["ranges"]["restitution"] == [None, None]


def test_json_text_writes_null_for_non_finite_numbers():
    from soilbin.strict_json import finite_json, json_text

    value = {"a": float("nan"), "b": [np.float64("inf"), 1.5], "c": np.array([np.nan, 2.0])}
    assert json_text(value) == '{"a": null, "b": [null, 1.5], "c": [null, 2.0]}'
    assert finite_json((1, np.int64(2))) == [1, 2]


def test_run_counts_are_words(flagged):
    from soilbin.calibration.store import counts_text, runs_text

    folder, stdout = flagged
    assert counts_text({"done": 34, "failed": 2}) == "34 done, 2 failed"
    assert counts_text({"pending": 1, "done": 3, "failed": 0}) == "3 done, 1 pending"
    assert counts_text({}) == "no runs"
    # runs by their last attempt, then the failed attempts when some were retried
    assert runs_text({"done": 34, "failed": 1}, {"done": 34, "failed": 4}) == (
        "34 done, 1 failed; 4 failed attempts in all")
    assert runs_text({"done": 34, "failed": 2}, {"done": 34, "failed": 2}) == (
        "34 done, 2 failed")
    # 2 tests x (17 design + 2 verification runs)
    assert stdout.splitlines()[0].endswith("runs: 38 done")
    page = (folder / "report" / "report.html").read_text(encoding="utf-8")
    assert "Runs: 38 done." in page


def test_a_best_solution_within_a_hundredth_of_a_degree_reaches_the_target():
    # the target set's sampling can miss a thin sliver of the iso-surface; the optimiser's
    # best point then decides, within 0.01 deg (the set's own 1e-6 relative tolerance is
    # far finer than where the optimiser stops)
    from types import SimpleNamespace

    from soilbin.calibration.analysis import CalibrationAnalysis

    rule = CalibrationAnalysis.target_reachable.fget
    empty = SimpleNamespace(size=0, target=30.0, tolerance=3e-5)
    assert rule(SimpleNamespace(target_set=empty, best_predicted_deg=30.004))
    assert not rule(SimpleNamespace(target_set=empty, best_predicted_deg=30.05))
    found = SimpleNamespace(size=12, target=30.0, tolerance=3e-5)
    assert rule(SimpleNamespace(target_set=found, best_predicted_deg=31.0))
