"""Design-Expert's model warnings, read from the ANOVA (soilbin.doe.Analysis.model_warnings)."""

import numpy as np

from soilbin.doe.analysis import analyze_arrays
from soilbin.doe.designs import box_behnken
from soilbin.doe.factors import Factor


def _fit(response_of):
    coded = box_behnken([Factor(name=n, low=0, high=1) for n in "ABC"]).coded
    return analyze_arrays(coded=coded, response=response_of(coded), factor_names=("A", "B", "C"))


def test_a_clean_quadratic_warns_of_nothing():
    rng = np.random.default_rng(1)
    fit = _fit(lambda x: 30 + 5 * x[:, 0] + 3 * x[:, 1] - 2 * x[:, 2] + 2 * x[:, 0] * x[:, 1]
               - 1.5 * x[:, 2] ** 2 + rng.normal(0, 0.1, len(x)))
    assert fit.model_warnings() == []


def test_pure_noise_is_not_significant_and_identifies_no_factor():
    rng = np.random.default_rng(2)
    fit = _fit(lambda x: 30 + rng.normal(0, 1.0, len(x)))
    notes = fit.model_warnings()
    p_model = fit.anova.row("Model").p
    assert p_model > 0.05
    assert notes[0] == (f"the model is not significant (p = {p_model:.3g} > 0.05): the "
                        "factors explain the response no better than the run-to-run noise")
    assert fit.anova.fit.pred_r2 < 0 and any("negative predicted R²" in n for n in notes)
    assert any("differ by more than 0.2" in n for n in notes)
    # a factor is flagged exactly when all its terms' p exceed 0.1 (noise: some by chance)
    for f in "ABC":
        terms = [t for t in fit.surface.term_names if f in t]    # A, A*B, A*C, A^2
        unidentified = all(fit.anova.row(t).p > 0.1 for t in terms)
        assert any(n.startswith(f"{f} is not identified") for n in notes) == unidentified
    assert any("not identified by this design" in n for n in notes)


def test_a_factor_without_effect_is_not_identified():
    rng = np.random.default_rng(6)
    fit = _fit(lambda x: 30 + 5 * x[:, 0] + 4 * x[:, 1] ** 2 + rng.normal(0, 0.2, len(x)))
    notes = [n for n in fit.model_warnings() if "not identified" in n]
    # C's four terms carry only noise: all p > 0.1 with this seed
    assert all(fit.anova.row(t).p > 0.1 for t in ("C", "A*C", "B*C", "C^2"))
    assert notes == ["C is not identified by this design: its main effect and every term "
                     "containing it have p > 0.1"]
