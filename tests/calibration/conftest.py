"""Shared pieces of the calibration tests: stand-in campaign files.

The virtual test used here is ``analytic_standin``, a TEST DOUBLE (a known smooth surface
with seeded noise, soilbin.calibration.standin), not physics.
"""

from __future__ import annotations

from pathlib import Path

import pytest

FACTORS = """
[[test.factor]]
name = "restitution"
low = 0.35
high = 0.75
[[test.factor]]
name = "rolling_friction"
low = 0.05
high = 0.15
[[test.factor]]
name = "static_friction"
low = 0.3
high = 0.7
"""


def standin_campaign_text(*, sleep_s: float = 0.0, fail_first_attempt: str = "[]",
                          verification_repeats: int = 2, seed: int = 5,
                          noise_sd_deg: float = 0.5, extra: str = "") -> str:
    """A one-test campaign on the stand-in (Box-Behnken, 17 runs)."""
    return f"""
name = "standin-test"
scale = "tiny"
seed = {seed}
verification_repeats = {verification_repeats}
{extra}
[[test]]
id = "repose"
test = "analytic_standin"
[test.target]
value_deg = 34.98
sd_deg = 1.0
[test.settings]
surface = "repose"
noise_sd_deg = {noise_sd_deg}
sleep_s = {sleep_s}
fail_first_attempt = {fail_first_attempt}
{FACTORS}
"""


@pytest.fixture
def write_campaign(tmp_path: Path):
    """Write campaign text to ``tmp_path/campaign.toml`` and return its path."""
    def write(text: str, name: str = "campaign.toml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path
    return write


@pytest.fixture(scope="session")
def standin_factors():
    """:data:`FACTORS`, the three factor tables of the stand-in campaigns (a fixture: test
    modules do not import conftest)."""
    return FACTORS


@pytest.fixture
def campaign_text():
    """:func:`standin_campaign_text` (a fixture: test modules do not import conftest)."""
    return standin_campaign_text
