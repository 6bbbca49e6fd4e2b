"""One call from a results table to a fitted, analysed response surface.

:func:`analyze` chains :func:`~soilbin.doe.results.results_table`,
:func:`~soilbin.doe.rsm.fit_response_surface`, optionally
:func:`~soilbin.doe.rsm.reduce_backward`, and :func:`~soilbin.doe.anova.anova_table`.
The command ``soilbin doe analyze`` is a thin layer over it.

Examples
--------
>>> from soilbin.doe import reference
>>> import pandas as pd
>>> frame = pd.DataFrame(reference.AOR_CODED, columns=reference.AOR_FACTOR_NAMES)
>>> frame["Y1"] = reference.AOR_Y1_DEG
>>> result = analyze(frame, response="Y1")
>>> round(result.anova.row("Model").ss, 2), round(result.anova.fit.r2, 2)
(1639.13, 0.91)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from soilbin.doe.anova import Anova, anova_table
from soilbin.doe.factors import Factor
from soilbin.doe.results import ResultsTable, results_from_arrays, results_table
from soilbin.doe.rsm import ResponseSurface, fit_response_surface, reduce_backward
from soilbin.doe.terms import ModelOrder
from soilbin.errors import InputError

__all__ = ["Analysis", "analyze", "analyze_arrays"]


@dataclass(frozen=True, eq=False)
class Analysis:
    """A fitted response surface with its ANOVA.

    Attributes
    ----------
    table : ResultsTable
        The checked input.
    surface : ResponseSurface
        The fitted (possibly reduced) model.
    anova : Anova
        ANOVA rows and fit statistics.
    """

    table: ResultsTable
    surface: ResponseSurface
    anova: Anova

    def model_warnings(self, *, alpha_model: float = 0.05,
                       alpha_term: float = 0.1) -> list[str]:
        """Design-Expert's warnings on this model, as plain sentences (empty: none).

        Read from the ANOVA already computed (nothing is refitted):

        * the model is not significant: Model p > ``alpha_model``;
        * the predicted R² is negative;
        * adjusted and predicted R² differ by more than 0.2 (Design-Expert's rule of thumb
          for "reasonable agreement");
        * a factor is not identified by this design: its main effect and every other term
          containing it have p > ``alpha_term`` (or left the model in a reduction).

        Parameters
        ----------
        alpha_model : float
            Significance level of the whole model [-].
        alpha_term : float
            Significance level of a term [-].
        """
        notes = []
        rows = {r.source: r for r in self.anova.rows}
        model = rows.get("Model")
        if model is not None and model.p is not None and model.p > alpha_model:
            notes.append(f"the model is not significant (p = {model.p:.3g} > {alpha_model:g}):"
                         " the factors explain the response no better than the run-to-run "
                         "noise")
        fit = self.anova.fit
        if fit.pred_r2 is not None and fit.pred_r2 < 0:
            notes.append(f"negative predicted R² ({fit.pred_r2:.3g}): the overall mean "
                         "predicts new runs better than this model")
        if fit.pred_r2 is not None and abs(fit.adj_r2 - fit.pred_r2) > 0.2:
            notes.append(f"adjusted R² {fit.adj_r2:.3g} and predicted R² {fit.pred_r2:.3g} "
                         "differ by more than 0.2: the model may predict new runs poorly "
                         "(outliers, or too many terms for the runs)")
        s = self.surface
        for i, factor in enumerate(s.factor_names):
            # p of every term holding factor i (its main effect, interactions, square)
            ps = [rows[name].p for name, t in zip(s.term_names, s.terms, strict=True)
                  if t[i] > 0 and name in rows]
            if all(p is not None and p > alpha_term for p in ps):
                notes.append(f"{factor} is not identified by this design: its main effect "
                             f"and every term containing it have p > {alpha_term:g}")
        return notes

    def as_dict(self) -> dict:
        """JSON-ready summary: ``response``, ``model``, ``factors``, ``coded_input``,
        ``anova``, ``fit``, ``coefficients_coded``, ``coefficients_actual`` (or null),
        ``equation_coded``, ``equation_actual`` (or null)."""
        coefs = [{"term": c.term, "estimate": c.estimate, "std_error": c.std_error,
                  "t": _finite(c.t), "p": _finite(c.p), "ci_low": c.ci_low,
                  "ci_high": c.ci_high, "vif": _finite(c.vif)}
                 for c in self.surface.coefficients()]
        try:
            actual = [{"term": t, "estimate": v} for t, v in
                      self.surface.coefficients_actual()]
            equation_actual = self.surface.equation_actual()
        except InputError:
            actual, equation_actual = None, None
        return {"response": self.surface.response_name, "model": self.surface.model,
                "runs": self.surface.run_count, "factors": list(self.surface.factor_names),
                "coded_input": self.table.coded_input, **self.anova.as_dict(),
                "coefficients_coded": coefs, "coefficients_actual": actual,
                "equation_coded": self.surface.equation_coded(),
                "equation_actual": equation_actual}


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _finish(table: ResultsTable, model: ModelOrder, reduce: bool, alpha_out: float,
            hierarchy: bool) -> Analysis:
    surface = fit_response_surface(table, model=model)
    if reduce:
        surface = reduce_backward(surface, alpha_out=alpha_out, hierarchy=hierarchy)
    return Analysis(table=table, surface=surface, anova=anova_table(surface))


def analyze(frame, *, response: str, factor_columns: Sequence[str] | None = None,
            factors: Sequence[Factor] | None = None, coded: bool | None = None,
            model: ModelOrder = "quadratic", reduce: bool = False, alpha_out: float = 0.1,
            hierarchy: bool = True) -> Analysis:
    """Fit a response surface to a results table and run its ANOVA.

    Parameters
    ----------
    frame : pandas.DataFrame
        One row per run (see :func:`soilbin.doe.results.results_table` for the columns).
    response : str
        Response column.
    factor_columns : sequence of str, optional
        Factor columns; by default every other column except run bookkeeping.
    factors : sequence of Factor, optional
        Factors of those columns (needed when they hold actual values).
    coded : bool, optional
        Force coded / actual reading of the factor columns.
    model : {"linear", "2fi", "quadratic"}
        Model to fit.
    reduce : bool
        Backward elimination of terms with p > ``alpha_out``.
    alpha_out : float
        p-value above which a term leaves (with ``reduce``).
    hierarchy : bool
        Keep the reduced model hierarchical.

    Returns
    -------
    Analysis

    Raises
    ------
    InputError
        Bad table (missing or non-numeric cell: row and column named), too few runs for the
        model, or a singular design (aliased terms named).
    """
    table = results_table(frame, response=response, factor_columns=factor_columns,
                          factors=factors, coded=coded)
    return _finish(table, model, reduce, alpha_out, hierarchy)


def analyze_arrays(*, coded: np.ndarray, response: np.ndarray, factor_names: Sequence[str],
                   response_name: str = "Y", factors: Sequence[Factor] | None = None,
                   model: ModelOrder = "quadratic", reduce: bool = False,
                   alpha_out: float = 0.1, hierarchy: bool = True) -> Analysis:
    """:func:`analyze` for arrays of coded settings (n, k) and responses (n,)."""
    table = results_from_arrays(coded=coded, response=response, factor_names=factor_names,
                                response_name=response_name, factors=factors)
    return _finish(table, model, reduce, alpha_out, hierarchy)
