"""Triangle meshes for tools and walls: loading, primitives, sphere contact, broad phase.

A :class:`TriangleMesh` holds the vertices (body frame, which is the world frame at
``t = 0``) and the triangles, plus the topology the contact needs: global edges, which
triangles share each edge and each vertex. The pose of a moving mesh comes from
:mod:`soilbin.dem.kinematics`.

Sphere-triangle contact and the one-contact rule
------------------------------------------------
For each candidate triangle, :func:`triangle_closest_feature` finds the point of the
triangle closest to the sphere centre and the *feature* it lies on: the open face, an
edge (global edge id) or a vertex (global vertex id). Edge and vertex features are
classified on the global edge with its vertices in a fixed order (lower id first), so
every triangle that shares an edge or a vertex computes the same point and the same
feature for it.

The true contacts of a sphere with a mesh surface are the local minima of the distance
from its centre to the surface. :func:`sphere_triangle_contact` keeps a triangle's
contact when it is one, and lets exactly one triangle report it:

* a **face** point (interior of the triangle) is always a local minimum: kept;
* an **edge** point is a local minimum only if every other triangle sharing the edge
  also finds that same edge as its closest feature (otherwise one of them has a closer
  point, on its face or elsewhere). It is then reported once, by the sharing triangle
  with the lowest id;
* a **vertex** point likewise: kept only if every triangle around the vertex finds that
  vertex as its closest feature, and reported by the lowest-id one.

So a sphere resting on a flat mesh made of many triangles feels one contact wherever it
sits (face, edge or vertex), with the plane's normal and overlap; a sphere on a convex
ridge feels one edge contact; a sphere in a concave corner feels one contact per wall.
That last holds for nearly coplanar faces too: near a concave seam of a faceted wall (the
inside of a cylinder, a folded "flat" CAD face) a sphere gets a face contact from each
face, up to twice the force of the smooth wall, in a band of half-width about
``min(r*theta/2, overlap/theta)`` (``docs/meshes.md``, "concave seams").
The method is the feature-based ("local minimum / Voronoi region") deduplication of
Kremmer & Favier (2001) and Hu et al. (2013), made order-independent by giving every
shared feature one owner. Each triangle decides alone (no list of already accepted
contacts), so a GPU thread per (sphere, triangle) pair needs no atomics.

The contact normal points from the closest point to the sphere centre (onto the sphere);
a sphere whose centre lies on a triangle's plane gets the triangle's normal.

Broad phase
-----------
:class:`MeshGrid` bins the triangles' bounding boxes into a uniform grid of cells in the
mesh's body frame, built once. :func:`mesh_grid_candidates` maps each particle into the
body frame by the mesh pose and collects the triangles whose boxes overlap the
particle's box (radius + skin), each triangle once: a triangle found in several cells is
taken only from the cell holding the low corner of the two boxes' intersection. Cost is
linear in particles and triangles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np

import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)
from soilbin.dem.kernel_args import readonly_view
from soilbin.errors import InputError

from numba import njit, prange  # noqa: E402  isort: skip

FEATURE_FACE = 0
"""Closest point in a triangle's open face."""
FEATURE_EDGE = 1
"""Closest point in the interior of an edge."""
FEATURE_VERTEX = 2
"""Closest point at a vertex."""

_BARYCENTRIC_EPS = 1e-12   # a face point needs all barycentric coordinates above this [-]
_EDGE_PARAMETER_EPS = 1e-12  # edge parameters within this of 0 or 1 snap to the vertex [-]


@dataclass(frozen=True)
class TriangleMesh:
    """A triangle mesh with the topology its contacts need (all arrays read-only).

    Attributes
    ----------
    name : str
        Mesh name.
    vertices : ndarray of shape (nv, 3)
        Vertex positions in the body frame (= world frame at t = 0) [m].
    triangles : ndarray of shape (nt, 3), int64
        Vertex indices of each triangle, counter-clockwise about its normal.
    triangle_normals : ndarray of shape (nt, 3)
        Unit normals by the right-hand rule, body frame [-].
    triangle_areas : ndarray of shape (nt,)
        Triangle areas [m^2].
    triangle_edges : ndarray of shape (nt, 3), int64
        Global edge ids; edge k of a triangle joins its vertices k and (k + 1) % 3.
    edge_vertices : ndarray of shape (ne, 2), int64
        The two vertices of each global edge, lower id first.
    edge_triangle_start, edge_triangle_ids : ndarray of int64
        Triangles sharing edge e: ``ids[start[e]:start[e + 1]]`` (CSR).
    vertex_triangle_start, vertex_triangle_ids : ndarray of int64
        Triangles around vertex v: ``ids[start[v]:start[v + 1]]`` (CSR).
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    triangle_normals: np.ndarray
    triangle_areas: np.ndarray
    triangle_edges: np.ndarray
    edge_vertices: np.ndarray
    edge_triangle_start: np.ndarray
    edge_triangle_ids: np.ndarray
    vertex_triangle_start: np.ndarray
    vertex_triangle_ids: np.ndarray

    @property
    def triangle_count(self) -> int:
        """Number of triangles [-]."""
        return len(self.triangles)

    @property
    def vertex_count(self) -> int:
        """Number of vertices [-]."""
        return len(self.vertices)

    @property
    def is_closed(self) -> bool:
        """Whether every edge is shared by exactly two triangles (watertight)."""
        return bool(np.all(np.diff(self.edge_triangle_start) == 2))


def _csr(keys: np.ndarray, values: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(keys, kind="stable")
    start = np.zeros(count + 1, dtype=np.int64)
    np.add.at(start, keys + 1, 1)
    return np.cumsum(start), values[order].astype(np.int64)


MERGE_TOLERANCE = 1e-9
"""Grid step for merging vertices, a fraction of a mesh's largest extent [-]: vertices that
round to one grid point are one vertex (coincident ones always do, unless they straddle a
grid edge by a last-bit difference; vertices this close are never distinct on purpose)."""


def _merge_coincident(v: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident vertices (:data:`MERGE_TOLERANCE`), keeping first-seen order."""
    quantum = MERGE_TOLERANCE * max(float(np.ptp(v, axis=0).max()), 1e-300)
    key = np.round((v - v.min(axis=0)) / quantum).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    if len(first) == len(v):
        return v, t
    order = np.argsort(first)  # the merged vertices in the order they first appear
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return v[first[order]], rank[inverse.reshape(-1)][t]


def mesh_from_arrays(*, vertices: np.ndarray, triangles: np.ndarray,
                     name: str = "mesh") -> TriangleMesh:
    """Build a :class:`TriangleMesh` (topology and per-triangle data) from arrays.

    Parameters
    ----------
    vertices : ndarray of shape (nv, 3)
        Vertex positions [m]. Vertices closer than 1e-9 of the mesh's largest extent are
        merged into the first of them (a triangle soup, parts built apart), so that the
        one-contact rule sees the shared edges: unmerged, a sphere on the seam of two
        triangles would feel two contacts, twice the force. A mesh without such
        vertices keeps its vertices as given.
    triangles : ndarray of shape (nt, 3), int
        Vertex indices.
    name : str
        Mesh name used in messages.

    Raises
    ------
    InputError
        Wrong shapes, indices out of range, non-finite vertices or a degenerate
        (zero-area) triangle.
    """
    v = np.array(vertices, dtype=np.float64)
    t = np.array(triangles)
    if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise InputError(f"mesh '{name}': need vertices of shape (nv, 3) and at least one "
                         f"triangle of shape (nt, 3); got {v.shape} and {t.shape}")
    if not np.issubdtype(t.dtype, np.integer):
        raise InputError(f"mesh '{name}': triangle indices must be integers, got {t.dtype}")
    t = t.astype(np.int64)
    if t.min() < 0 or t.max() >= len(v) or not np.all(np.isfinite(v)):
        raise InputError(f"mesh '{name}': triangle indices must lie in 0..{len(v) - 1} and "
                         "vertices must be finite")
    v, t = _merge_coincident(v, t)
    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    scale = max(float(np.ptp(v, axis=0).max()), 1e-300)
    bad = np.flatnonzero(area2 <= 1e-14 * scale * scale)
    if len(bad):
        raise InputError(f"mesh '{name}': triangle {int(bad[0])} (and {len(bad) - 1} more) "
                         "has zero area; remove degenerate triangles")
    # global edges, lower vertex first
    pairs = np.stack([t, np.roll(t, -1, axis=1)], axis=2).reshape(-1, 2)
    pairs = np.sort(pairs, axis=1)
    edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    tri_of_pair = np.repeat(np.arange(len(t)), 3)
    e_start, e_ids = _csr(inverse, tri_of_pair, len(edges))
    v_start, v_ids = _csr(t.reshape(-1), tri_of_pair, len(v))
    arrays = dict(vertices=v, triangles=t, triangle_normals=cross / area2[:, None],
                  triangle_areas=0.5 * area2, triangle_edges=inverse.reshape(-1, 3),
                  edge_vertices=edges.astype(np.int64), edge_triangle_start=e_start,
                  edge_triangle_ids=e_ids, vertex_triangle_start=v_start,
                  vertex_triangle_ids=v_ids)
    return TriangleMesh(name=name, **{k: readonly_view(a) for k, a in arrays.items()})


def read_mesh_file(path: str | Path, *, length_unit: Literal["mm", "m"]):
    """Read an STL or OBJ file with trimesh, in metres: the one reader of user meshes.

    Duplicate vertices are merged (an STL is a triangle soup) and degenerate faces dropped.

    Parameters
    ----------
    path : path-like
        The mesh file (``.stl`` or ``.obj``).
    length_unit : {"mm", "m"}
        Unit of the coordinates in the file; converted to m.

    Returns
    -------
    trimesh.Trimesh
        The mesh, coordinates [m].

    Raises
    ------
    InputError
        Unknown unit, a missing file or a folder, another suffix, a file trimesh cannot
        parse, a file without triangles, non-finite (NaN or inf) coordinates, or only
        degenerate (zero-area) triangles.
    """
    import trimesh

    path = Path(path)
    if length_unit not in ("mm", "m"):
        raise InputError(f"{path}: length_unit = {length_unit!r}; allowed: 'mm' or 'm'")
    if path.is_dir():
        raise InputError(f"{path}: is a folder; give the mesh file (.stl or .obj)")
    if not path.is_file():
        raise InputError(f"{path}: no such mesh file")
    if path.suffix.lower() not in (".stl", ".obj"):
        raise InputError(f"{path}: mesh files must be .stl or .obj, got '{path.suffix}' "
                         "(export STEP/IGES from the CAD program as STL)")
    try:
        # unprocessed first: processing drops non-finite vertices and their faces, which
        # would hide the real fault behind "no triangles"; the NaN warnings of its
        # normals are silenced, the check below names the fault
        with np.errstate(invalid="ignore", over="ignore"):
            loaded = trimesh.load(path, force="mesh", process=False)
    except ImportError:
        # trimesh guessed a format whose optional reader is missing: the file is not an
        # STL/OBJ it can parse, and the module's name would not tell the user that
        raise InputError(f"{path}: not a valid STL/OBJ file (unrecognised content)") from None
    except Exception as exc:  # trimesh raises many kinds on a broken file
        raise InputError(f"{path}: not a valid STL/OBJ file ({type(exc).__name__}: "
                         f"{exc})") from None
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))))
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise InputError(f"{path}: the file holds no triangles (a point cloud, lines or an "
                         "empty file?); soilbin needs a triangle surface mesh")
    corners = np.asarray(loaded.vertices)[faces]
    if not np.isfinite(corners).all():
        bad = int((~np.isfinite(corners).all(axis=(1, 2))).sum())
        raise InputError(f"{path}: non-finite coordinates (NaN or inf) in {bad} of "
                         f"{len(faces)} triangles; export the mesh again from the CAD "
                         "program")
    loaded.process()  # merge duplicate vertices (an STL is a triangle soup)
    keep = loaded.nondegenerate_faces()
    if not keep.any():
        raise InputError(f"{path}: all {len(keep)} triangles are degenerate (zero area); "
                         "soilbin needs a triangle surface mesh")
    loaded.update_faces(keep)
    loaded.remove_unreferenced_vertices()
    if length_unit == "mm":
        loaded.apply_scale(1e-3)
    return loaded


def mesh_load(path: str | Path, *, length_unit: Literal["mm", "m"],
              name: str | None = None) -> TriangleMesh:
    """Load an STL or OBJ file (:func:`read_mesh_file`) as a :class:`TriangleMesh`.

    ``path`` and ``length_unit`` are those of :func:`read_mesh_file`.

    Parameters
    ----------
    name : str, optional
        Mesh name (default: the file stem).

    Raises
    ------
    InputError
        As :func:`read_mesh_file`, or a degenerate mesh (:func:`mesh_from_arrays`).
    """
    loaded = read_mesh_file(path, length_unit=length_unit)
    return mesh_from_arrays(vertices=np.asarray(loaded.vertices),
                            triangles=np.asarray(loaded.faces), name=name or Path(path).stem)


# ---------------------------------------------------------------------------------------
# Primitives (built in code; normals point outward for the closed box, inward for
# containers: trough, cylinder and funnel, where particles sit inside)
# ---------------------------------------------------------------------------------------

def _grid_triangles(nu: int, nv: int, offset: int = 0) -> np.ndarray:
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = offset + i * (nv + 1) + j
    b = a + (nv + 1)
    tris = np.concatenate([np.stack([a, b, b + 1], -1), np.stack([a, b + 1, a + 1], -1)])
    return tris.reshape(-1, 3)


def mesh_plate(*, size_x: float, size_y: float, cell_count_x: int = 1,
               cell_count_y: int = 1, name: str = "plate") -> TriangleMesh:
    """A flat rectangular plate in the plane z = 0, centred on the origin, normal +z.

    Parameters
    ----------
    size_x, size_y : float
        Plate side lengths [m].
    cell_count_x, cell_count_y : int
        Subdivisions; the plate has ``2 * cell_count_x * cell_count_y`` triangles.
    """
    if size_x <= 0 or size_y <= 0 or cell_count_x < 1 or cell_count_y < 1:
        raise InputError(f"plate: sizes ({size_x}, {size_y}) m must be > 0 and cell counts "
                         f"({cell_count_x}, {cell_count_y}) >= 1")
    x = np.linspace(-size_x / 2, size_x / 2, cell_count_x + 1)
    y = np.linspace(-size_y / 2, size_y / 2, cell_count_y + 1)
    X, Y = np.meshgrid(x, y, indexing="ij")
    verts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    return mesh_from_arrays(vertices=verts, triangles=_grid_triangles(cell_count_x,
                                                                      cell_count_y), name=name)


_BOX_FACES = (  # corner indices of each face, counter-clockwise seen from outside
    (0, 2, 3, 1),  # bottom z = lo (normal -z)
    (4, 5, 7, 6),  # top
    (0, 1, 5, 4),  # y = lo
    (2, 6, 7, 3),  # y = hi
    (0, 4, 6, 2),  # x = lo
    (1, 3, 7, 5),  # x = hi
)


def _box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1],
                      hi[2] if i & 4 else lo[2]] for i in range(8)])


def mesh_box(*, lower: tuple[float, float, float], upper: tuple[float, float, float],
             open_top: bool = False, name: str = "box") -> TriangleMesh:
    """An axis-aligned box of 12 triangles, or an open box (trough) without its top.

    Parameters
    ----------
    lower, upper : tuple of 3 floats
        Opposite corners [m].
    open_top : bool
        Leave out the face at ``z = upper[2]`` (a trough, 10 triangles). The closed box
        has outward normals; the open box has inward normals (particles sit inside).
    """
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    if not np.all(hi > lo):
        raise InputError(f"box '{name}': upper {tuple(hi)} m must exceed lower {tuple(lo)} m "
                         "in x, y and z")
    faces = [f for k, f in enumerate(_BOX_FACES) if not (open_top and k == 1)]
    tris = []
    for a, b, c, d in faces:
        tris += [(a, b, c), (a, c, d)] if not open_top else [(a, c, b), (a, d, c)]
    return mesh_from_arrays(vertices=_box_corners(lo, hi), triangles=np.array(tris), name=name)


def mesh_frustum(*, radius_bottom: float, radius_top: float, height: float,
                 segment_count: int = 48, base_z: float = 0.0,
                 name: str = "frustum") -> TriangleMesh:
    """The lateral surface of a frustum (open at both ends) about the z axis.

    A cylinder has equal radii; a funnel has a small ``radius_bottom`` (the outlet).
    Normals point inward (towards the axis).

    Parameters
    ----------
    radius_bottom, radius_top : float
        Radii at ``z = base_z`` and ``z = base_z + height`` [m]; both > 0.
    height : float
        Height [m].
    segment_count : int
        Facets around the circumference [-].
    base_z : float
        Height of the bottom rim [m].
    """
    if min(radius_bottom, radius_top, height) <= 0 or segment_count < 3:
        raise InputError(f"frustum '{name}': radii ({radius_bottom}, {radius_top}) m and "
                         f"height {height} m must be > 0; segment_count {segment_count} >= 3")
    phi = 2 * np.pi * np.arange(segment_count) / segment_count
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    bottom = np.column_stack([radius_bottom * ring, np.full(segment_count, base_z)])
    top = np.column_stack([radius_top * ring, np.full(segment_count, base_z + height)])
    i = np.arange(segment_count)
    j = (i + 1) % segment_count
    n = segment_count
    tris = np.concatenate([np.stack([i, n + i, j], 1), np.stack([j, n + i, n + j], 1)])
    return mesh_from_arrays(vertices=np.concatenate([bottom, top]), triangles=tris, name=name)


def mesh_cylinder(*, radius: float, height: float, segment_count: int = 48,
                  base_z: float = 0.0, name: str = "cylinder") -> TriangleMesh:
    """An open cylinder about the z axis (the lifting cylinder); normals inward.

    Parameters as :func:`mesh_frustum` with ``radius_bottom = radius_top = radius`` [m].
    """
    return mesh_frustum(radius_bottom=radius, radius_top=radius, height=height,
                        segment_count=segment_count, base_z=base_z, name=name)


# ---------------------------------------------------------------------------------------
# Narrow phase (scalar @njit; arrays are read-only inputs, nothing is allocated). Inlined
# into the kernels at the Numba IR level: as plain calls, the slip test's mesh pass took
# twice as long
# ---------------------------------------------------------------------------------------

@njit(error_model="numpy", cache=True, inline="always")
def _segment_feature(px, py, pz, vertices, lo, hi):
    """Closest point on the segment (lo, hi) with a canonical vertex/edge classification.

    Returns ``(kind, vertex, cx, cy, cz, dist2)`` with ``kind`` FEATURE_EDGE (vertex -1)
    or FEATURE_VERTEX (the vertex id).
    """
    ax, ay, az = vertices[lo, 0], vertices[lo, 1], vertices[lo, 2]
    ex, ey, ez = vertices[hi, 0] - ax, vertices[hi, 1] - ay, vertices[hi, 2] - az
    t = ((px - ax) * ex + (py - ay) * ey + (pz - az) * ez) / (ex * ex + ey * ey + ez * ez)
    if t <= _EDGE_PARAMETER_EPS:
        kind, vert, cx, cy, cz = 2, lo, ax, ay, az
    elif t >= 1.0 - _EDGE_PARAMETER_EPS:
        kind, vert = 2, hi
        cx, cy, cz = vertices[hi, 0], vertices[hi, 1], vertices[hi, 2]
    else:
        kind, vert, cx, cy, cz = 1, -1, ax + t * ex, ay + t * ey, az + t * ez
    return kind, vert, cx, cy, cz, (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2


@njit(error_model="numpy", cache=True, inline="always")
def triangle_closest_feature(px, py, pz, vertices, triangles, triangle_edges,
                             edge_vertices, tri, cutoff2=np.inf):
    """Closest point of triangle ``tri`` to the point p, and the feature it lies on.

    Parameters
    ----------
    px, py, pz : float
        The point (sphere centre), same frame as ``vertices`` [m].
    vertices : ndarray of shape (nv, 3)
        Vertex positions [m].
    triangles, triangle_edges, edge_vertices : int64 arrays
        As in :class:`TriangleMesh`.
    tri : int
        Triangle index.
    cutoff2 : float
        A squared distance [m^2] beyond which the caller needs no feature: a point whose
        projection lies outside the triangle and whose distance is provably above it
        returns ``kind = -1``, ``feature = -1`` and that lower bound as ``dist2``,
        without the three edge tests.

    Returns
    -------
    (kind, feature, cx, cy, cz, dist2)
        ``kind`` is FEATURE_FACE (feature = tri), FEATURE_EDGE (global edge id) or
        FEATURE_VERTEX (vertex id); ``(cx, cy, cz)`` the closest point [m]; ``dist2`` the
        squared distance [m^2].
    """
    i0, i1, i2 = triangles[tri, 0], triangles[tri, 1], triangles[tri, 2]
    ax, ay, az = vertices[i0, 0], vertices[i0, 1], vertices[i0, 2]
    e1x, e1y, e1z = vertices[i1, 0] - ax, vertices[i1, 1] - ay, vertices[i1, 2] - az
    e2x, e2y, e2z = vertices[i2, 0] - ax, vertices[i2, 1] - ay, vertices[i2, 2] - az
    wx, wy, wz = px - ax, py - ay, pz - az
    d00 = e1x * e1x + e1y * e1y + e1z * e1z
    d01 = e1x * e2x + e1y * e2y + e1z * e2z
    d11 = e2x * e2x + e2y * e2y + e2z * e2z
    d20 = wx * e1x + wy * e1y + wz * e1z
    d21 = wx * e2x + wy * e2y + wz * e2z
    den = d00 * d11 - d01 * d01
    b1 = (d11 * d20 - d01 * d21) / den
    b2 = (d00 * d21 - d01 * d20) / den
    b0 = 1.0 - b1 - b2
    if b0 > _BARYCENTRIC_EPS and b1 > _BARYCENTRIC_EPS and b2 > _BARYCENTRIC_EPS:
        cx = ax + b1 * e1x + b2 * e2x
        cy = ay + b1 * e1y + b2 * e2y
        cz = az + b1 * e1z + b2 * e2z
        return 0, tri, cx, cy, cz, (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2
    if cutoff2 < np.inf:
        # outside: the distance is at least that to the plane and, in the plane, to the
        # line of each edge whose opposite barycentric coordinate is negative (|b_k| times
        # the height over that edge, height^2 = den / |edge|^2); the margin covers round-off
        plane2 = wx * wx + wy * wy + wz * wz - (b1 * d20 + b2 * d21)
        line2 = 0.0
        if b0 < 0.0:
            line2 = max(line2, b0 * b0 * den / (d00 + d11 - 2.0 * d01))
        if b1 < 0.0:
            line2 = max(line2, b1 * b1 * den / d11)
        if b2 < 0.0:
            line2 = max(line2, b2 * b2 * den / d00)
        bound2 = max(plane2, 0.0) + line2
        if bound2 > cutoff2 * (1.0 + 1e-6):
            return -1, -1, px, py, pz, bound2
    best_kind, best_feature = 1, -1
    bx = by = bz = 0.0
    best = np.inf
    for k in range(3):
        e = triangle_edges[tri, k]
        kind, vert, cx, cy, cz, d2 = _segment_feature(px, py, pz, vertices,
                                                      edge_vertices[e, 0], edge_vertices[e, 1])
        if d2 < best:
            best = d2
            best_kind = kind
            best_feature = e if kind == 1 else vert
            bx, by, bz = cx, cy, cz
    return best_kind, best_feature, bx, by, bz, best


@njit(error_model="numpy", cache=True, inline="always")
def sphere_triangle_contact(px, py, pz, radius, tri, vertices, triangles, triangle_edges,
                            edge_vertices, edge_triangle_start, edge_triangle_ids,
                            vertex_triangle_start, vertex_triangle_ids):
    """Contact of a sphere with triangle ``tri``, reported only by the feature's owner.

    Applies the one-contact rule of the module docstring: a face contact is kept; an
    edge or vertex contact is kept only if every triangle sharing the feature finds it
    as its own closest feature, and only by the lowest-id such triangle.

    Parameters
    ----------
    px, py, pz : float
        Sphere centre, frame of ``vertices`` [m].
    radius : float
        Sphere radius [m].
    tri : int
        Candidate triangle.
    vertices ... vertex_triangle_ids : arrays
        As in :class:`TriangleMesh` (``vertices`` may be the posed world vertices).

    Returns
    -------
    (found, cx, cy, cz, nx, ny, nz, overlap, kind, feature)
        ``found`` whether this triangle reports a contact; the contact point (closest
        point on the mesh) [m]; the unit normal from the mesh onto the sphere [-]; the
        overlap ``radius - distance`` [m]; the feature kind and id.
    """
    kind, feature, cx, cy, cz, d2 = triangle_closest_feature(
        px, py, pz, vertices, triangles, triangle_edges, edge_vertices, tri, radius * radius)
    if d2 >= radius * radius:
        return False, cx, cy, cz, 0.0, 0.0, 0.0, 0.0, kind, feature
    if kind != 0:
        if kind == 1:
            start, stop = edge_triangle_start[feature], edge_triangle_start[feature + 1]
        else:
            start, stop = vertex_triangle_start[feature], vertex_triangle_start[feature + 1]
        for s in range(start, stop):
            other = edge_triangle_ids[s] if kind == 1 else vertex_triangle_ids[s]
            if other == tri:
                continue
            if other < tri:  # a lower id shares the feature: tri does not report it, either way
                return False, cx, cy, cz, 0.0, 0.0, 0.0, 0.0, kind, feature
            k2, f2, _, _, _, _ = triangle_closest_feature(
                px, py, pz, vertices, triangles, triangle_edges, edge_vertices, other)
            if k2 != kind or f2 != feature:
                return False, cx, cy, cz, 0.0, 0.0, 0.0, 0.0, kind, feature
    dist = math.sqrt(d2)
    if dist > 1e-12 * radius:
        nx, ny, nz = (px - cx) / dist, (py - cy) / dist, (pz - cz) / dist
    else:  # centre on the surface: the triangle's normal
        i0, i1, i2 = triangles[tri, 0], triangles[tri, 1], triangles[tri, 2]
        ux = vertices[i1, 0] - vertices[i0, 0]
        uy = vertices[i1, 1] - vertices[i0, 1]
        uz = vertices[i1, 2] - vertices[i0, 2]
        vx = vertices[i2, 0] - vertices[i0, 0]
        vy = vertices[i2, 1] - vertices[i0, 1]
        vz = vertices[i2, 2] - vertices[i0, 2]
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        n = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / n, ny / n, nz / n
    return True, cx, cy, cz, nx, ny, nz, radius - dist, kind, feature


class MeshContacts(NamedTuple):
    """Deduplicated contacts of one sphere with one mesh.

    Attributes
    ----------
    points : ndarray of shape (m, 3)
        Contact points on the mesh [m].
    normals : ndarray of shape (m, 3)
        Unit normals from the mesh onto the sphere [-].
    overlaps : ndarray of shape (m,)
        ``radius - distance`` [m], > 0.
    triangle_ids : ndarray of shape (m,), int64
        Reporting triangle of each contact.
    kinds : ndarray of shape (m,), int64
        FEATURE_FACE, FEATURE_EDGE or FEATURE_VERTEX.
    """

    points: np.ndarray
    normals: np.ndarray
    overlaps: np.ndarray
    triangle_ids: np.ndarray
    kinds: np.ndarray


@njit(error_model="numpy", cache=True)
def _sphere_mesh_contacts(px, py, pz, radius, candidates, vertices, triangles,
                          triangle_edges, edge_vertices, e_start, e_ids, v_start, v_ids,
                          out_f, out_i):
    m = 0
    for c in range(len(candidates)):
        tri = candidates[c]
        found, cx, cy, cz, nx, ny, nz, ov, kind, _ = sphere_triangle_contact(
            px, py, pz, radius, tri, vertices, triangles, triangle_edges, edge_vertices,
            e_start, e_ids, v_start, v_ids)
        if found:
            out_f[m, 0], out_f[m, 1], out_f[m, 2] = cx, cy, cz
            out_f[m, 3], out_f[m, 4], out_f[m, 5] = nx, ny, nz
            out_f[m, 6] = ov
            out_i[m, 0], out_i[m, 1] = tri, kind
            m += 1
    return m


def sphere_mesh_contacts(*, centre: np.ndarray, radius: float, mesh: TriangleMesh,
                         candidates: np.ndarray | None = None,
                         vertices: np.ndarray | None = None) -> MeshContacts:
    """All contacts of one sphere with a mesh, one per touched surface feature.

    Parameters
    ----------
    centre : ndarray of shape (3,)
        Sphere centre [m].
    radius : float
        Sphere radius [m].
    mesh : TriangleMesh
        The mesh (topology).
    candidates : ndarray of int, optional
        Candidate triangle ids (from :func:`mesh_grid_candidates`); default all.
    vertices : ndarray of shape (nv, 3), optional
        Posed vertex positions [m]; default the mesh's own.
    """
    cand = np.arange(mesh.triangle_count) if candidates is None else np.asarray(candidates)
    verts = mesh.vertices if vertices is None else np.ascontiguousarray(vertices, float)
    out_f = np.empty((len(cand), 7))
    out_i = np.empty((len(cand), 2), dtype=np.int64)
    c = np.asarray(centre, dtype=float)
    m = _sphere_mesh_contacts(c[0], c[1], c[2], float(radius), cand.astype(np.int64), verts,
                              mesh.triangles, mesh.triangle_edges, mesh.edge_vertices,
                              mesh.edge_triangle_start, mesh.edge_triangle_ids,
                              mesh.vertex_triangle_start, mesh.vertex_triangle_ids,
                              out_f, out_i)
    return MeshContacts(points=out_f[:m, :3], normals=out_f[:m, 3:6], overlaps=out_f[:m, 6],
                        triangle_ids=out_i[:m, 0], kinds=out_i[:m, 1])


# ---------------------------------------------------------------------------------------
# Broad phase: uniform grid of triangle bounding boxes in the mesh body frame
# ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MeshGrid:
    """Triangles binned by bounding box into a uniform grid (mesh body frame).

    Attributes
    ----------
    origin : ndarray of shape (3,)
        Low corner of the grid [m].
    cell_size : float
        Cell edge length [m].
    dims : ndarray of shape (3,), int64
        Cells along x, y, z.
    cell_start, cell_triangles : ndarray of int64
        Triangles of cell c: ``cell_triangles[cell_start[c]:cell_start[c + 1]]``.
    triangle_lower, triangle_upper : ndarray of shape (nt, 3)
        Triangle bounding boxes [m].
    """

    origin: np.ndarray
    cell_size: float
    dims: np.ndarray
    cell_start: np.ndarray
    cell_triangles: np.ndarray
    triangle_lower: np.ndarray
    triangle_upper: np.ndarray


@njit(error_model="numpy", cache=True)
def cell_index(x, origin, h, dim):
    """Index of the grid cell holding coordinate x [m] along one axis (origin [m], cell
    edge h [m], dim cells), clamped to the grid."""
    i = int(math.floor((x - origin) / h))
    return min(max(i, 0), dim - 1)


@njit(error_model="numpy", cache=True)
def _grid_fill(tlo, thi, origin, h, dims, start, out, count_only):
    nt = len(tlo)
    for t in range(nt):
        i0 = cell_index(tlo[t, 0], origin[0], h, dims[0])
        i1 = cell_index(thi[t, 0], origin[0], h, dims[0])
        j0 = cell_index(tlo[t, 1], origin[1], h, dims[1])
        j1 = cell_index(thi[t, 1], origin[1], h, dims[1])
        k0 = cell_index(tlo[t, 2], origin[2], h, dims[2])
        k1 = cell_index(thi[t, 2], origin[2], h, dims[2])
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                for k in range(k0, k1 + 1):
                    c = (i * dims[1] + j) * dims[2] + k
                    if count_only:
                        start[c + 1] += 1
                    else:
                        out[start[c]] = t
                        start[c] += 1


MESH_GRID_MAX_CELLS = 1 << 24
"""Largest number of cells a :class:`MeshGrid` may have [-]."""


def mesh_grid_build(mesh: TriangleMesh, *, cell_size: float) -> MeshGrid:
    """Bin a mesh's triangles into a uniform grid (built once, in the body frame).

    Parameters
    ----------
    mesh : TriangleMesh
        The mesh.
    cell_size : float
        Cell edge [m]; about the particle diameter plus skin, or the typical triangle
        size if that is larger.

    Raises
    ------
    InputError
        If the cell size is not positive or would give more than
        :data:`MESH_GRID_MAX_CELLS` cells.
    """
    v = mesh.vertices[mesh.triangles]
    tlo = np.ascontiguousarray(v.min(axis=1))
    thi = np.ascontiguousarray(v.max(axis=1))
    lo = tlo.min(axis=0)
    hi = thi.max(axis=0)
    if not cell_size > 0:
        raise InputError(f"mesh grid cell_size = {cell_size} m must be > 0")
    dims = np.maximum(np.ceil((hi - lo) / cell_size).astype(np.int64), 1)
    if int(np.prod(dims)) > MESH_GRID_MAX_CELLS:
        raise InputError(f"mesh '{mesh.name}': cell_size = {cell_size} m gives {dims.tolist()}"
                         f" cells (> {MESH_GRID_MAX_CELLS}); use a larger cell size")
    ncell = int(np.prod(dims))
    start = np.zeros(ncell + 1, dtype=np.int64)
    _grid_fill(tlo, thi, lo, float(cell_size), dims, start, start[:0], True)
    start = np.cumsum(start)
    out = np.empty(start[-1], dtype=np.int64)
    cursor = start[:-1].copy()
    _grid_fill(tlo, thi, lo, float(cell_size), dims, cursor, out, False)
    return MeshGrid(origin=lo, cell_size=float(cell_size), dims=dims, cell_start=start,
                    cell_triangles=out, triangle_lower=tlo, triangle_upper=thi)


@njit(error_model="numpy", cache=True)
def _query_one(p, rot, trans, r, origin, h, dims, cstart, ctris, tlo, thi, out, write):
    # particle centre in the mesh body frame: X = R^T (x - d)
    dx, dy, dz = p[0] - trans[0], p[1] - trans[1], p[2] - trans[2]
    q0 = rot[0, 0] * dx + rot[1, 0] * dy + rot[2, 0] * dz
    q1 = rot[0, 1] * dx + rot[1, 1] * dy + rot[2, 1] * dz
    q2 = rot[0, 2] * dx + rot[1, 2] * dy + rot[2, 2] * dz
    lo0, lo1, lo2 = q0 - r, q1 - r, q2 - r
    hi0, hi1, hi2 = q0 + r, q1 + r, q2 + r
    # boxes entirely outside the grid find nothing
    if (hi0 < origin[0] or hi1 < origin[1] or hi2 < origin[2]
            or lo0 > origin[0] + dims[0] * h or lo1 > origin[1] + dims[1] * h
            or lo2 > origin[2] + dims[2] * h):
        return 0
    i0, i1 = cell_index(lo0, origin[0], h, dims[0]), cell_index(hi0, origin[0], h, dims[0])
    j0, j1 = cell_index(lo1, origin[1], h, dims[1]), cell_index(hi1, origin[1], h, dims[1])
    k0, k1 = cell_index(lo2, origin[2], h, dims[2]), cell_index(hi2, origin[2], h, dims[2])
    m = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            for k in range(k0, k1 + 1):
                c = (i * dims[1] + j) * dims[2] + k
                for s in range(cstart[c], cstart[c + 1]):
                    t = ctris[s]
                    if (thi[t, 0] < lo0 or tlo[t, 0] > hi0 or thi[t, 1] < lo1
                            or tlo[t, 1] > hi1 or thi[t, 2] < lo2 or tlo[t, 2] > hi2):
                        continue
                    # report once: from the cell of the intersection's low corner
                    if (cell_index(max(tlo[t, 0], lo0), origin[0], h, dims[0]) != i
                            or cell_index(max(tlo[t, 1], lo1), origin[1], h, dims[1]) != j
                            or cell_index(max(tlo[t, 2], lo2), origin[2], h, dims[2]) != k):
                        continue
                    if write:
                        out[m] = t
                    m += 1
    return m


@njit(error_model="numpy", parallel=True, cache=True)
def _query_all(centres, reach, rot, trans, origin, h, dims, cstart, ctris, tlo, thi):
    n = len(centres)
    counts = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int64)
    for p in prange(n):
        counts[p + 1] = _query_one(centres[p], rot, trans, reach[p], origin, h, dims,
                                   cstart, ctris, tlo, thi, dummy, False)
    start = np.cumsum(counts)
    ids = np.empty(start[-1], dtype=np.int64)
    for p in prange(n):
        _query_one(centres[p], rot, trans, reach[p], origin, h, dims, cstart, ctris, tlo,
                   thi, ids[start[p]:start[p + 1]], True)
    return start, ids


def mesh_grid_candidates(grid: MeshGrid, *, centres: np.ndarray, radii: np.ndarray,
                         skin: float = 0.0, rotation: np.ndarray | None = None,
                         translation: np.ndarray | None = None
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Candidate triangles near each sphere (bounding-box overlap), each listed once.

    Parameters
    ----------
    grid : MeshGrid
        The mesh's grid (body frame).
    centres : ndarray of shape (n, 3)
        Sphere centres, world frame [m].
    radii : ndarray of shape (n,)
        Sphere radii [m].
    skin : float
        Extra reach for a Verlet-style list [m].
    rotation : ndarray of shape (3, 3), optional
        Mesh pose ``R`` (world = R body + d); default identity.
    translation : ndarray of shape (3,), optional
        Mesh pose ``d`` [m]; default zero.

    Returns
    -------
    start : ndarray of shape (n + 1,), int64
        CSR offsets.
    triangle_ids : ndarray of int64
        Candidates of sphere i: ``triangle_ids[start[i]:start[i + 1]]``.
    """
    rot = np.eye(3) if rotation is None else np.ascontiguousarray(rotation, float)
    trans = np.zeros(3) if translation is None else np.ascontiguousarray(translation, float)
    reach = np.ascontiguousarray(radii, float) + float(skin)
    return _query_all(np.ascontiguousarray(centres, float), reach, rot, trans, grid.origin,
                      grid.cell_size, grid.dims, grid.cell_start, grid.cell_triangles,
                      grid.triangle_lower, grid.triangle_upper)
