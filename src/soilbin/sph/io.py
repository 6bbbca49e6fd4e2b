"""Output of SPH runs: VTK files for ParaView (meshio) and JSON (CSV: :mod:`soilbin.tables`).

Every file is written atomically (:mod:`soilbin.atomic`): a crash never leaves a
half-written file. Particles go to ``.vtu`` files (vertex cells) with point data
``stress`` (Voigt xx, yy, zz, xy, yz, zx) [Pa], ``pressure`` (mean stress, compression
positive) [Pa], ``plastic_strain`` [-], ``velocity`` [m/s], ``density`` [kg/m^3] and
``kind`` (0 soil, 1 wall, 2 soil lost over a wall); the blade goes to ``.vtu`` files
(triangles). A ``.pvd`` collection per series lets ParaView play them against the
simulated time. :func:`write_cut_plot` draws the forces, torque and energies of a cut
(PNG, matplotlib Agg).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from soilbin.atomic import write_atomic, write_text_atomic


def write_particles_vtu(path: str | Path, *, x: np.ndarray, v: np.ndarray,
                        stress: np.ndarray, plastic_strain: np.ndarray, rho: np.ndarray,
                        kind: np.ndarray) -> Path:
    """Write particles to a VTK unstructured-grid file.

    Parameters
    ----------
    path : path-like
        Target ``.vtu`` file.
    x, v : ndarray of shape (n, 3)
        Positions [m] and velocities [m/s].
    stress : ndarray of shape (n, 6)
        Stress, tension positive [Pa].
    plastic_strain, rho : ndarray of shape (n,)
        Equivalent plastic strain [-] and density [kg/m^3].
    kind : ndarray of shape (n,)
        0 soil, 1 wall, 2 lost (left the bin).
    """
    import meshio

    n = len(x)
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    data = {"velocity": np.asarray(v, float), "stress": np.asarray(stress, float),
            "pressure": -np.asarray(stress[:, :3], float).mean(axis=1),
            "plastic_strain": np.asarray(plastic_strain, float),
            "density": np.asarray(rho, float), "kind": np.asarray(kind, np.int32)}
    mesh = meshio.Mesh(points=np.asarray(x, float), cells=cells, point_data=data)
    return write_atomic(path, lambda p: meshio.write(p, mesh, file_format="vtu"))


def write_blade_vtu(path: str | Path, *, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write the blade surface (world coordinates [m]) to a ``.vtu`` file."""
    import meshio

    mesh = meshio.Mesh(points=np.asarray(vertices, float),
                       cells=[("triangle", np.asarray(faces, np.int64))])
    return write_atomic(path, lambda p: meshio.write(p, mesh, file_format="vtu"))


def write_pvd(path: str | Path, *, entries: list[tuple[float, str]]) -> Path:
    """Write a ParaView collection of (time [s], relative file name) entries."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t:.9g}" group="" part="0" '
                     f"file={quoteattr(name)}/>")
    lines += ["  </Collection>", "</VTKFile>", ""]
    return write_text_atomic(path, "\n".join(lines))


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as indented, strict JSON (non-finite numbers as null)."""
    from soilbin.strict_json import json_text

    return write_text_atomic(path, json_text(data, indent=2, sort_keys=True) + "\n")


def write_cut_plot(path: str | Path, series, *, axis: np.ndarray) -> Path:
    """Plot a cut's time series: blade force, torque about the axis, energies (PNG).

    Parameters
    ----------
    path : path-like
        Target ``.png`` file (written atomically).
    series : CutTimeSeries
        The samples (:mod:`soilbin.sph.results`).
    axis : ndarray of shape (3,)
        Unit rotation axis of the blade; the torque is plotted about it (right-hand rule:
        negative when the soil brakes the forward rotation) [-].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(series.time, float)
    f = np.asarray(series.blade_force, float).reshape(-1, 3)
    torque = np.asarray(series.blade_torque, float).reshape(-1, 3) @ np.asarray(axis, float)
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 8.0), sharex=True)
    ax = axes[0]
    ax.plot(t, np.linalg.norm(f, axis=1), "k-", lw=1.0, label="|F|")
    for j, (name, colour) in enumerate((("$F_x$", "C3"), ("$F_y$", "C1"), ("$F_z$", "C2"))):
        ax.plot(t, f[:, j], color=colour, lw=0.8, label=name)
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_ylabel("force of the soil on the blade [N]")
    ax.legend(fontsize=7, ncol=4)
    ax = axes[1]
    ax.plot(t, torque, "C0-", lw=0.9)
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_ylabel("torque about the axis [N m]\n(negative: soil brakes)")
    ax = axes[2]
    for values, label, colour in ((series.blade_work, "blade work", "C0"),
                                  (series.plastic_work, "plastic work", "C1"),
                                  (series.kinetic_energy, "kinetic energy", "C4"),
                                  (series.elastic_energy, "elastic energy", "C2"),
                                  (series.total_energy, "total (balance)", "k")):
        ax.plot(t, np.asarray(values, float), color=colour, lw=0.9, label=label,
                ls="--" if label.startswith("total") else "-")
    ax.set_ylabel("energy [J]")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    try:
        return write_atomic(path, lambda p: fig.savefig(p, dpi=100, format="png"))
    finally:
        plt.close(fig)
