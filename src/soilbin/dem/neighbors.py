"""Neighbour search: a cell list feeding a Verlet list with a skin.

The list holds every pair closer than r_i + r_j + skin and is rebuilt only once some
particle has moved more than skin / 2 since the last build (then no pair can have come
into contact unseen). Building bins the particles into cubic cells of edge
>= 2 r_max + skin, so each particle looks only at the 27 cells around it: the cost grows
linearly with the particle count. The contact history of every surviving pair moves
with it to its new slot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from soilbin.dem.kernels_cpu import (
    bin_particles,
    bounding_box,
    build_neighbor_list,
    carry_history,
    gather_cells,
    late_pairs,
)
from soilbin.dem.state import NeighborList, packed_start

MAX_CELLS_PER_PARTICLE = 4


def grid_for(position: np.ndarray, cell_min: float) -> tuple[np.ndarray, float, np.ndarray]:
    """Choose a uniform grid over the particles' bounding box.

    Parameters
    ----------
    position : ndarray of shape (n, 3)
        Centres [m].
    cell_min : float
        Smallest allowed cell edge (the largest interaction reach) [m].

    Returns
    -------
    lo : ndarray of shape (3,)
        Lower corner [m].
    cell_size : float
        Cell edge [m]; grown beyond ``cell_min`` only to cap the cell count at a few per
        particle when particles are spread thinly.
    dims : ndarray of shape (3,), int64
        Cells along each axis.
    """
    lo, hi = bounding_box(position)
    lo -= 1e-9
    extent = np.maximum(hi - lo, cell_min) + 1e-9
    cell_size = cell_min
    cap = max(27, MAX_CELLS_PER_PARTICLE * position.shape[0])
    while True:
        dims = np.maximum(np.floor(extent / cell_size).astype(np.int64), 1)
        if int(np.prod(dims)) <= cap:
            return lo, cell_size, dims
        cell_size *= 1.26


@dataclass
class LateParticles:
    """The late particles of a force-pass cut and their reaction buffer
    (:func:`soilbin.dem.kernels_cpu.late_pairs`, :func:`soilbin.dem.kernels_cpu.force_pass`).

    Attributes
    ----------
    flag : ndarray of shape (n,), uint8
        1 for a late particle.
    slot : ndarray of shape (entries,), int32
        Buffer entry of each owned pair with a late partner, else -1 (packed as
        ``NeighborList.history``).
    particles : ndarray of shape (late,), int64
        The late particles, in increasing index.
    start : ndarray of shape (late + 1,), int64
        Late particle r owns the entries ``start[r]:start[r + 1]``.
    buffer : ndarray of shape (entries, 6)
        Force [N] and torque [N m] shares; all +0.0 between force passes.
    """

    flag: np.ndarray
    slot: np.ndarray
    particles: np.ndarray
    start: np.ndarray
    buffer: np.ndarray


def late_particles_for(neighbors: NeighborList, block_start: np.ndarray) -> LateParticles:
    """The late particles of ``neighbors`` for the force-pass blocks ``block_start``."""
    n = neighbors.index.shape[0]
    flag, slot = np.zeros(n, np.uint8), np.zeros(neighbors.partner.shape[0], np.int32)
    particles, start = np.zeros(n, np.int64), np.zeros(n + 1, np.int64)
    late, entries = late_pairs(neighbors.index, neighbors.count, neighbors.owned,
                               neighbors.history_start, block_start, flag, slot, particles,
                               start)
    return LateParticles(flag=flag, slot=slot, particles=particles[:late],
                         start=start[:late + 1], buffer=np.zeros((entries, 6)))


def initial_slots(radius: np.ndarray, skin: float) -> int:
    """Neighbour slots per particle to start with (grown on demand)."""
    ratio = (float(radius.max()) + skin / 2) / float(radius.min())
    return int(min(256, max(16, math.ceil(14 * ratio**2))))


def rebuild(position: np.ndarray, radius: np.ndarray, neighbors: NeighborList,
            spare: NeighborList | None = None, body: np.ndarray | None = None,
            skin: float | None = None) -> NeighborList:
    """Build a new Verlet list at ``position``, carrying the history of ``neighbors`` over.

    Parameters
    ----------
    position : ndarray of shape (n, 3)
        Centres [m].
    radius : ndarray of shape (n,)
        Radii [m].
    neighbors : NeighborList
        The current list (left untouched).
    spare : NeighborList, optional
        A list whose arrays may be reused (saves allocating and zeroing them).
    body : ndarray of shape (n,), int32, optional
        Rigid body of each sphere; spheres of one clump are never neighbours. Default:
        every sphere its own body.
    skin : float, optional
        Skin of the new list [m]. Default: that of ``neighbors``.

    Returns
    -------
    NeighborList
        The new list.
    """
    skin = neighbors.skin if skin is None else float(skin)
    lo, cell_size, dims = grid_for(position, 2.0 * float(radius.max()) + skin)
    cell_start, cell_items = bin_particles(position, lo, cell_size, dims)
    slots = neighbors.slots
    n = position.shape[0]
    width = neighbors.width
    if body is None:
        body = np.arange(n, dtype=np.int32)
    cell_points, cell_bodies = gather_cells(position, radius, body, cell_items)
    while True:
        if (spare is not None and spare is not neighbors
                and spare.index.shape == (n, slots)):
            fresh, spare = spare, None
        else:
            fresh = NeighborList.empty(n, slots, skin, width=width)
        largest = build_neighbor_list(
            position, radius, body, skin, lo, cell_size, dims, cell_start, cell_items,
            cell_points, cell_bodies, fresh.index, fresh.count, fresh.owned)
        if largest <= slots:
            break
        slots = int(largest * 1.25) + 1
    fresh.history_start = packed_start(fresh.owned)
    entries = int(fresh.history_start[-1])
    fresh.partner = np.empty(entries, np.int32)
    fresh.history = np.empty((entries, width))
    carry_history(neighbors.history_start, neighbors.partner, neighbors.history, fresh.index,
                  fresh.owned, fresh.history_start, fresh.partner, fresh.history)
    fresh.position_at_build[:] = position
    fresh.skin = skin
    fresh.builds = neighbors.builds + 1
    return fresh
