"""Numerical stabilisation: Monaghan artificial viscosity and the artificial stress.

Scalar ``@njit`` functions called by the drivers.

Artificial viscosity (Monaghan 1992, ARAA 30:543, eq. 4.1; Bui et al. 2008, eq. 27)::

    Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / rho_ij   if v_ij . x_ij < 0, else 0
    mu_ij = h v_ij . x_ij / (r_ij^2 + 0.01 h^2)

with ``c_ij``, ``rho_ij`` the pair means. It enters the momentum equation as
``- m_j Pi_ij grad_i W_ij`` and only ever dissipates energy.

Artificial stress against the tensile instability (Monaghan 2000, JCP 159:290; Gray,
Monaghan & Swift 2001, CMAME 190:6641; Bui et al. 2008, eq. 29)::

    R_i = sum_k  -eps max(sigma'_k, 0) / rho_i^2  n_k n_k^T     (principal axes n_k)
    f_ij = (W(r_ij) / W(dx))^n

entering as ``m_j (R_i + R_j) f_ij grad_i W_ij``. Only tensile principal stresses are
corrected; for a cohesionless soil with a zero tension cut-off it is essentially idle.
"""

from __future__ import annotations

import math

from soilbin.numba_setup import numba  # configured: TBB threading layer, cache dir

njit = numba.njit


@njit(error_model="numpy", cache=True, inline="always")
def artificial_viscosity(vdotx, r2, h, c_mean, rho_mean, alpha, beta):
    """Monaghan artificial viscosity Pi_ij [m^5/(kg s^2)], the unit of sigma/rho^2.

    Parameters
    ----------
    vdotx : float
        ``(v_i - v_j) . (x_i - x_j)`` [m^2/s].
    r2 : float
        Squared distance [m^2].
    h : float
        Smoothing length [m].
    c_mean, rho_mean : float
        Mean sound speed [m/s] and density [kg/m^3] of the pair.
    alpha, beta : float
        Linear and quadratic viscosity coefficients [-].

    Returns
    -------
    float
        Pi_ij, the term added to ``sigma/rho^2`` pairs with a minus sign [m^5/(kg s^2)].
    """
    if vdotx >= 0.0:
        return 0.0
    mu = h * vdotx / (r2 + 0.01 * h * h)
    return (-alpha * c_mean * mu + beta * mu * mu) / rho_mean


@njit(error_model="numpy", cache=True)
def symmetric_eigen3(a00, a11, a22, a01, a12, a20):
    """Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations.

    Returns
    -------
    tuple
        ``(l0, l1, l2, v00, v10, v20, v01, v11, v21, v02, v12, v22)``: eigenvalues and the
        eigenvectors as columns ``(v0k, v1k, v2k)`` of an orthogonal matrix.
    """
    m00, m11, m22, m01, m12, m02 = a00, a11, a22, a01, a12, a20
    v00, v01, v02 = 1.0, 0.0, 0.0
    v10, v11, v12 = 0.0, 1.0, 0.0
    v20, v21, v22 = 0.0, 0.0, 1.0
    scale = abs(m00) + abs(m11) + abs(m22) + abs(m01) + abs(m12) + abs(m02)
    for _ in range(12):
        off = abs(m01) + abs(m12) + abs(m02)
        if off <= 1e-15 * scale or off == 0.0:
            break
        # rotation in plane (0, 1)
        if m01 != 0.0:
            th = 0.5 * (m11 - m00) / m01
            t = (1.0 if th >= 0 else -1.0) / (abs(th) + math.sqrt(th * th + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            n00 = m00 - t * m01
            n11 = m11 + t * m01
            n02 = c * m02 - s * m12
            n12 = s * m02 + c * m12
            m00, m11, m01, m02, m12 = n00, n11, 0.0, n02, n12
            v00, v01 = c * v00 - s * v01, s * v00 + c * v01
            v10, v11 = c * v10 - s * v11, s * v10 + c * v11
            v20, v21 = c * v20 - s * v21, s * v20 + c * v21
        # rotation in plane (1, 2)
        if m12 != 0.0:
            th = 0.5 * (m22 - m11) / m12
            t = (1.0 if th >= 0 else -1.0) / (abs(th) + math.sqrt(th * th + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            n11 = m11 - t * m12
            n22 = m22 + t * m12
            n01 = c * m01 - s * m02
            n02 = s * m01 + c * m02
            m11, m22, m12, m01, m02 = n11, n22, 0.0, n01, n02
            v01, v02 = c * v01 - s * v02, s * v01 + c * v02
            v11, v12 = c * v11 - s * v12, s * v11 + c * v12
            v21, v22 = c * v21 - s * v22, s * v21 + c * v22
        # rotation in plane (0, 2)
        if m02 != 0.0:
            th = 0.5 * (m22 - m00) / m02
            t = (1.0 if th >= 0 else -1.0) / (abs(th) + math.sqrt(th * th + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            n00 = m00 - t * m02
            n22 = m22 + t * m02
            n01 = c * m01 - s * m12
            n12 = s * m01 + c * m12
            m00, m22, m02, m01, m12 = n00, n22, 0.0, n01, n12
            v00, v02 = c * v00 - s * v02, s * v00 + c * v02
            v10, v12 = c * v10 - s * v12, s * v10 + c * v12
            v20, v22 = c * v20 - s * v22, s * v20 + c * v22
    return m00, m11, m22, v00, v10, v20, v01, v11, v21, v02, v12, v22


@njit(error_model="numpy", cache=True)
def artificial_stress(sxx, syy, szz, sxy, syz, szx, rho, epsilon):
    """Artificial stress tensor R of one particle (Voigt order) [Pa/(kg/m^3)^2].

    Parameters
    ----------
    sxx, syy, szz, sxy, syz, szx : float
        Stress, tension positive [Pa].
    rho : float
        Density [kg/m^3].
    epsilon : float
        Artificial-stress coefficient [-] (0.5 in Bui et al. 2008); 0 disables it.
    """
    if epsilon == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    (l0, l1, l2, v00, v10, v20, v01, v11, v21,
     v02, v12, v22) = symmetric_eigen3(sxx, syy, szz, sxy, syz, szx)
    k = -epsilon / (rho * rho)
    r0 = k * l0 if l0 > 0.0 else 0.0
    r1 = k * l1 if l1 > 0.0 else 0.0
    r2 = k * l2 if l2 > 0.0 else 0.0
    if r0 == 0.0 and r1 == 0.0 and r2 == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return (r0 * v00 * v00 + r1 * v01 * v01 + r2 * v02 * v02,
            r0 * v10 * v10 + r1 * v11 * v11 + r2 * v12 * v12,
            r0 * v20 * v20 + r1 * v21 * v21 + r2 * v22 * v22,
            r0 * v00 * v10 + r1 * v01 * v11 + r2 * v02 * v12,
            r0 * v10 * v20 + r1 * v11 * v21 + r2 * v12 * v22,
            r0 * v20 * v00 + r1 * v21 * v01 + r2 * v22 * v02)
