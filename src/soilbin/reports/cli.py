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
        "JSON summary. With --run the two arguments are scene files, run first. Scenes: "
        "examples/comparison/; docs/comparison.md.")
    p.add_argument("dem", metavar="DEM_OUT_DIR",
                   help="output folder of `soilbin till` (with --run: its scene .toml)")
    p.add_argument("sph", metavar="SPH_OUT_DIR",
                   help="output folder of `soilbin sph-cut` (with --run: its scene .toml)")
    p.add_argument("--out", metavar="DIR", default="compare-cut-out",
                   help="output folder (default: ./compare-cut-out)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--interval", type=float, default=None, metavar="SECONDS",
                   help="spacing of the common time base [s] (default: the coarser "
                   "sampling of the two runs)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    p.add_argument("--run", action="store_true",
                   help="DEM_OUT_DIR and SPH_OUT_DIR are scene files: run `soilbin till` "
                   "and `soilbin sph-cut` on them first (outputs in OUT/dem and OUT/sph)")
    p.set_defaults(func=_run)


def _run_scenes(args: argparse.Namespace) -> tuple[str, str]:
    """Run both scenes through their own commands; return their output folders."""
    import contextlib
    import io
    from pathlib import Path

    from soilbin.cli import main
    from soilbin.errors import InputError

    out = Path(args.out)
    dem_out, sph_out = str(out / "dem"), str(out / "sph")
    for command, scene, folder in (("till", args.dem, dem_out),
                                   ("sph-cut", args.sph, sph_out)):
        if not Path(scene).is_file():
            raise InputError(f"--run: scene file {scene!r} for `soilbin {command}` does not "
                             "exist")
        argv = [command, scene, "--out", folder, "--no-progress"]
        sink = io.StringIO()
        with contextlib.redirect_stdout(sink) if args.json else contextlib.nullcontext():
            status = main(argv)
        if status != 0:
            raise InputError(f"--run: `soilbin {' '.join(argv)}` failed (exit status "
                             f"{status}); see its message above")
    return dem_out, sph_out


def _run(args: argparse.Namespace) -> int:
    from soilbin.reports.cut_comparison import compare_cut_folders
    from soilbin.strict_json import json_text

    dem_dir, sph_dir = (args.dem, args.sph) if not args.run else _run_scenes(args)
    result = compare_cut_folders(dem_dir, sph_dir, out_dir=args.out, interval=args.interval,
                                 figure=not args.no_plot)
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
