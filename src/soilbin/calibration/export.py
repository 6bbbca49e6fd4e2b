"""Export of the calibrated contact parameters as TOML and JSON.

``calibrated.toml`` holds one table per contact pair with the fields of
:class:`soilbin.materials.ContactPair`, so that ``ContactPair(**table)`` (and the lab-test
and tillage configurations, whose ``soil_soil`` / ``soil_plate`` fields are ContactPairs)
read it directly::

    [soil_soil]
    restitution = 0.402
    rolling_friction = 0.078
    static_friction = 0.621

``calibrated.json`` holds the same values plus their provenance (campaign, fingerprint,
boundary flags, target reachability, model warnings, verification). Both are written
atomically.

Every JSON file of a campaign folder (``calibrated.json``, ``analysis/<test>.json``) goes
through :func:`soilbin.strict_json.json_text`: non-finite numbers (the NaN ranges of an
empty target set) are written as ``null``, so the files are strict JSON that any parser
reads.
"""

from __future__ import annotations

from pathlib import Path

from soilbin.atomic import write_text_atomic
from soilbin.strict_json import json_text

FIELD_ORDER = ("restitution", "rolling_friction", "static_friction")


def calibrated_toml_text(calibrated: dict[str, dict[str, float]], *, campaign: str,
                         notes: list[str], targets: dict[str, dict] | None = None) -> str:
    """The TOML text: a comment header (the notes, then per test its target, whether it
    is reachable and the best predicted value [deg], when ``targets`` is given), then one
    ``[pair]`` table per contact pair. Only the pair tables are data, so that a lab-test
    or tillage configuration still reads the file directly (``calibrated.json`` has the
    targets as data)."""
    lines = [f"# Calibrated contact parameters, soilbin campaign '{campaign}'.",
             "# Tables read as soilbin.materials.ContactPair (soil_soil, soil_plate).",
             "# EDEM: coefficient of restitution, of static friction, of rolling friction."]
    lines += [f"# {n}" for n in notes]
    for test, t in (targets or {}).items():
        lines.append(f"# target {test} ({t['pair']}): {float(t['target_deg']):.6g} deg, "
                     + ("reachable" if t["target_reachable"] else "NOT reachable")
                     + f" in the design region (best predicted "
                     f"{float(t['best_predicted_deg']):.6g} deg)")
    for pair, values in calibrated.items():
        lines.append("")
        lines.append(f"[{pair}]")
        for key in FIELD_ORDER:
            if key in values:
                lines.append(f"{key} = {float(values[key]):.6g}")
    return "\n".join(lines) + "\n"


def write_calibrated(directory: str | Path, *, calibrated: dict[str, dict[str, float]],
                     campaign: str, provenance: dict, notes: list[str],
                     targets: dict[str, dict] | None = None) -> dict[str, Path]:
    """Write ``calibrated.toml`` and ``calibrated.json`` into ``directory``.

    ``targets`` (per test: ``pair``, ``target_deg``, ``target_reachable``,
    ``best_predicted_deg`` [deg], ``note``) goes into ``calibrated.json`` (key
    ``targets``) and into the TOML's comment header.

    Returns
    -------
    dict
        ``toml`` and ``json``: the paths written.
    """
    directory = Path(directory)
    toml_path = write_text_atomic(directory / "calibrated.toml",
                                  calibrated_toml_text(calibrated, campaign=campaign,
                                                       notes=notes, targets=targets))
    record = {"calibrated": calibrated, "campaign": campaign, **provenance}
    if targets is not None:
        record["targets"] = targets
    json_path = write_text_atomic(directory / "calibrated.json",
                                  json_text(record, indent=2, sort_keys=True))
    return {"toml": toml_path, "json": json_path}


def load_calibrated(path: str | Path) -> dict:
    """Read ``calibrated.toml`` back as ``{pair: ContactPair}`` (validated)."""
    from soilbin.config import ConfigModel, field, load_toml
    from soilbin.materials import ContactPair

    class CalibratedFile(ConfigModel):
        soil_soil: ContactPair | None = field(None, description="soil-soil contact")
        soil_plate: ContactPair | None = field(None, description="soil-plate contact")
        # files written on 2026-12-24 between 2d5340b and this fix carried a table
        targets: dict[str, dict] | None = field(
            None, description="per test: target_deg, target_reachable, best_predicted_deg")

    data = load_toml(path, CalibratedFile)
    return {k: v for k, v in (("soil_soil", data.soil_soil), ("soil_plate", data.soil_plate))
            if v is not None}
