"""Every docstring example in soilbin runs (STYLE rule 7: examples are doctests).

The modules are found, not listed: every soilbin module whose source contains ``>>>``.
A hand list let new modules' examples go unrun (and one go stale).
"""

import doctest
import importlib
import pkgutil
from pathlib import Path

import pytest

import soilbin


def _raise(name):
    raise ImportError(f"soilbin package {name} does not import")


def _modules_with_examples():
    found = {}
    for info in pkgutil.walk_packages(soilbin.__path__, "soilbin.", onerror=_raise):
        origin = info.module_finder.find_spec(info.name).origin
        if origin.endswith(".py") and ">>>" in Path(origin).read_text(encoding="utf-8"):
            found[info.name] = Path(origin).resolve()
    return found


MODULES = _modules_with_examples()


def test_every_source_file_with_examples_is_found():
    # cross-check the package walk against the files on disk, so none is skipped unseen
    root = Path(soilbin.__file__).resolve().parent
    on_disk = {p.resolve() for p in root.rglob("*.py") if ">>>" in p.read_text(encoding="utf-8")}
    assert on_disk == set(MODULES.values())
    assert len(MODULES) >= 20  # as of 2026-12: calibration, dem, doe, imaging, labtests, ...


@pytest.mark.parametrize("name", sorted(MODULES))
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name} has '>>>' but no doctest was found"
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest(s) failed in {name}"
