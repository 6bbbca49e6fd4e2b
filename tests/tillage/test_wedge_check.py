"""DEM flat-blade cut against the McKyes wedge theory at the bed's measured peak
friction angle (direct shear test of the same bed); see the wedge_check docstring."""

from __future__ import annotations

import math

import pytest

from soilbin.tillage.wedge_check import (
    FRICTION_ANGLE_UNCERTAINTY_DEG,
    reduced_scale,
    wedge_check_result,
)


@pytest.fixture(scope="module")
def cut():
    # reduced scale in CI (SOILBIN_TEST_SCALE=reduced): 3 mm spheres, d = 45 mm, 30 mm slab;
    # cached: the registered verify check and this test share one run
    return wedge_check_result()


@pytest.mark.slow
def test_flat_blade_draft_within_the_band_of_the_wedge_theory(cut):
    s = cut.shear
    report = (f"measured {cut.mean_draft:.1f} N/m; theory {cut.expected_draft:.1f} N/m at the "
              f"shear-box peak angle {math.degrees(cut.friction_angle):.2f} deg "
              f"(sigma {s.normal_stress:.0f} Pa; limits {cut.draft_at_phi_limits[0]:.1f} .. "
              f"{cut.draft_at_phi_limits[1]:.1f} at -+{FRICTION_ANGLE_UNCERTAINTY_DEG} deg), "
              f"{cut.draft_at_residual_angle:.1f} N/m at the residual angle "
              f"{math.degrees(s.friction_angle_residual):.2f} deg; ratio "
              f"{cut.mean_draft / cut.expected_draft:.3f}, band {cut.tolerance:.3f}; "
              f"back-calculated phi {math.degrees(cut.back_calculated_friction_angle):.1f} deg; "
              f"bed {cut.bulk_density:.0f} kg/m^3, box {s.bulk_density:.0f} kg/m^3; "
              f"{cut.wall_s:.0f} s")
    print(report)
    # the blade feels nothing before it reaches the soil (face starts r/2 behind the wall)
    assert abs(cut.draft[0]) < 1e-9, report
    # the bed is what was asked for: depth within 15 % of 15 radii (placed from a packing
    # guess before settling) or 20 radii, and a poured packing fraction of 0.5-0.65
    target = 15 * 0.003 if reduced_scale() else 20 * 0.0025
    assert cut.depth == pytest.approx(target, rel=0.15), report
    assert 0.5 < cut.bulk_density / 2600.0 < 0.65, report
    # the shear box was prepared like the bed: bulk densities within 5 %
    assert s.bulk_density == pytest.approx(cut.bulk_density, rel=0.05), report
    # the band: 25 % for the theory + the measured spread of phi (module doc), recomputed
    # here from the theory at phi -+ 2.5 deg; docs/validation.md records 0.357 (reduced)
    # and 0.358 (default), 0.3596 at phi = 34.66 deg (2026-12-25): it must not grow
    s_phi = max(abs(v / cut.expected_draft - 1.0) for v in cut.draft_at_phi_limits)
    assert cut.tolerance == pytest.approx(0.25 + s_phi, rel=1e-12), report
    assert cut.tolerance <= 0.37, report
    assert abs(cut.mean_draft / cut.expected_draft - 1.0) <= min(cut.tolerance, 0.36), report
    assert cut.passed, report


@pytest.mark.slow
def test_the_band_rejects_the_theory_at_the_frictionless_angle(cut):
    """Negative control, on the same run: the theory at the angle of frictionless spheres
    (residual T/N at most 0.2 in tests/labtests/test_shear_box.py, 11.3 deg) must fail the
    band, or the band would accept a bed without friction."""
    from soilbin.sph.wedge_theory import wedge_force
    from soilbin.units import GRAVITY

    def theory(phi, surcharge):
        return wedge_force(unit_weight=cut.bulk_density * GRAVITY, depth=cut.depth,
                           rake_angle=math.pi / 2, friction_angle=phi,
                           soil_metal_friction_angle=cut.blade_friction_angle,
                           surcharge=surcharge).draft

    # the draft is linear in the surcharge q: the heap's mean q from the check's theory
    assert theory(cut.friction_angle, 0.0) == pytest.approx(cut.bare_wedge_draft, rel=1e-12)
    n_q = theory(cut.friction_angle, 1.0) - theory(cut.friction_angle, 0.0)
    q = (cut.expected_draft - cut.bare_wedge_draft) / n_q  # 352 Pa on 2026-12-25
    # twice that heap, to be generous: 90.5 N/m against 157.2 measured, error 0.74
    frictionless = theory(math.atan(0.2), 2.0 * q)
    error = cut.mean_draft / frictionless - 1.0
    assert abs(error) > cut.tolerance, (
        f"theory {frictionless:.1f} N/m at 11.3 deg, measured {cut.mean_draft:.1f} N/m: error "
        f"{error:.3f} inside the band {cut.tolerance:.3f}")


def test_check_is_registered():
    from soilbin.verification import CHECK_MODULES, all_checks

    assert "soilbin.tillage.wedge_check" in CHECK_MODULES
    assert "mckyes-wedge-draft-dem" in [getattr(c, "check_name", "") for c in all_checks()]
