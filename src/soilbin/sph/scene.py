"""The ``sph-cut`` scene: a validated TOML configuration and the builder of the run.

User units appear only here, at the edge, in names ending ``_mm``, ``_deg``, ``_rpm``
and ``_m_per_h``; :func:`build_cut` converts them to SI.

The default scene resembles the single-blade FEM-SPH case of the reference study
(section 8): a soil block with 10 mm particle spacing, fixed floor and side walls, one
IT245 rotary blade (rotary radius 245 mm) at 100 mm depth, 800 m/h forward speed and
110 r/min forward (down-cut) rotation as in the study's tiller simulation, contact penalty
factor 0.2 with friction 0.2 / 0.18, and the MAT 147 hyperbolic Mohr-Coulomb soil.
Soil density 1250 kg/m^3 is the study's field value; the stiffness, friction angle and
cohesion are representative of a loose loam (the study does not give them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from soilbin.config import ConfigModel, field
from soilbin.errors import InputError
from soilbin.units import deg_to_rad, m_per_h_to_m_per_s, mm_to_m, rpm_to_rad_per_s


class SoilSection(ConfigModel):
    """Soil constants."""

    density: float = field(1250.0, unit="kg/m^3", gt=0, le=5000,
                           description="bulk density (study field value)")
    youngs_modulus: float = field(1.0e6, unit="Pa", gt=0, le=1e10,
                                  description="Young's modulus")
    poisson_ratio: float = field(0.3, unit="-", ge=0, lt=0.5, description="Poisson's ratio")
    friction_angle_deg: float = field(30.0, unit="deg", ge=0, lt=90,
                                      description="internal friction angle")
    cohesion: float = field(3000.0, unit="Pa", ge=0, description="cohesion")
    dilatancy_angle_deg: float = field(0.0, unit="deg", ge=0, lt=90,
                                       description="dilatancy angle (<= friction angle)")
    ahyp: float = field(500.0, unit="Pa", ge=0,
                        description="MAT 147 apex rounding (< cohesion / tan(phi))")
    tension_cutoff: float = field(0.0, unit="Pa", ge=0,
                                  description="largest mean tensile stress")
    yield_model: Literal["mat147", "drucker_prager"] = field(
        "mat147", description="yield surface")
    lode: Literal["willam_warnke", "mohr_coulomb"] = field(
        "willam_warnke", description="MAT 147 Lode-angle function K(theta)")
    dp_match: Literal["plane_strain", "compression", "extension"] = field(
        "compression", description="Drucker-Prager fit to Mohr-Coulomb")


class BinSection(ConfigModel):
    """The soil block (x: travel, y: across, z: up)."""

    length_mm: float = field(600.0, unit="mm", gt=0, le=5000, description="length along x")
    width_mm: float = field(200.0, unit="mm", gt=0, le=5000, description="width along y")
    height_mm: float = field(150.0, unit="mm", gt=0, le=2000, description="soil height")
    spacing_mm: float = field(10.0, unit="mm", gt=0, le=200, description="particle spacing")


class BladeSection(ConfigModel):
    """The blade."""

    type: Literal["IT245", "IT225", "stl"] = field("IT245", description="blade geometry")
    stl_path: str = field("", description="STL file for type = 'stl' (blade frame: rotation "
                          "axis y through the origin)")
    stl_unit: Literal["mm", "m"] = field("mm", description="length unit of the STL")
    lateral_offset_mm: float = field(70.0, unit="mm", description="y of the blade frame")


class KinematicsSection(ConfigModel):
    """Prescribed blade motion."""

    forward_speed_m_per_h: float = field(800.0, unit="m/h", ge=0, le=20000,
                                         description="forward speed")
    rotation_rpm: float = field(110.0, unit="r/min", ge=0, le=2000,
                                description="forward (down-cut) rotation speed")
    depth_mm: float = field(100.0, unit="mm", gt=0, le=500, description="working depth")
    axis_start_x_mm: float = field(250.0, unit="mm", description="x of the axis at t = 0")
    tip_start_angle_deg: float = field(-20.0, unit="deg", ge=-90, le=90,
                                       description="polar angle of the blade tip at t = 0 "
                                       "(0: horizontal, ahead of the axis; negative: below)")


class ContactSection(ConfigModel):
    """Blade-soil penalty contact (reference study values)."""

    penalty_factor: float = field(0.2, unit="-", gt=0, le=10, description="penalty factor")
    soft_scale: float = field(0.1, unit="-", ge=0, le=1,
                              description="soft-constraint scale (LS-DYNA SOFSCL): the "
                              "stiffness is at least 0.5 soft_scale m / dt^2; 0: off")
    mu_static: float = field(0.2, unit="-", ge=0, le=2, description="static friction")
    mu_dynamic: float = field(0.18, unit="-", ge=0, le=2, description="dynamic friction")
    friction_decay: float = field(10.0, unit="s/m", ge=0,
                                  description="decay from static to dynamic friction")


class NumericsSection(ConfigModel):
    """Discretisation and stabilisation."""

    kernel: Literal["cubic_spline", "wendland_c2"] = field("cubic_spline")
    smoothing_ratio: float = field(1.2, unit="-", ge=1.0, le=2.0, description="h / dx")
    cfl: float = field(0.2, unit="-", gt=0, le=0.5, description="Courant number")
    viscosity_alpha: float = field(0.1, unit="-", ge=0, le=2.0)
    viscosity_beta: float = field(0.0, unit="-", ge=0, le=4.0)
    artificial_stress: float = field(0.5, unit="-", ge=0, le=2.0)


class RunSection(ConfigModel):
    """Duration and outputs."""

    duration: float = field(0.6, unit="s", gt=0, le=20, description="simulated time")
    sample_interval: float = field(0.002, unit="s", gt=0, description="time-series interval")
    vtk_interval: float = field(0.02, unit="s", gt=0, description="VTK output interval")
    vtk: bool = field(True, description="write VTK files")
    threads: int | None = field(None, description="Numba threads (None: all cores)")


class CutScene(ConfigModel):
    """A single-blade SPH soil-cutting scene (``soilbin sph-cut SCENE.toml``)."""

    soil: SoilSection = SoilSection()
    bin: BinSection = BinSection()
    blade: BladeSection = BladeSection()
    kinematics: KinematicsSection = KinematicsSection()
    contact: ContactSection = ContactSection()
    numerics: NumericsSection = NumericsSection()
    run: RunSection = RunSection()


SCALES = ("tiny", "default")


def scaled_scene(scene: CutScene, *, scale: str) -> CutScene:
    """``scene`` at ``scale``: ``default`` unchanged; ``tiny`` coarsens the spacing to
    20 mm, shortens the run to 0.25 s and writes VTK every 0.05 s (a test-sized run)."""
    if scale == "default":
        return scene
    if scale != "tiny":
        raise InputError(f"scale = {scale!r}: must be one of {', '.join(SCALES)}")
    return scene.model_copy(update={
        "bin": scene.bin.model_copy(update={"spacing_mm": max(scene.bin.spacing_mm, 20.0)}),
        "run": scene.run.model_copy(update={"duration": min(scene.run.duration, 0.25),
                                            "vtk_interval": max(scene.run.vtk_interval, 0.05),
                                            "sample_interval": max(scene.run.sample_interval,
                                                                   0.005)})})


@dataclass
class CutSetup:
    """A built cutting run: model, state, solver, blade mesh and tracked particles.

    Attributes
    ----------
    model, state, solver, blade
        The SPH objects.
    mesh_faces : ndarray of shape (t, 3)
        Blade triangles (for VTK output).
    tracked : dict of str -> int
        Index of the tracked particle of each layer.
    layer_masks : dict of str -> ndarray of bool
        Soil particles of each layer (by initial depth).
    depth, surface : float
        Working depth and soil surface height [m].
    """

    model: object
    state: object
    solver: object
    blade: object
    mesh_faces: np.ndarray
    tracked: dict
    layer_masks: dict
    depth: float
    surface: float


def _blade_mesh(section: BladeSection, *, base: Path | None):
    """The blade mesh (trimesh, blade frame) [m] and a name for messages."""
    from soilbin.tillage.blades import load_blade_stl, rotary_blade

    if section.type == "stl":
        if not section.stl_path:
            raise InputError("blade.stl_path is empty: give the STL file for blade.type = "
                             "'stl'")
        path = Path(section.stl_path)
        if not path.is_absolute() and base is not None:
            path = base / path
        return (load_blade_stl(path, unit=section.stl_unit, unit_field="blade.stl_unit"),
                f"blade {path}")
    return rotary_blade(section.type), f"blade {section.type}"


def build_cut(scene: CutScene, *, base: Path | None = None,
              device: str = "cpu") -> CutSetup:
    """Build the soil bin, the blade and the solver of a cutting scene (SI inside).

    Parameters
    ----------
    scene : CutScene
        The validated scene.
    base : Path or None
        Folder against which a relative ``blade.stl_path`` is resolved.
    device : {"cpu", "cuda"}
        :class:`~soilbin.sph.solver.SolverSPH` or, on an NVIDIA GPU,
        :class:`~soilbin.sph.solver_cuda.SolverSPHCuda`
        (:class:`~soilbin.errors.DeviceError` without one).
    """
    if device not in ("cpu", "cuda"):
        raise InputError(f"device = {device!r}: must be 'cpu' or 'cuda'")
    from soilbin.sph.blade_contact import BladeContact, rotation_matrix
    from soilbin.sph.boundaries import build_soil_box
    from soilbin.sph.constitutive import (
        LODE_MOHR_COULOMB,
        LODE_WILLAM_WARNKE,
        MODEL_DRUCKER_PRAGER,
        MODEL_MAT147,
    )
    from soilbin.sph.kernels import KERNEL_NAMES
    from soilbin.sph.model import KIND_SOIL, NumericalParameters, SoilParameters
    from soilbin.sph.solver import SolverSPH

    s = scene.soil
    phi = deg_to_rad(s.friction_angle_deg)
    if s.dilatancy_angle_deg > s.friction_angle_deg:
        raise InputError(f"soil.dilatancy_angle_deg = {s.dilatancy_angle_deg} deg: must not "
                         f"exceed soil.friction_angle_deg = {s.friction_angle_deg} deg")
    soil = SoilParameters(
        density=s.density, youngs_modulus=s.youngs_modulus, poisson_ratio=s.poisson_ratio,
        friction_angle=phi, cohesion=s.cohesion,
        dilatancy_angle=deg_to_rad(s.dilatancy_angle_deg), ahyp=s.ahyp,
        tension_cutoff=s.tension_cutoff,
        yield_model=MODEL_MAT147 if s.yield_model == "mat147" else MODEL_DRUCKER_PRAGER,
        lode_id=LODE_WILLAM_WARNKE if s.lode == "willam_warnke" else LODE_MOHR_COULOMB,
        dp_match=s.dp_match)
    n = scene.numerics
    numerics = NumericalParameters(kernel_id=KERNEL_NAMES[n.kernel],
                                   smoothing_ratio=n.smoothing_ratio, cfl=n.cfl,
                                   viscosity_alpha=n.viscosity_alpha,
                                   viscosity_beta=n.viscosity_beta,
                                   artificial_stress=n.artificial_stress)
    b = scene.bin
    dx = mm_to_m(b.spacing_mm)
    height = mm_to_m(b.height_mm)
    k0 = 1.0 - math.sin(phi)  # Jaky's K0 for the initial geostatic state
    model, state = build_soil_box(dim=3, length=mm_to_m(b.length_mm),
                                  width=mm_to_m(b.width_mm), height=height, spacing=dx,
                                  soil=soil, numerics=numerics, k0=k0)
    kin = scene.kinematics
    depth = mm_to_m(kin.depth_mm)
    if depth >= height:
        raise InputError(f"kinematics.depth_mm = {kin.depth_mm} mm: must be less than the "
                         f"soil height bin.height_mm = {b.height_mm} mm")
    mesh, blade_name = _blade_mesh(scene.blade, base=base)
    verts = np.asarray(mesh.vertices, float)
    radial = np.hypot(verts[:, 0], verts[:, 2])
    tip = int(np.argmax(radial))
    tip_radius = float(radial[tip])
    if tip_radius <= depth:
        raise InputError(f"{blade_name}: tip radius {tip_radius * 1000:.1f} mm is not larger "
                         f"than the depth kinematics.depth_mm = {kin.depth_mm} mm")
    # a blade beside the bin would run the whole scene with zero load
    y_lo = verts[:, 1].min() + mm_to_m(scene.blade.lateral_offset_mm)
    y_hi = verts[:, 1].max() + mm_to_m(scene.blade.lateral_offset_mm)
    if y_hi <= 0.0 or y_lo >= mm_to_m(b.width_mm):
        raise InputError(f"{blade_name} at blade.lateral_offset_mm = "
                         f"{scene.blade.lateral_offset_mm} mm spans y = {y_lo * 1e3:.0f} .. "
                         f"{y_hi * 1e3:.0f} mm, outside the bin (0 .. {b.width_mm} mm): it "
                         "would never touch the soil")
    tip_angle_local = math.atan2(verts[tip, 2], verts[tip, 0])
    # a rotation by +theta about +y lowers the polar angle atan2(z, x) by theta
    theta0 = tip_angle_local - deg_to_rad(kin.tip_start_angle_deg)
    omega = rpm_to_rad_per_s(kin.rotation_rpm)
    speed = m_per_h_to_m_per_s(kin.forward_speed_m_per_h)
    centre = np.array([mm_to_m(kin.axis_start_x_mm), mm_to_m(scene.blade.lateral_offset_mm),
                       height - depth + tip_radius])
    # refuse a start with the blade already in the soil
    start = verts @ rotation_matrix(np.array([0.0, 1.0, 0.0]), theta0).T + centre
    if start[:, 2].min() < height + 0.5 * dx:
        raise InputError(f"kinematics.tip_start_angle_deg = {kin.tip_start_angle_deg} deg "
                         "puts the blade into the soil at t = 0; raise it (towards 0)")
    c = scene.contact
    blade = BladeContact(vertices=verts, faces=np.asarray(mesh.faces), centre=centre,
                         velocity=(speed, 0.0, 0.0), axis=(0.0, 1.0, 0.0),
                         angular_speed=omega, initial_angle=theta0, spacing=dx,
                         mass=float(model.mass[0]), bulk_modulus=soil.bulk_modulus, dim=3,
                         time_step=model.time_step_limit(speed_max=0.0),
                         penalty_factor=c.penalty_factor, soft_scale=c.soft_scale,
                         mu_static=c.mu_static,
                         mu_dynamic=c.mu_dynamic, friction_decay=c.friction_decay)
    if device == "cuda":
        from soilbin.sph.solver_cuda import SolverSPHCuda

        solver = SolverSPHCuda(model=model, blade=blade)
    else:
        solver = SolverSPH(model=model, blade=blade)
    # tracked particles and layers in the blade's path (y within the blade, x at the
    # bottom of the cut a quarter of the way along the bin)
    soil_idx = np.flatnonzero(model.kind == KIND_SOIL)
    xs = state.x[soil_idx]
    y_lo, y_hi = start[:, 1].min(), start[:, 1].max()
    x_target = centre[0] + 0.35 * tip_radius
    depth_of = height - xs[:, 2]
    layers = {"top": (0.0, depth / 3), "middle": (depth / 3, 2 * depth / 3),
              "deep": (2 * depth / 3, depth)}
    targets = {"top": 0.5 * dx, "middle": 0.5 * depth, "deep": depth - 0.5 * dx}
    in_path = (xs[:, 1] >= y_lo) & (xs[:, 1] <= y_hi)
    tracked, masks = {}, {}
    for name, (d0, d1) in layers.items():
        mask = np.zeros(model.particle_count, bool)
        mask[soil_idx[in_path & (depth_of >= d0) & (depth_of < d1)]] = True
        masks[name] = mask
        score = (np.abs(xs[:, 0] - x_target) + np.abs(depth_of - targets[name])
                 + np.abs(xs[:, 1] - 0.5 * (y_lo + y_hi)) + np.where(in_path, 0, 1e3))
        tracked[name] = int(soil_idx[int(np.argmin(score))])
    return CutSetup(model=model, state=state, solver=solver, blade=blade,
                    mesh_faces=np.asarray(mesh.faces), tracked=tracked, layer_masks=masks,
                    depth=depth, surface=height)
