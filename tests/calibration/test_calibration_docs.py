"""docs/calibration.md says what the code does: its campaign examples load."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "calibration.md"


def _campaign_blocks() -> list[str]:
    """The ```toml blocks of the doc that are campaign files (they have a [[test]])."""
    blocks = re.findall(r"^```toml\n(.*?)^```", DOC.read_text(), flags=re.M | re.S)
    return [b for b in blocks if "[[test]]" in b]


def test_every_campaign_example_loads(tmp_path):
    """The example had one factor under a box_behnken design and a [materials.soil]
    without yield_strength (the table replaces the default soil whole): it was refused."""
    from soilbin.calibration.spec import build_design, load_campaign

    blocks = _campaign_blocks()
    assert blocks, "docs/calibration.md shows no campaign file"
    for number, block in enumerate(blocks):
        path = tmp_path / f"example{number}.toml"
        path.write_text(block, encoding="utf-8")
        campaign = load_campaign(path)   # loading only: no run
        for test in campaign.test:
            assert build_design(campaign, test).run_count > 0


def test_the_materials_are_said_to_replace_the_defaults():
    text = " ".join(DOC.read_text().split())
    assert "They are not merged with the defaults" in text
    assert "replaces soilbin.labtests.config.SOIL_PARTICLE" in DOC.read_text()
