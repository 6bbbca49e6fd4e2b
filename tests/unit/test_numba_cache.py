"""The Numba cache folder follows every kernel source (soilbin.numba_setup)."""

import os
import shutil
from pathlib import Path

import soilbin
from soilbin.numba_setup import kernel_source_digest


def test_cache_folder_is_named_by_the_kernel_sources():
    assert Path(os.environ["NUMBA_CACHE_DIR"]).name == kernel_source_digest()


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
