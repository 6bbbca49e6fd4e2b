"""A lab test's particle seed is bounded to 32 bits: numba's generator keeps only the low
32 bits (2**32 generated what seed 0 did), and a seed above int64 failed deep in numba."""

from __future__ import annotations

import pytest

from soilbin.errors import InputError
from soilbin.labtests.config import ReposeTestConfig, SlipTestConfig


@pytest.mark.parametrize("cls", [ReposeTestConfig, SlipTestConfig])
@pytest.mark.parametrize("seed", [2**32, 99999999999999999999])
def test_a_seed_above_32_bits_is_refused_naming_the_bound(cls, seed):
    with pytest.raises(InputError, match=rf"field 'seed' = {seed}: .*less than or equal to "
                       "4294967295"):
        cls(seed=seed)


@pytest.mark.parametrize("cls", [ReposeTestConfig, SlipTestConfig])
def test_the_largest_32_bit_seed_is_accepted(cls):
    assert cls(seed=2**32 - 1).seed == 2**32 - 1
