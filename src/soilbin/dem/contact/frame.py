"""Contact frame of a sphere pair or a sphere and a wall: normal, overlap, relative motion.

Scalar ``@njit`` functions shared by the CPU and CUDA drivers, so that both compute the
same contact geometry and relative velocity, which feed :func:`.pair.contact_pair`.

For spheres 1 and 2 with centre offset d = x2 - x1 at distance |d| < r1 + r2:

    n = d / |d|,   overlap = r1 + r2 - |d|,   c_k = r_k - overlap / 2  (lever arms)
    v_r = v1 - v2 + (c1 w1 + c2 w2) x n        (velocity of 1's contact point w.r.t. 2's)
    R* = r1 r2 / (r1 + r2),   m* = m1 m2 / (m1 + m2)
    I_r = I1' I2' / (I1' + I2'),  I_k' = I_k + m_k c_k^2  (rolling inertia about the contact)

A plane wall counts as infinite radius and mass (R* = r, m* = m, as in LIGGGHTS).
Every output is odd under swapping the two spheres (n, v_r and w1 - w2 change sign).
"""

import math

import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)

from numba import njit  # noqa: E402  isort: skip


@njit(error_model="numpy", cache=True)
def sphere_pair_frame(dx, dy, dz, dist2, r1, r2, m1, m2, i1, i2, v1x, v1y, v1z, v2x, v2y,
                      v2z, w1x, w1y, w1z, w2x, w2y, w2z):
    """Contact frame of two touching spheres (see the module docstring).

    Parameters
    ----------
    dx, dy, dz : float
        Centre offset x2 - x1 [m].
    dist2 : float
        Its squared length [m^2] (already computed by the caller's touching test).
    r1, r2, m1, m2, i1, i2 : float
        Radii [m], masses [kg] and moments of inertia [kg m^2].
    v1x ... w2z : float
        Velocities [m/s] and angular velocities [rad/s] of both spheres.

    Returns
    -------
    tuple of 15 floats
        n (3) [-], overlap [m], c1, c2 [m], R* [m], m* [kg], I_r [kg m^2],
        v_r (3) [m/s], w1 - w2 (3) [rad/s].
    """
    dist = math.sqrt(dist2)
    inv_dist = 1.0 / dist
    nx = dx * inv_dist
    ny = dy * inv_dist
    nz = dz * inv_dist
    overlap = r1 + r2 - dist
    c1 = r1 - 0.5 * overlap
    c2 = r2 - 0.5 * overlap
    p1 = i1 + m1 * c1 * c1
    p2 = i2 + m2 * c2 * c2
    ax = c1 * w1x + c2 * w2x
    ay = c1 * w1y + c2 * w2y
    az = c1 * w1z + c2 * w2z
    return (nx, ny, nz, overlap, c1, c2, r1 * r2 / (r1 + r2), m1 * m2 / (m1 + m2),
            p1 * p2 / (p1 + p2),
            v1x - v2x + (ay * nz - az * ny), v1y - v2y + (az * nx - ax * nz),
            v1z - v2z + (ax * ny - ay * nx), w1x - w2x, w1y - w2y, w1z - w2z)


@njit(error_model="numpy", cache=True)
def sphere_wall_frame(nwx, nwy, nwz, overlap, r, m, inertia, vx, vy, vz, wx, wy, wz, vwx, vwy,
                      vwz):
    """Contact frame of a sphere touching a wall whose unit normal ``nw`` points at it.

    Parameters
    ----------
    nwx, nwy, nwz : float
        Unit normal of the wall towards the sphere [-].
    overlap : float
        r - distance to the wall, > 0 [m].
    r, m, inertia : float
        Sphere radius [m], mass [kg], moment of inertia [kg m^2].
    vx, vy, vz, wx, wy, wz : float
        Sphere velocity [m/s] and angular velocity [rad/s].
    vwx, vwy, vwz : float
        Velocity of the wall's material point at the contact [m/s].

    Returns
    -------
    tuple of 13 floats
        n (3) from the sphere to the wall [-], lever arm c [m], R* [m], m* [kg],
        I_r [kg m^2], v_r (3) [m/s], w (3) [rad/s] (relative to a non-rotating wall).
    """
    nx = -nwx
    ny = -nwy
    nz = -nwz
    c = r - 0.5 * overlap
    ax = c * wx
    ay = c * wy
    az = c * wz
    return (nx, ny, nz, c, r, m, inertia + m * c * c,
            vx - vwx + (ay * nz - az * ny), vy - vwy + (az * nx - ax * nz),
            vz - vwz + (ax * ny - ay * nx), wx, wy, wz)
