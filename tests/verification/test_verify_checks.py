"""Every ``soilbin verify`` check passes: the check a user runs is the check CI runs."""

import pytest

from soilbin.verification import all_checks, run_checks


@pytest.mark.parametrize("check", all_checks(), ids=lambda c: c.__name__)
def test_check_passes(check):
    (result,) = run_checks([check])
    assert result.passed, result.describe()


def test_verify_cli_json_lists_every_check(capsys):
    import json

    from soilbin.cli import main

    status = main(["verify", "--json", "--only", "hscm_restitution_e0.4"])
    out = json.loads(capsys.readouterr().out)
    assert status == 0
    assert [r["name"] for r in out] == ["hscm-restitution-e0.4"]
    assert set(out[0]) >= {"name", "measured", "expected", "tolerance", "passed"}


def test_verify_only_matching_nothing_is_an_error_naming_the_prefixes(capsys):
    from soilbin.cli import main

    # a typo must not run zero checks and pass
    assert main(["verify", "--only", "NOPE"]) == 2
    err = capsys.readouterr().err
    assert "--only 'NOPE': no check name starts with it" in err
    for prefix in ("hscm", "chung", "mesh", "clump", "image", "doe", "sph", "mckyes"):
        assert prefix in err, prefix
    assert "Traceback" not in err


def test_verify_only_matches_the_reported_names():
    from soilbin.verification.cli import select_checks

    checks = all_checks()
    # the name in the table ('-'), the function name ('_'), a leading underscore dropped
    assert [c.__name__ for c in select_checks(checks, "chung-ooi-1-peak")] == \
        ["chung_ooi_1_peak_force"]
    assert [c.__name__ for c in select_checks(checks, "hscm-pair")] == ["_hscm_pair_restitution"]
    assert len(select_checks(checks, "sph-")) == 7
