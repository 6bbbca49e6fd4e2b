"""Atomic writes: the finished file has ordinary permissions and no temporary is left."""

import os
import stat

import pytest

from soilbin.atomic import write_atomic, write_bytes_atomic, write_text_atomic
from soilbin.errors import InputError


def test_finished_file_is_readable_like_an_ordinary_file(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    ordinary = tmp_path / "ordinary.txt"
    ordinary.write_text("x")
    atomic = write_text_atomic(tmp_path / "report.html", "<html></html>")
    assert stat.S_IMODE(atomic.stat().st_mode) == stat.S_IMODE(ordinary.stat().st_mode)
    assert atomic.read_text() == "<html></html>"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ordinary.txt", "report.html"]


def test_bytes_replace_an_existing_file(tmp_path):
    target = tmp_path / "data.bin"
    write_bytes_atomic(target, b"old")
    write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new"
    assert [p.name for p in tmp_path.iterdir()] == ["data.bin"]


def test_a_folder_or_a_file_in_the_way_is_an_input_error_before_any_work(tmp_path):
    calls = []

    def writer(path):
        calls.append(path)
        path.write_text("x")

    (tmp_path / "out").mkdir()
    with pytest.raises(InputError, match=r"out: is a folder; give a file path"):
        write_atomic(tmp_path / "out", writer)
    (tmp_path / "afile").write_text("keep")
    with pytest.raises(InputError, match=r"afile/table.csv: cannot write there"):
        write_atomic(tmp_path / "afile" / "table.csv", writer)
    assert not calls and (tmp_path / "afile").read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "out"]


def test_the_command_line_reports_a_refused_path_in_one_line(capsys, monkeypatch):
    from soilbin.calibration import cli as calibration_cli
    from soilbin.cli import main

    def refused(args):
        raise IsADirectoryError(21, "Is a directory", "/data/heaps")

    monkeypatch.setattr(calibration_cli, "_report", refused)
    assert main(["report", "somewhere"]) == 2
    assert capsys.readouterr().err == "soilbin report: error: /data/heaps: Is a directory\n"

    def defect(args):  # an OSError naming no path is not the user's: it keeps its traceback
        raise OSError("device lost")

    monkeypatch.setattr(calibration_cli, "_report", defect)
    with pytest.raises(OSError, match="device lost"):
        main(["report", "somewhere"])
