#!/usr/bin/env python3
"""Scaling of the CPU solver with the particle count: the settling case, soilbin only.

Prints one line per case: particles, threads, steps, particle-steps per second (time-stepping
loop, compilation and the first step excluded), memory per particle (model, state and
neighbour-list arrays), neighbour builds. No LIGGGHTS run: for the same-run comparison use
``run_settling.py``. ``--json FILE`` is rewritten (atomically, strict JSON) after every
row, so a run cut off keeps the rows it finished. Usage:

    python benchmarks/scaling.py [--sizes 27 85 267] [--threads 1 2] [--steps 600]
                                 [--json FILE] [--settled [--warmup 100]]

Lattice side NX gives NX*NX*14 particles: 27 -> 10,206; 85 -> 101,150; 267 -> 998,046.

The first 600 steps are free fall and the first contacts. ``--settled`` measures a settled
bed instead (what a soil bin is): the 10k bed after the case's 4000 steps, tiled T x T side
by side in a box T times as wide; ``--sizes`` are then the tile counts T (1 -> 10,206;
3 -> 91,854; 10 -> 1,020,600). Each run first takes ``--warmup`` steps (the contact
histories build up again: the tiles start with an empty list), then times ``--steps``:

    python benchmarks/scaling.py --settled --sizes 1 3 10 --steps 200
"""

import argparse
import sys
import time

import numpy as np

from soilbin.atomic import write_text_atomic
from soilbin.benchcases.settling import (
    SKIN,
    SPACING,
    TIME_STEP,
    build_settling,
    memory_bytes,
    run_settling,
    warm_up,
)
from soilbin.errors import InputError
from soilbin.outdir import check_output_file
from soilbin.strict_json import json_text

SETTLED_SIDE = 27
"""Lattice side of the settled bed that ``--settled`` tiles (10,206 particles)."""


def settled_bed(steps: int = 4000):
    """The state of the 10k settling case after ``steps`` steps (one thread)."""
    from soilbin.dem.solver import make_solver

    model, state = build_settling(SETTLED_SIDE)
    make_solver(model, dt=TIME_STEP, skin=SKIN, threads=1).run(state, steps=steps)
    return state


def run_tiled(bed, tiles: int, steps: int, threads: int, warmup: int) -> dict:
    """Time ``steps`` steps of ``bed`` tiled ``tiles`` x ``tiles`` (after ``warmup``)."""
    from soilbin.dem.solver import make_solver

    warm_up(threads)
    model, state = build_settling(SETTLED_SIDE * tiles)
    side = SETTLED_SIDE * SPACING
    offsets = [np.array([tx * side, ty * side, 0.0]) for ty in range(tiles)
               for tx in range(tiles)]
    state.position[:] = np.concatenate([bed.position + o for o in offsets])
    state.velocity[:] = np.concatenate([bed.velocity] * len(offsets))
    state.angular_velocity[:] = np.concatenate([bed.angular_velocity] * len(offsets))
    solver = make_solver(model, dt=TIME_STEP, skin=SKIN, threads=threads)
    solver.run(state, steps=warmup)
    builds = state.neighbors.builds
    start = time.perf_counter()
    solver.run(state, steps=steps)
    wall = time.perf_counter() - start
    n = model.particle_count
    memory = memory_bytes(model, state, solver)
    return {"particles": n, "threads": solver.threads, "steps": steps, "wall_s": wall,
            "particle_steps_per_s": n * steps / wall, "memory_bytes_per_particle": memory / n,
            "neighbor_builds": state.neighbors.builds - builds,
            "coordination": state.coordination_number(model)}


def write_rows(path: str | None, rows: list) -> None:
    """Write the rows so far to ``path`` (if given): atomically, strict JSON."""
    if path:
        write_text_atomic(path, json_text(rows, indent=2))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=None,
                   help="lattice sides (default 27 85 267), or with --settled tile counts "
                        "(default 1 3 10)")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--json", default=None,
                   help="also write the rows to this JSON file (after each row)")
    p.add_argument("--settled", action="store_true",
                   help="tile the settled 10k bed (--sizes are tile counts) instead of "
                        "timing the first steps of a lattice")
    p.add_argument("--warmup", type=int, default=100,
                   help="--settled: steps before the timed ones [-]")
    args = p.parse_args(argv)
    if args.sizes is None:
        args.sizes = [1, 3, 10] if args.settled else [27, 85, 267]
    rows: list = []
    try:  # an unwritable --json is said now, not after the first case's minutes
        if args.json:  # checked without touching an earlier file of that name
            check_output_file(args.json, what="--json", purpose="the rows", writable=True)
    except InputError as err:
        print(f"scaling.py: {err}", file=sys.stderr)
        return 2
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}")
    print("particles threads steps particle_steps_per_s bytes_per_particle neighbor_builds")
    if args.settled:
        bed = settled_bed()
        for tiles in args.sizes:
            for threads in args.threads:
                r = run_tiled(bed, tiles, args.steps, threads, args.warmup)
                rows.append(r)
                write_rows(args.json, rows)
                print(f"{r['particles']} {r['threads']} {r['steps']} "
                      f"{r['particle_steps_per_s']:.3g} {r['memory_bytes_per_particle']:.0f} "
                      f"{r['neighbor_builds']}", flush=True)
        args.sizes = []
    for nx in args.sizes:
        for threads in args.threads:
            r = run_settling(nx, args.steps, threads=threads)
            rows.append(r.as_dict())
            write_rows(args.json, rows)
            print(f"{r.particles} {r.threads} {r.steps} {r.particle_steps_per_s:.3g} "
                  f"{r.memory_bytes_per_particle:.0f} {r.neighbor_builds}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
