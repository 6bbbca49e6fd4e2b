"""A calibration campaign end to end, in one call.

:func:`run_campaign`: open (or resume) the store, measure the targets, plan and run the
design runs, analyse each test, run the verification repeats at the calibrated
parameters, export the parameters and write the report. Each stage reads the store, so
running the same call again after an interruption resumes where it stopped.
"""

from __future__ import annotations

import json
import secrets
from pathlib import Path
from typing import Literal

from soilbin.calibration.spec import (
    CampaignSpec,
    VirtualTestSpec,
    build_design,
    fingerprint,
    fingerprint_data,
    resolve_target,
    resolved_factor_specs,
    response_key,
    run_config_base,
)
from soilbin.calibration.store import CampaignStore, derive_seed, run_key
from soilbin.errors import InputError


def campaign_toml_text(campaign: CampaignSpec) -> str:
    """The campaign as normalised TOML (as run; kept in the campaign folder).

    A test without ``[[test.factor]]`` tables gets the suggested starting ranges written
    in, so that the folder records the region its runs used (``soilbin report`` reads
    them back instead of asking a possibly newer :mod:`starting_ranges`). The fingerprint
    is the same either way: it holds the resolved factors.

    Raises
    ------
    InputError
        A test without factors whose target is photos (no value to suggest from).
    """
    import tomli_w
    data = json.loads(campaign.model_dump_json(exclude_none=True))
    for table, test in zip(data["test"], campaign.test, strict=True):
        if test.factor is None:
            table["factor"] = [json.loads(f.model_dump_json(exclude_none=True))
                               for f in resolved_factor_specs(campaign, test)]
    return tomli_w.dumps(data)


def design_rows(campaign: CampaignSpec, test: VirtualTestSpec) -> list[dict]:
    """The store rows of a test's design runs (points in standard order x repeats)."""
    from soilbin.calibration.analysis import fixed_parameters

    design = build_design(campaign, test)
    base = run_config_base(campaign, test)
    fixed = fixed_parameters(campaign, test)
    names = design.factor_names
    rows = []
    for i in range(design.run_count):
        coded = {n: float(design.coded[i, j]) for j, n in enumerate(names)}
        parameters = {**fixed, **{n: float(design.actual[i, j]) for j, n in enumerate(names)}}
        for rep in range(test.repeats):
            key = run_key(phase="design", test_id=test.key, point=i + 1, repeat=rep,
                          attempt=0)
            seed = (derive_seed(campaign.seed, key) if campaign.deterministic
                    else secrets.randbelow(2**31))
            config = {**base, "run_key": key, "attempt": 0, "seed": seed, "point": i + 1,
                      "repeat": rep, "phase": "design", "parameters": parameters,
                      "response_key": response_key(test)}
            rows.append({"run_key": key, "phase": "design", "test_id": test.key,
                         "point": i + 1, "repeat": rep, "attempt": 0,
                         "point_type": design.point_types[i], "coded": coded,
                         "parameters": parameters, "seed": seed, "config": config})
    return rows


def run_campaign(campaign: CampaignSpec, *, out_dir: str | Path, base_dir: str | Path = ".",
                 executor: Literal["local", "dask"] = "local", workers: int | None = None,
                 scheduler: str | None = None, dask_processes: bool = True,
                 new: bool = False, retry_failed: bool = False, progress: bool = True,
                 report: bool = True, stop_after_design: bool = False) -> dict:
    """Run (or resume) a campaign and return its summary.

    Parameters
    ----------
    campaign : CampaignSpec
        The validated campaign.
    out_dir : path-like
        The campaign folder.
    base_dir : path-like
        Folder that relative photo paths of the targets are read from.
    executor, workers, scheduler, dask_processes
        See :func:`soilbin.calibration.executor.execute_runs`.
    new : bool
        Start a new campaign: one the folder holds (changed or not) is moved to
        ``previous-<time>/`` and every run is done again.
    retry_failed : bool
        Give every run whose attempts all failed a new round before running
        (:func:`soilbin.calibration.executor.requeue_failed`: one new attempt with a new
        seed, and ``retries`` retries of it); finished runs are kept. Not with ``new``.
    progress : bool
        Progress bars on stderr.
    report : bool
        Write the HTML report at the end.
    stop_after_design : bool
        Stop after the design runs (no analysis; for tests of the store).

    Returns
    -------
    dict
        ``calibrated`` (per pair: ``restitution``, ``rolling_friction``,
        ``static_friction``), ``verification`` (per test: ``mean_deg``, ``sd_deg``,
        ``target_deg``, ``error_percent``, ...), ``solutions_count`` (per test),
        ``on_boundary`` (per test), ``reachability`` (per test: ``pair``,
        ``target_reachable``, ``target_deg``, ``best_predicted_deg`` [deg], ``note``),
        ``warnings`` (per test: model warnings), ``report`` (path or None), ``campaign_dir``,
        ``exported`` (paths), ``runs`` (counts per status, one per attempt),
        ``run_counts`` (counts per run by its last attempt,
        :meth:`~soilbin.calibration.store.CampaignStore.run_counts`), ``requeued`` (runs
        that ``retry_failed`` queued again; None without it).

    Raises
    ------
    InputError
        A campaign folder holding another campaign (without ``new``), ``retry_failed``
        with ``new``, unreadable target photos, or too few finished runs to fit a model.
    """
    from soilbin.calibration.analysis import analyze_test
    from soilbin.calibration.executor import execute_runs, requeue_failed
    from soilbin.calibration.export import write_calibrated
    from soilbin.calibration.verification_runs import verification_rows, verification_stats

    if retry_failed and new:
        raise InputError("retry_failed with new: new does every run again; give one of them")
    out_dir = Path(out_dir)
    # every design first: one the DoE refuses (a Box-Behnken of 2 factors) must leave no
    # campaign folder behind, whose fingerprint would then refuse the corrected campaign
    rows = {t.key: design_rows(campaign, t) for t in campaign.test}
    # the targets too (photos measured): an unreadable photo must leave no store without
    # targets, which `soilbin report` could not read
    targets = {t.key: resolve_target(t, base_dir=Path(base_dir)) for t in campaign.test}
    store = CampaignStore.open(out_dir, fingerprint=fingerprint(campaign),
                               campaign_text=campaign_toml_text(campaign),
                               fingerprint_data=fingerprint_data(campaign), new=new)
    try:
        requeued = None
        if retry_failed:
            requeued = requeue_failed(store, retries=campaign.retries, base_seed=campaign.seed)
        # the campaign as run now: a resumed campaign may carry a new name or target (they
        # leave the runs valid), and the report and `soilbin report` read this file
        text = campaign_toml_text(campaign)
        saved = out_dir / "campaign.toml"
        if not saved.exists() or saved.read_text(encoding="utf-8") != text:
            from soilbin.atomic import write_text_atomic
            write_text_atomic(saved, text)
        store.set_meta("targets", json.dumps(targets))
        for t in campaign.test:
            store.add_runs(rows[t.key])
        run_options = {"executor": executor, "workers": workers, "scheduler": scheduler,
                       "dask_processes": dask_processes, "timeout_s": campaign.timeout_s,
                       "retries": campaign.retries, "base_seed": campaign.seed,
                       "progress": progress}
        execute_runs(store, label="design runs", **run_options)
        if stop_after_design:
            return {"campaign_dir": str(out_dir), "runs": store.counts(),
                    "run_counts": store.run_counts(), "requeued": requeued}
        analyses = {t.key: analyze_test(store, campaign, t, target=targets[t.key])
                    for t in campaign.test}
        for t in campaign.test:
            store.add_runs(verification_rows(campaign, t,
                                             parameters=analyses[t.key].calibrated,
                                             repeats=campaign.verification_repeats))
        execute_runs(store, label="verification runs", **run_options)
        verification = {t.key: verification_stats(store, t.key,
                                                   parameters=analyses[t.key].calibrated,
                                                   target_deg=targets[t.key]["value_deg"],
                                                   repeats=campaign.verification_repeats)
                        for t in campaign.test}
        calibrated = {}
        for a in analyses.values():
            calibrated.setdefault(a.pair, a.calibrated)
        reach = {k: {"pair": a.pair, **a.reachability} for k, a in analyses.items()}
        notes = [f"WARNING: {k}: {r['note']}" for k, r in reach.items() if r["note"]]
        notes += [f"{a.test_id}: optimum on the {side} bound of {name}: extrapolation risk"
                  for a in analyses.values() for name, side in a.best.boundary_side.items()]
        notes += [f"{k}: model warning: {w}" for k, a in analyses.items() for w in a.warnings]
        analysis_dir = out_dir / "analysis"
        analysis_dir.mkdir(exist_ok=True)
        from soilbin.atomic import write_text_atomic
        from soilbin.strict_json import json_text
        for key, a in analyses.items():
            # strict JSON: an empty target set's NaN ranges are written as null
            write_text_atomic(analysis_dir / f"{key}.json", json_text(a.as_dict(), indent=1))
        exported = write_calibrated(out_dir, calibrated=calibrated, campaign=campaign.name,
                                    provenance={"fingerprint": fingerprint(campaign),
                                                "verification": verification,
                                                "on_boundary": {k: a.as_dict()["on_boundary"]
                                                                for k, a in analyses.items()},
                                                "warnings": {k: a.warnings
                                                             for k, a in analyses.items()}},
                                    notes=notes, targets=reach)
        report_path = None
        if report:
            from soilbin.calibration.report import write_report
            report_path = write_report(out_dir, campaign=campaign, store=store,
                                       analyses=analyses, verification=verification,
                                       targets=targets)
        return {"calibrated": calibrated,
                "verification": verification,
                "solutions_count": {k: len(a.optimization.solutions)
                                    for k, a in analyses.items()},
                "on_boundary": {k: a.as_dict()["on_boundary"] for k, a in analyses.items()},
                "target_set_ranges": {k: a.target_set.as_dict(count=0)["ranges"]
                                      for k, a in analyses.items()},
                "reachability": reach,
                "warnings": {k: a.warnings for k, a in analyses.items()},
                "report": None if report_path is None else str(report_path),
                "exported": {k: str(v) for k, v in exported.items()},
                "campaign_dir": str(out_dir), "runs": store.counts(),
                "run_counts": store.run_counts(), "requeued": requeued}
    finally:
        store.close()
