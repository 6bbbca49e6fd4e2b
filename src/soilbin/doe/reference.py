"""The reference study's design-of-experiments data (Sci. Rep. 13, 5757, 2023).

Source: the paper's Table 2 (factor levels), Table 3 (the angle-of-repose Box-Behnken
results, coded units) and its Design-Expert ANOVA for Table 3. These constants feed the verification
checks (:mod:`soilbin.doe.verification`) and the examples; the acceptance test reads its
own golden copy (``tests/doe/data/``) and checks that the two agree.

The paper's coded equation prints −5.54 for X1X2; least squares on Table 3 gives −5.45
(the paper transposed two digits). :data:`AOR_COEFFICIENTS_CODED` holds the corrected
value.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from soilbin.doe.factors import Factor

__all__ = ["AOR_ANOVA_PAPER", "AOR_COEFFICIENTS_CODED", "AOR_CODED", "AOR_FACTOR_NAMES",
           "AOR_R2_PAPER", "AOR_TARGET_DEG", "AOR_Y1_DEG", "aor_factors", "slip_factors"]

AOR_FACTOR_NAMES = ("X1", "X2", "X3")
"""Paper's names: X1 soil-soil restitution, X2 rolling friction, X3 static friction."""

AOR_CODED = np.array([
    [-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0],
    [-1, 0, -1], [1, 0, -1], [-1, 0, 1], [1, 0, 1],
    [0, -1, -1], [0, 1, -1], [0, -1, 1], [0, 1, 1],
    [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0],
], dtype=float)
"""Table 3 settings, coded, runs 1-17 (standard order), shape (17, 3)."""

AOR_Y1_DEG = np.array([19.1, 20.5, 45.2, 24.8, 24.9, 25.3, 48.7, 47.7, 24.6, 21.5, 28.0,
                       51.6, 32.8, 34.2, 39.5, 26.9, 30.8])
"""Table 3 angle of repose Y1 [deg], runs 1-17, shape (17,)."""

AOR_TARGET_DEG = 34.98
"""Measured angle of repose, mean of 20 photographs [deg] (section 4)."""

AOR_ANOVA_PAPER = {
    # source: (SS [deg^2], df, F, p) as printed in the paper
    "Model": (1639.13, 9, 7.95, 0.0061),
    "X1": (48.02, 1, 2.10, 0.1910),
    "X2": (323.85, 1, 14.13, 0.0071),
    "X3": (794.01, 1, 34.65, 0.0006),
    "X1*X2": (118.81, 1, 5.19, 0.0569),
    "X1*X3": (0.49, 1, 0.0214, 0.8879),
    "X2*X3": (178.22, 1, 7.78, 0.0269),
    "X1^2": (0.0487, 1, 0.0021, 0.9645),
    "X2^2": (119.73, 1, 5.23, 0.0561),
    "X3^2": (64.62, 1, 2.82, 0.1370),
    "Residual": (160.38, 7, None, None),
    "Lack of Fit": (74.73, 3, 1.16, 0.4271),
    "Pure Error": (85.65, 4, None, None),
    "Cor Total": (1799.51, 16, None, None),
}
"""The paper's ANOVA of Table 3 (full quadratic model)."""

AOR_R2_PAPER = 0.91
"""R² the paper reports for the angle-of-repose model (two decimals)."""

AOR_COEFFICIENTS_CODED = {
    "Intercept": 32.84, "X1": -2.45, "X2": 6.36, "X3": 9.96, "X1*X2": -5.45,
    "X1*X3": -0.35, "X2*X3": 6.68, "X1^2": -0.1075, "X2^2": -5.33, "X3^2": 3.92,
}
"""Paper's Eq. 6 in coded units, with X1X2 corrected from −5.54 to −5.45 [deg]."""


def aor_factors(*, coding: Literal["linear", "piecewise"] = "piecewise"
                ) -> tuple[Factor, ...]:
    """The angle-of-repose factors of Table 2 (X1 restitution, X2 rolling, X3 static).

    X1's levels 0.35 / 0.5 / 0.75 are not equally spaced, so constructing it emits a
    :class:`~soilbin.doe.factors.LevelSpacingWarning`. The default ``"piecewise"`` coding
    keeps the runs at the paper's levels; ``"linear"`` is Design-Expert's low-high coding
    (coded 0 = 0.55).
    """
    return (Factor(name="X1", unit="-", low=0.35, centre=0.5, high=0.75, coding=coding),
            Factor(name="X2", unit="-", low=0.05, centre=0.1, high=0.15),
            Factor(name="X3", unit="-", low=0.3, centre=0.5, high=0.7))


def slip_factors() -> tuple[Factor, ...]:
    """The slip-test factors of Table 2 (X4 restitution, X5 rolling, X6 static friction)."""
    return (Factor(name="X4", unit="-", low=0.28, centre=0.44, high=0.6),
            Factor(name="X5", unit="-", low=0.04, centre=0.12, high=0.2),
            Factor(name="X6", unit="-", low=0.4, centre=0.5, high=0.6))
