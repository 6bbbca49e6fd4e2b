"""VTK output for ParaView: particles and posed meshes as ``.vtu``, time series as ``.pvd``.

meshio (5.3) writes XML unstructured grids (``.vtu``) but no polydata (``.vtp``), so both
particles (one ``vertex`` cell per particle) and meshes (``triangle`` cells) are written
as ``.vtu``; ParaView reads both, and its "Point Gaussian" representation draws the
particles at their ``radius``. Every file is written atomically
(:func:`soilbin.atomic.write_atomic`), and the ``.pvd`` collection is rewritten
atomically after each step, so an interrupted run leaves readable files.

Use :class:`VtkSeries` during a run::

    series = VtkSeries(directory=out, name="particles")
    series.write_particles(step=100, time=0.01, positions=x, radii=r, velocities=v,
                           template_ids=tid)
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from soilbin.atomic import write_atomic, write_text_atomic
from soilbin.dem.meshes import TriangleMesh
from soilbin.errors import InputError
from soilbin.paths import file_safe_name


def _check_field(name: str, values: np.ndarray, count: int, *,
                 vector: bool = False) -> np.ndarray:
    """``values`` as an array of ``count`` rows (of 3 components where ``vector``)."""
    a = np.asarray(values)
    if vector and (a.ndim != 2 or a.shape[1] != 3):
        raise InputError(f"VTK field '{name}': shape {a.shape}; allowed: (n, 3), one "
                         "3-vector per point")
    if a.shape[:1] != (count,):
        raise InputError(f"VTK field '{name}': first dimension {a.shape[:1]} must equal the "
                         f"number of points {count}")
    return a


def vtk_write_particles(path: str | Path, *, positions: np.ndarray, radii: np.ndarray,
                        velocities: np.ndarray | None = None,
                        template_ids: np.ndarray | None = None,
                        fields: dict[str, np.ndarray] | None = None) -> Path:
    """Write particles as a ``.vtu`` of vertex cells with per-particle data.

    Parameters
    ----------
    path : path-like
        Output file (``.vtu``).
    positions : ndarray of shape (n, 3)
        Particle (or sphere) centres [m].
    radii : ndarray of shape (n,)
        Radii [m] (point data ``radius``).
    velocities : ndarray of shape (n, 3), optional
        Velocities [m/s] (point data ``velocity``); not written when omitted.
    template_ids : ndarray of shape (n,), int, optional
        Template index (point data ``template_id``); not written when omitted.
    fields : dict of str to ndarray of shape (n,) or (n, c), optional
        More per-particle data, written under their names (give the unit in the name,
        for example ``"force_N"``).

    Raises
    ------
    InputError
        ``positions`` or ``velocities`` not of shape (n, 3), or another array whose
        first dimension is not n (the error names the array).
    """
    import meshio

    x = np.asarray(positions, dtype=np.float64)
    n = len(x) if x.ndim else 0
    x = _check_field("positions", x, n, vector=True)
    data = {"radius": _check_field("radii", radii, n).astype(np.float64)}
    if velocities is not None:
        data["velocity"] = _check_field("velocities", velocities, n,
                                        vector=True).astype(np.float64)
    if template_ids is not None:
        data["template_id"] = _check_field("template_id", template_ids, n).astype(np.int32)
    for key, value in (fields or {}).items():
        if key in data:
            raise InputError(f"VTK field '{key}' is already written; choose another name")
        data[key] = _check_field(key, value, n)
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    grid = meshio.Mesh(points=x, cells=cells, point_data=data)
    return write_atomic(path, lambda p: meshio.write(p, grid, file_format="vtu"))


def vtk_write_mesh(path: str | Path, *, mesh: TriangleMesh, rotation: np.ndarray | None = None,
                   translation: np.ndarray | None = None,
                   cell_fields: dict[str, np.ndarray] | None = None) -> Path:
    """Write a mesh at its pose ``x = R X + d`` as a ``.vtu`` of triangles.

    Parameters
    ----------
    path : path-like
        Output file (``.vtu``).
    mesh : TriangleMesh
        The mesh (body-frame vertices).
    rotation : ndarray of shape (3, 3), optional
        ``R`` of the pose; default identity.
    translation : ndarray of shape (3,), optional
        ``d`` of the pose [m]; default zero.
    cell_fields : dict of str to ndarray of shape (nt,) or (nt, c), optional
        Per-triangle data, for example a pressure [Pa].
    """
    import meshio

    R = np.eye(3) if rotation is None else np.asarray(rotation, float)
    d = np.zeros(3) if translation is None else np.asarray(translation, float)
    points = mesh.vertices @ R.T + d
    cell_data = {"triangle_normal": [mesh.triangle_normals @ R.T]}
    for key, value in (cell_fields or {}).items():
        cell_data[key] = [_check_field(key, value, mesh.triangle_count)]
    grid = meshio.Mesh(points=points, cells=[("triangle", mesh.triangles)], cell_data=cell_data)
    return write_atomic(path, lambda p: meshio.write(p, grid, file_format="vtu"))


def _clip_polygon(points: list[np.ndarray], point: np.ndarray, normal: np.ndarray,
                  ) -> list[np.ndarray]:
    """The part of a convex polygon (its corners in order) on the side
    ``(x - point) . normal >= 0`` (Sutherland-Hodgman, one half-space)."""
    out = []
    for k, a in enumerate(points):
        b = points[(k + 1) % len(points)]
        da, db = float((a - point) @ normal), float((b - point) @ normal)
        if da >= 0.0:
            out.append(a)
        if (da >= 0.0) != (db >= 0.0):
            out.append(a + (b - a) * (da / (da - db)))
    return out


def plane_wall_faces(wall_point: np.ndarray, wall_normal: np.ndarray, lo: np.ndarray,
                     hi: np.ndarray) -> list[np.ndarray]:
    """The face of each plane wall: the plane inside the box ``lo``..``hi`` [m] and on
    the inner side of every other wall, as its corners in order (shape (c, 3) [m]; c = 0
    for a wall with no face there).

    Each plane is first cut to the box: a large square in the plane, clipped by the six
    box faces, then by the other walls' half-spaces (``(x - p_k) . n_k >= 0``).
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    size = 2.0 * float(np.linalg.norm(hi - lo))
    box = [(lo, np.eye(3)[d]) for d in range(3)] + [(hi, -np.eye(3)[d]) for d in range(3)]
    faces = []
    for k in range(len(wall_point)):
        n = np.asarray(wall_normal[k], float)
        # the point of the plane nearest the box centre, and two directions in the plane
        centre = 0.5 * (lo + hi)
        origin = centre - float((centre - wall_point[k]) @ n) * n
        u = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        polygon = [origin + size * (su * u + sv * v)
                   for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        others = [(wall_point[j], wall_normal[j]) for j in range(len(wall_point)) if j != k]
        for point, normal in box + others:
            if polygon:
                polygon = _clip_polygon(polygon, np.asarray(point, float),
                                        np.asarray(normal, float))
        faces.append(np.array(polygon).reshape(-1, 3))
    return faces


def vtk_write_walls(path: str | Path, *, wall_point: np.ndarray, wall_normal: np.ndarray,
                    lo: np.ndarray, hi: np.ndarray) -> Path:
    """Write the plane walls' faces (:func:`plane_wall_faces`) as a ``.vtu`` of
    triangles (each face fanned from its first corner), with the cell data
    ``wall_index`` and ``wall_normal``. Positions [m]."""
    import meshio

    points, triangles, index, normals = [], [], [], []
    for k, face in enumerate(plane_wall_faces(wall_point, wall_normal, lo, hi)):
        first = sum(len(f) for f in points)
        points.append(face)
        for c in range(1, len(face) - 1):
            triangles.append((first, first + c, first + c + 1))
            index.append(k)
            normals.append(wall_normal[k])
    grid = meshio.Mesh(
        points=np.concatenate(points) if points else np.zeros((0, 3)),
        cells=[("triangle", np.array(triangles, np.int64).reshape(-1, 3))],
        cell_data={"wall_index": [np.array(index, np.int32)],
                   "wall_normal": [np.array(normals, float).reshape(-1, 3)]})
    return write_atomic(path, lambda p: meshio.write(p, grid, file_format="vtu"))


class PvdCollection:
    """A ParaView ``.pvd`` time series, rewritten atomically after each added step.

    Parameters
    ----------
    path : path-like
        The ``.pvd`` file. An existing file is read, so a restarted run continues it
        (see :meth:`truncate_after`).

    The list stays in time order: :meth:`add` first drops the listed steps at or after
    the added time. So a run that continues the series (a later stage, a resume from a
    checkpoint) appends to it, and a new run that starts again at time 0 in the same
    folder starts a fresh series (the earlier run's ``.vtu`` files stay on disk, unlisted,
    and are overwritten where the step numbers meet).

    Raises
    ------
    InputError
        An existing file that is not a readable ``.pvd`` (not XML, or a ``DataSet``
        without a numeric ``timestep`` or without a ``file``).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.entries: list[tuple[float, str]] = []
        if self.path.exists():
            try:
                root = ET.parse(self.path).getroot()
            except ET.ParseError as exc:
                raise InputError(f"{self.path}: not a readable .pvd file ({exc})") from None
            for k, ds in enumerate(root.iter("DataSet")):
                time, file = ds.get("timestep"), ds.get("file")
                for key, value in (("timestep", time), ("file", file)):
                    if value is None:
                        raise InputError(f"{self.path}: DataSet {k} has no '{key}' "
                                         "attribute; not a readable .pvd time series")
                try:
                    self.entries.append((float(time), file))
                except ValueError:
                    raise InputError(f"{self.path}: DataSet {k} has timestep = {time!r}; "
                                     "allowed: a number [s]") from None

    def add(self, *, time: float, file: str | Path) -> None:
        """Add a step (``time`` [s]; ``file`` relative to the ``.pvd`` folder) and save.

        The steps listed at or after ``time`` are dropped first (see the class)."""
        rel = Path(file)
        if rel.is_absolute():
            rel = rel.relative_to(self.path.parent.resolve()) \
                if rel.is_relative_to(self.path.parent.resolve()) else rel
        # a step at or before the last listed one is a new run (or a redone frame)
        self.entries = [e for e in self.entries if e[0] < float(time)]
        self.entries.append((float(time), rel.as_posix()))
        self.save()

    def truncate_after(self, time: float) -> None:
        """Drop the steps later than ``time`` [s] (after a restart from a checkpoint)."""
        self.entries = [e for e in self.entries if e[0] <= time]
        self.save()

    def save(self) -> None:
        """Write the collection atomically."""
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "  <Collection>"]
        lines += [f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(f)}/>'
                  for t, f in self.entries]
        lines += ["  </Collection>", "</VTKFile>", ""]
        write_text_atomic(self.path, "\n".join(lines))


class VtkSeries:
    """Particle or mesh snapshots of one run, listed in ``<name>.pvd``.

    Parameters
    ----------
    directory : path-like
        Output folder (created if needed).
    name : str
        Series name: files are ``<name>_<step:08d>.vtu`` and ``<name>.pvd``.
    """

    def __init__(self, *, directory: str | Path, name: str) -> None:
        self.directory = Path(directory)
        self.name = name
        self.collection = PvdCollection(self.directory / f"{name}.pvd")

    def _file(self, step: int) -> Path:
        return self.directory / f"{self.name}_{int(step):08d}.vtu"

    def write_particles(self, *, step: int, time: float, positions: np.ndarray,
                        radii: np.ndarray, velocities: np.ndarray, template_ids: np.ndarray,
                        fields: dict[str, np.ndarray] | None = None) -> Path:
        """Write one particle snapshot and list it (arguments as
        :func:`vtk_write_particles`; ``time`` [s])."""
        path = vtk_write_particles(self._file(step), positions=positions, radii=radii,
                                   velocities=velocities, template_ids=template_ids,
                                   fields=fields)
        self.collection.add(time=time, file=path.name)
        return path

    def write_mesh(self, *, step: int, time: float, mesh: TriangleMesh,
                   rotation: np.ndarray | None = None, translation: np.ndarray | None = None,
                   cell_fields: dict[str, np.ndarray] | None = None) -> Path:
        """Write one posed mesh snapshot and list it (arguments as :func:`vtk_write_mesh`)."""
        path = vtk_write_mesh(self._file(step), mesh=mesh, rotation=rotation,
                              translation=translation, cell_fields=cell_fields)
        self.collection.add(time=time, file=path.name)
        return path


def _mesh_series_names(names: list[str]) -> list[str]:
    """File-safe series names of the meshes, one file each: ``mesh<k>_<name>`` for a name
    that is empty, taken by the particles, or shared (after :func:`file_safe_name`)."""
    safe = [file_safe_name(n) for n in names]
    return [f"mesh{k}_{n}" if not n or n == "particles" or safe.count(n) > 1 else n
            for k, n in enumerate(safe)]


class StateVtkWriter:
    """Writes a DEM scene for ParaView every N steps: spheres and posed meshes.

    Use it as the solver's callback (``solver.run(state, steps=..., callback=writer,
    callback_every=N)``) and call it once before the run for the initial frame. Files:
    ``particles.pvd`` (spheres at their centres [m] with ``radius`` [m], ``velocity``
    [m/s], ``angular_velocity`` [rad/s], ``force_N`` [N] and ``template_id``: -1 for a
    free sphere, else the clump's template index), one
    ``<mesh name>.pvd`` per mesh at its pose (the name made file-safe by
    :func:`file_safe_name`, and ``mesh<k>_<name>`` where that is empty, ``particles`` or
    shared by two meshes), and ``walls.vtu`` (the plane walls' faces
    around the scene of the first frame, written once: planes do not move) when the scene
    has plane walls.

    A writer pointed at a folder that already holds these series continues them by time
    (:class:`PvdCollection`): a run that starts again at time 0 replaces the listed
    frames (a fresh series), a run that goes on from a later time (the next stage of a
    tillage run, a resume from a checkpoint) appends to them.

    Parameters
    ----------
    model : DemModel
        The scene.
    directory : path-like
        Output folder.
    """

    def __init__(self, model, directory: str | Path) -> None:
        from soilbin.dem.kinematics import pose_at

        self._pose_at = pose_at
        self.model = model
        self.particles = VtkSeries(directory=directory, name="particles")
        names = _mesh_series_names([body.mesh.name for body in model.meshes])
        self.meshes = [VtkSeries(directory=directory, name=name) for name in names]
        template = np.full(model.particle_count, -1, dtype=np.int32)
        if model.clump_count:
            counts = np.diff(model.clump_sphere_start)
            template[model.clump_sphere_index] = np.repeat(model.clump_template, counts)
        self.template = template
        self.directory = Path(directory)
        self.walls: Path | None = None
        """``walls.vtu`` once written (at the first frame), else None."""
        self._walls_due = model.wall_count > 0

    def _scene_box(self, state) -> tuple[np.ndarray, np.ndarray]:
        """The box the walls are drawn in [m]: around the spheres and the posed meshes,
        padded by 5 % of its diagonal (at least two sphere diameters), within the domain
        (the domain is only the blow-up limit, often much larger)."""
        m = self.model
        points = [np.asarray(state.position).reshape(-1, 3)]
        for body in m.meshes:
            rotation, translation = self._pose_at(body.kinematics, time=state.time)
            points.append(body.mesh.vertices @ np.asarray(rotation).T + translation)
        points = np.concatenate(points)
        if len(points) == 0:  # nothing to draw around: the domain
            return np.asarray(m.domain_lo, float), np.asarray(m.domain_hi, float)
        lo, hi = points.min(axis=0), points.max(axis=0)
        pad = max(0.05 * float(np.linalg.norm(hi - lo)),
                  4.0 * float(m.radius.max()) if len(m.radius) else 0.0)
        return np.maximum(lo - pad, m.domain_lo), np.minimum(hi + pad, m.domain_hi)

    def __call__(self, state) -> None:
        """Write the current frame of ``state`` (and, at the first, the plane walls)."""
        if self._walls_due:
            self._walls_due = False  # once: planes do not move
            lo, hi = self._scene_box(state)
            faces = plane_wall_faces(self.model.wall_point, self.model.wall_normal, lo, hi)
            if any(len(f) >= 3 for f in faces):  # a file of no triangles would not read back
                self.walls = vtk_write_walls(self.directory / "walls.vtu",
                                             wall_point=self.model.wall_point,
                                             wall_normal=self.model.wall_normal, lo=lo, hi=hi)
        self.particles.write_particles(
            step=state.step, time=state.time, positions=state.position,
            radii=self.model.radius, velocities=state.velocity, template_ids=self.template,
            fields={"angular_velocity": state.angular_velocity, "force_N": state.force})
        for body, series in zip(self.model.meshes, self.meshes, strict=True):
            rotation, translation = self._pose_at(body.kinematics, time=state.time)
            series.write_mesh(step=state.step, time=state.time, mesh=body.mesh,
                              rotation=rotation, translation=translation)
