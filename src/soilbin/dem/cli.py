"""``soilbin demo``: contact-law verification, then a small settling bed for ParaView."""

import argparse

DEMO_OUTPUT_FILES = ("particles.pvd", "walls.vtu")
"""Files ``soilbin demo`` writes in ``--out`` (removed before a new demo writes there)."""
DEMO_OUTPUT_PATTERNS = ("particles_*.vtu",)
"""Its numbered particle frames."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` command."""
    p = subparsers.add_parser(
        "demo", help="verification table and a small settling bed (writes VTU/PVD)",
        description="Runs the DEM contact-law checks (those of soilbin verify), then "
        "settles a bed of r = 5 mm spheres in a box and writes it for ParaView "
        "(OUT/particles.pvd, and the box's walls OUT/walls.vtu). Prints a summary. "
        "A rerun into the same OUT replaces the earlier demo's files (particles.pvd, "
        "particles_*.vtu, walls.vtu); other files there stay.")
    p.add_argument("--out", default="soilbin-demo", help="output folder (default soilbin-demo)")
    p.add_argument("--particles", type=int, default=2016,
                   help="particle count, rounded to NX*NX*14 (default 2016)")
    p.add_argument("--steps", type=int, default=4000, help="time steps of 1.25e-4 s (4000)")
    p.add_argument("--frames", type=int, default=20,
                   help="particle snapshots (VTU) after the initial one: at every "
                   "(STEPS // FRAMES)-th step (every step when FRAMES > STEPS), and at the "
                   "last step when it is not one of those (default 20: with STEPS 4000, "
                   "steps 0, 200, ..., 4000)")
    p.add_argument("--threads", type=int, default=None,
                   help="CPU threads, 1 to the number of cores Numba sees (default: all)")
    p.add_argument("--skip-verify", action="store_true", help="skip the verification table")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from soilbin.benchcases.settling import SKIN, TIME_STEP, build_settling, lattice_side_for
    from soilbin.dem.solver import SolverDEM
    from soilbin.dem.vtk_output import StateVtkWriter
    from soilbin.errors import InputError
    from soilbin.numba_setup import check_thread_count
    from soilbin.outdir import prepare_output_dir, remove_previous_outputs
    from soilbin.strict_json import json_text

    for flag, value, least in (("--particles", args.particles, 14),
                               ("--steps", args.steps, 1), ("--frames", args.frames, 1)):
        if value < least:
            raise InputError(f"{flag} {value}: must be at least {least}")
    # before the table and the removal of the earlier demo
    check_thread_count(args.threads, name="--threads")
    # before the verification table: a folder that cannot take the bed is said at once
    out = prepare_output_dir(args.out, what="--out")
    summary: dict = {}
    if not args.skip_verify:
        from soilbin.verification import dem_checks, run_checks
        from soilbin.verification.cli import print_table

        results = run_checks(dem_checks.CHECKS)
        if not args.json:
            print_table(results)
        summary["verification"] = {"passed": sum(r.passed for r in results),
                                   "failed": sum(not r.passed for r in results)}
    # the earlier demo's files only (its .pvd would be continued, its frames would stay);
    # removed here, after the table, so an interrupted table keeps them
    remove_previous_outputs(out, names=DEMO_OUTPUT_FILES, patterns=DEMO_OUTPUT_PATTERNS)
    model, state = build_settling(lattice_side_for(args.particles))
    solver = SolverDEM(model, dt=TIME_STEP, skin=SKIN, threads=args.threads)
    snapshot = StateVtkWriter(model, out)
    snapshot(state)
    start = time.perf_counter()
    every = max(1, args.steps // args.frames)
    solver.run(state, steps=args.steps, callback=snapshot, callback_every=every,
               progress=not args.json, description="settling")
    if args.steps % every:  # the settled bed is the frame that matters most
        snapshot(state)
    wall = time.perf_counter() - start
    n = model.particle_count
    summary.update({
        "particles": n, "steps": args.steps, "simulated_s": state.time, "wall_s": wall,
        "particle_steps_per_s": n * args.steps / wall, "threads": solver.threads,
        "time_step_s": solver.dt, "critical_time_step_s": solver.critical_dt.seconds,
        "zcm_m": float(np.average(state.position[:, 2], weights=model.mass)),
        "coordination": state.coordination_number(model),
        "kinetic_energy_J": state.kinetic_energy(model),
        "paraview_file": str(snapshot.particles.collection.path),
        "walls_file": str(snapshot.walls) if snapshot.walls is not None else None,
    })
    if args.json:
        print(json_text(summary, indent=2))
    else:
        print(f"settled {n} spheres for {state.time:.3g} s in {wall:.1f} s "
              f"({summary['particle_steps_per_s']:.3g} particle-steps/s, {solver.threads} "
              f"threads); centre of mass at {summary['zcm_m'] * 1000:.2f} mm, "
              f"{summary['coordination']:.2f} contacts per particle, kinetic energy "
              f"{summary['kinetic_energy_J']:.3g} J")
        walls = f" (walls: {summary['walls_file']})" if summary["walls_file"] else ""
        print(f"open in ParaView: {summary['paraview_file']}{walls}")
    failed = summary.get("verification", {}).get("failed", 0)
    return 1 if failed else 0
