"""``soilbin bench``: the settling benchmark, optionally side by side with LIGGGHTS."""

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bench`` command."""
    p = subparsers.add_parser(
        "bench", help="throughput benchmarks (particle-steps per second)",
        description="Throughput benchmarks. 'settle' is the LIGGGHTS/Yade settling case: "
        "a jittered lattice of r = 5 mm spheres falls into an open box (Hertz-Mindlin, "
        "dt = 1.25e-4 s).")
    sub = p.add_subparsers(dest="bench_case", metavar="CASE", required=True)
    s = sub.add_parser("settle", help="the LIGGGHTS/Yade settling case",
                       description="Run the settling case and print particle-steps per second "
                       "and wall time (of all steps but the first, which runs untimed as "
                       "LIGGGHTS' setup does: JSON 'timed_steps'), the final bed "
                       "(centre-of-mass height, coordination) and the bytes per particle of "
                       "the host (NumPy) arrays (on --device cuda the device copies are not "
                       "counted). "
                       "The case is the project's LIGGGHTS/Yade settling benchmark, rebuilt "
                       "by soilbin.benchcases.settling; the measured figures, soilbin's "
                       "beside LIGGGHTS', are in benchmarks/RESULTS.md of the repository.")
    s.add_argument("--particles", type=int, default=10206,
                   help="particle count, rounded to NX*NX*14 (default 10206, NX = 27)")
    s.add_argument("--steps", type=int, default=4000, help="time steps (default 4000 = 0.5 s)")
    s.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    s.add_argument("--device", choices=("cpu", "cuda"), default="cpu",
                   help="run on the CPU (default) or an NVIDIA GPU (numba-cuda)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--compare-liggghts", action="store_true",
                   help="also run LIGGGHTS on the same case in this invocation (mpirun with "
                   "as many ranks as threads) and print the ratio")
    s.set_defaults(func=_settle)


def _settle(args: argparse.Namespace) -> int:
    from soilbin.benchcases.settling import lattice_side_for, run_settling
    from soilbin.errors import InputError
    from soilbin.numba_setup import check_thread_count
    from soilbin.strict_json import json_text

    if args.particles < 14 or args.steps < 2:
        raise InputError(f"--particles {args.particles} / --steps {args.steps}: need at least 14 "
                         "particles and 2 steps")
    check_thread_count(args.threads, name="--threads")
    nx = lattice_side_for(args.particles)
    if args.compare_liggghts:
        import numba

        from soilbin.benchcases.liggghts import require_liggghts

        # as many ranks as soilbin will have threads; said before soilbin's own run
        planned = 1 if args.device == "cuda" else (args.threads or numba.get_num_threads())
        require_liggghts(ranks=planned)
    ours = run_settling(nx, args.steps, threads=args.threads, progress=not args.json,
                        device=args.device)
    out = ours.as_dict()
    if args.compare_liggghts:
        from soilbin.benchcases.liggghts import run_liggghts

        ref = run_liggghts(nx, args.steps, ranks=max(1, ours.threads))
        out["liggghts"] = ref.as_dict()
        out["ratio_to_liggghts"] = ours.particle_steps_per_s / ref.particle_steps_per_s
    if args.json:
        print(json_text(out, indent=2))
        return 0
    on = f"{ours.threads} threads" if args.device == "cpu" else "GPU"
    print(f"soilbin  {ours.particles} particles x {ours.steps} steps, {on}: "
          f"{ours.particle_steps_per_s:.3g} particle-steps/s ({ours.wall_s:.2f} s for the last "
          f"{ours.timed_steps}), zcm {ours.zcm:.5f} m, coordination {ours.coordination:.3f}, "
          f"{ours.memory_bytes_per_particle:.0f} B/particle in host arrays")
    if args.compare_liggghts:
        ref = out["liggghts"]
        print(f"LIGGGHTS {ref['particles']} particles x {ref['steps']} steps, {ref['ranks']} "
              f"ranks: {ref['particle_steps_per_s']:.3g} particle-steps/s ({ref['loop_s']:.2f} s),"
              f" zcm {ref['zcm']:.5f} m, coordination {ref['coordination']:.3f}")
        print(f"ratio soilbin / LIGGGHTS: {out['ratio_to_liggghts']:.3g}")
    return 0
