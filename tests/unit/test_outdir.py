"""Output folders checked before the work (:mod:`soilbin.outdir`)."""

import os
from pathlib import Path

import pytest

from soilbin.errors import InputError
from soilbin.outdir import prepare_output_dir


def test_a_new_nested_folder_is_made_and_left_empty(tmp_path):
    folder = prepare_output_dir(tmp_path / "a" / "b", what="--out")
    assert folder.is_dir() and list(folder.iterdir()) == []


@pytest.mark.parametrize("inside", [False, True])
def test_a_file_in_the_way_is_named(tmp_path, inside):
    (tmp_path / "afile").write_text("x")
    target = tmp_path / "afile" / "sub" if inside else tmp_path / "afile"
    with pytest.raises(InputError, match=r"--out .*afile.*(is a file|cannot write)"):
        prepare_output_dir(target, what="--out")


@pytest.mark.skipif(os.name != "posix", reason="POSIX permissions")
def test_a_read_only_folder_is_refused_before_any_work(tmp_path):
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        probe = locked / "probe"
        try:
            probe.write_text("")  # root ignores the mode: nothing to test then
        except PermissionError:
            with pytest.raises(InputError, match=r"campaign folder .*ro.*cannot write there"):
                prepare_output_dir(locked / "sub", what="campaign folder")
        else:
            probe.unlink()
            pytest.skip("running with permission to write anywhere (root)")
    finally:
        locked.chmod(0o755)


def test_an_unwritable_folder_is_refused_even_as_root(tmp_path, monkeypatch):
    # the test above skips as root (who writes anywhere): the refusal itself, everywhere
    import soilbin.outdir as outdir

    def refused(**kwargs):
        raise PermissionError(13, "Permission denied", kwargs.get("dir"))

    monkeypatch.setattr(outdir.tempfile, "mkstemp", refused)
    with pytest.raises(InputError) as info:
        prepare_output_dir(tmp_path / "ro", what="campaign folder", hint="pick another")
    assert str(info.value) == (f"campaign folder {tmp_path / 'ro'}: cannot write there "
                               "(Permission denied); pick another")


def test_an_empty_path_is_refused_not_taken_for_the_current_folder(tmp_path, monkeypatch,
                                                                    capsys):
    # Path("") is "."; `soilbin demo --out ""` wrote, and cleared, files in the cwd
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=r'^--out: empty path; give a folder \("\." for '):
        prepare_output_dir("", what="--out")
    from soilbin.cli import main
    assert main(["demo", "--out", ""]) == 2
    assert capsys.readouterr().err.splitlines() == [
        'soilbin demo: error: --out: empty path; give a folder ("." for the current one)']
    assert list(tmp_path.iterdir()) == []
    assert prepare_output_dir(".", what="--out") == Path(".")  # "." written out still is


def test_remove_previous_outputs_takes_only_the_run_files(tmp_path):
    from soilbin.outdir import remove_previous_outputs

    (tmp_path / "vtk").mkdir()
    for name in ("summary.json", "vtk/particles_00003.vtu", "vtk/particles.pvd",
                 "notes.txt", "vtk/readme.md"):
        (tmp_path / name).write_text("old")
    (tmp_path / "plots.png").mkdir()  # a folder of the same name as an output stays
    remove_previous_outputs(tmp_path, names=("summary.json", "plots.png", "absent.csv"),
                            patterns=("vtk/*.vtu", "vtk/*.pvd"))
    left = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    assert left == ["notes.txt", "plots.png", "vtk", "vtk/readme.md"]
    remove_previous_outputs(tmp_path / "missing", names=("summary.json",))  # no folder: no-op


def test_an_output_file_path_that_is_a_folder_or_under_a_file_is_refused(tmp_path):
    from soilbin.outdir import check_output_file

    (tmp_path / "a_file").write_text("x")
    with pytest.raises(InputError, match=r"--out .*: is a folder; give a file path for the table"):
        check_output_file(tmp_path, what="--out", purpose="the table")
    with pytest.raises(InputError, match=r"a_file is a file, not a folder"):
        check_output_file(tmp_path / "a_file" / "t.csv", what="--out", purpose="the table")
    assert check_output_file(tmp_path / "new" / "t.csv", what="--out",
                             purpose="the table") == tmp_path / "new" / "t.csv"
    assert not (tmp_path / "new").exists()  # only checked: nothing made
