"""The settling benchmark: a jittered lattice of spheres falls into an open box.

The case of the project's LIGGGHTS/Yade benchmark, rebuilt here exactly: monodisperse
spheres r = 5 mm, rho = 2600 kg/m^3 on a simple-cubic lattice of spacing 11 mm (NX x NY x
14), each centre jittered uniformly by +-0.4 mm with Python's ``random.Random(seed)``
(draws in x, y, z order, particle by particle, x fastest), rounded to 7 decimals as the
LIGGGHTS data file stores them. Floor z = 0 and side walls at x = 0, LX, y = 0, LY.
Hertz-Mindlin with history, E = 5e6 Pa, nu = 0.3, e = 0.4, mu = 0.5, no pull, no rolling
friction; dt = 1.25e-4 s; 4000 steps.
"""

from __future__ import annotations

import random
import time
from dataclasses import asdict, dataclass

import numpy as np

RADIUS = 0.005
DENSITY = 2600.0
SPACING = 0.011
JITTER = 0.0004
LAYERS = 14
YOUNGS = 5e6
POISSON = 0.3
RESTITUTION = 0.4
FRICTION = 0.5
TIME_STEP = 1.25e-4
SKIN = 0.0025


def lattice_side_for(particles: int) -> int:
    """Lattice side NX (= NY) whose NX * NX * 14 is closest to ``particles``."""
    return max(1, round((particles / LAYERS) ** 0.5))


def lattice_positions(nx: int, ny: int, nz: int = LAYERS, seed: int = 12345) -> np.ndarray:
    """Jittered lattice centres of the benchmark, shape (nx*ny*nz, 3) [m]."""
    rng = random.Random(seed)
    out = np.empty((nx * ny * nz, 3))
    i = 0
    for k in range(nz):
        for j in range(ny):
            for ii in range(nx):
                x = SPACING / 2 + ii * SPACING + rng.uniform(-JITTER, JITTER)
                y = SPACING / 2 + j * SPACING + rng.uniform(-JITTER, JITTER)
                z = SPACING / 2 + k * SPACING + rng.uniform(-JITTER, JITTER)
                out[i] = (float(f"{x:.7f}"), float(f"{y:.7f}"), float(f"{z:.7f}"))
                i += 1
    return out


def build_settling(nx: int, ny: int | None = None, *, nz: int = LAYERS, seed: int = 12345,
                   walls: str = "planes", tools=()):
    """Model and initial state of the settling case (Hertz-Mindlin, no pull).

    ``walls="mesh"`` replaces the five plane walls by an open triangle-mesh box of the
    same size (the mesh contact path, for its verification). ``tools``: pairs of
    (TriangleMesh, MeshKinematics) added as moving meshes of the same material (the GPU
    benchmark's blade).

    Returns
    -------
    model : DemModel
    state : DemState
    """
    from soilbin.dem.model import DemModelBuilder
    from soilbin.materials import ContactPair, Material

    ny = nx if ny is None else ny
    lx, ly = nx * SPACING, ny * SPACING
    b = DemModelBuilder(normal_model="hertz_mindlin", no_pull=True)
    b.add_material(Material(name="bench", density=DENSITY, youngs_modulus=YOUNGS,
                            poisson_ratio=POISSON))
    b.set_contact_pair("bench", "bench",
                       ContactPair(restitution=RESTITUTION, static_friction=FRICTION))
    b.add_spheres(positions=lattice_positions(nx, ny, nz, seed), radii=RADIUS, material="bench")
    if walls == "mesh":
        from soilbin.dem.meshes import mesh_box

        b.add_wall_mesh(mesh_box(lower=(0.0, 0.0, 0.0), upper=(lx, ly, (nz + 2) * SPACING),
                                 open_top=True), material="bench")
    else:
        for point, normal in (((0, 0, 0), (0, 0, 1)), ((0, 0, 0), (1, 0, 0)),
                              ((lx, 0, 0), (-1, 0, 0)), ((0, 0, 0), (0, 1, 0)),
                              ((0, ly, 0), (0, -1, 0))):
            b.add_wall_plane(point=point, normal=normal, material="bench")
    for mesh, motion in tools:
        b.add_wall_mesh(mesh, material="bench", motion=motion)
    b.set_domain((-0.05, -0.05, -0.05), (lx + 0.05, ly + 0.05, nz * SPACING + 1.0))
    return b.finalize()


@dataclass(frozen=True)
class SettlingResult:
    """Throughput and final bed of one settling run.

    Attributes
    ----------
    particles, steps, threads : int
        ``steps`` run in all; ``threads`` 0 on the GPU.
    timed_steps : int
        Steps inside ``wall_s``: ``steps - 1``. The first step (the first neighbour list
        and forces) runs untimed, as LIGGGHTS' setup before its "Loop time", which then
        covers all of its own ``steps``: the two rates count the same work.
    wall_s : float
        Wall time of the ``timed_steps`` steps [s] (compilation and the first step
        excluded).
    particle_steps_per_s : float
        particles * timed_steps / wall_s [1/s].
    zcm : float
        Centre-of-mass height at the end [m].
    zmax : float
        Highest particle centre at the end [m].
    coordination : float
        Mean particle-particle contacts per particle at the end [-].
    kinetic_energy : float
        Kinetic energy at the end [J].
    neighbor_builds : int
        Verlet list builds during the run.
    memory_bytes_per_particle : float
        Bytes of the model, state and solver host (NumPy) arrays per particle
        (:func:`memory_bytes`); on ``device="cuda"`` the device copies are not in it.
    """

    particles: int
    steps: int
    timed_steps: int
    threads: int
    wall_s: float
    particle_steps_per_s: float
    zcm: float
    zmax: float
    coordination: float
    kinetic_energy: float
    neighbor_builds: int
    memory_bytes_per_particle: float

    def as_dict(self) -> dict:
        """JSON-ready dictionary."""
        return asdict(self)


def _owners(obj, depth: int, found: dict) -> None:
    """Put the buffer owner of every array among ``obj``'s attributes into ``found``
    (keyed by id), and go ``depth`` levels into attributes that hold more of them."""
    if isinstance(obj, (list, tuple)):
        values = obj
    else:
        values = vars(obj).values() if hasattr(obj, "__dict__") else ()
    for value in values:
        if isinstance(value, np.ndarray):
            while isinstance(value.base, np.ndarray):  # a view counts as its owner
                value = value.base
            found[id(value)] = value
        elif depth > 0 and (isinstance(value, (list, tuple)) or (
                hasattr(value, "__dict__") and not callable(value))):
            _owners(value, depth - 1, found)


def memory_bytes(model, state, solver=None) -> int:
    """Bytes of the distinct host (NumPy) arrays of the model, the state (its neighbour
    list and mesh contacts included) and, when given, the solver's scratch (its spare
    neighbour list, the force pass's own sums, late buffers and block arrays). A buffer
    that several of them view counts once; the kernels' short-lived temporaries are not
    counted, nor are a CUDA solver's device arrays (it holds them only during a run)."""
    found: dict = {}
    for obj in (model, state) if solver is None else (model, state, solver):
        _owners(obj, 2, found)
    return sum(a.nbytes for a in found.values())


def warm_up(threads: int | None = None, device: str = "cpu") -> None:
    """Compile (or load from cache) the kernels on a tiny copy of the case."""
    from soilbin.dem.solver import make_solver

    model, state = build_settling(2, 2, nz=2)
    make_solver(model, device=device, dt=TIME_STEP, skin=SKIN,
                threads=threads if device == "cpu" else None).run(state, steps=3)


def run_settling(nx: int, steps: int = 4000, *, threads: int | None = None,
                 progress: bool = False, device: str = "cpu") -> SettlingResult:
    """Run the settling case with an nx x nx x 14 lattice on ``device`` and time it
    (``steps`` in all, the last ``steps - 1`` timed: see :class:`SettlingResult`)."""
    from soilbin.dem.solver import make_solver

    warm_up(threads, device)
    model, state = build_settling(nx)
    solver = make_solver(model, device=device, dt=TIME_STEP, skin=SKIN,
                         threads=threads if device == "cpu" else None)
    solver.step(state)  # first build and forces outside the timed loop, as LIGGGHTS' setup
    timed = steps - 1
    start = time.perf_counter()
    solver.run(state, steps=timed, progress=progress, description="settling")
    wall = time.perf_counter() - start
    n = model.particle_count
    memory = memory_bytes(model, state, solver)
    return SettlingResult(
        particles=n, steps=steps, timed_steps=timed, threads=getattr(solver, "threads", 0),
        wall_s=wall, particle_steps_per_s=n * timed / wall,
        zcm=float(np.average(state.position[:, 2], weights=model.mass)),
        zmax=float(state.position[:, 2].max()), coordination=state.coordination_number(model),
        kinetic_energy=state.kinetic_energy(model), neighbor_builds=state.neighbors.builds,
        memory_bytes_per_particle=memory / n)
