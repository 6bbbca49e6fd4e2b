"""Run the settling case in LIGGGHTS, when it is installed, for a side-by-side ratio.

soilbin never needs LIGGGHTS; this module writes the case as a LIGGGHTS data file and
input deck (the same settings as :mod:`soilbin.benchcases.settling`), runs it serially or
with ``mpirun -np T``, and reads the loop time and the last thermo row.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

from soilbin.benchcases import settling as case
from soilbin.errors import SoilbinError

DECK = """\
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
processors * * 1
read_data lattice.data
neighbor {skin} bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype {youngs}
fix m2 all property/global poissonsRatio peratomtype {poisson}
fix m3 all property/global coefficientRestitution peratomtypepair 1 {restitution}
fix m4 all property/global coefficientFriction peratomtypepair 1 {friction}
pair_style gran model hertz tangential history limitForce on
pair_coeff * *
timestep {dt}
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix wz all wall/gran model hertz tangential history primitive type 1 zplane 0.0 limitForce on
fix wx0 all wall/gran model hertz tangential history primitive type 1 xplane 0.0 limitForce on
fix wx1 all wall/gran model hertz tangential history primitive type 1 xplane {lx} limitForce on
fix wy0 all wall/gran model hertz tangential history primitive type 1 yplane 0.0 limitForce on
fix wy1 all wall/gran model hertz tangential history primitive type 1 yplane {ly} limitForce on
fix integr all nve/sphere
compute cn all contact/atom
compute cnavg all reduce ave c_cn
variable zcm equal xcm(all,z)
variable zmax equal bound(all,zmax)
thermo_style custom step atoms ke c_cnavg v_zcm v_zmax
thermo {thermo}
thermo_modify lost ignore norm no
compute_modify thermo_temp dynamic yes
run {steps}
"""


@dataclass(frozen=True)
class LiggghtsResult:
    """Throughput and final bed of a LIGGGHTS run of the settling case."""

    particles: int
    steps: int
    ranks: int
    loop_s: float
    particle_steps_per_s: float
    zcm: float
    zmax: float
    coordination: float

    def as_dict(self) -> dict:
        """JSON-ready dictionary."""
        return asdict(self)


def liggghts_available() -> bool:
    """Whether the ``liggghts`` executable is on the PATH."""
    return shutil.which("liggghts") is not None


def require_liggghts(*, ranks: int = 1) -> None:
    """Check that LIGGGHTS (and ``mpirun`` for more than one rank) can be started.

    Called before soilbin's own run too, so that a missing reference is said at once
    rather than after minutes of benchmark.

    Raises
    ------
    SoilbinError
        ``liggghts`` (or, for ``ranks`` > 1, ``mpirun``) is not on the PATH.
    """
    if not liggghts_available():
        raise SoilbinError("LIGGGHTS is not installed (apt-get install -y "
                           "--no-install-recommends liggghts); it is only needed for "
                           "--compare-liggghts")
    if ranks > 1 and shutil.which("mpirun") is None:
        raise SoilbinError(f"mpirun is not on the PATH: LIGGGHTS on {ranks} ranks needs it "
                           "(apt-get install -y openmpi-bin), or use --threads 1")


def write_data_file(path: Path, nx: int) -> None:
    """Write the lattice as a LIGGGHTS ``atom_style granular`` data file."""
    positions = case.lattice_positions(nx, nx)
    lx = nx * case.SPACING
    lines = [f"soilbin settling lattice nx={nx}", "", f"{len(positions)} atoms", "1 atom types",
             "", f"-0.010000 {lx + 0.01:.6f} xlo xhi", f"-0.010000 {lx + 0.01:.6f} ylo yhi",
             f"-0.010000 {case.LAYERS * case.SPACING + 0.10:.6f} zlo zhi", "", "Atoms", ""]
    lines += [f"{i + 1} 1 {2 * case.RADIUS:.6f} {case.DENSITY:.1f} {x:.7f} {y:.7f} {z:.7f}"
              for i, (x, y, z) in enumerate(positions)]
    path.write_text("\n".join(lines) + "\n")


def run_liggghts(nx: int, steps: int = 4000, *, ranks: int = 1) -> LiggghtsResult:
    """Run the settling case in LIGGGHTS and parse its output.

    Raises
    ------
    SoilbinError
        If LIGGGHTS is not installed or its run fails.
    """
    require_liggghts(ranks=ranks)
    lx = nx * case.SPACING
    with tempfile.TemporaryDirectory(prefix="soilbin-liggghts-") as tmp:
        work = Path(tmp)
        write_data_file(work / "lattice.data", nx)
        (work / "in.settle").write_text(DECK.format(
            skin=case.SKIN, youngs=case.YOUNGS, poisson=case.POISSON,
            restitution=case.RESTITUTION, friction=case.FRICTION, dt=case.TIME_STEP, lx=lx,
            ly=lx, thermo=steps, steps=steps))
        command = ["liggghts", "-in", "in.settle", "-log", "none"]
        if ranks > 1:
            command = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks),
                       *command]
        done = subprocess.run(command, cwd=work, capture_output=True, text=True)
        if done.returncode != 0:
            raise SoilbinError(f"LIGGGHTS failed ({done.returncode}): {done.stdout[-500:]}"
                               f"{done.stderr[-500:]}")
        text = done.stdout
    loop = float(re.search(r"Loop time of ([0-9.eE+-]+) on", text).group(1))
    rows = [line.split() for line in text.splitlines()
            if len(line.split()) == 6 and line.split()[0].isdigit()]
    last = [float(v) for v in rows[-1]]
    n = nx * nx * case.LAYERS
    return LiggghtsResult(particles=n, steps=steps, ranks=ranks, loop_s=loop,
                          particle_steps_per_s=n * steps / loop, zcm=last[4], zmax=last[5],
                          coordination=last[3])
