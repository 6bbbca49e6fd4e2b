"""Tillage blades as watertight triangle meshes (trimesh), in metres.

* :func:`rotary_blade` -- the parametric rotary blade of the IT family (IT225 / IT245 of
  the Chinese standard GB/T 5669), dimensions from ``data/rotary_blades.toml``.
* :func:`flat_blade` -- a flat rectangular plate at a rake angle, for verification
  against the wedge theory.
* :func:`load_blade_stl` -- a user's own STL or OBJ in the blade frame, with its length
  unit declared; an implausible size (a wrong unit) or a blade away from its axis is
  refused.

Rotary-blade construction (blade frame: rotation axis = y through the origin, plane of
rotation = x-z):

1. *Shank*: a straight bar of ``shank_length`` leading into the side part, tangent to
   the side edge at its start (so the edge is smooth).
2. *Side part*: its cutting edge is the Archimedes spiral ``r = r_s + k (theta_s - theta)``
   in the plane of rotation, from ``spiral_start_radius`` to ``spiral_end_radius`` over
   ``spiral_sweep`` (theta decreasing, i.e. towards the direction the blade turns for a
   positive rotation about +y), ``k = (r_e - r_s) / sweep``. The plate lies in the plane
   of rotation; its thickness is along the axis.
3. *Bending section*: a circular arc of radius ``bending_radius`` that turns the plate out
   of the plane of rotation about its width direction by ``180 deg - bending_angle``
   (the bending angle is the angle between the side part and the tangential part).
4. *Tangential part*: a straight plate of ``tangential_length`` after the bend; its free
   edge is the tangential (front) cutting edge.

The bar of width x thickness (``width`` x ``thickness``) is swept along the spine and
closed by two end caps, so the mesh is watertight; its tip radius (largest distance
from the axis) is checked against the nominal rotary radius in the tests.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from soilbin.errors import InputError

DATA_FILE = "rotary_blades.toml"
LENGTH_UNITS = {"mm": 1.0e-3, "m": 1.0}


@dataclass(frozen=True)
class RotaryBladeDimensions:
    """Dimensions of a rotary blade, SI (m, rad).

    Attributes
    ----------
    name : str
        Blade code, e.g. ``"IT245"``.
    rotary_radius : float
        Nominal turning radius of the tip [m].
    shank_length : float
        Length of the straight shank [m].
    spiral_start_radius, spiral_end_radius : float
        Radii of the two ends of the Archimedes side edge [m].
    spiral_sweep : float
        Angle swept by the side edge [rad].
    bending_angle : float
        Angle between side and tangential parts [rad].
    bending_radius : float
        Radius of the bend [m].
    tangential_length : float
        Length of the tangential part [m].
    width, thickness : float
        Width and thickness of the blade plate [m].
    """

    name: str
    rotary_radius: float
    shank_length: float
    spiral_start_radius: float
    spiral_end_radius: float
    spiral_sweep: float
    bending_angle: float
    bending_radius: float
    tangential_length: float
    width: float
    thickness: float


def rotary_blade_names() -> list[str]:
    """The blade codes in the data file."""
    return sorted(_read_data())


def _read_data() -> dict:
    text = resources.files("soilbin.tillage").joinpath("data", DATA_FILE).read_text("utf-8")
    return tomllib.loads(text)


def rotary_blade_dimensions(name: str) -> RotaryBladeDimensions:
    """Dimensions of the blade ``name`` from ``data/rotary_blades.toml`` (converted to SI).

    Raises
    ------
    InputError
        If ``name`` is not in the data file.
    """
    data = _read_data()
    if name not in data:
        raise InputError(f"rotary blade '{name}' is unknown; known: {', '.join(sorted(data))}")
    d = data[name]
    mm = 1.0e-3
    return RotaryBladeDimensions(
        name=name, rotary_radius=d["rotary_radius_mm"] * mm,
        shank_length=d["shank_length_mm"] * mm,
        spiral_start_radius=d["spiral_start_radius_mm"] * mm,
        spiral_end_radius=d["spiral_end_radius_mm"] * mm,
        spiral_sweep=math.radians(d["spiral_sweep_deg"]),
        bending_angle=math.radians(d["bending_angle_deg"]),
        bending_radius=d["bending_radius_mm"] * mm,
        tangential_length=d["tangential_length_mm"] * mm, width=d["width_mm"] * mm,
        thickness=d["thickness_mm"] * mm)


def _sweep_mesh(centres: np.ndarray, width_dir: np.ndarray, normal_dir: np.ndarray,
                width: float, thickness: float):
    """Watertight mesh of a rectangular section swept through ``centres`` (k, 3)."""
    import trimesh

    hw, ht = 0.5 * width, 0.5 * thickness
    corners = []
    for sw, sn in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        corners.append(centres + sw * hw * width_dir + sn * ht * normal_dir)
    k = len(centres)
    verts = np.stack(corners, axis=1).reshape(-1, 3)  # section i, corner c -> 4 i + c
    faces = []
    for i in range(k - 1):
        for c in range(4):
            a, b = 4 * i + c, 4 * i + (c + 1) % 4
            a2, b2 = a + 4, b + 4
            faces.append((a, b, b2))
            faces.append((a, b2, a2))
    faces.append((0, 2, 1))
    faces.append((0, 3, 2))
    e = 4 * (k - 1)
    faces.append((e, e + 1, e + 2))
    faces.append((e, e + 2, e + 3))
    mesh = trimesh.Trimesh(vertices=verts, faces=np.array(faces), process=True)
    mesh.fix_normals()
    return mesh


def rotary_blade(name: str = "IT245", *, segment_length: float = 0.004):
    """The parametric rotary blade ``name`` as a watertight mesh in metres.

    Parameters
    ----------
    name : str
        Blade code in ``data/rotary_blades.toml`` (``"IT225"``, ``"IT245"``).
    segment_length : float
        Target length of the sweep segments along the spine [m].

    Returns
    -------
    trimesh.Trimesh
        The blade in its frame: rotation axis y through the origin, plane of rotation x-z
        (module docstring). ``mesh.metadata`` holds ``name`` and ``tip_radius_m``.
    """
    d = rotary_blade_dimensions(name)
    y = np.array([0.0, 1.0, 0.0])
    # Archimedes side edge, theta decreasing from 0 (towards -z for rotation about +y)
    rs, re_ = d.spiral_start_radius, d.spiral_end_radius
    k = (re_ - rs) / d.spiral_sweep
    arc_len = 0.5 * (rs + re_) * d.spiral_sweep
    th = np.linspace(0.0, d.spiral_sweep, max(3, int(arc_len / segment_length) + 1))
    r = rs + k * th
    spiral = np.column_stack([r * np.cos(-th), np.zeros_like(th), r * np.sin(-th)])
    # shank: straight, tangent to the spiral at its start, ending there
    t_start = np.array([k, 0.0, -rs]) / math.hypot(k, rs)
    n_sh = max(2, int(d.shank_length / segment_length) + 1)
    shank = spiral[0] - np.outer(np.linspace(d.shank_length, 0.0, n_sh)[:-1], t_start)
    pts = np.vstack([shank, spiral])
    tang = np.gradient(pts, axis=0)
    tang /= np.linalg.norm(tang, axis=1)[:, None]
    # width direction: in the plane of rotation, from the edge into the blade (towards the
    # axis on the side part); continuous along the edge
    wdir = -np.cross(tang, y)
    centres = pts + 0.5 * d.width * wdir
    ndir = np.tile(y, (len(pts), 1))
    # bend about the width direction
    t0, w0, n0, c0 = tang[-1], wdir[-1], y, centres[-1]
    deflection = math.pi - d.bending_angle
    n_bend = max(3, int(d.bending_radius * deflection / segment_length) + 1)
    bend_c, bend_n, bend_w = [], [], []
    for phi in np.linspace(0.0, deflection, n_bend)[1:]:
        bend_c.append(c0 + d.bending_radius * (math.sin(phi) * t0 + (1 - math.cos(phi)) * n0))
        bend_n.append(-math.sin(phi) * t0 + math.cos(phi) * n0)
        bend_w.append(w0)
    t_end = math.cos(deflection) * t0 + math.sin(deflection) * n0
    c_end = bend_c[-1] if bend_c else c0
    n_tan = max(2, int(d.tangential_length / segment_length) + 1)
    tan_c = [c_end + s * t_end for s in np.linspace(0.0, d.tangential_length, n_tan)[1:]]
    all_c = np.vstack([centres, np.array(bend_c), np.array(tan_c)])
    all_w = np.vstack([wdir, np.array(bend_w), np.tile(w0, (len(tan_c), 1))])
    all_n = np.vstack([ndir, np.array(bend_n), np.tile(bend_n[-1], (len(tan_c), 1))])
    mesh = _sweep_mesh(all_c, all_w, all_n, d.width, d.thickness)
    v = mesh.vertices
    mesh.metadata["name"] = name
    mesh.metadata["tip_radius_m"] = float(np.max(np.hypot(v[:, 0], v[:, 2])))
    return mesh


def flat_blade(*, width: float, length: float, thickness: float, rake_angle: float):
    """A flat rectangular plate blade as a watertight mesh in metres.

    The plate's lower edge (the cutting edge) runs along y through the origin; the plate
    rises from it at ``rake_angle`` from the horizontal, leaning back (towards -x) for
    a blade travelling in +x. Its thickness lies behind the front face.

    Parameters
    ----------
    width : float
        Extent along y (symmetric about y = 0) [m].
    length : float
        Length of the plate from the cutting edge up its face [m].
    thickness : float
        Plate thickness [m].
    rake_angle : float
        Angle between the plate and the horizontal, in (0, pi/2] [rad].
    """
    import trimesh

    for fname, value in (("width", width), ("length", length), ("thickness", thickness)):
        if not value > 0:
            raise InputError(f"flat blade {fname} = {value} m: must be > 0")
    if not 0 < rake_angle <= math.pi / 2 + 1e-12:
        raise InputError(f"rake_angle = {math.degrees(rake_angle):.3g} deg: must be in "
                         "(0, 90] deg")
    box = trimesh.creation.box(extents=(thickness, width, length))
    # front face at x = 0 before rotation, plate from z = 0 to z = length
    box.apply_translation((-0.5 * thickness, 0.0, 0.5 * length))
    lean = math.pi / 2 - rake_angle  # rotate about +y so the top leans to -x
    rot = trimesh.transformations.rotation_matrix(-lean, (0.0, 1.0, 0.0))
    box.apply_transform(rot)
    return box


BLADE_SIZE_RANGE = (0.01, 2.0)
"""Smallest and largest plausible blade size, the longest side of its bounding box [m]."""
BLADE_AXIS_REACH = 0.5
"""Largest distance of a blade's nearest point from its rotation axis [m]: a blade in
its frame reaches in to its holder on the shaft."""
BLADE_PLANE_REACH = 0.1
"""Largest distance of a blade's y-span from the plane of rotation y = 0 [m]."""


def load_blade_stl(path: str | Path, *, unit: str, unit_field: str = "stl_unit"):
    """Load a user's blade mesh (STL or OBJ) in its blade frame, in metres.

    Read by :func:`soilbin.dem.meshes.read_mesh_file` (the reader of every user mesh).
    The blade frame is that of :func:`rotary_blade`: rotation axis y through the origin,
    x-z the plane of rotation.

    Parameters
    ----------
    path : path-like
        The mesh file.
    unit : {"mm", "m"}
        Length unit of the file.
    unit_field : str
        Name of the scene key that holds ``unit``, for the messages.

    Returns
    -------
    trimesh.Trimesh
        The closed blade, outward normals, coordinates [m].

    Raises
    ------
    InputError
        For an unknown unit; a missing, unreadable or triangle-less file; a mesh that is
        not watertight (penalty contact needs a closed surface to tell inside from
        outside); a size outside :data:`BLADE_SIZE_RANGE` (a wrong unit, named in the
        message); or a blade not in its frame (nearest point farther than
        :data:`BLADE_AXIS_REACH` from the axis, or y-span farther than
        :data:`BLADE_PLANE_REACH` from y = 0).
    """
    from soilbin.dem.meshes import read_mesh_file

    if unit not in LENGTH_UNITS:
        raise InputError(f"blade {path}: {unit_field} = {unit!r}: must be one of "
                         f"{', '.join(LENGTH_UNITS)}")
    mesh = read_mesh_file(path, length_unit=unit)
    if not mesh.is_watertight:
        raise InputError(f"blade {path}: the mesh is not watertight (closed); close it "
                         "before using it for contact")
    _check_blade_size(mesh, path=path, unit=unit, unit_field=unit_field)
    _check_blade_frame(mesh, path=path)
    mesh.fix_normals()
    return mesh


def _check_blade_size(mesh, *, path, unit: str, unit_field: str) -> None:
    """Refuse a blade whose size is implausible, naming the likely unit."""
    lo, hi = BLADE_SIZE_RANGE
    size = float(np.max(mesh.extents))  # [m]
    if lo <= size <= hi:
        return
    drawn = " x ".join(f"{e / LENGTH_UNITS[unit]:.4g}" for e in mesh.extents)
    what = f"blade {path}: its extent is {drawn} {unit} ({unit_field} = '{unit}')"
    if unit == "m" and lo <= size * 1e-3 <= hi:
        raise InputError(f"{what}, which looks like millimetres; set {unit_field} = 'mm'")
    if unit == "mm" and lo <= size * 1e3 <= hi:
        raise InputError(f"{what}, which looks like metres; set {unit_field} = 'm'")
    raise InputError(f"{what}; a blade is {lo * 1e3:.0f} mm to {hi:.0f} m long")


def _check_blade_frame(mesh, *, path) -> None:
    """Refuse a blade drawn away from its rotation axis (e.g. in a CAD assembly frame)."""
    v = np.asarray(mesh.vertices)
    r_min = float(np.min(np.hypot(v[:, 0], v[:, 2])))
    y_lo, y_hi = float(v[:, 1].min()), float(v[:, 1].max())
    y_gap = max(y_lo, -y_hi, 0.0)
    if r_min <= BLADE_AXIS_REACH and y_gap <= BLADE_PLANE_REACH:
        return
    raise InputError(
        f"blade {path}: its nearest point is {r_min * 1e3:.0f} mm from the rotation axis "
        f"and it spans y = {y_lo * 1e3:.0f} .. {y_hi * 1e3:.0f} mm; the STL must be in the "
        "blade frame (rotation axis y through the origin, x-z the plane of rotation): "
        f"within {BLADE_AXIS_REACH * 1e3:.0f} mm of the axis and "
        f"{BLADE_PLANE_REACH * 1e3:.0f} mm of y = 0")
