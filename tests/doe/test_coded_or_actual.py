"""Coded or actual: factor columns that could be either are not guessed.

A factor ranging 0..1 run at its levels 0 and 1 gives a column of 0s and 1s, which is
also a column of coded levels (0 = centre, +1 = high). Read as coded, the effect of that
factor comes out twice as large and the actual-unit equation wrong, silently.
"""

import json

import numpy as np
import pandas as pd
import pytest

from soilbin.cli import main
from soilbin.doe.factors import Factor
from soilbin.doe.results import results_table
from soilbin.errors import InputError

UNIT_FACTORS = """
[[factor]]
name = "A"
low = 0
high = 1

[[factor]]
name = "B"
low = 0
high = 1
"""

# Y = 5 + 2*A + 0.5*B in actual units (A, B in 0..1), with a little noise.
SLOPE_A, SLOPE_B = 2.0, 0.5


@pytest.fixture()
def unit_study(tmp_path):
    """A 2^2 factorial from ``soilbin doe design`` in actual units 0/1, with its results."""
    factors = tmp_path / "f.toml"
    factors.write_text(UNIT_FACTORS)
    design = tmp_path / "design.csv"
    assert main(["doe", "design", "--type", "full-factorial", "--factors", str(factors),
                 "--standard-order", "--out", str(design)]) == 0
    frame = pd.read_csv(design)
    assert sorted(set(frame["A"])) == [0, 1]  # the ambiguity: 0/1 look like coded levels
    frame["Y"] = (5 + SLOPE_A * frame["A"] + SLOPE_B * frame["B"]
                  + np.array([0.01, -0.02, 0.03, 0.0]))
    results = tmp_path / "results.csv"
    frame.to_csv(results, index=False)
    return str(results), str(factors)


def test_analyze_refuses_values_that_read_as_coded_and_as_actual(unit_study, capsys):
    results, factors = unit_study
    capsys.readouterr()
    assert main(["doe", "analyze", results, "--response", "Y", "--factors", factors,
                 "--model", "linear"]) == 2
    err = capsys.readouterr().err
    assert "can be read either way" in err and "--coded" in err and "--actual" in err
    assert "A 0..1" in err and "Traceback" not in err


def test_analyze_actual_reads_the_factors_units(unit_study, capsys):
    results, factors = unit_study
    capsys.readouterr()
    assert main(["doe", "analyze", results, "--response", "Y", "--factors", factors,
                 "--model", "linear", "--actual", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["coded_input"] is False
    actual = {c["term"]: c["estimate"] for c in data["coefficients_actual"]}
    coded = {c["term"]: c["estimate"] for c in data["coefficients_coded"]}
    assert actual["A"] == pytest.approx(SLOPE_A, abs=0.05)
    assert coded["A"] == pytest.approx(SLOPE_A / 2, abs=0.03)  # half range 0.5
    # --coded still reads them as coded levels (then A's effect is over 0..1 coded).
    assert main(["doe", "analyze", results, "--response", "Y", "--factors", factors,
                 "--model", "linear", "--coded", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["coded_input"] is True
    assert {c["term"]: c["estimate"] for c in data["coefficients_coded"]}["A"] == \
        pytest.approx(SLOPE_A, abs=0.05)


def test_optimize_actual_gives_settings_in_actual_units(unit_study, capsys):
    results, factors = unit_study
    assert main(["doe", "optimize", results, "--response", "Y", "--factors", factors,
                 "--model", "linear", "--target", "6"]) == 2
    assert "--actual" in capsys.readouterr().err
    assert main(["doe", "optimize", results, "--response", "Y", "--factors", factors,
                 "--model", "linear", "--actual", "--target", "6", "--target-set", "0",
                 "--json"]) == 0
    best = json.loads(capsys.readouterr().out)["solutions"][0]
    a, b = best["actual"]["A"], best["actual"]["B"]
    assert 5 + SLOPE_A * a + SLOPE_B * b == pytest.approx(6, abs=0.05)


def test_actual_and_coded_exclude_each_other_and_actual_needs_a_factors_file(unit_study,
                                                                             capsys):
    results, factors = unit_study
    with pytest.raises(SystemExit):
        main(["doe", "analyze", results, "--response", "Y", "--factors", factors,
              "--coded", "--actual"])
    assert "not allowed with argument" in capsys.readouterr().err
    assert main(["doe", "analyze", results, "--response", "Y", "--factors", "A,B",
                 "--actual"]) == 2
    assert "--actual needs a factors file" in capsys.readouterr().err


def test_results_table_coded_only_when_unambiguous():
    frame = pd.DataFrame({"A": [-1, 1, -1, 1, 0], "B": [-1, -1, 1, 1, 0],
                          "Y": [1.0, 2.0, 3.0, 4.5, 2.6]})
    unit = [Factor(name="A", low=0.0, high=1.0), Factor(name="B", low=0.0, high=1.0)]
    # -1 lies outside 0..1: these can only be coded levels.
    assert results_table(frame, response="Y", factors=unit).coded_input is True
    # 0/1 inside 0..1 for both factors: refused, unless coded says which.
    zero_one = frame.assign(A=[0, 1, 0, 1, 1], B=[0, 0, 1, 1, 0])
    with pytest.raises(InputError, match="can be read either way"):
        results_table(zero_one, response="Y", factors=unit)
    table = results_table(zero_one, response="Y", factors=unit, coded=False)
    assert table.coded_input is False and table.coded[:, 0].tolist() == [-1, 1, -1, 1, 1]
    assert results_table(zero_one, response="Y", factors=unit, coded=True).coded_input
    # Only one factor's range holds the values: the table cannot be actual, so coded.
    wide_b = [unit[0], Factor(name="B", low=0.5, high=2.0)]
    assert results_table(zero_one, response="Y", factors=wide_b).coded_input is True
    # Both readings the same (factors ranging -1..1): nothing to ask.
    plain = [Factor(name="A", low=-1.0, high=1.0), Factor(name="B", low=-1.0, high=1.0)]
    assert results_table(frame, response="Y", factors=plain).coded_input is True
    # No factors: coded, as before.
    assert results_table(zero_one, response="Y").coded_input is True
    with pytest.raises(InputError, match="need the factors"):
        results_table(zero_one, response="Y", coded=False)
    # Actual values off the -1/0/+1 levels inside the ranges: actual, no question.
    halves = frame.assign(A=[0, 1, 0, 1, 0.5], B=[0, 0, 1, 1, 0.5])
    assert results_table(halves, response="Y", factors=unit).coded_input is False


SPEED_DEPTH = """
[[factor]]
name = "A"
unit = "rpm"
low = 100
high = 300

[[factor]]
name = "B"
unit = "mm"
low = 50
high = 150
"""


@pytest.mark.parametrize("face", ["rotatable", "inscribed"])
def test_coded_levels_other_than_pm1_are_not_read_as_actual(tmp_path, capsys, face):
    """A coded rotatable (±1.414) or inscribed (±0.707) CCD with a factors file was read
    as actual rpm and mm: exit 0, intercept -138613, VIF 1.9e5."""
    factors = tmp_path / "f.toml"
    factors.write_text(SPEED_DEPTH)
    design = tmp_path / "design.csv"
    assert main(["doe", "design", "--type", "central-composite", "--face", face,
                 "--factors", str(factors), "--coded", "--out", str(design)]) == 0
    frame = pd.read_csv(design)
    a, b = frame["A"], frame["B"]
    frame["Y"] = 40 + 2 * a - b + 0.5 * a * b - 1.5 * a**2 + np.linspace(0, 0.1, len(a))
    results = tmp_path / "results.csv"
    frame.to_csv(results, index=False)
    capsys.readouterr()
    assert main(["doe", "analyze", str(results), "--response", "Y", "--factors",
                 str(factors)]) == 2
    err = capsys.readouterr().err
    assert "factor column 'A'" in err and "100..300" in err and "--coded" in err
    assert "Traceback" not in err
    assert main(["doe", "analyze", str(results), "--response", "Y", "--factors",
                 str(factors), "--coded", "--json"]) == 0
    coded = {c["term"]: c["estimate"] for c in
             json.loads(capsys.readouterr().out)["coefficients_coded"]}
    assert coded["A"] == pytest.approx(2, abs=0.05)
    # Without a factors file the hint names --coded too.
    assert main(["doe", "analyze", str(results), "--response", "Y"]) == 2
    assert "--coded" in capsys.readouterr().err


def test_actual_values_of_a_rotatable_design_are_still_actual():
    """The actual settings of the same rotatable design (axial points outside the range)
    are read as actual, as before; --actual forces actual for odd tables."""
    from soilbin.doe.designs import central_composite
    factors = [Factor(name="A", low=100, high=300), Factor(name="B", low=50, high=150)]
    design = central_composite(factors, face="rotatable")
    frame = pd.DataFrame(design.actual, columns=["A", "B"]).assign(Y=np.arange(design.run_count))
    table = results_table(frame, response="Y", factors=factors)
    assert table.coded_input is False
    np.testing.assert_allclose(table.coded, design.coded, atol=1e-12)
    coded_frame = pd.DataFrame(design.coded, columns=["A", "B"]).assign(Y=1.0)
    with pytest.raises(InputError, match=r"'A' holds -1.41421..1.41421.*range 100..300"):
        results_table(coded_frame, response="Y", factors=factors)
    assert results_table(coded_frame, response="Y", factors=factors,
                         coded=False).coded_input is False
