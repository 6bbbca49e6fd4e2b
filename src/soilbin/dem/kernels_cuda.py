"""CUDA drivers (numba-cuda): cell binning, neighbour build, force loop, integration.

The same drivers as :mod:`soilbin.dem.kernels_cpu`, one GPU thread per particle (or per
cell, per clump), calling the same scalar ``@njit`` physics:
:func:`soilbin.dem.contact.pair.contact_pair` for every particle and wall contact, and the
quaternion functions of :mod:`soilbin.dem.clumps` for rigid clumps. Only the loop
structure (which pair, its geometry, where the result goes) is written here.

* Forces take the CPU's two passes and no atomics: pass 1 (:func:`compute_forces`)
  evaluates each touching pair once in the row of its owner (the lower index, owned
  slots first in each row), keeps the history there, and leaves the partner's share in
  ``partner[i, s, :6]``; pass 2 (:func:`gather_partner_forces`) lets every particle add the
  shares it is owed through ``mirror``, in slot order.
* The neighbour build runs on the device without a host round trip: a counting sort
  of the particles into cells (counts, a two-level prefix sum over tiles of cells,
  scatter), then one thread per particle over its 27 cells. :func:`kick_drift`
  reduces the largest displacement since the last build into ``health[HEALTH_DISP2]``;
  every build kernel reads it and returns at once unless it exceeds (skin/2)^2, so the
  host launches the same kernels every step and never waits for a flag. The cell sort
  uses atomics (counting sort), then sorts each cell by particle index, so the rows are
  deterministic (though they may order differently from the CPU's, whose grid spans
  the particles' bounding box rather than the domain).
* ``health`` also collects, until the host reads it every few steps, the largest squared
  speed, non-finite values, particles outside the domain, the largest neighbour count
  seen by a build (a row longer than the slots is an overflow) and the number of builds.
  Maxima are order independent, so these atomics leave the result deterministic.

Every kernel takes its sizes as arguments and guards ``i < n``; launch with
:data:`THREADS_PER_BLOCK` (force kernels) or :data:`THREADS_SMALL` threads per block.
"""

import math

import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)
from soilbin.dem.clumps import quat_rotate, rigid_body_step
from soilbin.dem.contact.frame import sphere_pair_frame, sphere_wall_frame
from soilbin.dem.contact.pair import (
    PAIR_BETA,
    PAIR_DAMP,
    PAIR_E_EFF,
    PAIR_ETA_R,
    PAIR_G_EFF,
    PAIR_MU,
    PAIR_MU_R,
    PAIR_UNLOAD,
    PAIR_YIELD,
    contact_pair,
)

from numba import cuda, float64, int64  # noqa: E402  isort: skip

THREADS_PER_BLOCK = 128  # register-heavy force kernels
THREADS_SMALL = 256  # binning, integration, reductions
SCAN_THREADS = 256  # threads of the one block that scans the tile sums
SCAN_TILE = 64  # cells per tile of the cell-count scan

# entries of the device ``health`` array (float64)
HEALTH_DISP2 = 0  # largest squared displacement since the build, this step [m^2]
HEALTH_SPEED2 = 1  # largest squared speed since the host last read [m^2/s^2]
HEALTH_BAD = 2  # 1 if a position, velocity or angular velocity was not finite
HEALTH_OUTSIDE = 3  # 1 if a particle left the domain
HEALTH_LARGEST = 4  # largest neighbour count any build found
HEALTH_BUILDS = 5  # neighbour builds on the device
HEALTH_SIZE = 6


@cuda.jit
def reset_displacement(health):
    """Clear ``health[HEALTH_DISP2]`` before a step's kick-drift (launch one thread)."""
    if cuda.grid(1) == 0:
        health[HEALTH_DISP2] = 0.0


# -- neighbour build (all gated on health[HEALTH_DISP2] > threshold) -------------------

@cuda.jit
def bin_count(position, n, lo_x, lo_y, lo_z, cell_size, dim_x, dim_y, dim_z, cell_of,
              cell_count, health, threshold):
    """Cell of each particle and the particle count of each cell (atomic).

    ``cell_count`` must be zero on entry (:func:`sort_cells` leaves it so).
    """
    if health[HEALTH_DISP2] <= threshold:
        return
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        cx = min(max(int((position[i, 0] - lo_x) / cell_size), 0), dim_x - 1)
        cy = min(max(int((position[i, 1] - lo_y) / cell_size), 0), dim_y - 1)
        cz = min(max(int((position[i, 2] - lo_z) / cell_size), 0), dim_z - 1)
        c = (cz * dim_y + cy) * dim_x + cx
        cell_of[i] = c
        cuda.atomic.add(cell_count, c, 1)


@cuda.jit
def sum_tiles(cell_count, cells, tile, tile_sums, health, threshold):
    """Particle count of each tile of ``tile`` consecutive cells (one thread per tile)."""
    if health[HEALTH_DISP2] <= threshold:
        return
    tiles = (cells + tile - 1) // tile
    for b in range(cuda.grid(1), tiles, cuda.gridsize(1)):
        total = 0
        for c in range(b * tile, min(cells, (b + 1) * tile)):
            total += cell_count[c]
        tile_sums[b] = total


@cuda.jit
def scan_runs(values, count, starts, health, threshold):
    """Exclusive prefix sum of ``values[:count]`` into ``starts`` (launch one block).

    Each thread (at most ``SCAN_THREADS``) sums a contiguous run, thread 0 scans the run
    totals, then each thread writes its run's starts.
    """
    t = cuda.threadIdx.x
    if health[HEALTH_DISP2] <= threshold:
        return  # every thread of the block takes this branch
    threads = cuda.blockDim.x
    totals = cuda.shared.array(SCAN_THREADS, dtype=int64)
    run = (count + threads - 1) // threads
    first = t * run
    last = min(count, first + run)
    total = 0
    for k in range(first, last):
        total += values[k]
    totals[t] = total
    cuda.syncthreads()
    if t == 0:
        acc = 0
        for k in range(threads):
            here = totals[k]
            totals[k] = acc
            acc += here
    cuda.syncthreads()
    acc = totals[t]
    for k in range(first, last):
        here = values[k]
        starts[k] = acc
        acc += here


@cuda.jit
def start_tiles(cell_count, cells, tile, tile_start, n, cell_start, health, threshold):
    """First item of each cell: scan each tile from its start (one thread per tile).

    Sets ``cell_start[cells] = n`` and clears the counts for reuse as fill counters by
    :func:`bin_scatter`.
    """
    if health[HEALTH_DISP2] <= threshold:
        return
    tiles = (cells + tile - 1) // tile
    for b in range(cuda.grid(1), tiles, cuda.gridsize(1)):
        acc = tile_start[b]
        for c in range(b * tile, min(cells, (b + 1) * tile)):
            here = cell_count[c]
            cell_start[c] = acc
            cell_count[c] = 0
            acc += here
        if b == tiles - 1:
            cell_start[cells] = n


@cuda.jit
def bin_scatter(n, cell_of, cell_start, cell_count, cell_items, health, threshold):
    """Put each particle into its cell's range of ``cell_items`` (atomic fill)."""
    if health[HEALTH_DISP2] <= threshold:
        return
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        c = cell_of[i]
        k = cuda.atomic.add(cell_count, c, 1)
        cell_items[cell_start[c] + k] = i


@cuda.jit
def sort_cells(cells, cell_start, cell_count, cell_items, health, threshold):
    """Sort each cell's particles by index (insertion sort; cells hold a few) and clear
    its count for the next build. Makes the neighbour rows deterministic."""
    if health[HEALTH_DISP2] <= threshold:
        return
    for c in range(cuda.grid(1), cells, cuda.gridsize(1)):
        begin = cell_start[c]
        end = cell_start[c + 1]
        for k in range(begin + 1, end):
            item = cell_items[k]
            m = k - 1
            while m >= begin and cell_items[m] > item:
                cell_items[m + 1] = cell_items[m]
                m -= 1
            cell_items[m + 1] = item
        cell_count[c] = 0


@cuda.jit
def build_neighbor_list(position, radius, body, n, skin, lo_x, lo_y, lo_z, cell_size, dim_x,
                        dim_y, dim_z, cell_start, cell_items, old_index, old_owned,
                        old_history, new_index, new_count, new_owned, new_history, health,
                        threshold):
    """Full Verlet list into scratch rows, owned pairs first, history carried over.

    The device twin of :func:`soilbin.dem.kernels_cpu.build_neighbor_list` (same rules:
    |x_i - x_j| < r_i + r_j + skin, different bodies, owned pairs (j > i) from the front,
    the others from the back then moved behind them, an owned pair's history copied bit
    for bit from its old slot in the same row). A row that needs more slots than it has
    counts them all in ``new_count`` and raises ``health[HEALTH_LARGEST]``; the host
    refuses to go on when that exceeds the slots. The CPU build also puts the owned pairs
    that touch first, for its branch predictor; the order only changes the rounding of
    the sums.
    """
    if health[HEALTH_DISP2] <= threshold:
        return
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        slots = new_index.shape[1]
        width = new_history.shape[2]
        xi = position[i, 0]
        yi = position[i, 1]
        zi = position[i, 2]
        ri = radius[i]
        cx = min(max(int((xi - lo_x) / cell_size), 0), dim_x - 1)
        cy = min(max(int((yi - lo_y) / cell_size), 0), dim_y - 1)
        cz = min(max(int((zi - lo_z) / cell_size), 0), dim_z - 1)
        front = 0
        back = 0
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dim_z:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dim_y:
                    continue
                for dx in range(-1, 2):
                    x = cx + dx
                    if x < 0 or x >= dim_x:
                        continue
                    c = (z * dim_y + y) * dim_x + x
                    for k in range(cell_start[c], cell_start[c + 1]):
                        j = cell_items[k]
                        if j == i or body[j] == body[i]:
                            continue
                        ddx = position[j, 0] - xi
                        ddy = position[j, 1] - yi
                        ddz = position[j, 2] - zi
                        reach = ri + radius[j] + skin
                        if ddx * ddx + ddy * ddy + ddz * ddz >= reach * reach:
                            continue
                        if front + back >= slots:
                            if j > i:
                                front += 1
                            else:
                                back += 1
                            continue
                        if j < i:
                            back += 1
                            new_index[i, slots - back] = j
                            continue
                        new_index[i, front] = j
                        found = -1
                        for s in range(old_owned[i]):
                            if old_index[i, s] == j:
                                found = s
                                break
                        for h in range(width):
                            new_history[i, front, h] = (old_history[i, found, h]
                                                        if found >= 0 else 0.0)
                        front += 1
        if front + back <= slots:
            for k in range(back):
                new_index[i, front + k] = new_index[i, slots - back + k]
        new_owned[i] = front
        new_count[i] = front + back
        cuda.atomic.max(health, HEALTH_LARGEST, float(front + back))


@cuda.jit
def commit_neighbor_list(position, n, new_index, new_count, new_owned, new_history, index,
                         count, owned, history, position_at_build, health, threshold):
    """Copy the scratch rows into the live list and record the build positions.

    An overflowing row is clipped to the slots (the host then stops the run).
    """
    if health[HEALTH_DISP2] <= threshold:
        return
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        slots = index.shape[1]
        width = history.shape[2]
        total = min(new_count[i], slots)
        mine = min(new_owned[i], total)
        for s in range(total):
            index[i, s] = new_index[i, s]
        for s in range(mine):
            for h in range(width):
                history[i, s, h] = new_history[i, s, h]
        count[i] = total
        owned[i] = mine
        for d in range(3):
            position_at_build[i, d] = position[i, d]
        if i == 0:
            health[HEALTH_BUILDS] += 1.0


@cuda.jit
def mirror_slots(n, index, count, owned, mirror, health, threshold):
    """For every slot (i, s) past the owned ones, i's slot in row j = index[i, s] < i."""
    if health[HEALTH_DISP2] <= threshold:
        return
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        for s in range(owned[i]):
            mirror[i, s] = -1
        for s in range(owned[i], count[i]):
            j = index[i, s]
            mirror[i, s] = -1
            for t in range(owned[j]):
                if index[j, t] == i:
                    mirror[i, s] = t
                    break


    # -- forces ---------------------------------------------------------------------------

@cuda.jit
def compute_forces(position, velocity, omega, radius, mass, inertia, gravity_mass, material,
                   pair_table, nbr_index, nbr_owned, history, partner, walls, wall_point,
                   wall_normal, wall_velocity, wall_material, wall_history, gravity_x,
                   gravity_y, gravity_z, normal_model, rolling_model, no_pull, dt, n, force,
                   torque):
    """Pass 1: owned contacts, plane walls and gravity of particle i = thread.

    The device twin of :func:`soilbin.dem.kernels_cpu.force_pass`'s kernel: the same contact
    geometry (effective radius and mass, contact-point velocity, rolling inertia), one
    call of :func:`~soilbin.dem.contact.pair.contact_pair` per touching contact, the
    partner's force [N] and torque [N m] into ``partner[i, s]``. ``walls`` is the number
    of plane walls (the wall arrays have at least one row).
    """
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        width = history.shape[2]
        xi = position[i, 0]
        yi = position[i, 1]
        zi = position[i, 2]
        ri = radius[i]
        mi = mass[i]
        ii = inertia[i]
        mat_i = material[i]
        fx = gravity_mass[i] * gravity_x
        fy = gravity_mass[i] * gravity_y
        fz = gravity_mass[i] * gravity_z
        tx = 0.0
        ty = 0.0
        tz = 0.0
        owned = nbr_owned[i]
        for s in range(owned + walls):
            if s < owned:
                j = nbr_index[i, s]
                dx = position[j, 0] - xi
                dy = position[j, 1] - yi
                dz = position[j, 2] - zi
                rj = radius[j]
                reach = ri + rj
                dist2 = dx * dx + dy * dy + dz * dz
                if dist2 >= reach * reach:
                    if history[i, s, 0] != 0.0 or history[i, s, 1] != 0.0 or (
                            history[i, s, 2] != 0.0):
                        for h in range(width):
                            history[i, s, h] = 0.0
                    elif width > 3:
                        for h in range(3, width):
                            history[i, s, h] = 0.0
                    continue
                (nx, ny, nz, overlap, ci, cj, r_eff, m_eff, i_roll, vrx, vry, vrz, wrx, wry,
                 wrz) = sphere_pair_frame(
                    dx, dy, dz, dist2, ri, rj, mi, mass[j], ii, inertia[j], velocity[i, 0],
                    velocity[i, 1], velocity[i, 2], velocity[j, 0], velocity[j, 1],
                    velocity[j, 2], omega[i, 0], omega[i, 1], omega[i, 2], omega[j, 0],
                    omega[j, 1], omega[j, 2])
                mat_j = material[j]
                h0 = history[i, s, 0]
                h1 = history[i, s, 1]
                h2 = history[i, s, 2]
                h3 = history[i, s, 3] if width > 3 else 0.0
                h4 = history[i, s, 4] if width > 4 else 0.0
                h5 = history[i, s, 5] if width > 4 else 0.0
                h6 = history[i, s, 6] if width > 4 else 0.0
            else:
                k = s - owned
                gap = ((xi - wall_point[k, 0]) * wall_normal[k, 0]
                       + (yi - wall_point[k, 1]) * wall_normal[k, 1]
                       + (zi - wall_point[k, 2]) * wall_normal[k, 2])
                overlap = ri - gap
                if overlap <= 0.0:
                    for h in range(width):
                        wall_history[i, k, h] = 0.0
                    continue
                cj = 0.0
                mat_j = wall_material[k]
                (nx, ny, nz, ci, r_eff, m_eff, i_roll, vrx, vry, vrz, wrx, wry,
                 wrz) = sphere_wall_frame(
                    wall_normal[k, 0], wall_normal[k, 1], wall_normal[k, 2], overlap, ri, mi, ii,
                    velocity[i, 0], velocity[i, 1], velocity[i, 2], omega[i, 0], omega[i, 1],
                    omega[i, 2], wall_velocity[k, 0], wall_velocity[k, 1], wall_velocity[k, 2])
                h0 = wall_history[i, k, 0]
                h1 = wall_history[i, k, 1]
                h2 = wall_history[i, k, 2]
                h3 = wall_history[i, k, 3] if width > 3 else 0.0
                h4 = wall_history[i, k, 4] if width > 4 else 0.0
                h5 = wall_history[i, k, 5] if width > 4 else 0.0
                h6 = wall_history[i, k, 6] if width > 4 else 0.0
            (fn, ftx, fty, ftz, trx, try_, trz, h0, h1, h2, h3, h4, h5, h6) = contact_pair(
                normal_model, rolling_model, no_pull, dt,
                (nx, ny, nz, overlap, vrx, vry, vrz, wrx, wry, wrz, r_eff, m_eff, i_roll),
                # the parameters one by one: the simulator cannot pass its arrays to njit code
                (pair_table[mat_i, mat_j, PAIR_E_EFF], pair_table[mat_i, mat_j, PAIR_G_EFF],
                 pair_table[mat_i, mat_j, PAIR_BETA], pair_table[mat_i, mat_j, PAIR_MU],
                 pair_table[mat_i, mat_j, PAIR_MU_R], pair_table[mat_i, mat_j, PAIR_YIELD],
                 pair_table[mat_i, mat_j, PAIR_UNLOAD], pair_table[mat_i, mat_j, PAIR_ETA_R],
                 pair_table[mat_i, mat_j, PAIR_DAMP]),
                (h0, h1, h2, h3, h4, h5, h6))
            cfx = ftx - fn * nx
            cfy = fty - fn * ny
            cfz = ftz - fn * nz
            fx += cfx
            fy += cfy
            fz += cfz
            # n x F_t, shared by both torques: T_i = c_i n x F_t + T_r, T_j = c_j n x F_t - T_r
            qx = ny * ftz - nz * fty
            qy = nz * ftx - nx * ftz
            qz = nx * fty - ny * ftx
            tx += ci * qx + trx
            ty += ci * qy + try_
            tz += ci * qz + trz
            if s < owned:
                history[i, s, 0] = h0
                history[i, s, 1] = h1
                history[i, s, 2] = h2
                if width > 3:
                    history[i, s, 3] = h3
                if width > 4:
                    history[i, s, 4] = h4
                    history[i, s, 5] = h5
                    history[i, s, 6] = h6
                partner[i, s, 0] = -cfx
                partner[i, s, 1] = -cfy
                partner[i, s, 2] = -cfz
                partner[i, s, 3] = cj * qx - trx
                partner[i, s, 4] = cj * qy - try_
                partner[i, s, 5] = cj * qz - trz
            else:
                k = s - owned
                wall_history[i, k, 0] = h0
                wall_history[i, k, 1] = h1
                wall_history[i, k, 2] = h2
                if width > 3:
                    wall_history[i, k, 3] = h3
                if width > 4:
                    wall_history[i, k, 4] = h4
                    wall_history[i, k, 5] = h5
                    wall_history[i, k, 6] = h6
        force[i, 0] = fx
        force[i, 1] = fy
        force[i, 2] = fz
        torque[i, 0] = tx
        torque[i, 1] = ty
        torque[i, 2] = tz


@cuda.jit
def gather_partner_forces(position, radius, nbr_index, nbr_count, nbr_owned, mirror, partner,
                          n, force, torque):
    """Pass 2: add to particle i the shares of the touching contacts its neighbours own.

    The touching test repeats pass 1's with the operands swapped (the same bits); the
    sum runs in slot order, as on the CPU.
    """
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        fx = force[i, 0]
        fy = force[i, 1]
        fz = force[i, 2]
        tx = torque[i, 0]
        ty = torque[i, 1]
        tz = torque[i, 2]
        for s in range(nbr_owned[i], nbr_count[i]):
            j = nbr_index[i, s]
            dx = position[i, 0] - position[j, 0]
            dy = position[i, 1] - position[j, 1]
            dz = position[i, 2] - position[j, 2]
            reach = radius[j] + radius[i]
            if dx * dx + dy * dy + dz * dz >= reach * reach:
                continue
            t = mirror[i, s]
            fx += partner[j, t, 0]
            fy += partner[j, t, 1]
            fz += partner[j, t, 2]
            tx += partner[j, t, 3]
            ty += partner[j, t, 4]
            tz += partner[j, t, 5]
        force[i, 0] = fx
        force[i, 1] = fy
        force[i, 2] = fz
        torque[i, 0] = tx
        torque[i, 1] = ty
        torque[i, 2] = tz


    # -- integration ------------------------------------------------------------------------

@cuda.jit
def kick_drift(position, velocity, omega, force, torque, inv_mass, inv_inertia, dt_close,
               dt_kick, dt_drift, position_at_build, domain_lo, domain_hi, n, health):
    """v += dt_close F/m, then v += dt_kick F/m (w alike), then x += dt_drift v.

    ``dt_close`` [s]: a pending closing half kick, fused into this pass (0: none), as in
    :func:`soilbin.dem.kernels_cpu.kick_drift`. Health checks as below.

    Each block reduces, in shared memory, the largest squared displacement since the
    build [m^2], the largest squared speed [m^2/s^2], non-finite values and particles
    outside the domain; one thread per block folds them into ``health`` with an atomic
    max (launch with a power of two, at most ``THREADS_SMALL``, threads per block).
    """
    t = cuda.threadIdx.x
    # one shared array per line: the simulator keys shared arrays by source line
    disp = cuda.shared.array(THREADS_SMALL, dtype=float64)
    speed = cuda.shared.array(THREADS_SMALL, dtype=float64)
    bad = cuda.shared.array(THREADS_SMALL, dtype=float64)
    outside = cuda.shared.array(THREADS_SMALL, dtype=float64)
    d2_max = 0.0
    s2_max = 0.0
    not_finite = 0.0
    out = 0.0
    for i in range(cuda.grid(1), n, cuda.gridsize(1)):
        im = inv_mass[i]
        ij = inv_inertia[i]
        if im > 0.0:  # spheres of clumps (inverse mass 0) move with their clump
            if dt_close != 0.0:
                for d in range(3):
                    velocity[i, d] += dt_close * force[i, d] * im
                    omega[i, d] += dt_close * torque[i, d] * ij
            for d in range(3):
                velocity[i, d] += dt_kick * force[i, d] * im
                omega[i, d] += dt_kick * torque[i, d] * ij
                position[i, d] += dt_drift * velocity[i, d]
        s2 = 0.0
        d2 = 0.0
        for d in range(3):
            s2 += velocity[i, d] * velocity[i, d]
            delta = position[i, d] - position_at_build[i, d]
            d2 += delta * delta
            if position[i, d] < domain_lo[d] or position[i, d] > domain_hi[d]:
                out = 1.0
        w2 = omega[i, 0] * omega[i, 0] + omega[i, 1] * omega[i, 1] + omega[i, 2] * omega[i, 2]
        if math.isfinite(s2) and math.isfinite(d2) and math.isfinite(w2):
            d2_max = max(d2_max, d2)
            s2_max = max(s2_max, s2)
        else:
            not_finite = 1.0  # kept out of the maxima; the host stops the run at its check
    disp[t] = d2_max
    speed[t] = s2_max
    bad[t] = not_finite
    outside[t] = out
    cuda.syncthreads()
    # halve down to one warp in shared memory, then thread 0 folds the last 32
    half = cuda.blockDim.x // 2
    while half >= 32:
        if t < half:
            disp[t] = max(disp[t], disp[t + half])
            speed[t] = max(speed[t], speed[t + half])
            bad[t] = max(bad[t], bad[t + half])
            outside[t] = max(outside[t], outside[t + half])
        cuda.syncthreads()
        half //= 2
    if t == 0:
        for k in range(1, min(32, cuda.blockDim.x)):
            disp[0] = max(disp[0], disp[k])
            speed[0] = max(speed[0], speed[k])
            bad[0] = max(bad[0], bad[k])
            outside[0] = max(outside[0], outside[k])
        cuda.atomic.max(health, HEALTH_DISP2, disp[0])
        cuda.atomic.max(health, HEALTH_SPEED2, speed[0])
        if bad[0] > 0.0:
            health[HEALTH_BAD] = 1.0
        if outside[0] > 0.0:
            health[HEALTH_OUTSIDE] = 1.0


@cuda.jit
def clump_kick_drift(clump_position, clump_velocity, clump_quaternion, clump_momentum,
                     clump_mass, clump_inertia, sphere_start, sphere_index, body_offset,
                     position, velocity, omega, force, torque, gravity_x, gravity_y,
                     gravity_z, dt_close, dt_kick, dt_drift, clumps):
    """Rigid clumps, clump c = thread: the device twin of
    :func:`soilbin.dem.kernels_cpu.clump_kick_drift` (weight plus member forces, torque
    about the centre of mass, the symplectic free rotation of :mod:`soilbin.dem.clumps`,
    then the member spheres placed rigidly)."""
    for c in range(cuda.grid(1), clumps, cuda.gridsize(1)):
        m = clump_mass[c]
        fx = m * gravity_x
        fy = m * gravity_y
        fz = m * gravity_z
        tx = 0.0
        ty = 0.0
        tz = 0.0
        for k in range(sphere_start[c], sphere_start[c + 1]):
            s = sphere_index[k]
            rx = position[s, 0] - clump_position[c, 0]
            ry = position[s, 1] - clump_position[c, 1]
            rz = position[s, 2] - clump_position[c, 2]
            fx += force[s, 0]
            fy += force[s, 1]
            fz += force[s, 2]
            tx += torque[s, 0] + ry * force[s, 2] - rz * force[s, 1]
            ty += torque[s, 1] + rz * force[s, 0] - rx * force[s, 2]
            tz += torque[s, 2] + rx * force[s, 1] - ry * force[s, 0]
        (vx, vy, vz, qw, qx, qy, qz, lx, ly, lz, wx, wy, wz, _) = rigid_body_step(
            clump_velocity[c, 0], clump_velocity[c, 1], clump_velocity[c, 2],
            clump_momentum[c, 0], clump_momentum[c, 1], clump_momentum[c, 2],
            clump_quaternion[c, 0], clump_quaternion[c, 1], clump_quaternion[c, 2],
            clump_quaternion[c, 3], fx, fy, fz, tx, ty, tz, m, clump_inertia[c, 0],
            clump_inertia[c, 1], clump_inertia[c, 2], dt_close, dt_kick, dt_drift, False)
        clump_velocity[c, 0] = vx
        clump_velocity[c, 1] = vy
        clump_velocity[c, 2] = vz
        if dt_drift > 0.0:
            clump_position[c, 0] += dt_drift * vx
            clump_position[c, 1] += dt_drift * vy
            clump_position[c, 2] += dt_drift * vz
        clump_quaternion[c, 0] = qw
        clump_quaternion[c, 1] = qx
        clump_quaternion[c, 2] = qy
        clump_quaternion[c, 3] = qz
        clump_momentum[c, 0] = lx
        clump_momentum[c, 1] = ly
        clump_momentum[c, 2] = lz
        for k in range(sphere_start[c], sphere_start[c + 1]):
            s = sphere_index[k]
            ox, oy, oz = quat_rotate(qw, qx, qy, qz, body_offset[k, 0], body_offset[k, 1],
                                     body_offset[k, 2])
            position[s, 0] = clump_position[c, 0] + ox
            position[s, 1] = clump_position[c, 1] + oy
            position[s, 2] = clump_position[c, 2] + oz
            velocity[s, 0] = clump_velocity[c, 0] + wy * oz - wz * oy
            velocity[s, 1] = clump_velocity[c, 1] + wz * ox - wx * oz
            velocity[s, 2] = clump_velocity[c, 2] + wx * oy - wy * ox
            omega[s, 0] = wx
            omega[s, 1] = wy
            omega[s, 2] = wz
