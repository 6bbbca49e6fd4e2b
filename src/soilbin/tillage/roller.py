"""A rotary tiller roller as triangle meshes: shaft, holders and rotary blades.

Roller frame (the blade frame of :mod:`soilbin.tillage.blades` and
:mod:`soilbin.tillage.kinematics`): the rotation axis is ``y`` through the origin, ``x``
points in the direction of travel and ``z`` up. Seen looking in the direction of
travel, ``+y`` is to the **left**.

Arrangement
-----------
* ``flange_count`` flanges (blade discs) sit on the shaft at ``flange_spacing`` along
  ``y``, centred on ``y = 0``; flange ``k`` is at ``y_k = (k - (F - 1) / 2) s``.
* Each flange carries ``blades_per_flange`` blades (an even number), evenly spaced in
  angle and alternating **left**, **right**, left, right, ... around the flange. A left
  blade is the parametric blade of :func:`soilbin.tillage.blades.rotary_blade`, whose
  bent tangential part points to ``+y``, or the user's STL (``blade = "stl"``, read by
  :func:`soilbin.tillage.blades.load_blade_stl`, drawn as a left blade in the same
  frame); a right blade is its mirror image across its own plane (``y -> -y`` in the
  blade frame). A blade's lowest y rests on its holder face: a left blade on the ``+y``
  face, a right blade on the ``-y`` face, so each bends away from its flange.
* Helical phase: flange ``k`` is turned by ``k * phase_angle`` (forward, i.e. its blades
  reach the soil ``k * phase_angle / omega`` later). The default phase angle
  ``360 deg / (blades_per_flange * flange_count)`` spreads the entries of all blades
  evenly over a revolution (one every 9 deg for 10 flanges x 4 blades), the usual aim
  of a helical arrangement: a smooth torque. Blade ``j`` of flange ``k`` has its tip at
  the polar angle ``phi_kj = phi_0 - k * phase_angle - j * 360 deg / blades_per_flange``
  (polar angle ``atan2(z, x)``, which decreases with forward rotation), ``phi_0`` =
  ``first_tip_angle``.
* Blade seating: each blade is moved in its plane along the radial line through its tip
  until its tip radius equals the nominal rotary radius of its code (245 mm for IT245);
  the parametric blade alone reaches 246.3 mm because its dimensions are estimates
  (``data/rotary_blades.toml``), and on a real roller the holder fixes the rotary radius.
  An STL blade is not seated: its tip radius as drawn is the rotary radius (the drawing
  is the user's statement of the blade on its holder), and ``blade_segment_mm`` does not
  apply to it.
* Holder: a rectangular block on the shaft under each blade's shank, from inside the
  shaft to ``holder_overhang`` beyond the innermost point of the shank, ``holder_width``
  wide (tangentially) and ``holder_thickness`` thick along ``y``, centred on its flange.
* Shaft: a closed cylinder of ``shaft_radius`` along ``y``, as long as the zone width
  ``flange_count * flange_spacing``.

Default: a 1GQK-125 (1.25 m working width)
------------------------------------------
The reference study names the machine (1GQK-125, 1.25 m, GB/T 5669 IT blades, helical
arrangement, alternating left and right) but gives no count, spacing or shaft size. The
numbers below are **estimates**, chosen to be consistent with the 1.25 m width and the
blade geometry, not taken from a drawing of the machine:

* IT245 blades (the study names IT225/IT245; 245 mm is the larger rotary radius);
* 10 flanges, 125 mm apart: ``10 x 125 mm = 1.25 m``, the working width; with the
  IT245 blade reaching 65 mm beside its flange (55 mm bend + 10 mm holder half-thickness
  and blade half-thickness), the left blade of one flange and the right blade of the
  next flange meet, so the zone between flanges is cut over its whole width, and the
  blades' outer edges span 1.256 m;
* 4 blades per flange (2 left + 2 right): two blades per side and flange is the common
  choice for dry-land rotary tillers; 40 blades in all (product sheets of comparable
  1.25 m machines list about 30-40; not verified for this model);
* shaft: a 89 mm tube (radius 44.5 mm), holders 12 mm thick and 40 mm wide: estimates.

Layouts: ``full`` (the whole roller), ``section`` (``section_flange_count`` flanges from
the middle of the roller, with their phases, centred on ``y = 0``, to fit a soil bin
narrower than the roller) and ``single`` (one left blade on its holder and a short
shaft).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from pydantic import model_validator

from soilbin.config import ConfigModel, field
from soilbin.errors import InputError
from soilbin.units import deg_to_rad, mm_to_m

_SEAT_TOLERANCE = 1.0e-7  # tip radius reached by the seating iteration [m]


class RollerConfig(ConfigModel):
    """The roller assembly, in user units (defaults: an estimated 1GQK-125, module doc).

    Raises :class:`~soilbin.errors.InputError` naming the field, value, unit and range.
    """

    blade: Literal["IT245", "IT225", "stl"] = field(
        "IT245", description="blade code (GB/T 5669), or 'stl': the user's own blade")
    blade_stl_path: str = field(
        "", description="STL or OBJ of the left blade for blade = 'stl', in the blade frame "
        "(rotation axis y through the origin); relative to the scene file's folder")
    blade_stl_unit: Literal["mm", "m"] = field("mm", description="length unit of the STL")
    layout: Literal["full", "section", "single"] = field(
        "full", description="full roller, a section of flanges, or a single blade")
    flange_count: int = field(10, ge=1, le=100, description="flanges on the full roller")
    section_flange_count: int = field(2, ge=1, le=100,
                                      description="flanges kept by the 'section' layout")
    blades_per_flange: int = field(4, ge=2, le=12,
                                   description="blades per flange, alternating left/right")
    flange_spacing_mm: float = field(125.0, unit="mm", gt=0, le=1000,
                                     description="distance between flanges along the axis")
    phase_angle_deg: float | None = field(
        None, unit="deg", ge=-180, le=180,
        description="phase step between successive flanges (None: 360 / (blades x flanges))")
    first_tip_angle_deg: float = field(0.0, unit="deg", ge=-360, le=360,
                                       description="polar angle of the tip of blade 0 of "
                                       "flange 0 (0: ahead of the axis, level with it)")
    shaft_radius_mm: float = field(44.5, unit="mm", gt=0, le=200, description="shaft radius")
    holder_thickness_mm: float = field(12.0, unit="mm", gt=0, le=100,
                                       description="holder thickness along the axis")
    holder_width_mm: float = field(40.0, unit="mm", gt=0, le=200,
                                   description="holder width (tangential)")
    holder_overhang_mm: float = field(20.0, unit="mm", ge=0, le=100,
                                      description="holder length beyond the shank's end")
    blade_segment_mm: float = field(4.0, unit="mm", gt=0.5, le=20,
                                    description="mesh segment length along the blade")
    shaft_sections: int = field(48, ge=8, le=720, description="facets around the shaft")

    error_source: ClassVar[str] = "roller"

    @model_validator(mode="after")
    def _consistent(self):
        if self.blade == "stl" and not self.blade_stl_path:
            raise ValueError("blade = 'stl' needs blade_stl_path, the blade's STL file")
        if self.blade != "stl" and self.blade_stl_path:
            raise ValueError(f"blade_stl_path = {self.blade_stl_path!r} is given but blade = "
                             f"{self.blade!r}; set blade = 'stl' to use the file")
        if self.blades_per_flange % 2:
            raise ValueError(f"blades_per_flange = {self.blades_per_flange}: must be even "
                             "(left and right blades alternate)")
        if self.layout == "section" and self.section_flange_count > self.flange_count:
            raise ValueError(f"section_flange_count = {self.section_flange_count} exceeds "
                             f"flange_count = {self.flange_count}")
        return self

    @property
    def phase_angle(self) -> float:
        """Phase step between successive flanges [rad]."""
        if self.phase_angle_deg is None:
            return 2.0 * math.pi / (self.blades_per_flange * self.flange_count)
        return deg_to_rad(self.phase_angle_deg)

    @property
    def blades_per_side(self) -> int:
        """Blades per flange on one side (``z`` of the bite length ``60 v / (z n)``) [-]."""
        return self.blades_per_flange // 2


@dataclass(frozen=True)
class RollerBlade:
    """One blade of the roller.

    Attributes
    ----------
    index : int
        Position in :attr:`RollerAssembly.blades` [-].
    label : str
        ``"F<flange>-<L|R><j>"``, e.g. ``"F03-R1"``: flange number on the full roller,
        side, blade number on the flange.
    flange : int
        Flange number on the full roller [-].
    side : {"left", "right"}
        Bending side (left = ``+y``).
    tip_angle : float
        Polar angle ``atan2(z, x)`` of the tip in the roller frame at t = 0 [rad].
    flange_y : float
        y of the flange plane [m].
    tip : ndarray of shape (3,)
        The tip (vertex farthest from the axis), roller frame [m].
    mesh : soilbin.dem.meshes.TriangleMesh
        The blade, roller frame [m].
    """

    index: int
    label: str
    flange: int
    side: str
    tip_angle: float
    flange_y: float
    tip: np.ndarray
    mesh: object


@dataclass(frozen=True)
class RollerAssembly:
    """A roller as triangle meshes in the roller frame (axis = y through the origin).

    Attributes
    ----------
    config : RollerConfig
        What it was built from.
    blades : tuple of RollerBlade
        One mesh per blade (so forces can be recorded per blade).
    hub : soilbin.dem.meshes.TriangleMesh
        Shaft and holders in one mesh (closed pieces that overlap inside the shaft) [m].
    rotary_radius : float
        Tip radius of the blades [m]: the nominal one of the blade code, or the STL
        blade's as drawn.
    zone_width : float
        Width of soil the flanges of this assembly till, ``flanges x spacing`` [m]
        (for ``single``: ``2 x`` the lateral reach of the blade beside its flange).
    blade_y_range : tuple of 2 floats
        Smallest and largest y of any blade vertex [m].
    axis_point, axis_direction : tuple of 3 floats
        The roller axis: ``(0, 0, 0)`` and ``(0, 1, 0)``.
    """

    config: RollerConfig
    blades: tuple
    hub: object
    rotary_radius: float
    zone_width: float
    blade_y_range: tuple
    axis_point: tuple = (0.0, 0.0, 0.0)
    axis_direction: tuple = (0.0, 1.0, 0.0)

    @property
    def blade_count(self) -> int:
        """Number of blades [-]."""
        return len(self.blades)

    @property
    def working_width(self) -> float:
        """Lateral extent of the blades, ``max y - min y`` of their vertices [m]."""
        return float(self.blade_y_range[1] - self.blade_y_range[0])

    def meshes_at(self, axis_start) -> list[tuple[str, object]]:
        """``(label, TriangleMesh)`` of the hub and every blade, shifted to ``axis_start``.

        These are the body-frame meshes for :func:`soilbin.tillage.kinematics.roller_motion`
        (one motion shared by all of them); the hub is labelled ``"hub"``.

        Parameters
        ----------
        axis_start : sequence of 3 floats
            The axis point at t = 0 [m].
        """
        from soilbin.tillage.kinematics import mesh_at_axis

        out = [("hub", mesh_at_axis(self.hub, axis_start, name="hub"))]
        out += [(b.label, mesh_at_axis(b.mesh, axis_start, name=b.label)) for b in self.blades]
        return out

    def bite_length(self, kin) -> float:
        """Bite ``60 v / (z n)`` of this roller under ``kin`` (z = blades per side) [m]."""
        from soilbin.tillage.kinematics import bite_length

        return bite_length(kin.forward_speed_m_per_s, kin.rotation_rpm,
                           blades_per_side=self.config.blades_per_side)


def _rotation_y(angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about +y (lowers the polar angle atan2(z, x))."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _left_blade(cfg: RollerConfig):
    """Left blade's vertices [m] and faces, and its rotary radius R [m].

    A parametric blade is seated to its nominal radius; an STL blade is taken as drawn,
    its tip radius being R.
    """
    if cfg.blade != "stl":
        return _seated_blade(cfg.blade, mm_to_m(cfg.blade_segment_mm))
    from soilbin.tillage.blades import load_blade_stl

    mesh = load_blade_stl(cfg.blade_stl_path, unit=cfg.blade_stl_unit,
                          unit_field="roller.blade_stl_unit")
    v = np.array(mesh.vertices, float)
    return v, np.asarray(mesh.faces, np.int64), float(np.max(np.hypot(v[:, 0], v[:, 2])))


def _seated_blade(name: str, segment: float):
    """Left blade (trimesh), moved in its plane so its tip radius is nominal; and R [m]."""
    from soilbin.tillage.blades import rotary_blade, rotary_blade_dimensions

    mesh = rotary_blade(name, segment_length=segment)
    nominal = rotary_blade_dimensions(name).rotary_radius
    v = np.array(mesh.vertices, float)
    for _ in range(20):
        r = np.hypot(v[:, 0], v[:, 2])
        i = int(np.argmax(r))
        if abs(r[i] - nominal) < _SEAT_TOLERANCE:
            break
        u = np.array([v[i, 0], 0.0, v[i, 2]]) / r[i]
        v = v + (nominal - r[i]) * u
    else:  # pragma: no cover - the tip radius is a smooth function of the shift
        raise InputError(f"blade {name}: cannot seat the tip at {nominal * 1e3:.1f} mm")
    return v, np.asarray(mesh.faces, np.int64), nominal


def _holder_box(angle: float, r_in: float, r_out: float, width: float, thickness: float,
                y: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed box from radius ``r_in`` to ``r_out`` along polar angle ``angle`` at ``y``."""
    import trimesh

    box = trimesh.creation.box(extents=(r_out - r_in, thickness, width))
    verts = np.asarray(box.vertices, float) + np.array([0.5 * (r_in + r_out), y, 0.0])
    # the box's x axis is radial at polar angle 0; turn it to ``angle``
    verts = verts @ _rotation_y(-angle).T
    return verts, np.asarray(box.faces, np.int64)


def _shaft(radius: float, length: float, sections: int) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder along y, centred on the origin."""
    import trimesh

    cyl = trimesh.creation.cylinder(radius=radius, height=length, sections=sections)
    v = np.asarray(cyl.vertices, float)[:, [0, 2, 1]]  # z axis -> y axis (a reflection)
    return v, np.asarray(cyl.faces, np.int64)[:, ::-1]  # keep the normals outward


def build_roller(config: RollerConfig | None = None) -> RollerAssembly:
    """Build the roller (or a section, or a single blade) of ``config``.

    Parameters
    ----------
    config : RollerConfig, optional
        Geometry and layout; default: the estimated 1GQK-125 (module docstring).

    Returns
    -------
    RollerAssembly
        Meshes in the roller frame (axis y through the origin) [m].

    Examples
    --------
    >>> roller = build_roller(RollerConfig(layout="section", section_flange_count=2))
    >>> roller.blade_count, [b.label for b in roller.blades][:3]
    (8, ['F04-L0', 'F04-R1', 'F04-L2'])
    """
    from soilbin.dem.meshes import mesh_from_arrays

    cfg = config or RollerConfig()
    spacing = mm_to_m(cfg.flange_spacing_mm)
    shaft_r = mm_to_m(cfg.shaft_radius_mm)
    h_t, h_w = mm_to_m(cfg.holder_thickness_mm), mm_to_m(cfg.holder_width_mm)
    v_left, faces_left, nominal = _left_blade(cfg)
    r_blade = np.hypot(v_left[:, 0], v_left[:, 2])
    r_shank = float(r_blade.min())
    shank_angle = float(math.atan2(v_left[int(np.argmin(r_blade)), 2],
                                   v_left[int(np.argmin(r_blade)), 0]))
    tip_local = v_left[int(np.argmax(r_blade))]
    tip_angle_local = float(math.atan2(tip_local[2], tip_local[0]))
    if shaft_r >= r_shank - 0.005:
        raise InputError(f"roller shaft_radius_mm = {cfg.shaft_radius_mm} mm: must be at "
                         f"least 5 mm less than the blade's shank radius "
                         f"{r_shank * 1e3:.1f} mm")
    # the blade's lowest y rests on the holder face (the parametric plate lies symmetric
    # about y = 0 at its shank): shift it by the half holder thickness plus that depth
    plate_half = -float(v_left[:, 1].min())
    offset = 0.5 * h_t + plate_half

    f_total = cfg.flange_count
    if cfg.layout == "full":
        flanges = list(range(f_total))
    elif cfg.layout == "section":
        first = (f_total - cfg.section_flange_count) // 2
        flanges = list(range(first, first + cfg.section_flange_count))
    else:
        flanges = [0]
    centre_k = 0.5 * (flanges[0] + flanges[-1])
    per = cfg.blades_per_flange if cfg.layout != "single" else 1
    step = 2.0 * math.pi / cfg.blades_per_flange
    phi0 = deg_to_rad(cfg.first_tip_angle_deg)

    blades, hub_v, hub_f = [], [], []
    n_hub = 0
    for k in flanges:
        y_k = (k - centre_k) * spacing
        for j in range(per):
            side = "left" if j % 2 == 0 else "right"
            sign = 1.0 if side == "left" else -1.0
            tip_angle = phi0 - k * cfg.phase_angle - j * step
            rot = _rotation_y(tip_angle_local - tip_angle)
            local = v_left * np.array([1.0, sign, 1.0]) + np.array([0.0, sign * offset, 0.0])
            faces = faces_left if sign > 0 else faces_left[:, ::-1]
            verts = local @ rot.T + np.array([0.0, y_k, 0.0])
            label = f"F{k:02d}-{side[0].upper()}{j}"
            mesh = mesh_from_arrays(vertices=verts, triangles=faces, name=label)
            r = np.hypot(verts[:, 0], verts[:, 2])
            tip = verts[int(np.argmax(r))].copy()
            tip.flags.writeable = False
            blades.append(RollerBlade(index=len(blades), label=label, flange=k, side=side,
                                      tip_angle=float(math.atan2(tip[2], tip[0])),
                                      flange_y=float(y_k), tip=tip, mesh=mesh))
            hv, hf = _holder_box(shank_angle - (tip_angle_local - tip_angle),
                                 shaft_r - 0.005, r_shank + mm_to_m(cfg.holder_overhang_mm),
                                 h_w, h_t, y_k)
            hub_v.append(hv)
            hub_f.append(hf + n_hub)
            n_hub += len(hv)
    reach = float(v_left[:, 1].max()) + offset  # lateral reach beside the flange plane
    if cfg.layout == "single":
        zone = 2.0 * reach
    else:
        zone = len(flanges) * spacing
    sv, sf = _shaft(shaft_r, zone, cfg.shaft_sections)
    hub_v.insert(0, sv)
    hub_f = [sf] + [f + len(sv) for f in hub_f]
    hub = mesh_from_arrays(vertices=np.vstack(hub_v), triangles=np.vstack(hub_f), name="hub")
    ys = np.concatenate([b.mesh.vertices[:, 1] for b in blades])
    return RollerAssembly(config=cfg, blades=tuple(blades), hub=hub, rotary_radius=nominal,
                          zone_width=float(zone),
                          blade_y_range=(float(ys.min()), float(ys.max())))
