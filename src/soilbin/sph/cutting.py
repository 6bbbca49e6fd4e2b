"""Run a built cutting scene: step, sample the time series, write VTK, CSV and JSON."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from soilbin.sph.model import KIND_SOIL
from soilbin.sph.results import LAYERS, CutTimeSeries, SphCutSummary, energy_totals
from soilbin.sph.scene import CutScene, CutSetup
from soilbin.tables import write_columns_csv


def run_cut(setup: CutSetup, *, scene: CutScene, out_dir: Path | None,
            progress: bool = False) -> tuple[SphCutSummary, CutTimeSeries]:
    """Advance a cutting scene to ``scene.run.duration`` and record its outputs.

    Parameters
    ----------
    setup : CutSetup
        From :func:`soilbin.sph.scene.build_cut`.
    scene : CutScene
        The scene (run section: duration, intervals, VTK switch).
    out_dir : Path or None
        Folder for ``timeseries.csv``, ``summary.json``, ``scene.json`` (the scene as
        run) and the VTK series; None writes nothing.
    progress : bool
        Show a progress bar (tqdm) on stderr.

    Returns
    -------
    (SphCutSummary, CutTimeSeries)
    """
    from soilbin.sph import io

    solver, state, model = setup.solver, setup.state, setup.model
    run = scene.run
    series = CutTimeSeries()
    solver.start(state)
    initial = energy_totals(solver=solver, state=state)
    pvd_p: list[tuple[float, str]] = []
    pvd_b: list[tuple[float, str]] = []
    vtk_dir = out_dir / "vtk" if (out_dir is not None and run.vtk) else None

    def sample() -> None:
        solver.sync(state)  # the device's arrays (a no-op on the CPU)
        tot = energy_totals(solver=solver, state=state)
        series.time.append(state.time)
        series.blade_force.append(np.array(solver.blade_force, float))
        series.blade_torque.append(np.array(solver.blade_torque, float))
        series.kinetic_energy.append(tot.kinetic)
        series.elastic_energy.append(tot.elastic)
        series.plastic_work.append(tot.plastic_work)
        series.blade_work.append(tot.blade_work)
        series.total_energy.append(tot.total_energy(initial=initial))
        series.lost_energy.append(tot.lost_energy)
        speed = np.sqrt(np.sum(state.v ** 2, axis=1))
        for k in LAYERS:
            series.tracked_speed[k].append(float(speed[setup.tracked[k]]))
            m = setup.layer_masks[k] & (solver.kind == KIND_SOIL)  # not the lost
            series.layer_mean_speed[k].append(float(speed[m].mean()) if m.any() else 0.0)
            series.layer_max_speed[k].append(float(speed[m].max()) if m.any() else 0.0)

    def write_vtk() -> None:
        solver.sync(state)
        k = len(pvd_p)
        name_p = f"particles_{k:05d}.vtu"
        name_b = f"blade_{k:05d}.vtu"
        io.write_particles_vtu(vtk_dir / name_p, x=state.x, v=state.v, stress=state.stress,
                               plastic_strain=state.plastic_strain, rho=state.rho,
                               kind=solver.kind)
        io.write_blade_vtu(vtk_dir / name_b, vertices=setup.blade.world_vertices(state.time),
                           faces=setup.mesh_faces)
        pvd_p.append((state.time, name_p))
        pvd_b.append((state.time, name_b))

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=run.duration, unit="s sim", desc="sph-cut",
                   bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")
    t0 = time.perf_counter()
    sample()
    if vtk_dir is not None:
        write_vtk()
    next_sample = run.sample_interval
    next_vtk = run.vtk_interval
    while state.time < run.duration - 1e-12:
        before = state.time
        solver.step(state)
        if bar is not None:
            bar.update(state.time - before)
        if state.time >= next_sample - 1e-12:
            sample()
            next_sample += run.sample_interval
        if vtk_dir is not None and state.time >= next_vtk - 1e-12:
            write_vtk()
            next_vtk += run.vtk_interval
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    solver.sync(state)
    final = energy_totals(solver=solver, state=state)
    forces = np.array(series.blade_force).reshape(-1, 3)
    mag = np.linalg.norm(forces, axis=1)
    torque_axis = np.array(series.blade_torque).reshape(-1, 3) @ setup.blade.axis
    contact = mag > 0
    paths = {"timeseries_csv": "", "summary_json": "", "pvd_particles": "", "pvd_blade": ""}
    if out_dir is not None:
        paths["timeseries_csv"] = str(write_columns_csv(out_dir / "timeseries.csv",
                                                      series.columns()))
        if vtk_dir is not None:
            paths["pvd_particles"] = str(io.write_pvd(vtk_dir / "particles.pvd",
                                                      entries=pvd_p))
            paths["pvd_blade"] = str(io.write_pvd(vtk_dir / "blade.pvd", entries=pvd_b))
        paths["summary_json"] = str(out_dir / "summary.json")
    summary = SphCutSummary(
        blade_work_J=final.blade_work, plastic_work_J=final.plastic_work,
        kinetic_energy_J=final.kinetic, elastic_energy_J=final.elastic,
        total_energy_J=final.total_energy(initial=initial),
        energy_balance_residual=final.balance_residual(initial=initial),
        mean_blade_force_N=float(mag[contact].mean()) if contact.any() else 0.0,
        peak_blade_force_N=float(mag.max()) if len(mag) else 0.0,
        mean_blade_torque_Nm=float(torque_axis[contact].mean()) if contact.any() else 0.0,
        particles=model.soil_count, steps=state.step, simulated_s=state.time, wall_s=wall,
        lost_particles=solver.lost_count, lost_energy_J=final.lost_energy, **paths)
    if out_dir is not None:
        io.write_json(out_dir / "summary.json", summary.as_dict())
        # the scene as run (after --scale): a run folder must tell what made it
        io.write_json(out_dir / "scene.json", scene.model_dump(mode="json"))
    return summary, series
