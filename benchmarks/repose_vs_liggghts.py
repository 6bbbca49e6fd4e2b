"""Cross-engine check: the lifting-cylinder repose test in soilbin and in LIGGGHTS 3.8.

Both engines run the same scene, the same particles and the same schedule:

- single spheres of radius 6 mm (reference template (a)) only, in both engines (the
  clump templates would need LIGGGHTS' multisphere fix, not used here);
- Hertz-Mindlin with restitution damping and tangential history, type A rolling friction
  (soilbin ``normal_model = "hertz_mindlin"``, ``rolling_model = "constant_torque"``;
  LIGGGHTS ``model hertz tangential history rolling_friction cdt``), no tensile clip in
  either (soilbin ``no_pull = False``, LIGGGHTS ``limitForce`` off, its default);
- Table 6 contacts (soil-soil e 0.402, mu 0.621, mu_r 0.078; soil-65Mn e 0.508, mu 0.401,
  mu_r 0.200), soil G = 1e7 Pa (E = 2.72e7 Pa), nu = 0.36, 2600 kg/m^3; 65Mn
  E = 2.054e11 Pa, nu = 0.3 (LIGGGHTS needs ``hard_particles yes`` above 1e9 Pa);
- the same initial positions (soilbin's factory fill of the repose runner,
  ``repose._fill_column``, same seed, written to the LIGGGHTS data file to 1 nm), at rest;
- the same plane plate at z = 0 (soilbin ``add_wall_plane``, LIGGGHTS ``primitive
  zplane``), the same cylinder mesh (``mesh_cylinder``, 48 segments, as tall as the
  repose runner's fill guide, ``max(height, column + 20 mm)``, written as ASCII STL for
  ``fix mesh/surface``), both of the plate material;
- the same time step (40 % of soilbin's critical step, which LIGGGHTS'
  ``check/timestep/gran`` reports as 40 % of the Rayleigh time), gravity 9.81 m/s^2;
- the same fixed schedule: the column settles inside the cylinder until ``--lift-start``
  (default 1.5 s; both columns are at rest by ~0.4 s), then the cylinder rises at
  ``lift_speed`` (50 mm/s; soilbin ``KinematicsTranslation(start_time=...)`` in one
  model, LIGGGHTS ``fix move/mesh ... linear``) until ``--end-time`` (default 7 s), the
  same whole number of steps in both.

soilbin is run through its DEM API with that schedule (one model, no stage change), not
through ``run_repose_test``: the runner's settle loop never ends for these spheres (the
fill did not settle by 20 s at 1000 spheres: mean kinetic energy 1.2e-7 J per particle,
largest displacement 0.56 mm per 0.05 s, measured 2026-12-12), and LIGGGHTS has no such
loop. Both heaps are measured by the same function (``measure_heap_profile``, 8 sectors,
20 %-80 % band) from the final sphere centres (LIGGGHTS: ``write_dump``), on the spheres
within the plate's radius. Both engines record, every 0.05 s, the translational and
rotational kinetic energy, the highest sphere centre and the centre-of-mass height
(soilbin ``thermo.csv``, LIGGGHTS ``log.liggghts``).

Known differences of the contact laws (the sources: LIGGGHTS-PUBLIC
``rolling_model_cdt.h``, ``tangential_model_history.h``; soilbin
``dem/contact/rolling.py``, ``tangential.py``):

- **Rolling torque magnitude.** LIGGGHTS cdt: M = -mu_r F_n R* w_rel/|w_rel| with the
  *whole* relative angular velocity, then the component along the normal removed, so
  |M| = mu_r F_n R* |w_roll|/|w_rel|: smaller when the pair also twists about the
  normal. soilbin: M = -mu_r F_n R* w_roll/|w_roll| (twist removed first), always the
  full mu_r F_n R*. Same R* (R1 R2/(R1 + R2); R on a wall, LIGGGHTS R - delta/2), same
  F_n (the elastic Hertz force), same sign convention.
- **Tangential history.** LIGGGHTS adds v_t dt, then projects the spring onto the
  tangent plane (it shortens as the contact turns); soilbin rotates it into the plane
  keeping its length, then adds v_t dt. Same k_t = 8 G* sqrt(R* delta) on the whole
  spring, same damping 2 sqrt(5/6) |beta| sqrt(k_t m*) only while sticking, same Coulomb
  rescale; LIGGGHTS limits by mu |F_n| (a pulling damper still gives friction), soilbin
  by mu max(F_n, 0).
- Mesh contact: LIGGGHTS' own edge/corner handling against soilbin's triangle/edge/vertex
  search (same STL).

Usage::

    python benchmarks/repose_vs_liggghts.py [--count 1000] [--seed 0] [--end-time 7]
        [--engine both|soilbin|liggghts] [--soilbin-rolling constant_torque|liggghts_cdt]
        [--out DIR] [--json out.json]

``--soilbin-rolling liggghts_cdt`` runs soilbin with LIGGGHTS' cdt torque magnitude
(``dem/contact/rolling.py``, ``ROLLING_CDT_LIGGGHTS``: the first difference listed above
removed; the wall lever R - delta/2 is not matched, a factor 1 - delta/(2R)); the
LIGGGHTS deck is the same either way.

The LIGGGHTS box reaches above the cylinder's final height, so its height depends on
``--end-time``. A LIGGGHTS run repeats to the bit (seed 0, 7 s, twice: 20.448486 deg), but
runs with different end times (decks that differ only in the box height and the run
length; most likely the binning differs) are, a heap being chaotic, different
trajectories (measured 2026-12-17, 3000 spheres: the angle at
6.5 s was 20.68 / 21.28 deg in the 7 s / 12 s runs of seed 0, 21.50 / 19.55 deg for seed
2). soilbin's trajectory does not depend on the end time (the 7 s and 12 s runs give the
same snapshot angles up to 7 s, seeds 0-2).

The issue's tolerance is 1.5 deg between the two angles. Results: ``docs/validation.md``,
"Cross-engine check against LIGGGHTS (lifting cylinder)".
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from soilbin.errors import InputError

LIFT_START = 1.5
"""When the cylinder starts to rise [s] (both engines; the column is at rest by ~0.4 s)."""

END_TIME = 7.0
"""End of both runs [s]."""

TOLERANCE_DEG = 1.5

THERMO_INTERVAL = 0.05
"""Both engines: interval of the energy / height record [s]."""

SNAPSHOT_RECORDS = 10
"""Both engines: sphere positions every this many records (0.5 s) after the lift start,
each measured as the final heap (``angle_history``: how the angle creeps)."""

DECK = """\
# soilbin cross-engine check: lifting-cylinder repose test (written by
# benchmarks/repose_vs_liggghts.py)
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
hard_particles yes
processors * * 1
read_data heap.data
neighbor {skin} bin
neigh_modify delay 0
# type 1 soil, type 2 plate/cylinder (65Mn)
fix m1 all property/global youngsModulus peratomtype {e_soil} {e_plate}
fix m2 all property/global poissonsRatio peratomtype {nu_soil} {nu_plate}
fix m3 all property/global coefficientRestitution peratomtypepair 2 {e_pairs}
fix m4 all property/global coefficientFriction peratomtypepair 2 {mu_pairs}
fix m5 all property/global coefficientRollingFriction peratomtypepair 2 {mr_pairs}
pair_style gran {gm}
pair_coeff * *
timestep {dt}
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix cyl all mesh/surface file cylinder.stl type 2
fix walls all wall/gran {gm} mesh n_meshes 1 meshes cyl
fix floor all wall/gran {gm} primitive type 2 zplane 0.0
fix integr all nve/sphere
fix ts all check/timestep/gran {thermo} 0.25 0.25
compute rke all erotate/sphere
variable zmax equal bound(all,zmax)
variable zcm equal xcm(all,z)
variable t equal time
thermo_style custom step v_t atoms ke c_rke v_zmax v_zcm
thermo {thermo}
thermo_modify lost ignore norm no
run {fill_steps}
fix lift all move/mesh mesh cyl linear 0.0 0.0 {lift_speed}
dump snap all custom {snap} snap_*.dump id type x y z radius
run {lift_steps}
write_dump all custom final.dump id type x y z radius
"""


def pairs(soil_soil: float, soil_plate: float) -> str:
    """A 2 x 2 peratomtypepair matrix (type 1 soil, type 2 plate; plate-plate unused)."""
    return f"{soil_soil} {soil_plate} {soil_plate} {soil_plate}"


SOILBIN_ROLLING = ("constant_torque", "liggghts_cdt")
"""soilbin rolling laws of the check (``--soilbin-rolling``): type A, or LIGGGHTS' cdt."""


def cross_engine_config(*, count: int, seed: int, rolling_model: str = "constant_torque"):
    """The soilbin repose configuration of the check (lengths scaled as the presets).

    ``rolling_model`` is soilbin's rolling law; it changes neither the time step, the
    fill nor the LIGGGHTS deck.
    """
    from soilbin.labtests.config import ReposeTestConfig

    f = (count / 3000.0) ** (1.0 / 3.0)
    return ReposeTestConfig.model_validate({
        "setup": "lifting_cylinder", "particle_count": count, "seed": seed,
        "normal_model": "hertz_mindlin", "rolling_model": rolling_model,
        "mix": {"templates": ["single"], "fractions": [1.0]},
        "plate_diameter_mm": 500.0 * f,
        "cylinder": {"inner_diameter_mm": 180.0 * f, "height_mm": 300.0 * f,
                     "lift_height_mm": 300.0 * f, "lift_speed_mm_per_s": 50.0},
        "soil_soil": {"restitution": 0.402, "static_friction": 0.621,
                      "rolling_friction": 0.078},
        "soil_plate": {"restitution": 0.508, "static_friction": 0.401,
                       "rolling_friction": 0.200}})


def youngs(material) -> float:
    """E = 2 G (1 + nu) [Pa]."""
    return 2.0 * material.shear_modulus * (1.0 + material.poisson_ratio)


def write_stl(path: Path, mesh) -> None:
    """Write a TriangleMesh as ASCII STL."""
    v, t = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    lines = ["solid cylinder"]
    for a, b, c in t:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        n = n / (np.linalg.norm(n) or 1.0)
        lines.append(f"facet normal {n[0]:.6e} {n[1]:.6e} {n[2]:.6e}")
        lines.append("outer loop")
        for k in (a, b, c):
            lines.append(f"vertex {v[k, 0]:.7e} {v[k, 1]:.7e} {v[k, 2]:.7e}")
        lines += ["endloop", "endfacet"]
    lines.append("endsolid cylinder")
    path.write_text("\n".join(lines) + "\n")


def measure(centres, radii, config, plate_radius: float) -> dict:
    """The particle-based angle as the repose runner measures it."""
    from soilbin.labtests.heap_profile import measure_heap_profile

    keep = np.hypot(centres[:, 0], centres[:, 1]) <= plate_radius
    p = measure_heap_profile(centres=centres[keep], radii=radii[keep], axis=(0.0, 0.0), z0=0.0,
                             sector_count=config.sector_count,
                             toe_fraction=config.toe_fraction,
                             apex_fraction=config.apex_fraction)
    return {"angle_deg": math.degrees(p.angle), "spread_deg": math.degrees(p.spread),
            "heap_height_mm": p.height * 1e3, "on_plate": int(keep.sum())}


def measure_or_refusal(centres, radii, config, plate_radius: float) -> dict:
    """:func:`measure`, or ``angle_deg = None`` and the reason when the heap is refused."""
    try:
        return measure(centres, radii, config, plate_radius)
    except InputError as exc:
        return {"angle_deg": None, "error": str(exc)}


def read_dump(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres [m] and radii [m] of the last snapshot of a LIGGGHTS custom dump."""
    text = path.read_text().splitlines()
    start = max(i for i, line in enumerate(text) if line.startswith("ITEM: ATOMS"))
    columns = text[start].split()[2:]
    rows = np.array([[float(v) for v in line.split()] for line in text[start + 1:]
                     if line.strip()])
    rows = rows[np.argsort(rows[:, columns.index("id")])]
    xyz = [columns.index(k) for k in ("x", "y", "z")]
    return rows[:, xyz], rows[:, columns.index("radius")]


def run_liggghts_heap(config, *, dt: float, lift_start: float, end_time: float,
                      out_dir: Path | None = None) -> dict:
    """Run the scene in LIGGGHTS with a fixed schedule and measure its heap.

    The column settles until ``lift_start`` [s]; the cylinder then rises at the lift speed
    until ``end_time`` [s] (as soilbin's, it keeps rising once clear of the heap).
    """
    from soilbin.dem.meshes import mesh_cylinder
    from soilbin.labtests.repose import _fill_column

    if shutil.which("liggghts") is None:
        raise SystemExit("liggghts is not on the PATH")
    count = config.resolved_particle_count
    radius = 0.5 * config.cylinder.inner_diameter
    fill, column = _fill_column(config, count=count, radius=radius, base_z=0.0)
    cyl_height = max(config.cylinder.height, column + 0.02)
    radii = np.asarray([t.sphere_radii[0] for t in _templates(config)])[fill.template_ids]
    r_sphere = float(np.max(radii))
    plate_r = 0.5 * config.plate_diameter
    half = 2.0 * plate_r
    lift_steps = int(round((end_time - lift_start) / dt))
    fill_steps = int(round(lift_start / dt))
    ztop = cyl_height + config.cylinder.lift_speed * lift_steps * dt + 0.05
    rho = config.soil.density
    every = max(1, int(round(THERMO_INTERVAL / dt)))
    with tempfile.TemporaryDirectory(prefix="soilbin-repose-liggghts-", dir=_tmp_root()) as tmp:
        work = Path(tmp)
        lines = ["soilbin repose cross-engine", "", f"{count} atoms", "2 atom types", "",
                 f"{-half:.6f} {half:.6f} xlo xhi", f"{-half:.6f} {half:.6f} ylo yhi",
                 f"-0.020000 {ztop:.6f} zlo zhi", "", "Atoms", ""]
        lines += [f"{i + 1} 1 {2 * r:.7f} {rho:.1f} {x:.9f} {y:.9f} {z:.9f}"
                  for i, ((x, y, z), r) in enumerate(zip(fill.positions, radii,
                                                               strict=True))]
        (work / "heap.data").write_text("\n".join(lines) + "\n")
        write_stl(work / "cylinder.stl", mesh_cylinder(radius=radius, height=cyl_height))
        ss, sp = config.soil_soil, config.soil_plate
        (work / "in.repose").write_text(DECK.format(
            skin=0.5 * r_sphere, e_soil=youngs(config.soil),
            e_plate=youngs(config.plate_material), nu_soil=config.soil.poisson_ratio,
            nu_plate=config.plate_material.poisson_ratio,
            e_pairs=pairs(ss.restitution, sp.restitution),
            mu_pairs=pairs(ss.static_friction, sp.static_friction),
            mr_pairs=pairs(ss.rolling_friction, sp.rolling_friction),
            gm="model hertz tangential history rolling_friction cdt", dt=repr(dt),
            thermo=every, snap=every * SNAPSHOT_RECORDS, lift_speed=config.cylinder.lift_speed,
            fill_steps=fill_steps, lift_steps=lift_steps))
        t0 = time.perf_counter()
        done = subprocess.run(["liggghts", "-in", "in.repose", "-log", "log.liggghts"],
                              cwd=work, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            for name in ("in.repose", "log.liggghts", "final.dump", "heap.data",
                         "cylinder.stl"):
                if (work / name).exists():
                    shutil.copy(work / name, out_dir / name)
        if done.returncode != 0 or not (work / "final.dump").exists():
            raise SystemExit(f"LIGGGHTS failed ({done.returncode}):\n{done.stdout[-3000:]}\n"
                             f"{done.stderr[-1000:]}")
        centres, sphere_radii = read_dump(work / "final.dump")
        thermo = _last_thermo(done.stdout)
        snapshots = {int(f.name[5:-5]) * dt: read_dump(f) for f in work.glob("snap_*.dump")}
    result = measure_or_refusal(centres, sphere_radii, config, plate_r)
    result.update(engine="LIGGGHTS 3.8.0", particles=int(centres.shape[0]),
                  lift_start_s=fill_steps * dt, simulated_time_s=(fill_steps + lift_steps) * dt,
                  wall_time_s=wall, final_thermo=thermo,
                  angle_history=angle_history(snapshots, config, plate_r))
    return result


def angle_history(snapshots: dict, config, plate_radius: float) -> list[dict]:
    """The measured angle of each snapshot {time: (centres, radii)}; None where refused."""
    history = []
    for t in sorted(snapshots):
        centres, radii = snapshots[t]
        try:
            angle = round(measure(centres, radii, config, plate_radius)["angle_deg"], 3)
        except InputError:
            angle = None
        history.append({"time_s": round(t, 4), "angle_deg": angle})
    return history


def _last_thermo(stdout: str) -> dict:
    """The last thermo row (step, time, atoms, translational and rotational KE, highest
    sphere top, centre-of-mass height)."""
    rows = [line.split() for line in stdout.splitlines()
            if len(line.split()) == 7 and line.split()[0].isdigit()]
    if not rows:
        return {}
    step, t, atoms, ke, rke, zmax, zcm = rows[-1]
    return {"step": int(step), "time_s": float(t), "atoms": int(atoms),
            "kinetic_energy_J": float(ke), "rotational_energy_J": float(rke),
            "zmax_m": float(zmax), "zcm_m": float(zcm)}


def _templates(config):
    from soilbin.labtests.scene import scene_templates

    return scene_templates(config)


def _tmp_root() -> str | None:
    root = Path("/tmp/repose")
    return str(root) if root.is_dir() else None


def run_soilbin_heap(config, *, dt: float, lift_start: float, end_time: float,
                     out_dir: Path | None = None) -> dict:
    """Run the same scene in soilbin with the same fixed schedule and measure its heap.

    One model (no stage change): the particles of the repose runner's fill, the plate
    plane, and the guide-height cylinder mesh with ``KinematicsTranslation`` starting at
    ``lift_start`` [s]; advanced to ``end_time`` [s]. Every ``THERMO_INTERVAL`` it
    records what the LIGGGHTS thermo output gives: the time, translational and rotational
    kinetic energy, the highest sphere *centre* (LIGGGHTS ``bound(all,zmax)``) and the
    centre-of-mass height.
    """
    from soilbin.dem.kinematics import KinematicsTranslation
    from soilbin.dem.meshes import mesh_cylinder
    from soilbin.labtests.repose import _fill_column
    from soilbin.labtests.scene import (
        PLATE_MATERIAL_NAME,
        scene_add_particles,
        scene_builder,
        scene_solver,
    )

    count = config.resolved_particle_count
    radius = 0.5 * config.cylinder.inner_diameter
    fill, column = _fill_column(config, count=count, radius=radius, base_z=0.0)
    cyl_height = max(config.cylinder.height, column + 0.02)
    builder = scene_builder(config)
    scene_add_particles(builder, fill=fill, templates=_templates(config))
    builder.add_wall_plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                           material=PLATE_MATERIAL_NAME)
    lift = KinematicsTranslation(velocity=(0.0, 0.0, config.cylinder.lift_speed),
                                 start_time=lift_start)
    builder.add_wall_mesh(mesh_cylinder(radius=radius, height=cyl_height,
                                        name="lifting-cylinder"),
                          material=PLATE_MATERIAL_NAME, motion=lift)
    model, state = builder.finalize()
    solver = scene_solver(model, dt=dt)
    every = max(1, int(round(THERMO_INTERVAL / dt)))
    total = int(round(end_time / dt))
    rows = []
    snapshots = {}
    fill_steps = int(round(lift_start / dt))
    t0 = time.perf_counter()
    done = 0
    while done < total:
        n = min(every, total - done)
        solver.run(state, steps=n)
        done += n
        trans = 0.5 * float(np.sum(model.mass * np.sum(state.velocity**2, axis=1)))
        rot = 0.5 * float(np.sum(model.inertia * np.sum(state.angular_velocity**2, axis=1)))
        rows.append((done, state.time, trans, rot,
                     float(np.max(state.position[:, 2])),
                     float(np.average(state.position[:, 2], weights=model.mass))))
        if done >= fill_steps and done % (every * SNAPSHOT_RECORDS) == 0:
            snapshots[done * dt] = (state.position.copy(), np.asarray(model.radius, float))
        if not np.all(np.isfinite(state.position)):
            raise SystemExit(f"soilbin: non-finite positions at t = {state.time:.4g} s")
    wall = time.perf_counter() - t0
    centres, radii = state.position.copy(), np.asarray(model.radius, float).copy()
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        np.savetxt(out_dir / "thermo.csv", np.array(rows), delimiter=",", comments="",
                   header="step,time_s,ke_J,rke_J,zmax_m,zcm_m", fmt="%.8g")
        np.savetxt(out_dir / "final_spheres.csv", np.column_stack([centres, radii]),
                   delimiter=",", comments="", header="x_m,y_m,z_m,radius_m", fmt="%.9g")
    result = measure_or_refusal(centres, radii, config, 0.5 * config.plate_diameter)
    step, t, ke, rke, zmax, zcm = rows[-1]
    result.update(engine="soilbin", rolling_model=config.rolling_model,
                  particles=int(centres.shape[0]), lift_start_s=lift_start,
                  simulated_time_s=float(state.time), wall_time_s=wall,
                  final_thermo={"step": int(step), "time_s": t, "kinetic_energy_J": ke,
                                "rotational_energy_J": rke, "zmax_m": zmax, "zcm_m": zcm},
                  angle_history=angle_history(snapshots, config, 0.5 * config.plate_diameter))
    return result


def soilbin_time_step(config) -> float:
    """40 % of soilbin's critical step for this scene [s] (the lab tests' default)."""
    from soilbin.dem.timestep import critical_time_step
    from soilbin.labtests.repose import _fill_column
    from soilbin.labtests.scene import (
        PLATE_MATERIAL_NAME,
        TIME_STEP_FRACTION,
        scene_add_particles,
        scene_builder,
        scene_templates,
    )

    fill, _ = _fill_column(config, count=config.resolved_particle_count,
                           radius=0.5 * config.cylinder.inner_diameter, base_z=0.0)
    builder = scene_builder(config)
    scene_add_particles(builder, fill=fill, templates=scene_templates(config))
    builder.add_wall_plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0),
                           material=PLATE_MATERIAL_NAME)
    model, _ = builder.finalize()
    return TIME_STEP_FRACTION * critical_time_step(model).seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--engine", choices=("both", "soilbin", "liggghts"), default="both")
    parser.add_argument("--soilbin-rolling", choices=SOILBIN_ROLLING, default=SOILBIN_ROLLING[0],
                        help="soilbin's rolling law (default %(default)s; LIGGGHTS always "
                        "runs rolling_friction cdt)")
    parser.add_argument("--lift-start", type=float, default=LIFT_START,
                        help="when the cylinder starts to rise [s] (default %(default)g)")
    parser.add_argument("--end-time", type=float, default=END_TIME,
                        help="end of the run [s] (default %(default)g)")
    parser.add_argument("--dt", type=float, default=None,
                        help="time step [s] (default 40 %% of soilbin's critical step)")
    parser.add_argument("--out", type=Path, default=None, help="keep the outputs here")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    config = cross_engine_config(count=args.count, seed=args.seed,
                                 rolling_model=args.soilbin_rolling)
    dt = args.dt if args.dt is not None else soilbin_time_step(config)
    # whole steps, so that both engines start the lift and stop at the same step
    lift_start = round(args.lift_start / dt) * dt
    end_time = lift_start + round((args.end_time - lift_start) / dt) * dt
    print(f"{args.count} spheres, seed {args.seed}, dt = {dt:.6g} s, lift from "
          f"{lift_start:.4f} s, end {end_time:.4f} s, soilbin rolling "
          f"{args.soilbin_rolling}", flush=True)
    results = {}
    runners = {"soilbin": run_soilbin_heap, "liggghts": run_liggghts_heap}
    for name in ("liggghts", "soilbin"):
        if args.engine in ("both", name):
            try:
                results[name] = runners[name](config, dt=dt, lift_start=lift_start,
                                              end_time=end_time,
                                              out_dir=args.out and args.out / name)
            except InputError as exc:  # a heap the measurement refuses
                results[name] = {"engine": name, "angle_deg": None, "error": str(exc)}
            print(results[name], flush=True)
    record = {"count": args.count, "seed": args.seed, "dt_s": dt,
              "lift_start_s": lift_start, "end_time_s": end_time,
              "lift_speed_mm_per_s": config.cylinder.lift_speed_mm_per_s,
              "cylinder_diameter_mm": config.cylinder.inner_diameter_mm,
              "plate_diameter_mm": config.plate_diameter_mm,
              "soilbin_rolling_model": args.soilbin_rolling,
              "liggghts_rolling_model": "rolling_friction cdt", "results": results}
    angles = [results.get(k, {}).get("angle_deg") for k in ("soilbin", "liggghts")]
    if None not in angles:
        diff = angles[0] - angles[1]
        record.update(difference_deg=diff, tolerance_deg=TOLERANCE_DEG,
                      within_tolerance=abs(diff) <= TOLERANCE_DEG)
        print(f"soilbin - LIGGGHTS = {diff:+.2f} deg (tolerance {TOLERANCE_DEG} deg)")
    if args.json is not None:
        args.json.write_text(json.dumps(record, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
