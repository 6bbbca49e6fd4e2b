"""SPH smoothing kernels: scalar ``@njit`` functions (one source of truth, CPU and CUDA).

Two kernels are provided, both with compact support of radius 2h:

* cubic B-spline (Monaghan & Lattanzio 1985; Monaghan 1992, ARAA 30:543), the kernel of
  Bui et al. (2008) with h = 1.2 dx;
* Wendland C2 (Wendland 1995, Adv. Comput. Math. 4:389; normalisation as in Dehnen & Aly
  2012, MNRAS 425:1068, written here for support 2h).

With q = r/h:

cubic spline::

    W = sigma_d (1 - 1.5 q^2 + 0.75 q^3)     0 <= q < 1
    W = sigma_d 0.25 (2 - q)^3               1 <= q < 2
    sigma_2 = 10 / (7 pi h^2),  sigma_3 = 1 / (pi h^3)

Wendland C2::

    W = alpha_d (1 - q/2)^4 (2 q + 1)        0 <= q < 2
    alpha_2 = 7 / (4 pi h^2),   alpha_3 = 21 / (16 pi h^3)

``kernel_id`` selects the kernel inside the drivers: :data:`KERNEL_CUBIC_SPLINE` (0) or
:data:`KERNEL_WENDLAND_C2` (1).
"""

from __future__ import annotations

import math

from soilbin.numba_setup import numba  # configured: TBB threading layer, cache dir

njit = numba.njit

KERNEL_CUBIC_SPLINE = 0
KERNEL_WENDLAND_C2 = 1
KERNEL_NAMES = {"cubic_spline": KERNEL_CUBIC_SPLINE, "wendland_c2": KERNEL_WENDLAND_C2}
SUPPORT_RADIUS_FACTOR = 2.0
"""Kernel support radius in units of the smoothing length h (both kernels) [-]."""


@njit(error_model="numpy", cache=True, inline="always")
def kernel_sigma(kernel_id: int, h: float, dim: int) -> float:
    """Normalisation constant of the kernel.

    Parameters
    ----------
    kernel_id : int
        0 cubic spline, 1 Wendland C2.
    h : float
        Smoothing length [m].
    dim : int
        Spatial dimension, 2 or 3.

    Returns
    -------
    float
        sigma_d [1/m^dim].
    """
    if kernel_id == 0:
        if dim == 2:
            return 10.0 / (7.0 * math.pi * h * h)
        return 1.0 / (math.pi * h * h * h)
    if dim == 2:
        return 7.0 / (4.0 * math.pi * h * h)
    return 21.0 / (16.0 * math.pi * h * h * h)


@njit(error_model="numpy", cache=True, inline="always")
def kernel_value(kernel_id: int, r: float, h: float, dim: int) -> float:
    """Kernel value W(r, h).

    Parameters
    ----------
    kernel_id : int
        0 cubic spline, 1 Wendland C2.
    r : float
        Distance between the two particles [m].
    h : float
        Smoothing length [m].
    dim : int
        Spatial dimension, 2 or 3.

    Returns
    -------
    float
        W [1/m^dim]; zero for r >= 2h.
    """
    q = r / h
    if q >= 2.0:
        return 0.0
    s = kernel_sigma(kernel_id, h, dim)
    if kernel_id == 0:
        if q < 1.0:
            return s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        t = 2.0 - q
        return s * 0.25 * t * t * t
    t = 1.0 - 0.5 * q
    return s * t * t * t * t * (2.0 * q + 1.0)


@njit(error_model="numpy", cache=True, inline="always")
def kernel_derivative(kernel_id: int, r: float, h: float, dim: int) -> float:
    """Radial derivative dW/dr.

    The gradient with respect to x_i of W(|x_i - x_j|) is ``dW/dr * (x_i - x_j) / r``.

    Parameters
    ----------
    kernel_id : int
        0 cubic spline, 1 Wendland C2.
    r : float
        Distance between the two particles [m].
    h : float
        Smoothing length [m].
    dim : int
        Spatial dimension, 2 or 3.

    Returns
    -------
    float
        dW/dr [1/m^(dim+1)]; zero for r >= 2h and at r = 0.
    """
    q = r / h
    if q >= 2.0:
        return 0.0
    s = kernel_sigma(kernel_id, h, dim) / h
    if kernel_id == 0:
        if q < 1.0:
            return s * (-3.0 * q + 2.25 * q * q)
        t = 2.0 - q
        return -s * 0.75 * t * t
    t = 1.0 - 0.5 * q
    # d/dq [(1 - q/2)^4 (2q + 1)] = -5 q (1 - q/2)^3
    return -s * 5.0 * q * t * t * t
