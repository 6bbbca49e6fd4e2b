"""The registry of virtual tests that a campaign can run.

A virtual test is a name bound to a *runner*: a picklable top-level function
``runner(config: dict, out_dir: pathlib.Path) -> dict``. ``config`` holds plain data
(JSON types only, so that it crosses process and Dask boundaries):

``test``
    The registered name.
``pair``
    The contact pair whose parameters are varied (``"soil_soil"`` or ``"soil_plate"``).
``parameters``
    ``{"restitution": e, "rolling_friction": mu_r, "static_friction": mu_s}`` of that pair.
``seed``, ``attempt``
    Random seed of this run [-] and the attempt number (0 first, then its retries).
``last_attempt`` (optional)
    The last attempt number of the round that ``--retry-failed`` gave a failed run
    (:func:`~soilbin.calibration.executor.requeue_failed`); absent, it is the campaign's
    ``retries``.
``scale``, ``particle_count``
    Size preset and optional explicit particle count.
``materials``, ``mix``
    Campaign-wide soil and plate materials and particle mix (``model_dump`` form) or None.
``settings``
    The test's own table of the campaign file (already validated).

The runner writes its artifacts (heap picture, profile, VTK) into ``out_dir`` and returns
a JSON-ready dict that holds the response (``angle_deg`` for the registered tests). It
raises :class:`~soilbin.errors.SimulationError` for a run that cannot finish.

Registered here: ``repose`` and ``slip`` (the DEM lab tests of :mod:`soilbin.labtests`,
imported only when a run starts), and ``analytic_standin`` (:mod:`soilbin.calibration.standin`,
a test double for the machinery, never physics).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from soilbin.errors import InputError

PAIRS = ("soil_soil", "soil_plate")
"""Contact pairs that a virtual test can vary."""

PARAMETERS = ("restitution", "rolling_friction", "static_friction")
"""Contact parameters that a campaign can calibrate (fields of ``ContactPair``)."""


@dataclass(frozen=True)
class VirtualTest:
    """A registered virtual test.

    Attributes
    ----------
    name : str
        Name used in the campaign file.
    runner : str
        ``"module:function"`` of the runner (resolved in the worker process).
    pair : str
        Default contact pair it varies.
    response : str
        Default key of the result dict that is the response [deg].
    target_range_deg : tuple of float
        Plausible range of a physical target of this test [deg]; a target outside is
        refused as a typo or a wrong unit.
    settings_model : str or None
        ``"module:Class"`` of a ConfigModel that validates the test's ``settings`` table
        (merged with the campaign's scale, particle count and seed), or None.
    kind : str
        ``"physics"`` or ``"test double"``.
    description : str
        One line for listings and the report.
    responses : tuple of str or None
        The keys of the result dict that a campaign may name as ``response`` (angles
        [deg]); a campaign naming another key is refused before any run. None (the
        default, for tests registered before this field existed): not checked, a wrong
        key fails each run.
    """

    name: str
    runner: str
    pair: str
    response: str
    target_range_deg: tuple[float, float]
    settings_model: str | None
    kind: str
    description: str
    responses: tuple[str, ...] | None = None


REGISTRY: dict[str, VirtualTest] = {}
"""Registered virtual tests by name."""


def register_virtual_test(test: VirtualTest) -> None:
    """Add (or replace) a virtual test in :data:`REGISTRY`.

    Registering in the campaign's process is enough: each run carries its registration to
    the workers (local processes and Dask), which register it there. The runner must be a
    module-level function, named ``"module:function"``, in a module that the workers can
    import (an installed package, or a folder on their ``sys.path``), since each worker
    resolves it itself.
    """
    from soilbin.calibration.spec import TEST_ID_RULE, is_test_id

    if test.pair not in PAIRS:
        raise InputError(f"virtual test '{test.name}': pair '{test.pair}' is not one of "
                         f"{', '.join(PAIRS)}")
    if not is_test_id(test.name):
        raise InputError(f"virtual test name = {test.name!r}: it is the default test id, "
                         f"and {TEST_ID_RULE}")
    if test.responses is not None and test.response not in test.responses:
        raise InputError(f"virtual test '{test.name}': response = {test.response!r} is not "
                         f"one of its responses ({', '.join(test.responses)})")
    REGISTRY[test.name] = test


def get_virtual_test(name: str) -> VirtualTest:
    """The registered test called ``name``; InputError listing the known names otherwise."""
    test = REGISTRY.get(name)
    if test is None:
        raise InputError(f"virtual test '{name}' is not registered; known: "
                         f"{', '.join(sorted(REGISTRY))}")
    return test


def resolve_object(path: str):
    """Import ``"module:name"`` and return the object."""
    module, _, name = path.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"cannot import {path!r} ({exc})") from None


def resolve_runner(name: str) -> Callable[[dict, Path], dict]:
    """The runner function of the registered test ``name``."""
    return resolve_object(get_virtual_test(name).runner)


def lab_test_config_data(config: dict) -> dict:
    """The fields of a ``ReposeTestConfig`` / ``SlipTestConfig`` for one run.

    The test's ``settings`` table, then the campaign-wide materials and mix, the scale, the
    particle count, the seed and the varied contact pair on top.
    """
    data = dict(config.get("settings") or {})
    materials = config.get("materials") or {}
    if materials.get("soil") is not None:
        data["soil"] = materials["soil"]
    if materials.get("plate") is not None:
        data["plate_material"] = materials["plate"]
    if config.get("mix") is not None:
        data["mix"] = config["mix"]
    data["scale"] = config.get("scale", "default")
    if config.get("particle_count") is not None:
        data["particle_count"] = config["particle_count"]
    data["seed"] = int(config.get("seed", 0))
    if "parameters" in config:
        base = dict(data.get(config["pair"], {}))
        base.update(config["parameters"])
        if "restitution" not in base or "static_friction" not in base:
            from soilbin.labtests.config import TABLE6_SOIL_65MN, TABLE6_SOIL_SOIL
            preset = TABLE6_SOIL_SOIL if config["pair"] == "soil_soil" else TABLE6_SOIL_65MN
            base = {**preset.model_dump(), **base}
        data[config["pair"]] = base
    return data


def _missing_runner(module: str, function: str) -> InputError:
    return InputError(f"the runner {module}.{function} is not available in this soilbin "
                      "installation (the DEM lab-test scene runners are not installed yet); "
                      "use test = 'analytic_standin' to exercise the campaign machinery")


def run_repose(config: dict, out_dir: Path) -> dict:
    """Runner of ``repose``: :func:`soilbin.labtests.repose.run_repose_test` as a dict.

    Returns ``ReposeResult.as_json()`` (``angle_deg``, ``angle_image_deg``, ...).
    """
    from soilbin.labtests.config import ReposeTestConfig
    try:
        from soilbin.labtests.repose import run_repose_test
    except ImportError:
        raise _missing_runner("soilbin.labtests.repose", "run_repose_test") from None
    from soilbin.config import validate
    lab = validate(ReposeTestConfig, lab_test_config_data(config), source="repose")
    return run_repose_test(lab, out_dir=out_dir, progress=False).as_json()


def run_slip(config: dict, out_dir: Path) -> dict:
    """Runner of ``slip``: :func:`soilbin.labtests.slip.run_slip_test` as a dict.

    Returns ``SlipResult.as_json()`` (``angle_deg``, ``fraction_curve``, ...).
    """
    from soilbin.labtests.config import SlipTestConfig
    try:
        from soilbin.labtests.slip import run_slip_test
    except ImportError:
        raise _missing_runner("soilbin.labtests.slip", "run_slip_test") from None
    from soilbin.config import validate
    lab = validate(SlipTestConfig, lab_test_config_data(config), source="slip")
    return run_slip_test(lab, out_dir=out_dir, progress=False).as_json()


register_virtual_test(VirtualTest(
    name="repose", runner="soilbin.calibration.virtual_tests:run_repose", pair="soil_soil",
    response="angle_deg", target_range_deg=(5.0, 75.0),
    settings_model="soilbin.labtests.config:ReposeTestConfig", kind="physics",
    description="angle of repose (DEM funnel or lifting cylinder), soilbin.labtests",
    responses=("angle_deg", "angle_image_deg", "angle_image_left_deg",
               "angle_image_right_deg")))
register_virtual_test(VirtualTest(
    name="slip", runner="soilbin.calibration.virtual_tests:run_slip", pair="soil_plate",
    response="angle_deg", target_range_deg=(1.0, 75.0),
    settings_model="soilbin.labtests.config:SlipTestConfig", kind="physics",
    description="sliding angle on a tilting 65Mn plate (DEM), soilbin.labtests",
    responses=("angle_deg",)))
register_virtual_test(VirtualTest(
    name="analytic_standin", runner="soilbin.calibration.standin:run_standin",
    pair="soil_soil", response="angle_deg", target_range_deg=(1.0, 85.0),
    settings_model="soilbin.calibration.standin:StandinSettings", kind="test double",
    description="TEST DOUBLE: a known smooth surface of the factors with seeded noise "
    "(not physics)", responses=("angle_deg", "angle_exact_deg")))
