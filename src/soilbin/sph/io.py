"""Output of SPH runs: VTK files for ParaView (meshio) and JSON (CSV: :mod:`soilbin.tables`).

Every file is written atomically (:mod:`soilbin.atomic`): a crash never leaves a
half-written file. Particles go to ``.vtu`` files (vertex cells) with point data
``stress`` (Voigt xx, yy, zz, xy, yz, zx) [Pa], ``pressure`` (mean stress, compression
positive) [Pa], ``plastic_strain`` [-], ``velocity`` [m/s], ``density`` [kg/m^3] and
``kind`` (0 soil, 1 wall, 2 soil lost over a wall); the blade goes to ``.vtu`` files
(triangles). A ``.pvd`` collection per series lets ParaView play them against the
simulated time.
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
