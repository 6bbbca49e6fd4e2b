"""Neighbour search: a cell list (linear cost) and per-particle neighbour rows.

The particles are sorted into cubic cells of edge ``cell_size`` (>= the kernel support
2h) by a counting sort, O(n). Each particle then scans its own cell and the adjacent ones
(27 in 3D; a degenerate axis has one layer of cells) and writes its neighbours into its own
row of a fixed-width table: no atomics, one thread per particle. Optionally the x axis is
periodic with period ``periodic_length`` (minimum-image distances).
"""

from __future__ import annotations

import math

import numpy as np

from soilbin.errors import SimulationError
from soilbin.numba_setup import numba  # configured: TBB threading layer, cache dir
from soilbin.sph.model import KIND_LOST

njit = numba.njit
prange = numba.prange

MAX_CELLS_PER_PARTICLE = 64
"""A cell grid larger than this many cells per particle means particles flew apart."""


@njit(error_model="numpy", cache=True)
def _grid(x, cell_size, periodic_length, periodic_origin):
    """Origin [m] and cell counts of the grid covering all particles."""
    n = x.shape[0]
    lo0, lo1, lo2 = np.inf, np.inf, np.inf
    hi0, hi1, hi2 = -np.inf, -np.inf, -np.inf
    for i in range(n):
        lo0 = min(lo0, x[i, 0])
        lo1 = min(lo1, x[i, 1])
        lo2 = min(lo2, x[i, 2])
        hi0 = max(hi0, x[i, 0])
        hi1 = max(hi1, x[i, 1])
        hi2 = max(hi2, x[i, 2])
    if periodic_length > 0.0:
        lo0 = periodic_origin
        n0 = max(1, int(math.floor(periodic_length / cell_size)))
    else:
        n0 = int((hi0 - lo0) / cell_size) + 1
    n1 = int((hi1 - lo1) / cell_size) + 1
    n2 = int((hi2 - lo2) / cell_size) + 1
    return lo0, lo1, lo2, n0, n1, n2


@njit(error_model="numpy", cache=True)
def _cell_sort(x, cell_size, periodic_length, lo0, lo1, lo2, n0, n1, n2):
    """Counting sort of the particles into cells: (cell_start, order, cell_index)."""
    n = x.shape[0]
    ncell = n0 * n1 * n2
    cell_index = np.empty(n, dtype=np.int64)
    counts = np.zeros(ncell + 1, dtype=np.int64)
    edge = periodic_length / n0 if periodic_length > 0.0 else cell_size
    for i in range(n):
        if periodic_length > 0.0:
            u = (x[i, 0] - lo0) % periodic_length
            c0 = min(int(u / edge), n0 - 1)
        else:
            c0 = min(int((x[i, 0] - lo0) / cell_size), n0 - 1)
        c1 = min(int((x[i, 1] - lo1) / cell_size), n1 - 1)
        c2 = min(int((x[i, 2] - lo2) / cell_size), n2 - 1)
        c = (c2 * n1 + c1) * n0 + c0
        cell_index[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    fill = counts[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_index[i]
        order[fill[c]] = i
        fill[c] += 1
    return counts, order, cell_index


@njit(error_model="numpy", cache=True, parallel=True)
def _fill_rows(x, kind, radius, periodic_length, n0, n1, n2, cell_start, order, cell_index,
               max_neighbors, nb_index, nb_count):
    """Write each particle's neighbours (r < radius, j != i) into its own row; pairs of
    two fixed wall particles (kind != 0) are skipped (they never interact), and so is
    every pair with a lost particle (``KIND_LOST``: its row stays empty)."""
    n = x.shape[0]
    r2max = radius * radius
    for i in prange(n):
        if kind[i] == KIND_LOST:
            nb_count[i] = 0
            continue
        c = cell_index[i]
        c0 = c % n0
        c1 = (c // n0) % n1
        c2 = c // (n0 * n1)
        count = 0
        for d2 in range(-1, 2):
            k2 = c2 + d2
            if k2 < 0 or k2 >= n2:
                continue
            for d1 in range(-1, 2):
                k1 = c1 + d1
                if k1 < 0 or k1 >= n1:
                    continue
                for d0 in range(-1, 2):
                    k0 = c0 + d0
                    if periodic_length > 0.0:
                        if n0 < 3 and d0 != 0 and (n0 == 1 or d0 == 1):
                            continue  # avoid visiting the same cell twice on tiny grids
                        k0 = k0 % n0
                    elif k0 < 0 or k0 >= n0:
                        continue
                    cell = (k2 * n1 + k1) * n0 + k0
                    for s in range(cell_start[cell], cell_start[cell + 1]):
                        j = order[s]
                        if j == i or (kind[i] != 0 and kind[j] != 0) or kind[j] == KIND_LOST:
                            continue
                        dx = x[i, 0] - x[j, 0]
                        if periodic_length > 0.0:
                            dx -= periodic_length * np.floor(dx / periodic_length + 0.5)
                        dy = x[i, 1] - x[j, 1]
                        dz = x[i, 2] - x[j, 2]
                        if dx * dx + dy * dy + dz * dz < r2max:
                            if count < max_neighbors:
                                nb_index[i, count] = j
                            count += 1
        nb_count[i] = count


def neighbor_build(*, x: np.ndarray, radius: float, periodic_length: float = 0.0,
                   periodic_origin: float = 0.0, max_neighbors: int = 64,
                   kind: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour rows of every particle.

    Parameters
    ----------
    x : ndarray of shape (n, 3)
        Positions [m].
    radius : float
        Search radius, the kernel support 2h [m].
    periodic_length : float
        Period of the x axis [m]; 0 for no periodicity.
    periodic_origin : float
        Lower x bound of the periodic cell [m].
    max_neighbors : int
        Initial width of the neighbour table; widened automatically.
    kind : ndarray of shape (n,) or None
        Particle kinds (0 soil, 1 fixed wall, 2 lost); wall-wall pairs and lost
        particles are left out.

    Returns
    -------
    nb_index : ndarray of shape (n, width), int64
        Neighbour indices; row i is valid up to ``nb_count[i]``.
    nb_count : ndarray of shape (n,), int64
        Number of neighbours of each particle.

    Raises
    ------
    SimulationError
        If the particles spread so far that the cell grid would be unreasonably large.
    """
    n = x.shape[0]
    lo0, lo1, lo2, n0, n1, n2 = _grid(x, radius, periodic_length, periodic_origin)
    if n0 * n1 * n2 > MAX_CELLS_PER_PARTICLE * max(n, 1000):
        span = x.max(axis=0) - x.min(axis=0)
        far = int(np.argmax(np.abs(x - np.median(x, axis=0)).max(axis=1)))
        raise SimulationError(
            f"particles spread over {span[0]:.3g} x {span[1]:.3g} x {span[2]:.3g} m (particle "
            f"{far} at {x[far].round(4).tolist()} m): the simulation blew up or a particle "
            "escaped; reduce the time step (cfl) or check the boundaries and the blade speed")
    cell_start, order, cell_index = _cell_sort(x, radius, periodic_length, lo0, lo1, lo2,
                                               n0, n1, n2)
    kinds = np.zeros(n, np.int8) if kind is None else np.asarray(kind, np.int8)
    width = max_neighbors
    while True:
        nb_index = np.empty((n, width), dtype=np.int64)
        nb_count = np.empty(n, dtype=np.int64)
        _fill_rows(x, kinds, radius, periodic_length, n0, n1, n2, cell_start, order, cell_index,
                   width, nb_index, nb_count)
        need = int(nb_count.max()) if n else 0
        if need <= width:
            return nb_index, nb_count
        width = need + 8
