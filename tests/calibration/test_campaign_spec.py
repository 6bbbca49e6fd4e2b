"""The campaign file: malformed files refused before any run, with the field named."""

from __future__ import annotations

import warnings

import pytest

from soilbin.calibration.spec import (
    build_design,
    default_campaign,
    fingerprint,
    load_campaign,
    resolved_factor_specs,
)
from soilbin.calibration.starting_ranges import (
    suggest_repose_ranges,
    suggest_slip_ranges,
    zhou_repose_angle_deg,
)
from soilbin.cli import main
from soilbin.errors import InputError


def _refused(write_campaign, tmp_path, capsys, text: str) -> str:
    """Load through the API and the CLI; both refuse and no run folder appears."""
    path = write_campaign(text)
    with pytest.raises(InputError) as info:
        load_campaign(path)
    out = tmp_path / "out"
    assert main(["calibrate", str(path), "--out", str(out), "--no-progress"]) == 2
    assert not out.exists(), "a refused campaign must not start (no campaign folder)"
    err = capsys.readouterr().err
    assert str(path) in err
    return str(info.value)


def test_valid_standin_campaign_loads(write_campaign, campaign_text):
    campaign = load_campaign(write_campaign(campaign_text()))
    assert build_design(campaign, campaign.test[0]).run_count == 17


def test_unknown_key_is_named(write_campaign, tmp_path, capsys, campaign_text):
    text = campaign_text().replace("[test.target]", "verfication_repeats = 3\n[test.target]")
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "unknown key 'test.0.verfication_repeats'" in msg


def test_wrong_unit_of_a_factor_is_named(write_campaign, tmp_path, capsys, campaign_text):
    text = campaign_text().replace('name = "static_friction"',
                                   'name = "static_friction"\nunit = "deg"')
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "test.0.factor.2" in msg and "unit = 'deg'" in msg and "tan(theta)" in msg


def test_wrong_unit_of_a_target_is_named(write_campaign, tmp_path, capsys, campaign_text):
    text = campaign_text().replace("value_deg = 34.98", 'value_deg = 0.61\nunit = "rad"')
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "test.0.target" in msg and "unit = 'rad'" in msg


def test_reversed_factor_range_is_named(write_campaign, tmp_path, capsys, campaign_text):
    text = campaign_text().replace("low = 0.05\nhigh = 0.15", "low = 0.15\nhigh = 0.05")
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "test.0.factor.1" in msg and "rolling_friction: low = 0.15 must be below high" in msg


def test_implausible_target_is_refused(write_campaign, tmp_path, capsys, campaign_text):
    text = campaign_text().replace("value_deg = 34.98", "value_deg = 120.0")
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "test.0" in msg and "120.0 deg is outside any plausible" in msg


def test_repose_target_of_120_deg_for_the_real_test(write_campaign, tmp_path, capsys,
                                                     campaign_text):
    text = campaign_text().replace('test = "analytic_standin"', 'test = "repose"').replace(
        "value_deg = 34.98", "value_deg = 120.0").split("[test.settings]")[0] + \
        "[test.settings]\nsetup = 'lifting_cylinder'\n"
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "plausible repose angle (5.0-75.0 deg)" in msg


def test_lab_test_settings_are_validated(write_campaign, tmp_path, capsys, campaign_text):
    text = campaign_text().replace('test = "analytic_standin"', 'test = "repose"').split(
        "[test.settings]")[0] + "[test.settings]\nsetup = 'bucket'\n"
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "test 'repose' settings" in msg and "setup" in msg


def test_a_gpu_campaign_without_a_gpu_is_refused_before_any_run(write_campaign, tmp_path,
                                                                 capsys, campaign_text):
    from soilbin.dem.solver_cuda import cuda_available
    from soilbin.errors import DeviceError

    if cuda_available():
        pytest.skip("a CUDA GPU is present")
    text = campaign_text().replace('test = "analytic_standin"', 'test = "repose"').split(
        "[test.settings]")[0] + "[test.settings]\nsetup = 'lifting_cylinder'\ndevice = 'cuda'\n"
    path = write_campaign(text)
    with pytest.raises(DeviceError, match="--device cpu"):
        load_campaign(path)
    out = tmp_path / "out"
    assert main(["calibrate", str(path), "--out", str(out), "--no-progress"]) == 2
    assert not out.exists(), "a refused campaign must not start (no campaign folder)"
    assert "no CUDA GPU found" in capsys.readouterr().err


def test_restitution_above_one_is_refused(write_campaign, tmp_path, capsys, campaign_text):
    text = campaign_text().replace("low = 0.35\nhigh = 0.75", "low = 0.35\nhigh = 1.5")
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "restitution: levels 0.35..1.5" in msg


def test_default_campaign_is_the_reference_study():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        campaign = default_campaign(scale="default")
        designs = [build_design(campaign, t) for t in campaign.test]
    assert [t.target.value_deg for t in campaign.test] == [34.98, 26.98]
    assert [d.run_count for d in designs] == [17, 17]
    assert [d.point_types.count("center") for d in designs] == [5, 5]
    tiny = default_campaign(scale="tiny")  # the pipeline test: 3 centre points
    assert [build_design(tiny, t).run_count for t in tiny.test] == [15, 15]
    assert designs[0].actual[:, 0].min() == 0.35 and designs[0].actual[:, 0].max() == 0.75
    # unequal restitution levels 0.35/0.5/0.75 must be warned about (reference-study sec. 5)
    assert any("not equally spaced" in str(w.message) for w in caught)
    assert default_campaign(scale="default").verification_repeats == 10


@pytest.mark.parametrize("scale,count", [("tiny", 300), ("default", 1000), ("full", 3000)])
def test_default_campaign_heaps_scale_their_set_up(scale, count):
    from soilbin.calibration.virtual_tests import lab_test_config_data
    from soilbin.config import validate
    from soilbin.labtests.config import ReposeTestConfig

    settings = default_campaign(scale=scale).test[0].settings
    lab = validate(ReposeTestConfig, lab_test_config_data({"settings": settings,
                                                           "scale": scale}), source="test")
    factor = (count / 3000) ** (1 / 3)  # the lab test's lengths are those of 3000
    assert lab.resolved_particle_count == count
    assert lab.cylinder.inner_diameter_mm == pytest.approx(180.0 * factor, abs=1e-3)
    assert lab.plate_diameter_mm == pytest.approx(500.0 * factor, abs=1e-3)
    # only the tiny pipeline test lowers the flat-layer floor of the heap measurement
    assert lab.resolved_min_heap_diameters == (2.0 if scale == "tiny" else 3.0)


def test_fingerprint_ignores_targets_but_not_levels(write_campaign, campaign_text):
    a = load_campaign(write_campaign(campaign_text(), "a.toml"))
    b = load_campaign(write_campaign(campaign_text().replace("34.98", "33.0"), "b.toml"))
    c = load_campaign(write_campaign(campaign_text().replace("high = 0.7", "high = 0.8"),
                                     "c.toml"))
    assert fingerprint(a) == fingerprint(b)
    assert fingerprint(a) != fingerprint(c)


def test_suggested_ranges_when_no_factors(write_campaign, campaign_text):
    text = campaign_text().split("[[test.factor]]")[0]
    campaign = load_campaign(write_campaign(text))
    specs = {f.name: f for f in resolved_factor_specs(campaign, campaign.test[0])}
    ranges = suggest_repose_ranges(target_deg=34.98, particle_radius=0.006)
    assert (specs["rolling_friction"].low, specs["rolling_friction"].high) == \
        ranges["rolling_friction"]
    # the centre of the suggested region reproduces the target through the correlation
    centre = 0.5 * sum(ranges["rolling_friction"])
    angle = zhou_repose_angle_deg(static_friction=0.5, rolling_friction=centre,
                                  particle_radius=0.006)
    assert abs(angle - 34.98) < 1e-2, angle
    lo, hi = suggest_slip_ranges(target_deg=26.98)["static_friction"]
    assert lo < 0.5089 < hi   # tan(26.98 deg) = 0.5089


def test_box_behnken_of_two_factors_is_refused(write_campaign, tmp_path, capsys,
                                               campaign_text):
    text = campaign_text().replace('[[test.factor]]\nname = "static_friction"\nlow = 0.3\n'
                                   'high = 0.7\n', "")
    assert "static_friction" not in text
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "box_behnken needs 3 or more factors, got 2" in msg


def test_a_design_the_doe_refuses_leaves_no_campaign_folder(write_campaign, tmp_path,
                                                            campaign_text, monkeypatch):
    import soilbin.calibration.campaign as campaign_module

    def refused(campaign, test):
        raise InputError(f"test '{test.key}': no such design")

    campaign = load_campaign(write_campaign(campaign_text()))
    monkeypatch.setattr(campaign_module, "build_design", refused)
    out = tmp_path / "out"
    with pytest.raises(InputError, match="no such design"):
        campaign_module.run_campaign(campaign, out_dir=out, workers=1, progress=False)
    assert not out.exists()


def test_two_tests_on_one_contact_pair_are_refused(write_campaign, tmp_path, capsys,
                                                   campaign_text):
    # calibrated.toml has one table per pair: the second test's parameters were dropped
    second = campaign_text().split("[[test]]")[1].replace('id = "repose"', 'id = "other"')
    msg = _refused(write_campaign, tmp_path, capsys, campaign_text() + "[[test]]" + second)
    assert ("tests 'repose' and 'other' both calibrate the contact pair soil_soil: they "
            "would give two conflicting parameter sets") in msg
    # on separate pairs they load
    text = campaign_text() + "[[test]]" + second.replace(
        'test = "analytic_standin"', 'test = "analytic_standin"\npair = "soil_plate"')
    assert [t.key for t in load_campaign(write_campaign(text, "ok.toml")).test] == \
        ["repose", "other"]


def test_a_response_the_test_does_not_return_is_refused(write_campaign, tmp_path, capsys,
                                                        campaign_text):
    text = campaign_text().replace('test = "analytic_standin"',
                                   'test = "analytic_standin"\nresponse = "angle_image_dg"')
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert msg.endswith("test.0: response = 'angle_image_dg': analytic_standin returns "
                        "angle_deg, angle_exact_deg")
    text = campaign_text().replace('test = "analytic_standin"',
                                   'test = "analytic_standin"\nresponse = "angle_exact_deg"')
    assert load_campaign(write_campaign(text, "ok.toml")).test[0].response == "angle_exact_deg"


def test_a_registered_test_without_responses_is_not_checked(write_campaign, campaign_text,
                                                            monkeypatch):
    # registrations written before VirtualTest.responses existed keep working
    import dataclasses

    from soilbin.calibration import virtual_tests

    plain = dataclasses.replace(virtual_tests.REGISTRY["analytic_standin"], name="plain",
                                responses=None)
    monkeypatch.setitem(virtual_tests.REGISTRY, "plain", plain)
    text = campaign_text().replace('test = "analytic_standin"',
                                   'test = "plain"\nresponse = "anything_deg"')
    assert load_campaign(write_campaign(text)).test[0].response == "anything_deg"
    with pytest.raises(InputError, match="response = 'x' is not one of its responses"):
        virtual_tests.register_virtual_test(dataclasses.replace(plain, response="x",
                                                                responses=("angle_deg",)))


@pytest.mark.parametrize("bad", ["rep/ose", "..", ".", "a b", "../x"])
def test_a_test_id_that_is_no_file_name_is_refused(write_campaign, tmp_path, capsys,
                                                   campaign_text, bad):
    text = campaign_text().replace('id = "repose"', f'id = "{bad}"')
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert f"field 'test.0.id' = {bad!r}: a test id names the campaign's files" in msg
    assert "letters, digits, '_', '.' and '-' only" in msg


def test_ids_with_dots_dashes_and_underscores_load(write_campaign, campaign_text):
    text = campaign_text().replace('id = "repose"', 'id = "Repose_2.v-1"')
    assert load_campaign(write_campaign(text)).test[0].key == "Repose_2.v-1"


def test_a_design_of_one_factor_is_refused(write_campaign, tmp_path, capsys, campaign_text,
                                           standin_factors):
    one = standin_factors.split("[[test.factor]]")[3]
    assert "static_friction" in one
    text = campaign_text().replace(standin_factors, "[[test.factor]]" + one).replace(
        'test = "analytic_standin"',
        'test = "analytic_standin"\ndesign = "latin_hypercube"\nsamples = 10')
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "test.0: factor: latin_hypercube needs at least 2 factors, got 1" in msg


@pytest.mark.parametrize("factors, samples, needed", [(3, 10, 11), (2, 6, 7)])
def test_a_latin_hypercube_too_small_for_the_quadratic_is_refused(
        write_campaign, tmp_path, capsys, campaign_text, standin_factors, factors, samples,
        needed):
    from soilbin.calibration.spec import quadratic_runs_needed

    assert quadratic_runs_needed(factors) == needed   # the analysis' own rule
    kept = "[[test.factor]]".join(standin_factors.split("[[test.factor]]")[:factors + 1])
    text = campaign_text().replace(standin_factors, kept).replace(
        'test = "analytic_standin"',
        f'test = "analytic_standin"\ndesign = "latin_hypercube"\nsamples = {samples}')
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert (f"test.0: samples = {samples}: a latin_hypercube in {factors} factors needs at "
            f"least {needed} runs") in msg
    ok = text.replace(f"samples = {samples}", f"samples = {needed}")
    assert load_campaign(write_campaign(ok, "ok.toml")).test[0].samples == needed
    # without [[test.factor]] the suggested ranges vary three parameters
    bare = text.split("[[test.factor]]")[0].replace(f"samples = {samples}", "samples = 10")
    msg = _refused(write_campaign, tmp_path / "bare", capsys, bare)
    assert "a latin_hypercube in 3 factors needs at least 11 runs" in msg


def test_box_behnken_of_one_factor_names_its_own_minimum(write_campaign, tmp_path, capsys,
                                                         campaign_text, standin_factors):
    """One factor said "box_behnken needs at least 2 factors" though it needs 3."""
    one = standin_factors.split("[[test.factor]]")[3]
    text = campaign_text().replace(standin_factors, "[[test.factor]]" + one)
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert "test.0: factor: box_behnken needs 3 or more factors, got 1" in msg
    assert "at least 2 factors, got" not in msg


REPOSE_CAMPAIGN = """
name = "yield"
scale = "tiny"
{materials}
[[test]]
id = "repose"
test = "repose"
[test.target]
value_deg = 34.98
[test.settings]
{settings}
"""  # + the stand-in campaigns' factors (the standin_factors fixture)
NO_YIELD = 'name = "{name}"\ndensity = 2600.0\npoisson_ratio = 0.36\nshear_modulus = 1.0e7\n'


@pytest.mark.parametrize("materials, settings, table", [
    ("[materials.soil]\n" + NO_YIELD.format(name="soil"), "", "materials.soil"),
    ("[materials.plate]\n" + NO_YIELD.format(name="steel"), "", "materials.plate"),
    ("", "[test.settings.soil]\n" + NO_YIELD.format(name="soil"), "test.settings.soil"),
], ids=["materials.soil", "materials.plate", "test.settings.soil"])
def test_a_material_without_yield_strength_names_the_campaign_table(
        write_campaign, standin_factors, tmp_path, capsys, materials, settings, table):
    """The lab test's message said 'add yield_strength to [soil]', a table a campaign file
    does not have; [materials.*] replaces the default material whole."""
    text = REPOSE_CAMPAIGN.format(materials=materials, settings=settings) + standin_factors
    msg = _refused(write_campaign, tmp_path, capsys, text)
    assert f"{table}.yield_strength" in msg and f"add yield_strength to [{table}]" in msg
    assert "[soil]" not in msg and "not merged with it" in msg
    # the Hertz-Mindlin law needs no yield strength
    text = REPOSE_CAMPAIGN.format(materials=materials, settings=settings.replace(
        "[test.settings.soil]", 'normal_model = "hertz_mindlin"\n[test.settings.soil]')
        or 'normal_model = "hertz_mindlin"') + standin_factors
    assert load_campaign(write_campaign(text, "ok.toml")).test[0].test == "repose"
