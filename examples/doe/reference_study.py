"""The reference study's design-of-experiments workflow, end to end, with soilbin.doe.

1. Declare the angle-of-repose factors of Table 2 (restitution, rolling and static
   friction), with the explicit piecewise coding the unequal restitution levels need.
2. Generate the 17-run Box-Behnken design (5 centre points) in a seeded run order.
3. Analyse the measured angles of Table 3: Design-Expert's ANOVA, fit statistics, equations.
4. Optimise to the measured angle 34.98 deg: ranked solutions with boundary flags.
5. Show that the target does not pin down the three parameters: sample the set of
   settings that hit it, and draw the iso-surface.

Run ``python examples/doe/reference_study.py [OUT_DIR]``; the pictures go to OUT_DIR (a
temporary folder by default). The script asserts the physical sanity of its results.
"""

from __future__ import annotations

import argparse
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

import soilbin.doe as doe
from soilbin.doe import plots, reference


def main(out_dir: str | Path | None = None, *, samples: int = 500) -> dict:
    """Run the workflow; return the key numbers (and write pictures to ``out_dir``)."""
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="doe-"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        factors = (doe.Factor(name="restitution", low=0.35, centre=0.5, high=0.75,
                              coding="piecewise"),
                   doe.Factor(name="rolling_friction", low=0.05, high=0.15),
                   doe.Factor(name="static_friction", low=0.3, high=0.7))
    print("\n".join(f"warning: {w.message}" for w in caught))

    design = doe.box_behnken(factors, center_points=5).randomized(seed=2023)
    doe.write_design_csv(design, out / "design.csv")

    # The measured angles of Table 3 belong to the standard-order runs.
    frame = pd.DataFrame(design.actual, columns=design.factor_names)
    frame["angle_deg"] = reference.AOR_Y1_DEG
    result = doe.analyze(frame, response="angle_deg", factors=factors)
    fit = result.anova.fit
    print(f"Model SS {result.anova.row('Model').ss:.2f} deg^2, F "
          f"{result.anova.row('Model').f:.2f}, p {result.anova.row('Model').p:.4f}; "
          f"R² {fit.r2:.4f}, adj R² {fit.adj_r2:.4f}, pred R² {fit.pred_r2:.4f}, "
          f"adeq precision {fit.adeq_precision:.2f}")
    print(result.surface.equation_coded(digits=4))

    goal = doe.Goal(response="angle_deg", kind="target", target=reference.AOR_TARGET_DEG)
    opt = doe.optimize([result.surface], [goal], seed=0, max_solutions=5)
    for s in opt.solutions:
        where = ", ".join(s.on_boundary) or "interior"
        print(" ".join(f"{k}={v:.4f}" for k, v in s.actual.items()),
              f"-> {s.predicted['angle_deg']:.3f} deg, D={s.desirability:.4f} ({where})")

    tset = doe.target_set(result.surface, target=reference.AOR_TARGET_DEG, samples=samples,
                          seed=0)
    for name, (lo, hi) in tset.ranges().items():
        print(f"  {name} ranges over {lo:.4f} .. {hi:.4f} across {tset.size} settings "
              "that all give 34.98 deg")
    plots.plot_diagnostics(result.surface, path=out / "diagnostics.png")
    plots.plot_target_set(result.surface, tset, resolution=25, path=out / "target_set.png")

    # Sanity: Table 6's calibrated set lies near the target surface, the model reaches the
    # target in the interior, and one angle leaves restitution undetermined over its range.
    table6 = float(result.surface.predict_actual(np.array([0.402, 0.078, 0.621]))[0])
    assert abs(table6 - reference.AOR_TARGET_DEG) < 0.5, table6
    assert abs(opt.best.predicted["angle_deg"] - reference.AOR_TARGET_DEG) < 1e-3
    lo, hi = tset.ranges()["restitution"]
    assert hi - lo > 0.3, (lo, hi)
    assert round(fit.r2, 2) == 0.91
    return {"r2": fit.r2, "pred_r2": fit.pred_r2, "adeq_precision": fit.adeq_precision,
            "table6_prediction_deg": table6, "target_set_size": tset.size,
            "out_dir": str(out)}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", nargs="?", default=None,
                        help="folder for the pictures (default: a temporary folder)")
    main(parser.parse_args().out_dir)
