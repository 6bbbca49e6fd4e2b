"""The campaign file: what to run, at which factor levels, against which targets.

A campaign is TOML validated by :class:`CampaignSpec` (STYLE rule 4: unknown keys,
reversed ranges, wrong units and implausible targets are refused before any run, with the
field named). Layout::

    name = "reference-study"
    scale = "tiny"                 # tiny | default | full (lab-test size preset)
    seed = 1                       # base seed; every run's seed derives from it
    verification_repeats = 10

    [[test]]
    id = "repose"                  # unique; letters, digits, _ . - (default: the test name)
    test = "repose"                # registered virtual test (repose, slip, analytic_standin)
    design = "box_behnken"
    center_points = 5
    repeats = 1
    [test.target]
    value_deg = 34.98              # or photos = ["photos/heap_01.jpg", ...]
    sd_deg = 1.1
    [[test.factor]]
    name = "restitution"
    low = 0.35
    centre = 0.5
    high = 0.75
    coding = "piecewise"
    [test.settings]                # the lab test's own configuration (validated)
    setup = "lifting_cylinder"

Without ``[[test.factor]]`` tables the design region is suggested by
:mod:`soilbin.calibration.starting_ranges` (Zhou et al. 2002 for the angle of repose,
the Coulomb slope for the slip test) and the suggestion is written into the campaign
folder's ``campaign.toml`` (:func:`soilbin.calibration.campaign.campaign_toml_text`).

Each test calibrates its own contact pair: two tests on one pair are refused (they would
give two parameter sets for the one table of ``calibrated.toml``).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path
from typing import Literal

from pydantic import field_validator, model_validator

from soilbin.config import ConfigModel, field, load_toml, validate
from soilbin.errors import InputError
from soilbin.labtests.config import TINY_HEAP_FLOOR_DIAMETERS, ParticleMix
from soilbin.materials import Material, missing_yield_strength

ParameterName = Literal["restitution", "rolling_friction", "static_friction"]
PairName = Literal["soil_soil", "soil_plate"]
DesignName = Literal["box_behnken", "central_composite", "full_factorial", "latin_hypercube"]
Scale = Literal["tiny", "default", "full"]

PARAMETER_LIMITS = {"restitution": (0.0, 1.0), "rolling_friction": (0.0, 1.0),
                    "static_friction": (0.0, 10.0)}
"""Physically allowed (exclusive low, inclusive high) range of each parameter [-]."""

TEST_ID_PATTERN = re.compile(r"[A-Za-z0-9_.-]+")
"""A test id names the campaign's files and folders (``analysis/<id>.json``,
``report/figures/<id>/``) and is a segment of the ``/``-separated run keys."""


def quadratic_runs_needed(factor_count: int) -> int:
    """Finished runs a full quadratic model in ``factor_count`` factors needs [-]: its
    (k + 1)(k + 2)/2 terms plus one residual degree of freedom for the ANOVA."""
    k = int(factor_count)
    return (k + 1) * (k + 2) // 2 + 1


TEST_ID_RULE = ("a test id names the campaign's files and folders: letters, digits, '_', "
                "'.' and '-' only (no '/' or spaces), and not '.' or '..'")


def is_test_id(value: str) -> bool:
    """Whether ``value`` may be a test id (:data:`TEST_ID_PATTERN`, not ``.``/``..``)."""
    return bool(TEST_ID_PATTERN.fullmatch(value)) and value not in (".", "..")


class TargetSpec(ConfigModel):
    """The physical target of a virtual test: a measured angle, or the photos to measure."""

    value_deg: float | None = field(None, unit="deg",
                                    description="measured angle (mean of the lab tests)")
    sd_deg: float | None = field(None, unit="deg", ge=0.0,
                                 description="standard deviation of the lab measurements")
    count: int | None = field(None, unit="-", ge=1,
                              description="number of lab measurements behind value_deg")
    photos: tuple[str, ...] | None = field(
        None, min_length=1,
        description="photos of the lab heaps, measured by soilbin's imaging pipeline "
        "(paths relative to the campaign file)")
    unit: str = field("deg", description="unit of value_deg and sd_deg: always deg")

    @model_validator(mode="after")
    def _check(self) -> TargetSpec:
        if self.unit != "deg":
            raise ValueError(f"unit = {self.unit!r}: targets are angles in degrees "
                             "(value_deg, sd_deg); convert the value and write unit = 'deg'")
        if (self.value_deg is None) == (self.photos is None):
            raise ValueError("give exactly one of value_deg [deg] or photos")
        return self


class FactorSpec(ConfigModel):
    """One contact parameter varied by the design, with its levels."""

    name: ParameterName = field(..., description="contact parameter of the test's pair")
    low: float = field(..., unit="-", description="level at coded -1")
    high: float = field(..., unit="-", description="level at coded +1")
    centre: float | None = field(None, unit="-", description="level at coded 0")
    coding: Literal["linear", "piecewise"] = field(
        "linear", description="linear (Design-Expert) or piecewise through the centre")
    unit: str = field("-", description="unit of the levels: coefficients are '-'")

    @model_validator(mode="after")
    def _check(self) -> FactorSpec:
        if self.unit != "-":
            raise ValueError(f"unit = {self.unit!r}: {self.name} is a dimensionless "
                             "coefficient (unit '-'); a friction angle theta is given as "
                             "tan(theta)")
        if not self.low < self.high:
            raise ValueError(f"{self.name}: low = {self.low} must be below high = "
                             f"{self.high} (range reversed or empty)")
        lo, hi = PARAMETER_LIMITS[self.name]
        if self.low <= lo or self.high > hi:
            if not (self.name != "restitution" and self.low == lo):
                raise ValueError(f"{self.name}: levels {self.low}..{self.high} [-] leave "
                                 f"the allowed range ({lo}, {hi}]")
        if self.centre is not None and not self.low < self.centre < self.high:
            raise ValueError(f"{self.name}: centre = {self.centre} must lie between low = "
                             f"{self.low} and high = {self.high}")
        return self


class VirtualTestSpec(ConfigModel):
    """One virtual test of the campaign: its design, target and settings."""

    id: str | None = field(None, description="unique name in the campaign (default: test); "
                           "letters, digits, '_', '.', '-', not '.' or '..'")
    test: str = field(..., description="registered virtual test: repose, slip, "
                      "analytic_standin")
    pair: PairName | None = field(None, description="contact pair varied (default: the "
                                  "test's own)")
    response: str | None = field(None, description="key of the result that is the "
                                 "response (default angle_deg); one of the keys the test "
                                 "declares (VirtualTest.responses)")
    design: DesignName = field("box_behnken", description="design family")
    center_points: int = field(5, unit="-", ge=0, le=50, description="centre points")
    samples: int | None = field(None, unit="-", ge=4, le=10000,
                                description="latin_hypercube: number of runs, at least "
                                "(k + 1)(k + 2)/2 + 1 for k factors (11 for 3)")
    repeats: int = field(1, unit="-", ge=1, le=50,
                         description="runs per design point (new seed each)")
    particle_count: int | None = field(None, unit="-", gt=0, le=10_000_000,
                                       description="particles (default: from scale)")
    target: TargetSpec = field(..., description="the physical target")
    factor: tuple[FactorSpec, ...] | None = field(
        None, description="the factors (default: suggested by starting_ranges)")
    settings: dict = field({}, description="the test's own configuration table")

    @property
    def key(self) -> str:
        """The test's id in the campaign."""
        return self.id or self.test

    @field_validator("id")
    @classmethod
    def _check_id(cls, value: str | None) -> str | None:
        if value is not None and not is_test_id(value):
            raise ValueError(TEST_ID_RULE)
        return value

    @model_validator(mode="after")
    def _check(self) -> VirtualTestSpec:
        from soilbin.calibration.virtual_tests import get_virtual_test
        try:
            vt = get_virtual_test(self.test)
        except InputError as exc:
            raise ValueError(str(exc)) from None
        if self.id is None and not is_test_id(self.test):
            raise ValueError(f"test = {self.test!r} is the default id: set id = ... ("
                             f"{TEST_ID_RULE})")
        if (self.response is not None and vt.responses is not None
                and self.response not in vt.responses):
            raise ValueError(f"response = {self.response!r}: {self.test} returns "
                             f"{', '.join(vt.responses)}")
        if self.target.value_deg is not None:
            lo, hi = vt.target_range_deg
            if not lo <= self.target.value_deg <= hi:
                raise ValueError(f"target.value_deg = {self.target.value_deg} deg is outside "
                                 f"any plausible {self.test} angle ({lo}-{hi} deg)")
        # without [[test.factor]] the suggested ranges vary all three parameters
        count = len(PARAMETER_LIMITS) if self.factor is None else len(self.factor)
        if self.factor is not None:
            names = [f.name for f in self.factor]
            if len(set(names)) != len(names):
                raise ValueError(f"factor names {names}: each parameter at most once")
            if len(names) < 3 and self.design == "box_behnken":
                hint = "for 2, use central_composite" if len(names) == 2 else \
                    "every design needs at least 2"
                raise ValueError(f"factor: box_behnken needs 3 or more factors, got "
                                 f"{len(names)} ({hint})")
            if len(names) < 2:
                # the analysis plots and samples factor pairs: one factor fails after the runs
                raise ValueError(f"factor: {self.design} needs at least 2 factors, got "
                                 f"{len(names)}")
        if self.design == "latin_hypercube":
            needed = quadratic_runs_needed(count)
            if self.samples is None:
                raise ValueError("design = 'latin_hypercube' needs samples")
            if self.samples < needed:
                raise ValueError(f"samples = {self.samples}: a latin_hypercube in {count} "
                                 f"factors needs at least {needed} runs, the quadratic "
                                 f"model's {needed - 1} terms plus 1 for the ANOVA")
        return self


class MaterialsSpec(ConfigModel):
    """Campaign-wide materials (default: those of soilbin.labtests.config)."""

    soil: Material | None = field(None, description="soil particle material")
    plate: Material | None = field(None, description="plate (tool) material")


class CampaignSpec(ConfigModel):
    """A calibration campaign."""

    name: str = field("campaign", description="campaign name")
    scale: Scale = field("default", description="lab-test size preset")
    seed: int = field(0, unit="-", ge=0, description="base random seed")
    deterministic: bool = field(
        True, description="seeds depend only on the base seed and the run's identity, so an "
        "interrupted and resumed campaign equals an uninterrupted one")
    timeout_s: float = field(3600.0, unit="s", gt=0.0, description="wall-clock limit per run")
    retries: int = field(1, unit="-", ge=0, le=3,
                         description="retries of a failed run, each with a new seed")
    verification_repeats: int = field(10, unit="-", ge=0, le=200,
                                      description="verification runs per test")
    particle_radius_mm: float = field(
        6.0, unit="mm", gt=0.0, le=1000.0,
        description="particle radius for the suggested ranges (reference templates: 6 mm)")
    materials: MaterialsSpec | None = field(None, description="soil and plate materials")
    mix: ParticleMix | None = field(None, description="particle templates and shares")
    test: tuple[VirtualTestSpec, ...] = field(..., min_length=1, description="the virtual tests")

    @model_validator(mode="after")
    def _check(self) -> CampaignSpec:
        keys = [t.key for t in self.test]
        if len(set(keys)) != len(keys):
            raise ValueError(f"test ids {keys}: each must be unique (set id = ...)")
        from soilbin.calibration.virtual_tests import get_virtual_test
        by_pair: dict[str, str] = {}
        for t in self.test:
            pair = t.pair or get_virtual_test(t.test).pair
            if pair in by_pair:
                # calibrated.toml has one table per pair: a second set would be dropped
                raise ValueError(f"tests '{by_pair[pair]}' and '{t.key}' both calibrate the "
                                 f"contact pair {pair}: they would give two conflicting "
                                 "parameter sets for it; set pair = ... of one of them to "
                                 "another pair, or run them as two campaigns")
            by_pair[pair] = t.key
        for t in self.test:
            _check_settings(self, t)
        return self


def _check_settings(campaign: CampaignSpec, test: VirtualTestSpec) -> None:
    """Validate a test's ``settings`` with its registered model (before any run)."""
    from soilbin.calibration.virtual_tests import (
        get_virtual_test,
        lab_test_config_data,
        resolve_object,
    )
    vt = get_virtual_test(test.test)
    if vt.settings_model is None:
        return
    model = resolve_object(vt.settings_model)
    if vt.kind == "physics":
        data = lab_test_config_data(run_config_base(campaign, test))
        _check_yield_strengths(campaign, test, model, data)
    else:
        data = dict(test.settings)
    settings = validate(model, data, source=f"test '{test.key}' settings")
    if getattr(settings, "device", "cpu") == "cuda":
        from soilbin.dem.solver_cuda import require_cuda

        require_cuda()  # before any run: without a GPU every run would fail


def _check_yield_strengths(campaign: CampaignSpec, test: VirtualTestSpec, model,
                           data: dict) -> None:
    """Refuse an HSCM test whose soil or plate material lacks ``yield_strength``.

    The lab-test model refuses it too, but names its own tables ([soil]); here the
    material comes from [materials.*] or [test.settings.*], and the message names that.
    """
    fields = getattr(model, "model_fields", {})
    if "normal_model" not in fields:
        return
    normal_model = data.get("normal_model", fields["normal_model"].default)
    if normal_model != "hscm":
        return
    for key, campaign_key in (("soil", "soil"), ("plate_material", "plate")):
        material = data.get(key)
        if not isinstance(material, dict) or material.get("yield_strength") is not None:
            continue  # the default material (it has one), or left to the model's checks
        from_campaign = (campaign.materials is not None
                         and getattr(campaign.materials, campaign_key) is not None)
        table = f"materials.{campaign_key}" if from_campaign else f"test.settings.{key}"
        raise ValueError(f"test '{test.key}': " + missing_yield_strength(
            table, material.get("name"),
            alternative='set normal_model = "hertz_mindlin" in [test.settings]'))


def run_config_base(campaign: CampaignSpec, test: VirtualTestSpec) -> dict:
    """The plain-data part of a run's config shared by every run of ``test``."""
    from soilbin.calibration.virtual_tests import get_virtual_test
    vt = get_virtual_test(test.test)
    return {
        "test": test.test, "test_id": test.key, "pair": test.pair or vt.pair,
        "scale": campaign.scale, "particle_count": test.particle_count,
        "materials": campaign.materials.model_dump() if campaign.materials else None,
        "mix": campaign.mix.model_dump() if campaign.mix else None,
        "settings": dict(test.settings),
    }


def response_key(test: VirtualTestSpec) -> str:
    """The key of a run's result that holds the response."""
    from soilbin.calibration.virtual_tests import get_virtual_test
    return test.response or get_virtual_test(test.test).response


def resolved_factor_specs(campaign: CampaignSpec, test: VirtualTestSpec) -> tuple[FactorSpec, ...]:
    """The test's factors, or the suggested starting ranges when none are given.

    The suggestion needs a target value; with photos, the photos are measured first.
    """
    if test.factor is not None:
        return test.factor
    from soilbin.calibration import starting_ranges
    target = test.target.value_deg
    if target is None:
        raise InputError(f"test '{test.key}': give [[test.factor]] levels, or a target "
                         "value_deg to suggest them from (photos are measured later)")
    surface = test.settings.get("surface", "repose") if test.test == "analytic_standin" else ""
    if test.test == "slip" or surface == "slip":
        ranges = starting_ranges.suggest_slip_ranges(target_deg=target)
    else:
        ranges = starting_ranges.suggest_repose_ranges(
            target_deg=target, particle_radius=campaign.particle_radius_mm * 1e-3)
    return tuple(FactorSpec(name=n, low=lo, high=hi) for n, (lo, hi) in ranges.items())


def doe_factors(campaign: CampaignSpec, test: VirtualTestSpec):
    """The test's factors as :class:`soilbin.doe.Factor` (warnings: unequal spacing)."""
    from soilbin.doe import Factor
    return tuple(Factor(name=f.name, unit="-", low=f.low, high=f.high, centre=f.centre,
                        coding=f.coding) for f in resolved_factor_specs(campaign, test))


def build_design(campaign: CampaignSpec, test: VirtualTestSpec):
    """The :class:`soilbin.doe.Design` of a test (standard order)."""
    import soilbin.doe as doe
    factors = doe_factors(campaign, test)
    if test.design == "box_behnken":
        if len(factors) < 3:
            raise InputError(f"test '{test.key}': box_behnken needs 3 or more factors")
        return doe.box_behnken(factors, center_points=test.center_points)
    if test.design == "central_composite":
        return doe.central_composite(factors, face="faced", center_points=test.center_points)
    if test.design == "full_factorial":
        return doe.full_factorial(factors, levels=3, center_points=test.center_points)
    return doe.latin_hypercube(factors, samples=int(test.samples), seed=campaign.seed)


def fingerprint_data(campaign: CampaignSpec) -> dict:
    """Everything that decides what a design run computes (targets excluded)."""
    return {
        "scale": campaign.scale, "seed": campaign.seed,
        "deterministic": campaign.deterministic,
        "materials": campaign.materials.model_dump() if campaign.materials else None,
        "mix": campaign.mix.model_dump() if campaign.mix else None,
        "tests": {t.key: {
            "test": t.test, "pair": run_config_base(campaign, t)["pair"],
            "response": response_key(t), "design": t.design,
            "center_points": t.center_points, "samples": t.samples, "repeats": t.repeats,
            "particle_count": t.particle_count, "settings": t.settings,
            "factors": [f.model_dump() for f in resolved_factor_specs(campaign, t)],
        } for t in campaign.test},
    }


def fingerprint(campaign: CampaignSpec) -> str:
    """SHA-256 of :func:`fingerprint_data` (canonical JSON)."""
    text = json.dumps(fingerprint_data(campaign), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def resolve_target(test: VirtualTestSpec, *, base_dir: Path) -> dict:
    """The target's value, SD and count [deg]; photos are measured here.

    Returns
    -------
    dict
        ``value_deg``, ``sd_deg`` (None if unknown), ``count``, ``source``, ``photos``
        (per photo: ``path``, ``angle_deg``, ``status``).
    """
    t = test.target
    if t.photos is None:
        return {"value_deg": t.value_deg, "sd_deg": t.sd_deg, "count": t.count,
                "source": "value", "photos": []}
    from soilbin.imaging import measure_repose_photo
    rows, angles = [], []
    for name in t.photos:
        path = Path(name) if Path(name).is_absolute() else base_dir / name
        if not path.exists():
            raise InputError(f"test '{test.key}': target.photos: {path}: no such file")
        res = measure_repose_photo(path)
        angle = math.degrees(res.angle) if res.status == "ok" else None
        rows.append({"path": str(path), "angle_deg": angle, "status": res.status})
        if angle is not None:
            angles.append(angle)
    if not angles:
        raise InputError(f"test '{test.key}': none of the {len(rows)} target photos could be "
                         "measured (all excluded by the imaging pipeline)")
    mean = sum(angles) / len(angles)
    sd = (math.sqrt(sum((a - mean) ** 2 for a in angles) / (len(angles) - 1))
          if len(angles) > 1 else None)
    return {"value_deg": mean, "sd_deg": sd, "count": len(angles), "source": "photos",
            "photos": rows}


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign file.

    Raises
    ------
    InputError
        Missing file, bad TOML, an unknown key, a wrong unit, a reversed range, an
        implausible target or invalid lab-test settings (field named).
    """
    return load_toml(path, CampaignSpec)


REFERENCE_REPOSE_LEVELS = (("restitution", 0.35, 0.5, 0.75), ("rolling_friction", 0.05, 0.1,
                           0.15), ("static_friction", 0.3, 0.5, 0.7))
REFERENCE_SLIP_LEVELS = (("restitution", 0.28, 0.44, 0.6), ("rolling_friction", 0.04, 0.12,
                         0.2), ("static_friction", 0.4, 0.5, 0.6))
DEFAULT_VERIFICATION_REPEATS = {"tiny": 3, "default": 10, "full": 10}
DEFAULT_REPOSE_PARTICLES = {"tiny": 300, "default": 1000, "full": 3000}
"""Heap size of the built-in campaign's angle-of-repose runs per scale [-]. 1000 particles
is the smallest heap whose friction sweeps rose monotonically (``docs/validation.md``); the
surface of a heap of 300 falls only ~2.6 particle diameters, below the measurement's floor
of 3 (600 passed once, by 2.7 mm), so the tiny scale, a pipeline test and not a calibration,
lowers the floor to :data:`TINY_HEAP_FLOOR_DIAMETERS`. The set-up scales with the count
(:func:`soilbin.labtests.verification.repose_sweep_config`)."""

TINY_CENTER_POINTS = 3
"""Centre points of the tiny scale's designs [-]: the study's 5 made the tiny campaign
3 min 09 s on 2 cores (2026-12-17), above its 3 min; 3 still leave 2 degrees of freedom of
pure error for the lack-of-fit test."""



def default_repose_settings(scale: Scale) -> dict:
    """The built-in campaign's lifting-cylinder settings at ``scale``: the lab test's
    defaults with the cylinder and plate scaled to :data:`DEFAULT_REPOSE_PARTICLES`."""
    from soilbin.labtests.config import ReposeTestConfig
    from soilbin.labtests.verification import repose_sweep_config

    count = DEFAULT_REPOSE_PARTICLES[scale]
    config = repose_sweep_config(ReposeTestConfig(setup="lifting_cylinder"),
                                 particle_count=count)
    c = config.cylinder
    settings = {"setup": "lifting_cylinder", "particle_count": count,
                "plate_diameter_mm": round(config.plate_diameter_mm, 3),
                "cylinder": {"inner_diameter_mm": round(c.inner_diameter_mm, 3),
                             "height_mm": round(c.height_mm, 3),
                             "lift_height_mm": round(c.lift_height_mm, 3)}}
    if scale == "tiny":
        settings["min_heap_diameters"] = TINY_HEAP_FLOOR_DIAMETERS
    return settings


def default_campaign(*, scale: Scale = "default", test: str | None = None) -> CampaignSpec:
    """The built-in campaign: the reference study (both designs and targets) at ``scale``.

    Two Box-Behnken designs of 17 runs (5 centre points; the tiny pipeline test: 15 runs,
    :data:`TINY_CENTER_POINTS`) with the levels of the study's Table 2 (restitution of the
    angle-of-repose design piecewise-coded, as its levels are unequally spaced), targets
    34.98 deg (angle of repose) and 26.98 deg (sliding angle), lifting-cylinder heaps of
    :data:`DEFAULT_REPOSE_PARTICLES`, the slip test at the lab
    test's own ``scale``. ``test`` replaces both virtual tests (e.g. ``analytic_standin``
    for the machinery tests; its surfaces then follow the two tests).
    """
    def factors(levels, piecewise_first):
        return [{"name": n, "low": lo, "centre": c, "high": hi,
                 "coding": "piecewise" if (piecewise_first and n == "restitution")
                 else "linear"} for n, lo, c, hi in levels]

    repose = {"id": "repose", "test": test or "repose",
              "target": {"value_deg": 34.98, "count": 20},
              "factor": factors(REFERENCE_REPOSE_LEVELS, True)}
    slip = {"id": "slip", "test": test or "slip", "pair": "soil_plate",
            "target": {"value_deg": 26.98, "count": 20},
            "factor": factors(REFERENCE_SLIP_LEVELS, False)}
    if scale == "tiny":
        repose["center_points"] = slip["center_points"] = TINY_CENTER_POINTS
    if test == "analytic_standin":
        repose["settings"] = {"surface": "repose"}
        slip["settings"] = {"surface": "slip"}
    else:
        repose["settings"] = default_repose_settings(scale)
    data = {"name": f"reference-study-{scale}", "scale": scale, "seed": 2024,
            "verification_repeats": DEFAULT_VERIFICATION_REPEATS[scale],
            "test": [repose, slip]}
    return validate(CampaignSpec, data, source="built-in default campaign")
