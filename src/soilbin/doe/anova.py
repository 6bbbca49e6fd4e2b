"""Analysis of variance of a response surface, as Design-Expert prints it.

With ``n`` runs, ``p`` coefficients (intercept included), fitted values ``ŷ`` and mean
``ȳ``::

    Cor Total   SST = sum (y_i - ȳ)^2                    df = n - 1
    Residual    SSE = sum (y_i - ŷ_i)^2                  df = n - p
    Model       SSM = SST - SSE                          df = p - 1
    term j      SS_j = beta_j^2 / [(X'X)^-1]_jj          df = 1

``SS_j`` is the *partial* (type III) sum of squares: the increase of SSE when term j alone
leaves the model. Design-Expert's ANOVA uses it by default. Mean squares are ``SS / df``;
``F = MS / MS_residual`` and ``p = P(F_{df, n-p} > F)``.

Replicated runs (identical coded settings) split the residual::

    Pure Error   SS_PE  = sum over groups g of sum (y_i - ȳ_g)^2   df = n - G
    Lack of Fit  SS_LOF = SSE - SS_PE                              df = G - p

with ``G`` the number of distinct settings; ``F_LOF = MS_LOF / MS_PE``. The two rows are
shown only when both have at least one degree of freedom.

A sum of squares below 1e-12 SST is round-off and reported as 0. An F whose denominator
mean square is then 0 (an exact fit: residual 0; identical replicates: pure error 0) is
undefined: F and p are None (blank in the text table, null in JSON), not infinite and
significant.

Fit statistics::

    Std. Dev.      s = sqrt(MS_residual)
    Mean           ȳ
    C.V. %         100 s / ȳ
    R²             1 - SSE / SST
    Adjusted R²    1 - (SSE / (n - p)) / (SST / (n - 1))
    PRESS          sum (e_i / (1 - h_ii))^2        (leave-one-out prediction errors)
    Predicted R²   1 - PRESS / SST
    Adeq Precision (max ŷ - min ŷ) / sqrt(mean_i V(ŷ_i)),  V(ŷ_i) = s^2 h_ii,
                   so mean_i V(ŷ_i) = p s^2 / n

``h_ii`` is the leverage (diagonal of the hat matrix). Adequate precision is a signal to
noise ratio; Design-Expert calls a value above 4 adequate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from soilbin.doe.rsm import ResponseSurface
from soilbin.errors import InputError

__all__ = ["Anova", "AnovaRow", "FitStatistics", "anova_table", "pure_error"]

# Settings that agree to this many decimals (coded units) count as replicates.
_REPLICATE_DECIMALS = 9


@dataclass(frozen=True)
class AnovaRow:
    """One row of the ANOVA table.

    Attributes
    ----------
    source : str
        ``"Model"``, a term name (``"A"``, ``"A*B"``, ``"A^2"``), ``"Residual"``,
        ``"Lack of Fit"``, ``"Pure Error"`` or ``"Cor Total"``.
    ss : float
        Sum of squares, in (response unit)^2.
    df : int
        Degrees of freedom.
    ms : float or None
        Mean square ``ss / df`` (None for Cor Total).
    f : float or None
        F value (None for Residual, Pure Error, Cor Total, and where the denominator mean
        square is 0: an exact fit, identical replicates).
    p : float or None
        p-value of F (None where F is None).
    """

    source: str
    ss: float
    df: int
    ms: float | None
    f: float | None
    p: float | None

    def as_dict(self) -> dict:
        """JSON-ready dict with keys source, ss, df, ms, f, p (None -> null)."""
        return {"source": self.source, "ss": self.ss, "df": self.df, "ms": self.ms,
                "f": self.f, "p": self.p}


@dataclass(frozen=True)
class FitStatistics:
    """Fit statistics printed under Design-Expert's ANOVA.

    Attributes
    ----------
    r2, adj_r2 : float
        R² and adjusted R².
    pred_r2 : float or None
        Predicted R² from PRESS (None if a run has leverage 1).
    press : float or None
        Prediction error sum of squares, in (response unit)^2.
    adeq_precision : float or None
        Adequate precision (None for a perfect fit).
    std_dev : float
        Residual standard deviation, in the response unit.
    mean : float
        Mean response, in the response unit.
    cv_percent : float or None
        Coefficient of variation 100 std_dev / mean (None if the mean is 0).
    """

    r2: float
    adj_r2: float
    pred_r2: float | None
    press: float | None
    adeq_precision: float | None
    std_dev: float
    mean: float
    cv_percent: float | None

    def as_dict(self) -> dict:
        """JSON-ready dict with keys r2, adj_r2, pred_r2, press, adeq_precision, std_dev,
        mean, cv_percent."""
        return {"r2": self.r2, "adj_r2": self.adj_r2, "pred_r2": self.pred_r2,
                "press": self.press, "adeq_precision": self.adeq_precision,
                "std_dev": self.std_dev, "mean": self.mean, "cv_percent": self.cv_percent}


@dataclass(frozen=True)
class Anova:
    """ANOVA table and fit statistics of one response surface.

    Attributes
    ----------
    response_name : str
        The response.
    model : str
        Model label (``"quadratic"``, ``"reduced quadratic"``, ...).
    rows : tuple of AnovaRow
        Model, one row per term, Residual, [Lack of Fit, Pure Error,] Cor Total.
    fit : FitStatistics
        R², adjusted and predicted R², adequate precision, ...
    """

    response_name: str
    model: str
    rows: tuple[AnovaRow, ...]
    fit: FitStatistics

    def row(self, source: str) -> AnovaRow:
        """The row named ``source`` (KeyError if absent)."""
        for r in self.rows:
            if r.source == source:
                return r
        raise KeyError(source)

    def as_dict(self) -> dict:
        """JSON-ready dict: ``anova`` (list of row dicts) and ``fit``."""
        return {"anova": [r.as_dict() for r in self.rows], "fit": self.fit.as_dict()}


def pure_error(coded: np.ndarray, response: np.ndarray) -> tuple[float, int, int]:
    """Pure-error sum of squares from replicated settings.

    Parameters
    ----------
    coded : ndarray of shape (n, k)
        Coded settings.
    response : ndarray of shape (n,)
        Response.

    Returns
    -------
    ss : float
        Sum over groups of identical settings of the squared deviations from the group mean.
    df : int
        ``n - G``.
    groups : int
        Number ``G`` of distinct settings.
    """
    keys = np.round(np.asarray(coded, dtype=float), _REPLICATE_DECIMALS) + 0.0
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    groups = int(inverse.max()) + 1
    means = np.bincount(inverse, weights=response) / np.bincount(inverse)
    ss = float(np.sum((response - means[inverse]) ** 2))
    return ss, len(response) - groups, groups


# A sum of squares below this fraction of SST is round-off, reported as 0. Sums of squares
# go as squared residuals: a fit's round-off residuals are ~1e-16 |y| times the design's
# condition number, giving ~1e-28 SST (an exact quadratic: Lack of Fit 1.96e-28), while
# 1e-12 SST means residuals a millionth of the response's spread, far below any real
# run-to-run noise.
_ZERO_SS = 1e-12


def _f_row(source: str, ss: float, df: int, ms_den: float, df_den: int) -> AnovaRow:
    """A row with F = MS / ms_den and its p; both None (undefined) when ms_den is 0, as
    for an exact fit or identical replicates: there is no error to test against."""
    from scipy import stats

    ms = ss / df
    f = p = None
    if ms_den > 0:
        f = float(ms / ms_den)
        p = float(stats.f.sf(f, df, df_den))
    return AnovaRow(source=source, ss=float(ss), df=int(df), ms=float(ms), f=f, p=p)


def anova_table(surface: ResponseSurface) -> Anova:
    """ANOVA of a fitted response surface (see the module docstring for the formulas).

    Parameters
    ----------
    surface : ResponseSurface
        The fitted model.

    Returns
    -------
    Anova

    Raises
    ------
    InputError
        The response overflows the sums of squares (rescale it), or has the same value in
        every run.
    """
    y = surface.response
    n, p = surface.run_count, surface.parameter_count
    with np.errstate(over="ignore", invalid="ignore"):
        sst = float(np.sum((y - y.mean()) ** 2))
        ss_raw = float(np.sum(y**2))
    # Before the constant-response test: an inf sum (a value ~1e155 or more) would pass it.
    if not (math.isfinite(sst) and math.isfinite(ss_raw)):
        raise InputError(f"{surface.source}: response {surface.response_name!r} holds values "
                         f"too large for the sums of squares (largest |y| = "
                         f"{float(np.max(np.abs(y))):g}); rescale the response (another "
                         "unit)")
    if sst <= 1e-24 * max(1.0, ss_raw):
        raise InputError(f"{surface.source}: response {surface.response_name!r} has the same "
                         f"value ({y[0]:g}) in every run; R², F and p are undefined")
    def clean(ss: float) -> float:
        return 0.0 if ss < _ZERO_SS * sst else float(ss)

    sse = clean(surface.sse)
    dfr = surface.df_residual
    mse = sse / dfr
    rows = [_f_row("Model", sst - sse, p - 1, mse, dfr)] if p > 1 else []
    diag = np.diag(surface.xtx_inv)
    for j, name in enumerate(surface.term_names):
        if sum(surface.terms[j]) == 0:
            continue
        rows.append(_f_row(name, clean(surface.beta[j] ** 2 / diag[j]), 1, mse, dfr))
    rows.append(AnovaRow(source="Residual", ss=sse, df=dfr, ms=mse, f=None, p=None))
    ss_pe, df_pe, _ = pure_error(surface.coded, y)
    ss_pe = clean(ss_pe)
    df_lof = dfr - df_pe
    if df_pe > 0 and df_lof > 0:
        ms_pe = ss_pe / df_pe
        rows.append(_f_row("Lack of Fit", clean(sse - ss_pe), df_lof, ms_pe, df_pe))
        rows.append(AnovaRow(source="Pure Error", ss=ss_pe, df=df_pe, ms=ms_pe, f=None,
                             p=None))
    rows.append(AnovaRow(source="Cor Total", ss=sst, df=n - 1, ms=None, f=None, p=None))

    h = surface.leverage
    if np.all(h < 1.0 - 1e-10):
        press = float(np.sum((surface.residuals / (1.0 - h)) ** 2))
        pred_r2 = 1.0 - press / sst
    else:
        press = pred_r2 = None
    fitted = surface.fitted
    adeq = (float((fitted.max() - fitted.min()) / math.sqrt(p * mse / n))
            if mse > 0 else None)
    mean = float(y.mean())
    std_dev = math.sqrt(mse)
    fit = FitStatistics(
        r2=1.0 - sse / sst, adj_r2=1.0 - (sse / dfr) / (sst / (n - 1)), pred_r2=pred_r2,
        press=press, adeq_precision=adeq, std_dev=std_dev, mean=mean,
        cv_percent=100.0 * std_dev / mean if mean != 0 else None)
    return Anova(response_name=surface.response_name, model=surface.model, rows=tuple(rows),
                 fit=fit)
