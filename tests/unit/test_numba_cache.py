"""The Numba cache folder follows every kernel source (soilbin.numba_setup)."""

import os
import shutil
from pathlib import Path

import soilbin
from soilbin.numba_setup import kernel_source_digest


def test_cache_folder_is_named_by_the_kernel_sources():
    assert Path(os.environ["NUMBA_CACHE_DIR"]).name == "soilbin-" + kernel_source_digest()


def test_digest_changes_with_a_called_function_not_only_the_kernel_file(tmp_path):
    package = Path(soilbin.__file__).parent
    copy = tmp_path / "soilbin"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = kernel_source_digest(copy)
    assert before == kernel_source_digest(package)
    law = copy / "dem" / "contact" / "rolling.py"  # inlined into dem/kernels_cpu.py
    law.write_text(law.read_text() + "\n# edited\n")
    edited = kernel_source_digest(copy)
    assert edited != before
    other = copy / "cli.py"  # no kernels: no recompile
    other.write_text(other.read_text() + "\n# edited\n")
    assert kernel_source_digest(copy) == edited


def test_old_cache_folders_are_pruned_but_the_newest_and_others_kept(tmp_path):
    from soilbin.numba_setup import KEPT_CACHES, STALE_CACHE_DAYS, prune_stale_caches

    now = 1.9e9
    day = 86400.0
    ages = [1, 40, 50, 60, 70, 5]  # days since last used
    folders = []
    for k, age in enumerate(ages):
        folder = tmp_path / f"soilbin-{k:016x}"
        folder.mkdir()
        (folder / "kernel.nbi").write_bytes(b"x")
        os.utime(folder, (now - age * day, now - age * day))
        folders.append(folder)
    # anything else is left alone, however old: another tool's folder, a bare digest
    others = [tmp_path / "not-a-digest", tmp_path / f"{7:016x}"]
    for other in others:
        other.mkdir()
        os.utime(other, (now - 400 * day, now - 400 * day))
    removed = prune_stale_caches(tmp_path, now=now)
    # kept: the KEPT_CACHES newest (1, 5, 40 days) whatever their age; removed: the
    # others older than STALE_CACHE_DAYS (50, 60, 70 days)
    assert KEPT_CACHES == 3 and STALE_CACHE_DAYS == 30
    assert sorted(removed) == sorted(folders[2:5])
    assert [f.exists() for f in folders] == [True, True, False, False, False, True]
    assert all(other.exists() for other in others)
    assert prune_stale_caches(tmp_path / "missing", now=now) == []


def test_using_a_cache_folder_marks_it_used(tmp_path):
    from soilbin.numba_setup import _use_cache_folder

    before = os.environ["NUMBA_CACHE_DIR"]
    folder = tmp_path / "soilbin-0123456789abcdef"
    folder.mkdir()
    os.utime(folder, (1e9, 1e9))
    try:
        _use_cache_folder(tmp_path, folder.name)
        assert os.environ["NUMBA_CACHE_DIR"] == str(folder)
        assert folder.stat().st_mtime > 1.5e9
    finally:
        os.environ["NUMBA_CACHE_DIR"] = before
