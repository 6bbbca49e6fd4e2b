"""``soilbin sph-cut``: a rigid rotary blade cutting elasto-plastic SPH soil."""

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``sph-cut`` command."""
    p = subparsers.add_parser(
        "sph-cut", help="SPH soil cut by a rigid rotary blade (energy, forces, velocities)",
        description="Run a single-blade soil-cutting simulation with elasto-plastic SPH "
        "(Drucker-Prager or MAT 147 soil, penalty contact with Coulomb friction). Without "
        "SCENE.toml the documented default scene runs (src/soilbin/sph/data/default_scene.toml"
        ": IT245 blade, 10 mm spacing, 100 mm depth, 800 m/h, 110 r/min). Writes "
        "timeseries.csv, summary.json and a VTK series (ParaView) to --out.")
    p.add_argument("scene", nargs="?", default=None, metavar="SCENE.toml",
                   help="scene file (see docs/sph.md); default: the built-in scene")
    p.add_argument("--scale", choices=("tiny", "default"), default="default",
                   help="tiny: 20 mm spacing and 0.25 s (a couple of minutes); "
                   "default: the scene as written")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", metavar="DIR", default="sph-cut-out",
                   help="output folder (default: ./sph-cut-out)")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu",
                   help="run on the CPU (default) or an NVIDIA GPU (numba-cuda)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from soilbin.config import load_toml, validate
    from soilbin.sph.scene import CutScene, build_cut, scaled_scene
    from soilbin.strict_json import json_text

    if args.scene is None:
        import tomllib
        from importlib import resources

        text = resources.files("soilbin.sph").joinpath("data", "default_scene.toml")
        scene = validate(CutScene, tomllib.loads(text.read_text("utf-8")),
                         source="default_scene.toml")
        base = None
    else:
        scene = load_toml(args.scene, CutScene)
        base = Path(args.scene).resolve().parent
    scene = scaled_scene(scene, scale=args.scale)
    if scene.run.threads is not None:
        from soilbin.numba_setup import set_thread_count

        set_thread_count(scene.run.threads)
    from soilbin.sph.cutting import run_cut

    out = Path(args.out)
    setup = build_cut(scene, base=base, device=args.device)
    summary, _ = run_cut(setup, scene=scene, out_dir=out,
                         progress=not args.no_progress and sys.stderr.isatty())
    data = summary.as_dict()
    if args.json:
        print(json_text(data, indent=2, sort_keys=True))
    else:
        print(f"soil particles        {summary.particles}")
        print(f"steps                 {summary.steps} ({summary.simulated_s:.3f} s simulated, "
              f"{summary.wall_s:.1f} s wall)")
        print(f"blade work            {summary.blade_work_J:.4g} J")
        print(f"plastic work          {summary.plastic_work_J:.4g} J")
        print(f"kinetic energy (end)  {summary.kinetic_energy_J:.4g} J")
        print(f"mean blade force      {summary.mean_blade_force_N:.4g} N")
        print(f"energy balance error  {100 * summary.energy_balance_residual:.2f} %")
        if summary.lost_particles:
            print(f"lost over the walls   {summary.lost_particles} particles, "
                  f"{summary.lost_energy_J:.4g} J")
        print(f"time series           {summary.timeseries_csv}")
    return 0
