"""`soilbin bench settle --compare-liggghts`: a missing reference is said before soilbin runs."""

import pytest

import soilbin.benchcases.liggghts as liggghts
import soilbin.benchcases.settling as settling
from soilbin.cli import main


@pytest.fixture
def no_soilbin_run(monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("soilbin's run started although LIGGGHTS cannot run")

    monkeypatch.setattr(settling, "run_settling", never)


@pytest.mark.parametrize(("missing", "threads", "message"), [
    ("liggghts", "1", "LIGGGHTS is not installed"),
    ("mpirun", "2", "mpirun is not on the PATH: LIGGGHTS on 2 ranks"),
])
def test_a_missing_reference_is_refused_before_soilbins_run(monkeypatch, capsys, no_soilbin_run,
                                                            missing, threads, message):
    monkeypatch.setattr(liggghts.shutil, "which",
                        lambda name: None if name == missing else f"/usr/bin/{name}")
    assert main(["bench", "settle", "--particles", "14", "--steps", "2", "--threads", threads,
                 "--compare-liggghts"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
