"""The lab tests' texts (--help, the examples, docs/labtests.md) say what the code does:
measured run times, the configuration keys, the JSON keys."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "labtests.md"


def _help(capsys, labtest: str) -> str:
    from soilbin.cli import main

    with pytest.raises(SystemExit):
        main(["labtest", labtest, "--help"])
    return " ".join(capsys.readouterr().out.split())


def test_run_times_are_the_measured_ones(capsys):
    """The texts claimed "a few minutes on 2 cores" for the default repose run (measured:
    ~31 min wall, ~10 min CPU) and "about a minute" for a tiny slip (45-233 s)."""
    from soilbin.labtests.config import SCALE_PARTICLE_COUNTS, ReposeTestConfig

    repose, slip = _help(capsys, "repose"), _help(capsys, "slip")
    for text in (repose, slip):
        assert "about a minute" not in text and "minutes on 2 cores" not in text
        assert "the count only when the file sets no particle_count" in text
    assert "~31 min wall, ~10 min CPU" in repose
    assert "45 s wall" in slip and "233 s wall" in slip
    example = (ROOT / "examples" / "labtests" / "repose_cylinder.toml").read_text()
    assert "a few minutes" not in example and "~31 min wall" in example
    described = ReposeTestConfig.model_fields["scale"].description
    assert "minutes on 2 cores" not in described and "~31 min" in described
    source = (ROOT / "src" / "soilbin" / "labtests" / "config.py").read_text()
    assert "a few minutes on 2 cores" not in source
    assert SCALE_PARTICLE_COUNTS["default"] == 3000  # the count the figures were measured at
    assert "--scale` sets the count only when" in " ".join(DOC.read_text().split())


def _doc() -> str:
    return " ".join(DOC.read_text().split())


def test_the_damper_is_documented_as_off_by_default():
    """The size results were said to be measured "with the 5 % HSCM damper"; the
    default is none (HSCM_RINGING_DAMPING = 0)."""
    from soilbin.labtests.config import HSCM_RINGING_DAMPING, ReposeTestConfig

    doc = _doc()
    assert "with the 5 % HSCM damper" not in doc
    config = ReposeTestConfig()
    assert config.soil_soil.normal_damping_ratio == config.soil_plate.normal_damping_ratio \
        == HSCM_RINGING_DAMPING == 0.0
    assert (f"`normal_damping_ratio`** (in `[soil_soil]` and `[soil_plate]`; unit -, range "
            f"0-1, default {HSCM_RINGING_DAMPING:.1f}") in doc


def _written_keys(path: Path) -> set[tuple[str, str]]:
    """(table, key) of every ``key = value`` line of a TOML file, commented or not."""
    import re

    keys, table = set(), ""
    for line in path.read_text().splitlines():
        header = re.match(r"^\s*\[([a-z_]+)\]", line)
        if header:
            table = header.group(1)
            continue
        entry = re.match(r"^\s*#?\s*([a-z_]+)\s*=", line)
        if entry:
            keys.add((table, entry.group(1)))
    return keys


def _model_keys(model, table: str = "") -> set[tuple[str, str]]:
    from pydantic import BaseModel

    keys = set()
    for name, info in model.model_fields.items():
        if isinstance(info.default, BaseModel):
            keys |= _model_keys(type(info.default), name)
        else:
            keys.add((table, name))
    return keys


def test_the_cylinder_example_writes_out_every_field():
    """docs/labtests.md says repose_cylinder.toml has "all fields written out"; it lacked
    device, min_heap_diameters, kinetic_energy, moving_fraction, the damping ratios, the
    youngs_modulus alternative and [funnel] (commented where a value would change it)."""
    from soilbin.labtests.config import ReposeTestConfig, load_repose_config

    path = ROOT / "examples" / "labtests" / "repose_cylinder.toml"
    missing = _model_keys(ReposeTestConfig) - _written_keys(path)
    assert not missing, sorted(missing)
    assert "liggghts_cdt" in path.read_text()
    assert load_repose_config(path) == ReposeTestConfig()
    assert "`examples/labtests/repose_cylinder.toml` (all fields written out" in _doc()
