"""Seeds, start counts, factor names and ranges, comments, 'nan' cells and overflowing
responses are refused with one clear line (API: InputError; CLI: exit 2, no traceback)."""

from pathlib import Path

import numpy as np
import pytest

from soilbin.cli import main
from soilbin.doe import designs
from soilbin.doe.analysis import analyze, analyze_arrays
from soilbin.doe.factors import Factor, load_factors
from soilbin.doe.optimization import MAX_STARTS, Goal, optimize
from soilbin.doe.results import read_results_csv
from soilbin.doe.target_sets import target_set
from soilbin.errors import InputError

DATA = Path(__file__).parent / "data"
TABLE3 = str(DATA / "reference_study_table3.csv")
ABC = [Factor(name=n, low=-1.0, high=1.0) for n in "ABC"]

FACTORS = """
[[factor]]
name = "A"
low = 0.1
high = 0.5
[[factor]]
name = "{b}"
low = {b_low}
high = {b_high}
"""


def _factors(tmp_path, b="B", b_low=10, b_high=20):
    path = tmp_path / "factors.toml"
    path.write_text(FACTORS.format(b=b, b_low=b_low, b_high=b_high))
    return path


def _surface():
    return analyze(read_results_csv(TABLE3), response="Y1").surface


# ------------------------------------------------------------------------ seeds, starts
@pytest.mark.parametrize("kind", ["box-behnken", "latin-hypercube"])
def test_cli_design_refuses_a_negative_seed(tmp_path, capsys, kind):
    extra = ["--samples", "5"] if kind == "latin-hypercube" else []
    args = ["doe", "design", "--type", kind, "--factors", str(_factors(tmp_path)),
            "--seed", "-1", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--seed -1: must be a whole number >= 0" in err and "Traceback" not in err


def test_api_refuses_a_negative_seed():
    design = designs.box_behnken(ABC, center_points=1)
    with pytest.raises(InputError, match=r"seed = -1: must be a whole number >= 0"):
        design.randomized(seed=-1)
    with pytest.raises(InputError, match=r"seed = -1: must be a whole number >= 0"):
        designs.latin_hypercube(ABC, samples=5, seed=-1)
    surface = _surface()
    with pytest.raises(InputError, match=r"seed = -1: must be a whole number >= 0"):
        optimize([surface], [Goal(response="Y1", kind="target", target=35.0)], seed=-1)
    with pytest.raises(InputError, match=r"seed = -1: must be a whole number >= 0"):
        target_set(surface, target=35.0, seed=-1)
    # Large seeds are fine: numpy's generators have no upper bound.
    assert designs.latin_hypercube(ABC, samples=3, seed=2**64).run_count == 3


def test_cli_optimize_refuses_a_negative_seed_and_too_many_starts(capsys):
    base = ["doe", "optimize", TABLE3, "--response", "Y1", "--target", "35"]
    assert main([*base, "--seed", "-1"]) == 2
    err = capsys.readouterr().err
    assert "--seed -1: must be a whole number >= 0" in err and "Traceback" not in err
    assert main([*base, "--starts", "100000000"]) == 2
    err = capsys.readouterr().err
    assert f"--starts 100000000: at most {MAX_STARTS}" in err and "Traceback" not in err


def test_api_optimize_caps_starts():
    with pytest.raises(InputError, match=rf"starts = {MAX_STARTS + 1}: at most {MAX_STARTS}"):
        optimize([_surface()], [Goal(response="Y1", kind="target", target=35.0)],
                 starts=MAX_STARTS + 1)


# ---------------------------------------------------------------------- factor files
@pytest.mark.parametrize("name", ["std_order", "Run_Order", "POINT_TYPE", "run"])
def test_factor_named_like_a_bookkeeping_column_is_refused(tmp_path, name):
    with pytest.raises(InputError, match=rf"factor name '{name}' is not allowed: .*"
                       "run-bookkeeping column"):
        load_factors(_factors(tmp_path, b=name))


def test_cli_design_refuses_a_factor_named_std_order(tmp_path, capsys):
    # It used to write a CSV with two std_order columns, which its own analyze refused.
    path = _factors(tmp_path, b="std_order")
    path.write_text(path.read_text() + '[[factor]]\nname = "C"\nlow = 1\nhigh = 3\n')
    out = tmp_path / "design.csv"
    assert main(["doe", "design", "--type", "box-behnken", "--factors", str(path),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "factor name 'std_order' is not allowed" in err and "Traceback" not in err
    assert not out.exists()


def test_factor_range_that_overflows_is_refused(tmp_path):
    with pytest.raises(InputError, match=r"factor 'B': .*not a finite number; rescale"):
        load_factors(_factors(tmp_path, b_low=-1e308, b_high=1e308))
    with pytest.raises(InputError, match=r"high \+ low is not a finite number"):
        Factor(name="B", low=1e308, high=1.7e308)
    # reversed and huge: the reversal is what to fix first (was "not a finite number")
    with pytest.raises(InputError, match=r"low = 1e\+308 must be less than high"):
        Factor(name="B", low=1e308, high=-1e308)


# ------------------------------------------------------------------------ results tables
def test_hash_inside_a_cell_is_text_and_whole_line_comments_are_skipped(tmp_path):
    lines = [line for line in (DATA / "reference_study_table3.csv").read_text().splitlines()
             if not line.startswith("#")]
    header, rows = lines[0], lines[1:]
    text = ["# a comment", f"note,{header}", "   # an indented comment"]
    text += [f"run #{i + 1},{row}" for i, row in enumerate(rows)]
    path = tmp_path / "notes.csv"
    path.write_text("\n".join(text) + "\n")
    frame = read_results_csv(path)
    assert len(frame) == len(rows) and frame["note"].iloc[1] == "run #2"
    expected = analyze(read_results_csv(TABLE3), response="Y1")
    got = analyze(frame, response="Y1", factor_columns=["X1", "X2", "X3"])
    assert got.surface.beta == pytest.approx(expected.surface.beta)


def test_nan_text_is_named_as_such(tmp_path):
    lines = [line for line in (DATA / "reference_study_table3.csv").read_text().splitlines()
             if not line.startswith("#")]
    cells = lines[2].split(",")
    cells[-1] = "nan"
    lines[2] = ",".join(cells)
    path = tmp_path / "nan.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"row 2, column 'Y1': response Y1 is 'nan' "
                       r"\(a missing value\)"):
        analyze(read_results_csv(path), response="Y1")


def test_overflowing_response_is_refused_not_called_constant():
    coded = designs.box_behnken(ABC, center_points=3).coded
    y = np.linspace(1.0, 2.0, len(coded))
    y[1] = 1e308
    with pytest.raises(InputError, match=r"too large for the sums of squares.*rescale"):
        analyze_arrays(coded=coded, response=y, factor_names=list("ABC"))
