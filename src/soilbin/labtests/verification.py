"""Verification checks of the virtual lab tests (``soilbin verify``).

``labtest-slip-single-sphere-tan-mu``: spheres whose rotation is fixed (sliding blocks)
lie scattered on a plate of friction ``mu`` (Hertz-Mindlin, no rolling resistance); the
plate tilts at ``omega``. A block sticks while ``tan(theta) < mu`` and slides from
``theta_c = atan(mu)`` on. Why fixed rotation: a free sphere on a slope rolls at any
angle above ``atan(mu_r)`` (type A rolling resistance) and never tests the sliding
friction.

The closed-form answer includes two known, small effects of the measurement:

- *Creep up the slope before the onset.* A sphere that cannot rotate cannot follow the
  plate's rotation, so while it sticks its centre moves up the plate by ``r theta``
  (the plate turns under its fixed contact point). At the onset it stands ``r theta_c``
  above its reference place.
- *Slide distance to the threshold.* After the onset the acceleration along the plate is
  ``a = g sin(theta - theta_c) / cos(theta_c) ~ g omega t / cos(theta_c)``, so the block
  has slid ``s = g omega t^3 / (6 cos theta_c)`` after ``t``; it counts as slid when
  ``s = threshold + r theta_c``, i.e. at ``t* = (6 cos(theta_c) s / (g omega))^(1/3)``.

The check reports ``tan(theta_measured - omega t*)`` against ``mu``. It is valid for
``mu < tan(SLIP_THRESHOLD_RADII) ~ 0.546`` only (:func:`slip_max_mu`): the slid rule
counts any displacement along the plate, so from there on the creep ``r atan(mu)`` alone
reaches the threshold ``SLIP_THRESHOLD_RADII r`` before the onset, and
:func:`slip_single_sphere_config` refuses such a ``mu``.
"""

from __future__ import annotations

import math

from soilbin.errors import InputError
from soilbin.verification import CheckResult, compare, named

SLIP_MU = 0.4
SLIP_TILT_DEG_PER_S = 5.0
SLIP_THRESHOLD_RADII = 0.5
SPHERE_RADIUS = 0.006


def slip_max_mu() -> float:
    """Largest plate friction the single-sphere check can measure, ``tan(0.5)`` [-]: the
    creep ``r theta`` before the onset stays below the slid threshold
    (``SLIP_THRESHOLD_RADII r``) only while ``theta_c = atan(mu) < SLIP_THRESHOLD_RADII``."""
    return math.tan(SLIP_THRESHOLD_RADII)


def slip_single_sphere_config(*, mu: float = SLIP_MU, particle_count: int = 12):
    """The slip configuration of the single-sphere check (Hertz-Mindlin, spheres of 6 mm,
    no rolling resistance: every pair's rolling_friction is 0).

    Raises
    ------
    InputError
        ``mu`` not below :func:`slip_max_mu`: the creep while sticking would count as slid
        before the onset (module docstring).
    """
    from soilbin.labtests.config import SlipTestConfig

    bound = slip_max_mu()
    if not mu < bound:  # also refuses NaN; the config refuses mu <= 0 itself
        raise InputError(
            f"mu = {mu!r}: the single-sphere slip check is valid for mu < tan("
            f"{SLIP_THRESHOLD_RADII:g}) = {bound:.4f} only: a sphere of fixed rotation creeps "
            f"up the plate by r atan(mu) while it sticks, {math.atan(mu):.3g} r here, which "
            f"reaches the slid threshold of {SLIP_THRESHOLD_RADII:g} r before the onset")

    config = SlipTestConfig.model_validate({
        "particle_count": particle_count, "normal_model": "hertz_mindlin",
        "rolling_model": "none", "mix": {"templates": ["single"], "fractions": [1.0]},
        "plate_length_mm": 200.0, "plate_width_mm": 150.0, "layer_height_mm": 14.0,
        "tilt_speed_deg_per_s": SLIP_TILT_DEG_PER_S, "max_angle_deg": 35.0,
        "slide_threshold_radii": SLIP_THRESHOLD_RADII,
        "soil_plate": {"restitution": 0.5, "static_friction": mu, "rolling_friction": 0.0},
        "settle": {"hold_time": 0.2, "check_interval": 0.05, "max_time": 3.0}})
    # the soil-soil default's rolling_friction would be ignored (rolling_model "none")
    # and warned about; 0 says so without changing the run
    return config.model_copy(update={
        "soil_soil": config.soil_soil.model_copy(update={"rolling_friction": 0.0})})


def slip_expected_delay(*, mu: float, tilt_speed: float, threshold: float,
                        radius: float) -> float:
    """Tilt time from the onset until a block has slid the threshold, ``t*`` [s]."""
    theta_c = math.atan(mu)
    distance = threshold + radius * theta_c
    return (6.0 * math.cos(theta_c) * distance / (9.81 * tilt_speed)) ** (1.0 / 3.0)


def repose_sweep_config(config, *, particle_count: int, static_friction: float | None = None,
                        rolling_friction: float | None = None):
    """``config`` with ``particle_count`` particles and the soil-soil friction changed.

    The lengths of ``config`` are read as those of the ``default`` scale (3000 particles);
    the cylinder (diameter, height, lift height) and the plate scale by the cube root of
    ``particle_count / 3000``, as the ``scale`` presets do
    (:func:`soilbin.labtests.scene.setup_length_factor`), so any count gives a heap of the
    same shape. Used by the friction sweeps of ``docs/validation.md`` and their
    test.
    """
    from soilbin.labtests.config import SCALE_PARTICLE_COUNTS

    factor = (particle_count / SCALE_PARTICLE_COUNTS["default"]) ** (1.0 / 3.0)
    c = config.cylinder
    cylinder = c.model_copy(update={
        "inner_diameter_mm": c.inner_diameter_mm * factor, "height_mm": c.height_mm * factor,
        "lift_height_mm": c.lift_height_mm * factor})
    contact = {}
    if static_friction is not None:
        contact["static_friction"] = static_friction
    if rolling_friction is not None:
        contact["rolling_friction"] = rolling_friction
    return config.model_copy(update={
        "particle_count": particle_count, "cylinder": cylinder,
        "plate_diameter_mm": config.plate_diameter_mm * factor,
        "soil_soil": config.soil_soil.model_copy(update=contact)})


@named("labtest-slip-single-sphere-tan-mu")
def _labtest_slip_single_sphere_tan_mu() -> CheckResult:
    from soilbin.labtests.slip import run_slip_test

    config = slip_single_sphere_config()
    result = run_slip_test(config, fixed_rotation=True)
    delay = slip_expected_delay(mu=SLIP_MU, tilt_speed=config.tilt_speed,
                                threshold=SLIP_THRESHOLD_RADII * SPHERE_RADIUS,
                                radius=SPHERE_RADIUS)
    onset = result.angle - config.tilt_speed * delay
    # 2 %: the record has one frame per 0.25 deg (0.5 % of tan at 22 deg), the small-angle
    # acceleration and the plate's 1-2 um elastic tangential spring add < 0.5 %; the
    # remaining margin covers spheres that touch a neighbour in the scattered layer
    return compare("labtest-slip-single-sphere-tan-mu", math.tan(onset), SLIP_MU, 0.02,
                   source="sliding block on a tilting plate: tan(theta_c) = mu, minus the "
                   "closed-form creep and slide delay (module docstring)")


CHECKS = (_labtest_slip_single_sphere_tan_mu,)
