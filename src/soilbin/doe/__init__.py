"""Design of experiments: designs, response surfaces with a Design-Expert ANOVA, optimisation.

The public API, imported lazily (``import soilbin.doe`` loads no scipy, pandas or pyDOE3):

Factors and designs
    :class:`Factor`, :func:`load_factors`, :func:`to_coded`, :func:`to_actual`,
    :class:`Design`, :func:`box_behnken`, :func:`central_composite`,
    :func:`full_factorial`, :func:`fractional_factorial`, :func:`plackett_burman`,
    :func:`taguchi`, :func:`latin_hypercube`, :func:`write_design_csv`,
    :func:`design_resolution`
Results and models
    :func:`read_results_csv`, :func:`results_table`, :func:`results_from_arrays`,
    :func:`fit_response_surface`, :func:`reduce_backward`, :class:`ResponseSurface`,
    :func:`anova_table`, :class:`Anova`, :func:`analyze`, :func:`analyze_arrays`,
    :class:`Analysis`
Optimisation
    :class:`Goal`, :func:`optimize`, :class:`OptimizationResult`, :class:`Solution`,
    :func:`target_set`, :class:`TargetSet`

Pictures live in :mod:`soilbin.doe.plots` (matplotlib, imported on use), the reference
study's data in :mod:`soilbin.doe.reference`, the verification checks in
:mod:`soilbin.doe.verification`.

Examples
--------
>>> import soilbin.doe as doe
>>> abc = [doe.Factor(name=n, low=0.0, high=1.0) for n in "ABC"]
>>> doe.box_behnken(abc, center_points=5).run_count
17
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "Factor": "factors", "FactorsFile": "factors", "LevelSpacingWarning": "factors",
    "load_factors": "factors", "to_coded": "factors", "to_actual": "factors",
    "Design": "designs", "box_behnken": "designs", "central_composite": "designs",
    "full_factorial": "designs", "fractional_factorial": "designs",
    "plackett_burman": "designs", "taguchi": "designs", "latin_hypercube": "designs",
    "write_design_csv": "designs", "design_resolution": "designs",
    "ResultsTable": "results", "read_results_csv": "results", "results_table": "results",
    "results_from_arrays": "results",
    "ResponseSurface": "rsm", "Coefficient": "rsm", "fit_response_surface": "rsm",
    "reduce_backward": "rsm",
    "Anova": "anova", "AnovaRow": "anova", "FitStatistics": "anova", "anova_table": "anova",
    "Analysis": "analysis", "analyze": "analysis", "analyze_arrays": "analysis",
    "Goal": "optimization", "optimize": "optimization", "OptimizationResult": "optimization",
    "Solution": "optimization", "desirability": "optimization",
    "TargetSet": "target_sets", "target_set": "target_sets",
    "model_terms": "terms", "term_name": "terms",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'soilbin.doe' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"soilbin.doe.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
