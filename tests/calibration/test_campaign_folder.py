"""What a campaign folder keeps and `soilbin report` reads back from it.

The virtual test is the analytic stand-in (a test double, not physics). One campaign is
run; each test works on its own copy of the folder.
"""

from __future__ import annotations

import json
import shutil
import tomllib
import warnings

import pytest

from soilbin.calibration.campaign import run_campaign
from soilbin.calibration.report import report_from_folder
from soilbin.calibration.spec import fingerprint, load_campaign, resolved_factor_specs
from soilbin.calibration.store import CampaignStore
from soilbin.errors import InputError

# no [[test.factor]]: the starting ranges are suggested; every verification run's first
# attempt fails (point -1) and its retry finishes
CAMPAIGN = """
name = "folder-test"
scale = "tiny"
seed = 4
verification_repeats = 3
[[test]]
id = "repose"
test = "analytic_standin"
[test.target]
value_deg = 34.98
[test.settings]
surface = "repose"
noise_sd_deg = 0.3
fail_first_attempt = [-1]
"""


def _run(campaign, folder):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_campaign(campaign, out_dir=folder, workers=1, progress=False)


def _report(folder):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return report_from_folder(folder)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """(campaign file, folder, summary) of the campaign run once."""
    root = tmp_path_factory.mktemp("folder")
    path = root / "campaign.toml"
    path.write_text(CAMPAIGN, encoding="utf-8")
    folder = root / "c"
    return path, folder, _run(load_campaign(path), folder)


@pytest.fixture
def copy(finished, tmp_path):
    """A copy of the finished folder, free to change."""
    target = tmp_path / "c"
    shutil.copytree(finished[1], target)
    return target


def test_the_suggested_starting_ranges_are_written_into_the_folder(finished):
    path, folder, _ = finished
    campaign = load_campaign(path)
    kept = tomllib.loads((folder / "campaign.toml").read_text(encoding="utf-8"))
    suggested = resolved_factor_specs(campaign, campaign.test[0])
    assert [(f["name"], f["low"], f["high"]) for f in kept["test"][0]["factor"]] == \
        [(f.name, f.low, f.high) for f in suggested]
    # the written file is the same campaign: same fingerprint as the store's
    store = CampaignStore.open(folder)
    try:
        assert fingerprint(load_campaign(folder / "campaign.toml")) == \
            store.meta("fingerprint") == fingerprint(campaign)
    finally:
        store.close()


def test_report_reads_the_written_ranges_not_a_new_suggestion(copy, monkeypatch):
    from soilbin.calibration import starting_ranges

    before = json.loads((copy / "analysis" / "repose.json").read_text(encoding="utf-8"))
    # a later soilbin that suggests another region must not change an old report
    monkeypatch.setattr(starting_ranges, "suggest_repose_ranges", lambda **_: {
        "restitution": (0.3, 0.6), "rolling_friction": (0.02, 0.2),
        "static_friction": (0.2, 0.9)})
    page = _report(copy).read_text(encoding="utf-8")
    c = before["calibrated"]
    assert f"{c['static_friction']:.4g}" in page


def test_a_folder_without_written_ranges_still_resumes(finished, copy):
    # folders written before the ranges were recorded: campaign.toml without factors
    path, _, summary = finished
    (copy / "campaign.toml").write_text(CAMPAIGN, encoding="utf-8")
    again = _run(load_campaign(path), copy)
    assert again["runs"] == summary["runs"]     # resumed: no run redone
    assert again["calibrated"] == summary["calibrated"]
    assert "factor" in tomllib.loads((copy / "campaign.toml").read_text(encoding="utf-8"))[
        "test"][0]


def test_report_refuses_an_edited_campaign_toml(copy):
    text = (copy / "campaign.toml").read_text(encoding="utf-8")
    edited = text.replace("noise_sd_deg = 0.3", "noise_sd_deg = 0.9")
    assert edited != text
    (copy / "campaign.toml").write_text(edited, encoding="utf-8")
    with pytest.raises(InputError, match=r"campaign.toml: does not match the campaign whose "
                                         r"runs the store holds \(changed: test 'repose' "
                                         r"settings\)"):
        _report(copy)
    # a new name (outside the fingerprint) is no reason to refuse
    (copy / "campaign.toml").write_text(text.replace("folder-test", "renamed"),
                                        encoding="utf-8")
    assert "Calibration report: renamed" in _report(copy).read_text(encoding="utf-8")


def test_failed_counts_repeats_without_a_finished_attempt(finished):
    _, folder, summary = finished
    v = summary["verification"]["repose"]
    # every first attempt failed and every retry finished: 3 runs, none failed
    assert (v["count"], v["failed"]) == (3, 0)
    record = json.loads((folder / "calibrated.json").read_text(encoding="utf-8"))
    assert record["verification"]["repose"]["failed"] == 0
    page = (folder / "report" / "report.html").read_text(encoding="utf-8")
    assert "<tr><td class='l'>repose</td><td>3</td><td>0</td>" in page


def test_failed_leaves_out_a_repeat_still_to_run():
    from soilbin.calibration.verification_runs import parameters_label, verification_stats

    label = parameters_label({"restitution": 0.5})

    def row(repeat, attempt, status):
        return {"run_key": f"verification/t/{label}/r{repeat:02d}/a{attempt}",
                "repeat": repeat, "status": status, "response": 30.0}

    class Store:
        def runs(self, **_):
            return [row(0, 0, "failed"), row(0, 1, "done"), row(1, 0, "failed"),
                    row(1, 1, "failed"), row(2, 0, "failed"), row(2, 1, "pending")]

    v = verification_stats(Store(), "t", parameters={"restitution": 0.5}, target_deg=30.0,
                           repeats=3)
    assert (v["count"], v["failed"]) == (1, 1)


def test_heap_pictures_are_of_the_current_parameters_only(finished, copy):
    # a new target gives new calibrated parameters and new verification runs; the old
    # ones stay in the store (the factors given as suggested, so that the new target
    # does not also move the suggested region)
    campaign = load_campaign(finished[0])
    test = campaign.test[0]
    moved = campaign.model_copy(update={"test": (test.model_copy(update={
        "factor": resolved_factor_specs(campaign, test),
        "target": test.target.model_copy(update={"value_deg": 31.0})}),)})
    summary = _run(moved, copy)
    current = set(summary["verification"]["repose"]["runs"])
    store = CampaignStore.open(copy)
    try:
        runs = store.runs(phase="verification", status="done")
    finally:
        store.close()
    assert len(runs) > len(current) == 3
    for r in runs:
        (copy / r["artifacts"] / "heap.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    page = _report(copy).read_text(encoding="utf-8")
    shown = [r["run_key"] for r in runs if f"{r['run_key']}: heap.png" in page]
    assert sorted(shown) == sorted(current)
