"""``soilbin compare-cut``: a DEM and an SPH single-blade cut side by side.

Only argparse at import (``soilbin --help`` stays fast); numpy, matplotlib and the
simulation rooms are imported when the command runs.
"""

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``compare-cut`` command."""
    p = subparsers.add_parser(
        "compare-cut", help="DEM (till) and SPH (sph-cut) cuts of one blade on one time base",
        description="Read the output folder of `soilbin till` (DEM) and of `soilbin sph-cut` "
        "(SPH) of the same single-blade scene, resample both onto one time base, and write "
        "a figure (force, drive torque, energies, layer mean speeds), a table (CSV and "
        "Markdown: mean and peak of the force magnitude, of each force component and of the "
        "drive torque, blade work, each method's own energies (DEM drive energy, SPH "
        "plastic work and kinetic energy), layer peak speeds and decay times, per method, "
        "with the ratio DEM/SPH where both have the quantity), the resampled series and a "
        "JSON summary (an earlier comparison's files in --out are replaced). With --run the two "
        "arguments are scene files, both checked, then run. Warns when a blade never touched "
        "the soil, the runs' durations, kinematics, soil heights, bins, blades or start "
        "poses differ, or the DEM roller turns in reverse. Scenes: "
        "examples/comparison/; docs/comparison.md.")
    p.add_argument("dem", metavar="DEM_OUT_DIR",
                   help="output folder of `soilbin till` (with --run: its scene .toml)")
    p.add_argument("sph", metavar="SPH_OUT_DIR",
                   help="output folder of `soilbin sph-cut` (with --run: its scene .toml)")
    p.add_argument("--out", metavar="DIR", default="compare-cut-out",
                   help="output folder (default: ./compare-cut-out)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--interval", type=float, default=None, metavar="SECONDS",
                   help="spacing of the common time base [s], positive and at most the "
                   "span the runs share (default: the coarser sampling of the two runs)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    p.add_argument("--run", action="store_true",
                   help="DEM_OUT_DIR and SPH_OUT_DIR are scene files: run `soilbin till` "
                   "and `soilbin sph-cut` on them first (outputs in OUT/dem and OUT/sph)")
    p.set_defaults(func=_run)


def _check_scenes(args: argparse.Namespace) -> None:
    """Load and check both scene files before either runs: a mistake in the SPH scene
    must not surface after the DEM run's minutes, nor one in the DEM scene (its roller,
    travel, placement: :func:`soilbin.tillage.scene.check_scene`) after its settling."""
    from pathlib import Path

    from soilbin.config import load_toml
    from soilbin.errors import InputError
    from soilbin.sph.scene import CutScene, check_cut
    from soilbin.sph.scene import scaled_scene as sph_scaled
    from soilbin.tillage.scene import check_scene, load_scene
    from soilbin.tillage.scene import scaled_scene as till_scaled
    from soilbin.tillage.soil_bin import resolve_calibrated

    scenes = (("till", "DEM_OUT_DIR", args.dem), ("sph-cut", "SPH_OUT_DIR", args.sph))
    for command, name, scene in scenes:
        path = Path(scene)
        if path.is_dir():
            raise InputError(f"--run: {name} {scene!r} (the scene for `soilbin {command}`) is "
                             "a folder: with --run both arguments are scene .toml files; to "
                             "compare the output folders of earlier runs, leave out --run")
        if not path.is_file():
            raise InputError(f"--run: scene file {scene!r} for `soilbin {command}` does not "
                             "exist")
    if Path(args.dem).resolve() == Path(args.sph).resolve():
        raise InputError(f"--run: {args.dem!r} is given as both scenes: `soilbin till` and "
                         "`soilbin sph-cut` read different scene files (examples/comparison/"
                         "single_blade_dem.toml and single_blade_sph.toml)")
    for command, _name, scene in scenes:
        if not _has_settings(Path(scene)):
            raise InputError(f"--run: scene file {scene!r} for `soilbin {command}` is empty "
                             "(no settings): it would run the default scene of `soilbin "
                             f"{command}`, not the blade to compare; give its scene file")
    dem, base = load_scene(args.dem)
    dem = till_scaled(dem, scale="default")
    dem = dem.model_copy(update={"bin": resolve_calibrated(dem.bin, base=base)})
    # the roller, the travel and the placement, as `soilbin till` checks them before
    # it settles the bin (the inner till prints the warnings itself)
    check_scene(dem)
    # the inner sph-cut prints these warnings itself
    check_cut(sph_scaled(load_toml(args.sph, CutScene), scale="default"),
              base=Path(args.sph).resolve().parent)


def _has_settings(path) -> bool:
    """Whether a scene file sets anything: False for an empty file or one of comments
    only (a TOML file the scene loader cannot read is left to it to report)."""
    import tomllib

    try:
        return bool(tomllib.loads(path.read_text(encoding="utf-8-sig")))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):
        return True


def _run_scenes(args: argparse.Namespace) -> tuple[str, str]:
    """Run both scenes through their own commands; return their output folders."""
    import contextlib
    import io
    import sys
    from pathlib import Path

    from soilbin.cli import main
    from soilbin.errors import InputError

    _check_scenes(args)
    out = Path(args.out)
    dem_out, sph_out = str(out / "dem"), str(out / "sph")
    for command, scene, folder in (("till", args.dem, dem_out),
                                   ("sph-cut", args.sph, sph_out)):
        argv = [command, scene, "--out", folder]
        if not sys.stderr.isatty():
            argv.append("--no-progress")  # a bar into a log file is noise
        sink = io.StringIO()
        with contextlib.redirect_stdout(sink) if args.json else contextlib.nullcontext():
            status = main(argv)
        if status != 0:
            raise InputError(f"--run: `soilbin {' '.join(argv)}` failed (exit status "
                             f"{status}); see its message above")
    return dem_out, sph_out


def _run(args: argparse.Namespace) -> int:
    import sys

    from soilbin.outdir import prepare_output_dir
    from soilbin.reports.cut_comparison import check_interval, compare_cut_folders
    from soilbin.strict_json import json_text

    # before the runs (--run) and the reading: a bad --interval, a folder that cannot
    # take the results
    if args.interval is not None:
        check_interval(args.interval)
    prepare_output_dir(args.out, what="--out")
    dem_dir, sph_dir = (args.dem, args.sph) if not args.run else _run_scenes(args)
    result = compare_cut_folders(dem_dir, sph_dir, out_dir=args.out, interval=args.interval,
                                 figure=not args.no_plot)
    for warning in result.warnings:
        print(f"soilbin compare-cut: warning: {warning}", file=sys.stderr)
    if args.json:
        print(json_text(result.as_dict(), indent=2, sort_keys=True))
        return 0
    from soilbin.reports.cut_comparison import table_markdown

    print(f"DEM  {dem_dir}\nSPH  {sph_dir}")
    print(table_markdown(result), end="")
    for key in ("figure_png", "table_csv", "table_md", "timeseries_csv", "summary_json"):
        value = getattr(result, key)
        if value:
            print(f"{key:16s} {value}")
    return 0
