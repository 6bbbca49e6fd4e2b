"""`soilbin calibrate`'s text output (stand-in campaign: a test double, not physics)."""

from __future__ import annotations

from soilbin.cli import main


def test_no_report_says_the_report_was_skipped(write_campaign, campaign_text, tmp_path,
                                               capsys):
    """--no-report printed 'report: None'."""
    out = tmp_path / "out"
    path = write_campaign(campaign_text(verification_repeats=1))
    assert main(["calibrate", str(path), "--out", str(out), "--workers", "1",
                 "--no-progress", "--no-report"]) == 0
    text = capsys.readouterr().out
    assert "report: None" not in text
    assert f"report: skipped (--no-report; write it with soilbin report {out})" in text
    assert not (out / "report").exists()
