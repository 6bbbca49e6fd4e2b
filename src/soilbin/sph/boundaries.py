"""Builders of soil blocks with fixed floor and side walls of dummy particles.

The walls are layers of fixed particles on the same lattice as the soil, thick enough
(``ceil(2 h / dx - 1/2)`` layers: a soil particle sits dx/2 from the wall surface) to
complete the kernel support of every soil particle. They do
not move (no-slip) and carry a stress extrapolated from the soil
(:func:`soilbin.sph.kernels_cpu.wall_stress_extrapolate`).

2D models are plane strain in the x-z plane (all particles at y = 0, gravity along -z);
masses are then per metre of thickness [kg/m] and forces per metre [N/m].
"""

from __future__ import annotations

import math

import numpy as np

from soilbin.errors import InputError
from soilbin.sph.kernels import SUPPORT_RADIUS_FACTOR
from soilbin.sph.model import KIND_SOIL, KIND_WALL, NumericalParameters, SoilParameters, SphModel
from soilbin.sph.state import SphState


def lattice_cells(extent: float, spacing: float) -> int:
    """Cells of ``spacing`` [m] a lattice lays along ``extent`` [m]: the nearest whole
    number, halves rounded up (150 mm in 20 mm cells: 8, 145 mm in 10 mm: 15, whatever
    the binary round-off of the ratio) [-]."""
    return max(int(math.floor(extent / spacing + 0.5 + 1e-9)), 0)


def lattice_extent(extent: float, spacing: float) -> float:
    """The length [m] the lattice of :func:`lattice_cells` covers along ``extent`` [m]."""
    return lattice_cells(extent, spacing) * spacing


def _axis(lo: float, hi: float, spacing: float) -> np.ndarray:
    """Cell-centred lattice coordinates covering [lo, hi] [m]."""
    count = lattice_cells(hi - lo, spacing)
    return lo + spacing * (np.arange(count) + 0.5)


def build_soil_box(*, dim: int, length: float, height: float, spacing: float,
                   soil: SoilParameters, numerics: NumericalParameters,
                   width: float = 0.0, wall_x_min: bool = True, wall_x_max: bool = True,
                   wall_y: bool = True, periodic_x: bool = False, geostatic: bool = True,
                   k0: float | None = None, gravity: float = 9.81,
                   soil_length: float | None = None) -> tuple[SphModel, SphState]:
    """A soil block on a fixed floor, with optional fixed side walls.

    Parameters
    ----------
    dim : int
        2 (plane strain, x-z) or 3.
    length : float
        Inner length of the bin along x [m]. Like ``width``, ``height`` and
        ``soil_length``, rounded to a whole number of cells (:func:`lattice_extent`):
        the walls, the surface and the initial stress are those of the lattice built.
    height : float
        Soil height [m].
    spacing : float
        Particle spacing dx [m].
    soil : SoilParameters
        Soil constants.
    numerics : NumericalParameters
        Discretisation settings.
    width : float
        Inner width along y [m] (3D only).
    wall_x_min, wall_x_max, wall_y : bool
        Whether the x = 0, x = length and the two y walls exist.
    periodic_x : bool
        Make x periodic with period ``length`` (then no x walls).
    geostatic : bool
        Start from the geostatic stress ``sigma_zz = -rho g (H - z)``,
        ``sigma_xx = sigma_yy = K0 sigma_zz``; else stress free.
    k0 : float or None
        Lateral stress ratio of the initial state [-]; None uses ``nu / (1 - nu)``. The
        walls extrapolate the soil's lateral stress with the same ratio
        (:attr:`SphModel.wall_k0`), so the soil at rest stays in that state at the wall.
    gravity : float
        Gravitational acceleration along -z [m/s^2].
    soil_length : float or None
        Length of the soil column along x from x = 0 [m] (a column in a longer bin);
        None fills the whole bin.

    Returns
    -------
    (SphModel, SphState)
    """
    if dim not in (2, 3):
        raise InputError(f"dim = {dim}: must be 2 or 3")
    for name, value in (("length", length), ("height", height), ("spacing", spacing)):
        if not value > 0:
            raise InputError(f"{name} = {value} m: must be > 0")
    if dim == 3 and not width > 0:
        raise InputError(f"width = {width} m: a 3D box needs width > 0")
    if min(length, height) < 2 * spacing:
        raise InputError(f"spacing = {spacing} m is too coarse for a {length} x {height} m "
                         "block (needs at least 2 particles across)")
    # the block as the lattice builds it: walls, surface and stress from the same sizes
    length, height = lattice_extent(length, spacing), lattice_extent(height, spacing)
    width = lattice_extent(width, spacing) if dim == 3 else width
    if soil_length is not None:
        soil_length = lattice_extent(soil_length, spacing)
    h = numerics.smoothing_ratio * spacing
    layers = int(math.ceil(SUPPORT_RADIUS_FACTOR * h / spacing - 0.5 - 1e-9))
    wall_t = layers * spacing
    fill = length if soil_length is None else soil_length
    xs = _axis(0.0, fill, spacing)
    zs = _axis(0.0, height, spacing)
    ys = _axis(0.0, width, spacing) if dim == 3 else np.array([0.0])
    sx, sy, sz = np.meshgrid(xs, ys, zs, indexing="ij")
    soil_x = np.column_stack([sx.ravel(), sy.ravel(), sz.ravel()])

    if periodic_x:
        wall_x_min = wall_x_max = False
    x_lo = -wall_t if wall_x_min else 0.0
    x_hi = length + (wall_t if wall_x_max else 0.0)
    y_lo, y_hi = ((-wall_t, width + wall_t) if wall_y else (0.0, width)) if dim == 3 else (0, 0)
    top = height + 2 * wall_t
    gx = _axis(x_lo, x_hi, spacing)
    gz = _axis(-wall_t, top, spacing)
    gy = _axis(y_lo, y_hi, spacing) if dim == 3 else np.array([0.0])
    wx, wy, wz = np.meshgrid(gx, gy, gz, indexing="ij")
    cand = np.column_stack([wx.ravel(), wy.ravel(), wz.ravel()])
    is_wall = cand[:, 2] < 0.0
    if wall_x_min:
        is_wall |= cand[:, 0] < 0.0
    if wall_x_max:
        is_wall |= cand[:, 0] > length
    if dim == 3 and wall_y:
        is_wall |= (cand[:, 1] < 0.0) | (cand[:, 1] > width)
    wall_xyz = cand[is_wall]

    x = np.vstack([soil_x, wall_xyz])
    n_soil = len(soil_x)
    kind = np.concatenate([np.full(n_soil, KIND_SOIL, np.int8),
                           np.full(len(wall_xyz), KIND_WALL, np.int8)])
    volume = spacing ** dim
    mass = np.full(len(x), soil.density * volume)
    rho = np.full(len(x), soil.density)
    stress = np.zeros((len(x), 6))
    if geostatic:
        ratio = soil.k0_elastic if k0 is None else k0
        szz = -soil.density * gravity * np.clip(height - x[:, 2], 0.0, None)
        stress[:, 2] = szz
        stress[:, 0] = ratio * szz
        stress[:, 1] = ratio * szz
        stress[kind != KIND_SOIL] = 0.0
    # a soil particle a kernel support outside the walls' and the floor's outer faces
    # has left the bin for good: no wall particle reaches it, nothing stops its fall
    reach = SUPPORT_RADIUS_FACTOR * h
    bin_lo = np.array([-np.inf if periodic_x else x_lo - reach,
                       y_lo - reach if dim == 3 else -np.inf, -wall_t - reach])
    bin_hi = np.array([np.inf if periodic_x else x_hi + reach,
                       y_hi + reach if dim == 3 else np.inf, np.inf])
    model = SphModel(dim=dim, spacing=spacing, soil=soil, numerics=numerics, mass=mass,
                     kind=kind, gravity=np.array([0.0, 0.0, -gravity]),
                     periodic_length=length if periodic_x else 0.0, periodic_origin=0.0,
                     bin_lo=bin_lo, bin_hi=bin_hi, wall_k0=k0)
    state = SphState(x=x, v=np.zeros_like(x), rho=rho, stress=stress,
                     plastic_strain=np.zeros(len(x)))
    return model, state
