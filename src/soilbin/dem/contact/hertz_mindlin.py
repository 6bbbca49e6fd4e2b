"""Hertz-Mindlin normal contact with viscous damping derived from restitution.

The form used by EDEM and LIGGGHTS (``model hertz``):

    F_n   = 4/3 E* sqrt(R*) delta^(3/2)  +  gamma_n v_n
    S_n   = 2 E* sqrt(R* delta)                      (normal tangent stiffness)
    S_t   = 8 G* sqrt(R* delta)                      (Mindlin tangential stiffness)
    beta  = ln(e) / sqrt(ln(e)^2 + pi^2)
    gamma = 2 sqrt(5/6) |beta| sqrt(S m*)            (for S = S_n and S = S_t)

with overlap ``delta`` [m], approach speed ``v_n`` [m/s] (positive while closing),
effective radius R* [m], mass m* [kg], Young's modulus E* [Pa] and shear modulus G* [Pa].
Without a no-pull clip, a head-on impact rebounds with exactly the restitution e (the
damped Hertz oscillator has a velocity-independent restitution that this beta reproduces);
with the clip (``no_pull``) the rebound is livelier, for example 0.472 for e = 0.4.

Sources: Tsuji, Tanaka & Ishida (1992) Powder Technol. 71:239; EDEM Theory Reference
Guide; LIGGGHTS ``normal_model_hertz.h``; Johnson (1985) Contact Mechanics, ch. 4.
"""

import math

import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)

from numba import njit  # noqa: E402  isort: skip


SQRT_5_6 = math.sqrt(5.0 / 6.0)


@njit(error_model="numpy", cache=True)
def damping_beta(restitution):
    """Damping ratio beta(e) = ln e / sqrt(ln^2 e + pi^2) (negative; 0 for e = 1) [-]."""
    if restitution >= 1.0:
        return 0.0
    log_e = math.log(restitution)
    return log_e / math.sqrt(log_e * log_e + math.pi * math.pi)


@njit(error_model="numpy", cache=True)
def hertz_normal(overlap, approach_speed, r_eff, m_eff, e_eff, beta, no_pull):
    """Hertz normal force with viscous damping.

    Parameters
    ----------
    overlap : float
        Overlap delta > 0 [m].
    approach_speed : float
        Rate of change of the overlap, v_n [m/s] (positive while the bodies close).
    r_eff, m_eff : float
        Effective radius R* [m] and effective mass m* [kg].
    e_eff : float
        Effective Young's modulus E* [Pa].
    beta : float
        Damping ratio from :func:`damping_beta` [-].
    no_pull : bool
        If true, the total normal force is clipped at zero (no attraction).

    Returns
    -------
    force : float
        Normal force magnitude, positive = repulsive [N].
    elastic_force : float
        Its elastic part 4/3 E* sqrt(R*) delta^(3/2) [N].
    stiffness : float
        Tangent stiffness S_n = 2 E* sqrt(R* delta) [N/m].
    """
    root = math.sqrt(r_eff * overlap)
    stiffness = 2.0 * e_eff * root
    elastic = 4.0 / 3.0 * e_eff * root * overlap
    gamma = -2.0 * SQRT_5_6 * beta * math.sqrt(stiffness * m_eff)
    force = elastic + gamma * approach_speed
    if no_pull and force < 0.0:
        force = 0.0
    return force, elastic, stiffness


@njit(error_model="numpy", cache=True)
def mindlin_tangential_stiffness(overlap, r_eff, g_eff):
    """Mindlin-Deresiewicz no-slip tangential stiffness S_t = 8 G* sqrt(R* delta) [N/m]."""
    return 8.0 * g_eff * math.sqrt(r_eff * overlap)


@njit(error_model="numpy", cache=True)
def viscous_damping_coefficient(stiffness, m_eff, beta):
    """Damping coefficient gamma = 2 sqrt(5/6) |beta| sqrt(S m*) [N s/m]."""
    return -2.0 * SQRT_5_6 * beta * math.sqrt(stiffness * m_eff)
