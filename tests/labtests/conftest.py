"""Synthetic heaps and trajectories for the lab-test measurement tests (seeded)."""

from __future__ import annotations

import math

import numpy as np
import pytest


def make_cone_heap(*, angle_deg: float, height: float = 0.10, radius: float = 0.006,
                   jitter: float = 0.2, interior_count: int = 1500,
                   asymmetry_deg: float = 0.0, axis: tuple[float, float] = (0.0, 0.0),
                   z0: float = 0.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Spheres on and inside a cone of known flank angle, as a settled heap would hold them.

    The flank angle at azimuth phi is ``angle_deg + asymmetry_deg * cos(phi)``. Surface
    spheres touch the cone from below (centre ``radius / cos(angle)`` below the surface),
    at a random areal density of one per ``(2 radius)^2``, each moved by a uniform random
    jitter of ``+- jitter * radius`` in x, y and z. Interior spheres fill the volume below
    the surface layer (one diameter down) at random. All stand on the base ``z0``.

    Returns
    -------
    centres : ndarray of shape (n, 3) [m]
    radii : ndarray of shape (n,) [m]
    """
    rng = np.random.default_rng(seed)
    d = 2.0 * radius
    tan_min = math.tan(math.radians(angle_deg - abs(asymmetry_deg)))
    r_max = height / tan_min
    slant = math.hypot(height, r_max)
    surface_count = int(math.pi * r_max * slant / d**2 * 1.2)

    def tan_at(phi):
        return np.tan(np.radians(angle_deg + asymmetry_deg * np.cos(phi)))

    phi = rng.uniform(-math.pi, math.pi, surface_count)
    r = r_max * np.sqrt(rng.uniform(0.0, 1.0, surface_count))
    t = tan_at(phi)
    surface = height - r * t
    keep = surface > 0.0
    phi, r, t, surface = phi[keep], r[keep], t[keep], surface[keep]
    zc = z0 + surface - radius / np.cos(np.arctan(t))
    skin = np.column_stack([r * np.cos(phi), r * np.sin(phi), zc])
    skin += rng.uniform(-jitter * radius, jitter * radius, skin.shape)

    phi_i = rng.uniform(-math.pi, math.pi, interior_count * 4)
    r_i = r_max * np.sqrt(rng.uniform(0.0, 1.0, interior_count * 4))
    z_i = rng.uniform(radius, height, interior_count * 4)
    below = z_i < height - r_i * tan_at(phi_i) - d
    inner = np.column_stack([r_i * np.cos(phi_i), r_i * np.sin(phi_i), z0 + z_i])[below]
    inner = inner[:interior_count]

    centres = np.vstack([skin, inner])
    centres[:, 0] += axis[0]
    centres[:, 1] += axis[1]
    centres[:, 2] = np.maximum(centres[:, 2], z0 + radius)
    return centres, np.full(centres.shape[0], radius)


@pytest.fixture
def cone_heap():
    """The :func:`make_cone_heap` generator."""
    return make_cone_heap


@pytest.fixture
def settled_grid_heap():
    """A settled repose heap (``repose._Heap``) of 6 mm spheres on a square grid under a
    cone of slope 0.5 rad and 0.1 m base radius: what a stubbed repose run returns."""
    from soilbin.labtests.repose import _Heap
    from soilbin.labtests.scene import SettleOutcome

    r = 0.006
    g = np.arange(-0.1, 0.1 + 1e-9, 2 * r)
    x, y = (a.ravel() for a in np.meshgrid(g, g))
    keep = np.hypot(x, y) <= 0.1
    centres = np.column_stack([x[keep], y[keep],
                               (0.1 - np.hypot(x[keep], y[keep])) * np.tan(0.5) + r])
    return _Heap(centres=centres, radii=np.full(len(centres), r), particle_count=len(centres),
                 outcome=SettleOutcome(True, 1.0, 1.0, ""), simulated_time=1.0, message="")
