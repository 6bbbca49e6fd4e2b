"""``soilbin calibrate`` and ``soilbin report``.

A thin layer over :func:`soilbin.calibration.campaign.run_campaign` and
:func:`soilbin.calibration.report.report_from_folder`. Only argparse and the standard
library are imported at the top, so ``soilbin --help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
import warnings


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``soilbin calibrate`` and ``soilbin report``."""
    p = subparsers.add_parser(
        "calibrate", help="run a calibration campaign (or the built-in reference study)",
        description="Run a calibration campaign end to end: design runs (local processes or "
        "Dask), response surfaces and ANOVA, optimisation to the targets, verification "
        "runs, calibrated.toml/json and an HTML report. Running the same command again "
        "resumes an interrupted campaign without redoing finished runs.")
    p.add_argument("campaign", nargs="?", default=None, metavar="CAMPAIGN.toml",
                   help="campaign file (see docs/calibration.md)")
    p.add_argument("--default", action="store_true",
                   help="run the built-in campaign: the reference study (both designs and "
                   "targets) at --scale")
    p.add_argument("--scale", choices=("tiny", "default", "full"), default=None,
                   help="with --default: tiny (minutes, for tests), default, full; with a "
                   "campaign file: override its scale")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or Dask distributed")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="existing Dask scheduler, e.g. tcp://host:8786 (implies dask)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: one per core)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="campaign folder (default: ./<campaign name>)")
    p.add_argument("--new", action="store_true",
                   help="start a new campaign in DIR, doing every run again: the campaign it "
                   "holds (changed or not) is moved to DIR/previous-<time>/")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again every run whose attempts all failed (after raising "
                   "timeout_s, or fixing a runner): one new attempt with a new seed, and "
                   "'retries' retries of it; finished runs are kept")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-report", action="store_true",
                   help="skip the HTML report (write it later with soilbin report DIR)")
    p.add_argument("--json", action="store_true",
                   help="print the results as one JSON object: calibrated, verification, "
                   "solutions_count, on_boundary, reachability, warnings, report, "
                   "calibrated_toml, campaign_dir, runs")
    p.set_defaults(func=_calibrate)

    r = subparsers.add_parser(
        "report", help="write the HTML report of a campaign folder",
        description="Rebuild report/report.html (self-contained, figures embedded) and "
        "report/figures/*.png from a campaign folder's store.")
    r.add_argument("campaign_dir", metavar="CAMPAIGN_DIR", help="campaign folder")
    r.set_defaults(func=_report)


def _calibrate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from soilbin.calibration.campaign import run_campaign
    from soilbin.calibration.spec import default_campaign, load_campaign
    from soilbin.errors import InputError

    if args.default == (args.campaign is not None):
        raise InputError("give either a CAMPAIGN.toml file or --default")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if args.default:
            campaign = default_campaign(scale=args.scale or "default")
            base_dir = Path.cwd()
        else:
            campaign = load_campaign(args.campaign)
            if args.scale:
                campaign = campaign.model_copy(update={"scale": args.scale})
            base_dir = Path(args.campaign).resolve().parent
    for w in {str(w.message) for w in caught}:
        print(f"soilbin calibrate: warning: {w}", file=sys.stderr)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers = {args.workers}: must be >= 1")
    out = Path(args.out) if args.out else Path.cwd() / campaign.name
    if args.campaign is not None and (Path(args.campaign).resolve()
                                      == (out / "campaign.toml").resolve()):
        # the folder keeps the campaign as run, normalised: the user's comments would go
        raise InputError(f"{args.campaign}: is the campaign folder's own campaign.toml, "
                         "which a campaign rewrites; keep the campaign file outside --out "
                         "(or name it differently)")
    executor = "dask" if args.scheduler else args.executor
    if args.retry_failed and args.new:  # run_campaign refuses it too; this names the flags
        raise InputError("--retry-failed with --new: --new does every run again; give one "
                         "of them")
    if executor == "dask":
        from soilbin.calibration.executor import dask_timeout_note
        print(f"soilbin calibrate: warning: {dask_timeout_note(campaign.timeout_s)}",
              file=sys.stderr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = run_campaign(campaign, out_dir=out, base_dir=base_dir, executor=executor,
                               workers=args.workers, scheduler=args.scheduler, new=args.new,
                               retry_failed=args.retry_failed,
                               progress=not args.no_progress, report=not args.no_report)
    if summary["requeued"] is not None:
        print(f"soilbin calibrate: {summary['requeued']} failed run(s) queued again",
              file=sys.stderr)
    if args.json:
        from soilbin.strict_json import json_text

        keep = ("mean_deg", "sd_deg", "target_deg", "error_percent", "count", "failed")
        print(json_text({
            "calibrated": summary["calibrated"],
            "verification": {k: {f: v[f] for f in keep}
                             for k, v in summary["verification"].items()},
            "solutions_count": summary["solutions_count"],
            "on_boundary": summary["on_boundary"],
            "reachability": summary["reachability"], "warnings": summary["warnings"],
            "report": summary["report"], "calibrated_toml": summary["exported"]["toml"],
            "campaign_dir": summary["campaign_dir"], "runs": summary["runs"]}, indent=2))
        return 0
    from soilbin.calibration.store import runs_text
    print(f"campaign folder: {summary['campaign_dir']}  runs: "
          f"{runs_text(summary['run_counts'], summary['runs'])}")
    for pair, values in summary["calibrated"].items():
        print(f"{pair}: " + ", ".join(f"{k} = {v:.4g}" for k, v in values.items()))
    for key, v in summary["verification"].items():
        if v["mean_deg"] is None:
            print(f"verification {key}: no finished run")
        else:
            # the campaign defines no tolerance on the verification error, so no pass/fail
            sd = "n/a" if v["sd_deg"] is None else f"{v['sd_deg']:.2f}"
            print(f"verification {key}: {v['mean_deg']:.2f} deg (SD {sd}, n = {v['count']}) "
                  f"vs target {v['target_deg']:.2f} deg: error {v['error_percent']:.2f} %")
        # right under the test's summary, where the numbers are read
        note = summary["reachability"][key]["note"]
        if note:
            print(f"WARNING: {key}: {note}")
        for w in summary["warnings"][key]:
            print(f"warning: {key}: {w}")
    for key, b in summary["on_boundary"].items():
        for name, side in b["side"].items():
            print(f"warning: {key}: optimum on the {side} bound of {name} (extrapolation "
                  "risk; widen the range)", file=sys.stderr)
    print(f"calibrated parameters: {summary['exported']['toml']}")
    if summary["report"] is None:
        print(f"report: skipped (--no-report; write it with soilbin report "
              f"{summary['campaign_dir']})")
    else:
        print(f"report: {summary['report']}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from soilbin.calibration.report import report_from_folder

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = report_from_folder(args.campaign_dir)
    print(path)
    return 0
