"""The settling benchmark reproduces the bed LIGGGHTS and Yade produce (shared/bench).

Golden figures: ``shared/bench/README.md`` of the project, measured with LIGGGHTS 3.8.0 on
2026-12-12 (10,206 particles, 4000 steps): mean contacts per particle 4.72, centre-of-mass
height 0.05457 m. The two engines agree with each other to 0.2 %.
"""

import pytest

from soilbin.benchcases.settling import run_settling

LIGGGHTS_10K = {"coordination": 4.72, "zcm": 0.05457}


@pytest.mark.slow
def test_settled_bed_matches_liggghts():
    # the comparison needs the whole case (0.5 s); it takes about 15-30 s on 2 cores
    result = run_settling(27, 4000)
    # 1 %: the tolerance (the two reference engines agree to 0.2 %)
    assert result.zcm == pytest.approx(LIGGGHTS_10K["zcm"], rel=0.01)
    assert result.coordination == pytest.approx(LIGGGHTS_10K["coordination"], rel=0.01)


def test_memory_count_takes_each_buffer_once_and_the_solver_scratch():
    """The benchmarks' memory per particle: a buffer viewed twice counts once, and the
    solver's scratch (its spare neighbour list, own sums) is in it."""
    from types import SimpleNamespace

    import numpy as np

    from soilbin.benchcases.settling import SKIN, TIME_STEP, build_settling, memory_bytes
    from soilbin.dem.solver import make_solver

    a = np.zeros(100)
    shared = SimpleNamespace(a=a, view=a[:10], again=a.view(), other=np.zeros(7))
    assert memory_bytes(shared, SimpleNamespace()) == a.nbytes + 7 * 8

    model, state = build_settling(4, 4, nz=2)
    solver = make_solver(model, dt=TIME_STEP, skin=SKIN, threads=1)
    solver.run(state, steps=600)  # free fall: the list is built again
    assert state.neighbors.builds > 1
    alone = memory_bytes(model, state)
    assert alone >= state.position.nbytes + state.neighbors.history.nbytes + model.radius.nbytes
    spare = solver._spare
    assert spare is not None and spare is not state.neighbors
    with_solver = memory_bytes(model, state, solver)
    assert with_solver >= alone + spare.index.nbytes + spare.history.nbytes
