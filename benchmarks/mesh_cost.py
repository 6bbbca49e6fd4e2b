#!/usr/bin/env python3
"""Cost of a triangle-mesh floor against a plane floor under a large bed.

Builds the settling lattice (NX x NX x 14 spheres, default 85 -> 101,150) resting just
above the floor, then times steps with the floor as (a) a plane wall and (b) a mesh plate
of 2 x CELLS^2 triangles (default 71 -> 10,082), everything else equal. Prints the step time of
both and their ratio. Usage: python benchmarks/mesh_cost.py [NX] [CELLS] [STEPS]
"""

import argparse
import time


def step_time(nx: int, cells: int, steps: int, mesh: bool) -> float:
    """Mean wall time of one step [s] with a plane (``mesh`` False) or a mesh floor."""
    from soilbin.benchcases.settling import SKIN, SPACING, TIME_STEP, lattice_positions
    from soilbin.dem.meshes import mesh_plate
    from soilbin.dem.model import DemModelBuilder
    from soilbin.dem.solver import SolverDEM
    from soilbin.materials import ContactPair, Material

    b = DemModelBuilder(no_pull=True)
    b.add_material(Material(name="m", density=2600.0, youngs_modulus=5e6, poisson_ratio=0.3))
    b.set_contact_pair("m", "m", ContactPair(restitution=0.4, static_friction=0.5))
    pos = lattice_positions(nx, nx)
    pos[:, 2] -= pos[:, 2].min() - 0.0051  # bottom layer just above the floor
    side = nx * SPACING
    pos[:, :2] -= side / 2  # centred over the plate (the plate is centred on the origin)
    b.add_spheres(positions=pos, radii=0.005, material="m")
    if mesh:
        plate = mesh_plate(size_x=side, size_y=side, cell_count_x=cells, cell_count_y=cells)
        b.add_wall_mesh(plate, material="m")
    else:
        b.add_wall_plane(point=(0, 0, 0), normal=(0, 0, 1), material="m")
    model, state = b.finalize()
    solver = SolverDEM(model, dt=TIME_STEP, skin=SKIN)
    solver.run(state, steps=3)
    start = time.perf_counter()
    solver.run(state, steps=steps)
    return (time.perf_counter() - start) / steps


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: must be at least 1")
    return value


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Step time of the settling lattice on a plane floor and on a mesh "
        "floor of 2 x CELLS^2 triangles, and their ratio.")
    parser.add_argument("nx", nargs="?", type=_positive, default=85, metavar="NX",
                        help="lattice side: NX x NX x 14 spheres (default 85 -> 101,150)")
    parser.add_argument("cells", nargs="?", type=_positive, default=71, metavar="CELLS",
                        help="mesh cells per side (default 71 -> 10,082 triangles)")
    parser.add_argument("steps", nargs="?", type=_positive, default=20, metavar="STEPS",
                        help="timed steps of each floor (default 20)")
    args = parser.parse_args(argv)
    nx, cells, steps = args.nx, args.cells, args.steps
    plane = step_time(nx, cells, steps, mesh=False)
    meshed = step_time(nx, cells, steps, mesh=True)
    print(f"particles {nx * nx * 14}, triangles {2 * cells * cells}: plane floor "
          f"{plane * 1e3:.1f} ms/step, mesh floor {meshed * 1e3:.1f} ms/step, "
          f"ratio {meshed / plane:.2f}")


if __name__ == "__main__":
    main()
