"""Whether the particles fit, checked as early as it can be known: the slip fill box and
the repose cylinder at the densest packing before the fill, the settled repose bed
before the earlier run's files go, and the full-scale funnel heap against the outlet
(a warning before the run). No simulation runs here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import soilbin.labtests.repose as repose_module
import soilbin.labtests.slip as slip_module
from soilbin.errors import InputError
from soilbin.labtests.config import ReposeTestConfig, SlipTestConfig, load_repose_config
from soilbin.labtests.scene import (
    DENSEST_SOLID_FRACTION,
    LABTEST_OUTPUT_FILES,
    SettleOutcome,
    mean_particle_volume,
    scene_templates,
)

ROOT = Path(__file__).resolve().parents[2]
FUNNEL_EXAMPLE = ROOT / "examples" / "labtests" / "repose_funnel.toml"


def _no_fill(*args, **kwargs):
    raise AssertionError("the fill ran: the input should have been refused before it")


def _earlier_run(out: Path) -> None:
    out.mkdir()
    for name in LABTEST_OUTPUT_FILES:
        (out / name).write_text("from the earlier run")


def _untouched(out: Path) -> bool:
    return all((out / name).read_text() == "from the earlier run"
               for name in LABTEST_OUTPUT_FILES)


def test_a_slip_count_the_fill_box_cannot_hold_is_refused_before_the_fill(monkeypatch):
    """5000 particles in the default slip box went to the fill, which placed ~470 and
    then refused; now refused first, naming the count, the box and the most that fit."""
    monkeypatch.setattr(slip_module, "scene_fill", _no_fill)
    with pytest.raises(InputError) as info:
        slip_module.run_slip_test(SlipTestConfig(particle_count=5000))
    message = str(info.value)
    for words in ("particle_count = 5000", "282 x 182 x 44.5 mm", "layer_height_mm = 45 mm",
                  "holds at most 1507 particles", f"solid fraction {DENSEST_SOLID_FRACTION}",
                  "the random fill places fewer (about 468"):
        assert words in message, (words, message)


def test_a_slip_plate_narrower_than_the_inset_is_refused_by_name(monkeypatch):
    """Two sides below the inset made a box of positive volume from two negative sides."""
    monkeypatch.setattr(slip_module, "scene_fill", _no_fill)
    for key in ("plate_length_mm", "plate_width_mm"):
        with pytest.raises(InputError, match=rf"{key} = 10 mm: .* must exceed twice the "
                           r"largest particle's bounding radius \(18 mm\)"):
            slip_module.check_slip_inputs(SlipTestConfig(**{key: 10.0}))


def test_the_slip_box_bound_never_refuses_a_count_the_fill_places():
    """The bound is the densest packing: the random fill (no count limit) of the default
    box places about a third of it, and that count passes the check."""
    from soilbin.dem.factory import factory_fill

    config = SlipTestConfig()
    box = slip_module.slip_fill_box(config)
    fill = factory_fill(region=box, templates=scene_templates(config),
                        fractions=config.mix.fractions, solid_density=config.soil.density,
                        seed=0, target_count=1_000_000)
    slip_module.check_slip_inputs(config.model_copy(update={"particle_count": fill.count}))
    volume = float(np.prod(np.subtract(box.upper, box.lower)))
    assert fill.count < 0.5 * DENSEST_SOLID_FRACTION * volume / mean_particle_volume(config)
    # the run's box is the checked one (the plate of the scale, the inset, the gap)
    full = SlipTestConfig(scale="full")
    wide = slip_module.slip_fill_box(full)
    assert wide.upper[0] - wide.lower[0] == pytest.approx(2 * 0.3 - 2 * 0.009)
    slip_module.check_slip_inputs(full)


def test_the_particle_volume_follows_the_fill_basis():
    """With mass fractions the factory draws more of the lighter template: the expected
    volume per particle is the harmonic mean, not the arithmetic one (which overstated
    the repose bed's lower bound and refused counts that could fit)."""
    from soilbin.dem.clumps import clump_mass_properties

    mix = {"templates": ["single", "two_sphere"], "fractions": [1.0, 1.0]}
    by_count = ReposeTestConfig(particle_count=5100, mix=mix)
    by_mass = ReposeTestConfig(particle_count=5100, mix={**mix, "fraction_basis": "mass"})
    v = [clump_mass_properties(t).volume for t in scene_templates(by_count)]
    assert mean_particle_volume(by_count) == pytest.approx(0.5 * (v[0] + v[1]))
    assert mean_particle_volume(by_mass) == pytest.approx(2.0 / (1.0 / v[0] + 1.0 / v[1]))
    # 5100 lie between the two bounds of the 180 x 300 mm cylinder (5034 and 5230)
    with pytest.raises(InputError, match="packed as densely"):
        repose_module.check_repose_inputs(by_count)
    assert repose_module.check_repose_inputs(by_mass) == []


def _real_small_fill(config):
    from soilbin.dem.factory import FillRegionCylinder

    region = FillRegionCylinder(base_centre=(0.0, 0.0, 0.001), radius=0.08, height=0.1)
    from soilbin.labtests.scene import scene_fill

    return scene_fill(config, region=region, count=config.resolved_particle_count), 0.1


class _Solver:
    dt = 1e-5


def test_a_bed_settled_too_tall_keeps_the_earlier_results(tmp_path, monkeypatch):
    """The bed's settled height is known only once it has settled (the packing decides;
    the densest-packing bound refuses before the fill only what cannot fit at all). That
    refusal came after the earlier run's files had been removed: now they stay, and the
    message says how many would fit at the packing the bed settled to."""
    config = ReposeTestConfig(particle_count=60, mix={"templates": ["single"],
                                                      "fractions": [1.0]})
    monkeypatch.setattr(repose_module, "_fill_column",
                        lambda config, **kw: _real_small_fill(config))
    monkeypatch.setattr(repose_module, "scene_solver", lambda model, **kw: _Solver())
    _, height, _ = repose_module._cylinder_size(config)

    def too_tall(solver, state, **kwargs):  # a bed that settled 1.5 cylinders high
        state.position[:, 2] *= 1.5 * height / float(np.max(state.position[:, 2]))
        return SettleOutcome(True, 0.5, 0.5, "")

    monkeypatch.setattr(repose_module, "run_until_settled", too_tall)
    out = tmp_path / "out"
    _earlier_run(out)
    with pytest.raises(InputError) as info:
        repose_module.run_repose_test(config, out_dir=out)
    assert _untouched(out)
    message = str(info.value)
    for words in ("particle_count = 60: the settled bed stands", "above the cylinder's height "
                  "300 mm", "at the solid fraction it settled to", "particles fit"):
        assert words in message, (words, message)


def test_a_funnel_heap_that_may_reach_the_outlet_is_warned_about_before_the_run():
    """12000 particles under the outlet as written (150 mm above the plate) build a heap
    of 170-223 mm at 25-35 deg; the presets do not warn: default (3000: measured 110.1 mm
    at 30.93 deg, estimated 126 mm), tiny (300 under a 69.6 mm outlet) and full (12000
    under a 238 mm outlet, scaled since 2026-12-25)."""
    example = load_repose_config(FUNNEL_EXAMPLE)
    for scale in ("tiny", "default", "full"):
        assert repose_module.check_repose_inputs(
            example.model_copy(update={"scale": scale})) == []
    assert repose_module.check_repose_inputs(ReposeTestConfig(setup="funnel")) == []
    full = example.model_copy(update={"scale": "full", "particle_count": 12000})
    (warning,) = repose_module.check_repose_inputs(full)
    for words in ("funnel.outlet_height_mm = 150 mm", "12000 particles may reach the funnel "
                  "outlet", "170-223 mm high at 25-35 deg", "above 223 mm"):
        assert words in warning, (words, warning)
    # the estimate errs high against the measured default funnel heap
    default = example.model_copy(update={"scale": "default"})
    assert repose_module.funnel_heap_height(default, angle_deg=30.93) > 0.1101
    # a raised outlet passes
    raised = full.model_copy(update={"funnel": full.funnel.model_copy(
        update={"outlet_height_mm": 230.0})})
    assert repose_module.check_repose_inputs(raised) == []


def test_the_funnel_warning_reaches_the_cli_before_the_run_and_the_result(
        tmp_path, capsys, monkeypatch, settled_grid_heap):
    from soilbin.cli import main

    seen = {}

    def runner(config, **kwargs):
        seen["stderr"] = capsys.readouterr().err
        raise InputError("stop here")

    monkeypatch.setattr(repose_module, "run_repose_test", runner)
    many = tmp_path / "many.toml"
    many.write_text(FUNNEL_EXAMPLE.read_text(encoding="utf-8").replace(
        "seed = 1\n", "seed = 1\nparticle_count = 12000\n", 1), encoding="utf-8")
    assert main(["labtest", "repose", str(many)]) == 2
    assert "soilbin labtest repose: warning: funnel.outlet_height_mm = 150 mm" in seen["stderr"]
    monkeypatch.undo()
    # the runner's result carries it (a campaign reads the record, not stderr)
    heap = settled_grid_heap
    monkeypatch.setattr(repose_module, "_funnel", lambda config, **kw: heap)
    result = repose_module.run_repose_test(load_repose_config(FUNNEL_EXAMPLE).model_copy(
        update={"particle_count": 12000}))
    assert "may reach the funnel outlet" in result.message


@pytest.mark.parametrize("diameter_mm", [180.0, 350.0, 600.0, 2000.0])
def test_the_repose_fill_keeps_clear_of_the_cylinder_facets_at_any_size(monkeypatch,
                                                                        diameter_mm):
    """The 48 flat facets lie R (1 - cos(pi/48)) inside the circle through the vertices
    (0.64 mm at 600 mm): a fill FILL_GAP = 0.5 mm inside that circle started cut by them
    once the diameter passed ~467 mm (refused as a sphere-mesh overlap). The fill region
    stays FACET_GAP inside the facets, and FILL_GAP inside the circle below 350 mm, as
    before (the default, tiny and full scenes fill as they did)."""
    regions = []
    monkeypatch.setattr(repose_module, "scene_fill",
                        lambda config, *, region, count: regions.append(region) or "fill")
    radius = 0.5e-3 * diameter_mm
    repose_module._fill_column(ReposeTestConfig(scale="tiny"), count=300, radius=radius,
                               base_z=0.0)
    facets = radius * np.cos(np.pi / repose_module.WALL_FACETS)
    assert regions[0].radius <= facets - repose_module.FACET_GAP + 1e-15
    if diameter_mm <= 350.0:
        assert regions[0].radius == pytest.approx(radius - repose_module.FILL_GAP, abs=1e-15)


def test_a_fill_and_lift_past_max_time_are_refused_after_the_fill(tmp_path, monkeypatch):
    """Fill and lift share one clock ending at settle.max_time: a lift that passed the
    pre-fill check (the lift alone) but clears the bed only after max_time could never
    settle, and the run ended 'not settled ... never cleared the bed' (exit 1) with the
    earlier run's files gone. Now refused once the fill has settled, files kept."""
    config = ReposeTestConfig(particle_count=60, mix={"templates": ["single"],
                                                      "fractions": [1.0]},
                              settle={"max_time": 3.0})
    repose_module.check_repose_inputs(config)  # the lift alone fits within 3 s
    monkeypatch.setattr(repose_module, "_fill_column",
                        lambda config, **kw: _real_small_fill(config))
    monkeypatch.setattr(repose_module, "scene_solver", lambda model, **kw: _Solver())

    def late_fill(solver, state, **kwargs):  # a bed that settled late, 2.99 s of 3 s
        assert kwargs.get("ready") is None, "the lift ran: it should have been refused"
        state.position[:, 2] *= 0.05 / float(np.max(state.position[:, 2]))
        return SettleOutcome(True, 2.99, 2.99, "")

    monkeypatch.setattr(repose_module, "run_until_settled", late_fill)
    out = tmp_path / "out"
    _earlier_run(out)
    with pytest.raises(InputError) as info:
        repose_module.run_repose_test(config, out_dir=out)
    assert _untouched(out)
    message = str(info.value)
    for words in ("cylinder.lift_speed_mm_per_s = 50 mm/s", "the fill settled at 2.99 s",
                  "settle.hold_time = 0.5 s", "settle.max_time = 3 s", "raise settle.max_time"):
        assert words in message, (words, message)

    # the heap must also hold still for settle.hold_time once the bed is clear: a fill
    # whose lift clears it 0.25 s before max_time (less than the 0.5 s hold) is refused too
    import re

    lift = float(re.search(r"the lift takes ([0-9.]+) s more", message).group(1))
    settle_at = 3.0 - lift - 0.25

    def fill_leaving_less_than_the_hold(solver, state, **kwargs):
        assert kwargs.get("ready") is None, "the lift ran: it should have been refused"
        state.position[:, 2] *= 0.05 / float(np.max(state.position[:, 2]))
        return SettleOutcome(True, settle_at, settle_at, "")

    monkeypatch.setattr(repose_module, "run_until_settled", fill_leaving_less_than_the_hold)
    with pytest.raises(InputError, match=r"settle.hold_time = 0.5 s at rest"):
        repose_module.run_repose_test(config, out_dir=out)
