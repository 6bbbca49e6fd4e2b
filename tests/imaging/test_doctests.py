"""The docstring examples of the imaging modules run (STYLE rule 7)."""

import doctest
import importlib

import pytest

MODULES = ["soilbin.imaging.measure", "soilbin.imaging.batch", "soilbin.imaging.profile"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0, result
