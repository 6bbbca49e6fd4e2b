"""Store, retries and resume: a campaign killed with SIGKILL resumes without loss or rework.

The virtual test is the analytic stand-in (a test double, not physics).
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from soilbin.calibration.campaign import run_campaign
from soilbin.calibration.executor import perform_run
from soilbin.calibration.spec import load_campaign
from soilbin.calibration.store import CampaignStore
from soilbin.errors import InputError


def _rows(db: Path) -> list[tuple]:
    con = sqlite3.connect(db, timeout=30)
    try:
        return con.execute("SELECT run_key, status, started_at, finished_at, response, seed "
                           "FROM runs ORDER BY run_key").fetchall()
    finally:
        con.close()


def test_kill_then_resume_loses_and_redoes_nothing(write_campaign, campaign_text, tmp_path):
    text = campaign_text(sleep_s=0.4, verification_repeats=2)
    path = write_campaign(text)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "soilbin.cli", "calibrate", str(path), "--out", str(out),
           "--workers", "2", "--no-progress", "--no-report"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    db = out / "campaign.sqlite"
    deadline = time.time() + 120
    done_before = []
    try:
        while time.time() < deadline:
            if db.exists():
                try:
                    done_before = [r for r in _rows(db) if r[1] == "done"]
                except sqlite3.OperationalError:
                    done_before = []
                if len(done_before) >= 4:
                    break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.1)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)   # the campaign and its worker processes
        proc.wait()
    assert 4 <= len(done_before) < 17, f"kill came too late: {len(done_before)} runs done"
    before = {r[0]: r for r in _rows(db) if r[1] == "done"}
    assert len(before) >= len(done_before)

    resumed = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    after = {r[0]: r for r in _rows(db)}
    # nothing lost, nothing redone: finished runs keep their start/finish times and results
    for key, row in before.items():
        assert after[key] == row, f"{key} was redone or changed: {row} -> {after[key]}"
    assert len(after) == 17 + 2, sorted(after)
    assert all(r[1] == "done" for r in after.values())

    # deterministic mode: the same as an uninterrupted campaign, run by run
    campaign = load_campaign(path)
    ref = tmp_path / "uninterrupted"
    fast = campaign.model_copy(update={"test": (campaign.test[0].model_copy(update={
        "settings": {**campaign.test[0].settings, "sleep_s": 0.0}}),)})
    # sleep_s changes the fingerprint but not the results: compare responses by key
    run_campaign(fast, out_dir=ref, workers=2, progress=False, report=False)
    reference = {r[0]: (r[4], r[5]) for r in _rows(ref / "campaign.sqlite")}
    assert {k: (r[4], r[5]) for k, r in after.items()} == reference


def test_failed_runs_are_recorded_and_retried_with_a_new_seed(write_campaign, campaign_text,
                                                              tmp_path):
    campaign = load_campaign(write_campaign(campaign_text(fail_first_attempt="[3, 11]")))
    summary = run_campaign(campaign, out_dir=tmp_path / "c", workers=2, progress=False,
                           report=False)
    store = CampaignStore.open(tmp_path / "c")
    failed = store.runs(status="failed")
    assert sorted(r["point"] for r in failed) == [3, 11]
    assert all("planned failure" in r["error"] for r in failed)
    for r in failed:
        retry = [x for x in store.runs(phase="design") if x["point"] == r["point"]
                 and x["attempt"] == 1]
        assert len(retry) == 1 and retry[0]["status"] == "done"
        assert retry[0]["seed"] != r["seed"]
    assert summary["runs"] == {"done": 17 + 2, "failed": 2}
    # the artifacts of every run are in their own folder
    assert all((tmp_path / "c" / r["artifacts"]).is_dir() for r in store.runs())
    assert not list((tmp_path / "c" / "runs" / ".staging").iterdir())
    store.close()


def test_timeout_is_a_failed_run_with_its_diagnostic(tmp_path):
    config = {"test": "analytic_standin", "run_key": "design/t/p001/r00/a0", "seed": 1,
              "attempt": 0, "point": 1, "response_key": "angle_deg",
              "settings": {"sleep_s": 2.0},
              "parameters": {"restitution": 0.5, "rolling_friction": 0.1,
                             "static_friction": 0.5}}
    outcome = perform_run(config, str(tmp_path), 0.3)
    assert outcome["status"] == "failed"
    assert "RunTimeoutError" in outcome["error"] and "0.3 s" in outcome["error"]
    assert outcome["wall_s"] < 1.5


def test_changed_campaign_is_refused_unless_new(write_campaign, campaign_text, tmp_path):
    campaign = load_campaign(write_campaign(campaign_text()))
    out = tmp_path / "c"
    run_campaign(campaign, out_dir=out, workers=1, progress=False, report=False,
                 stop_after_design=True)
    changed = load_campaign(write_campaign(campaign_text().replace("high = 0.7",
                                                                  "high = 0.8"), "b.toml"))
    with pytest.raises(InputError, match=r"changed: test 'repose' factors.*--new"):
        run_campaign(changed, out_dir=out, workers=1, progress=False, report=False)
    run_campaign(changed, out_dir=out, workers=1, progress=False, report=False,
                 stop_after_design=True, new=True)
    previous = list(out.glob("previous-*"))
    assert len(previous) == 1 and (previous[0] / "campaign.sqlite").exists()
    # a target change does not invalidate the runs: accepted, nothing rerun
    retarget = load_campaign(write_campaign(campaign_text().replace("high = 0.7", "high = 0.8")
                                            .replace("34.98", "33.5"), "c.toml"))
    store = CampaignStore.open(out)
    started = {r["run_key"]: r["started_at"] for r in store.runs()}
    store.close()
    run_campaign(retarget, out_dir=out, workers=1, progress=False, report=False,
                 stop_after_design=True)
    store = CampaignStore.open(out)
    assert {r["run_key"]: r["started_at"] for r in store.runs()} == started
    assert store.meta("fingerprint") and store.counts() == {"done": 17}
    assert store._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    store.close()
    # the folder's campaign.toml (read by `soilbin report`) is the campaign as last run
    saved = load_campaign(out / "campaign.toml")
    assert saved.test[0].target.value_deg == 33.5
    renamed = load_campaign(write_campaign(campaign_text().replace("high = 0.7", "high = 0.8")
                                           .replace("standin-test", "renamed"), "d.toml"))
    run_campaign(renamed, out_dir=out, workers=1, progress=False, report=False,
                 stop_after_design=True)
    assert load_campaign(out / "campaign.toml").name == "renamed"


@pytest.mark.parametrize("content", ["junk", "sqlite"])
def test_a_file_that_is_not_a_store_is_refused_and_left_alone(tmp_path, content):
    path = tmp_path / "campaign.sqlite"
    if content == "junk":
        path.write_text("junk\n")
    else:  # someone else's SQLite database under the store's name
        con = sqlite3.connect(path)
        con.execute("CREATE TABLE photos (name TEXT)")
        con.commit()
        con.close()
    before = path.read_bytes()
    for kwargs in ({}, {"fingerprint": "abc"}, {"fingerprint": "abc", "new": True}):
        with pytest.raises(InputError, match=r"campaign.sqlite: not a soilbin campaign store "
                           r"\((file is not a database|.*other tables: photos)\).*--out"):
            CampaignStore.open(tmp_path, **kwargs)
    assert path.read_bytes() == before and sorted(os.listdir(tmp_path)) == ["campaign.sqlite"]


def test_local_workers_run_one_numba_thread_each():
    # a campaign runs one worker per core: a second Numba thread per worker only contends
    from soilbin.calibration.executor import local_pool
    from soilbin.numba_setup import set_thread_count

    with local_pool(1) as pool:
        assert pool.submit(set_thread_count, None).result(timeout=120) == 1


def test_dask_worker_processes_run_one_numba_thread_each():
    from distributed import Client

    from soilbin.calibration.executor import local_cluster
    from soilbin.numba_setup import set_thread_count

    with local_cluster(1, processes=True) as cluster, Client(cluster) as client:
        assert client.submit(set_thread_count, None).result(timeout=120) == 1


def test_a_store_locked_by_another_process_is_a_clear_error(tmp_path, monkeypatch):
    import soilbin.calibration.store as store_module

    store = CampaignStore.open(tmp_path, fingerprint="abc")
    store.close()
    other = sqlite3.connect(tmp_path / "campaign.sqlite", isolation_level=None)
    other.execute("PRAGMA locking_mode=EXCLUSIVE")
    other.execute("BEGIN EXCLUSIVE")  # another process in the middle of a write
    monkeypatch.setattr(store_module, "LOCK_WAIT_S", 0.05)
    try:
        with pytest.raises(InputError, match=r"campaign.sqlite: cannot use the campaign store "
                           r"\(database is locked\): another soilbin process"):
            CampaignStore.open(tmp_path, fingerprint="abc")
    finally:
        other.close()
    CampaignStore.open(tmp_path, fingerprint="abc").close()  # free again
