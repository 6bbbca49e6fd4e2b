#!/usr/bin/env python3
"""Balance of the force-pass blocks: equal-count cut against the solver's time-balanced cut.

Runs the settling case on one thread and, at a few steps, times the force pass of each of
the two blocks alone (process CPU time, best of 5 x 10 calls; the second block includes
its late rows and their second pass). The larger of the two is what a two-thread force
pass would take on two free cores, so ``one block / max(two blocks)`` is its ideal
speed-up; this can be measured on a loaded machine, where two-thread wall times cannot.
Usage:

    NUMBA_NUM_THREADS=1 python benchmarks/force_blocks.py [--size 27]
                                                           [--steps 300 600 1000 2000 4000]
"""

import argparse
import time

import numpy as np


def block_cost(model, state, solver, lo: int, hi: int) -> float:
    """Best CPU time of the force pass over particles lo:hi as one block [ms]."""
    from soilbin.dem import kernels_cpu
    from soilbin.dem.neighbors import late_particles_for

    n, nb = model.particle_count, state.neighbors
    # an empty block before lo:hi, so that its first rows are late as in the full cut
    block_start = np.array([lo, lo, hi], np.int64)
    late = late_particles_for(nb, block_start)
    args = (state.position, state.velocity, state.angular_velocity, model.radius, model.mass,
            model.inertia, model.gravity_mass, model.material, model.pair_table,
            nb.history_start, nb.partner, nb.history.copy(), model.wall_point, model.wall_normal,
            model.wall_velocity, model.wall_material, state.wall_history.copy(), model.gravity,
            model.no_pull, solver.dt, block_start,
            late.flag, late.slot, late.particles, late.start, late.buffer,
            np.zeros((n, 6)), solver._wall_near, np.zeros((n, 3)), np.zeros((n, 3)),
            np.zeros(2, np.int64))
    force_pass = kernels_cpu.force_pass(model.normal_model, model.rolling_model,
                                        nb.width)
    force_pass(*args)
    best = np.inf
    for _ in range(5):
        start = time.process_time()
        for _ in range(10):
            force_pass(*args)
        best = min(best, (time.process_time() - start) / 10)
    return 1e3 * best


def main() -> None:
    from soilbin.benchcases.settling import SKIN, TIME_STEP, build_settling
    from soilbin.dem.solver import SolverDEM

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=27, help="lattice side NX (NX*NX*14 particles)")
    p.add_argument("--steps", type=int, nargs="+", default=[300, 600, 1000, 2000, 4000])
    args = p.parse_args()
    model, state = build_settling(args.size)
    solver = SolverDEM(model, dt=TIME_STEP, skin=SKIN, threads=1)
    solver._blocks = 2  # the two-thread cut, made at each build from the blocks' times
    n = model.particle_count
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} {n} particles")
    print("step one_block_ms equal_cut equal_max_ms balanced_cut balanced_max_ms "
          "ideal_speedup_equal ideal_speedup_balanced")
    done = 0
    for target in args.steps:
        solver.run(state, steps=target - done)
        done = target
        whole = block_cost(model, state, solver, 0, n)
        equal = (n + 1) // 2
        balanced = int(solver._block_start[1])
        worst = {cut: max(block_cost(model, state, solver, 0, cut),
                          block_cost(model, state, solver, cut, n))
                 for cut in (equal, balanced)}
        print(f"{target} {whole:.3f} {equal} {worst[equal]:.3f} {balanced} "
              f"{worst[balanced]:.3f} {whole / worst[equal]:.2f} {whole / worst[balanced]:.2f}",
              flush=True)


if __name__ == "__main__":
    main()
