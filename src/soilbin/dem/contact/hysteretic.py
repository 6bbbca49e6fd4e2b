"""Hysteretic spring contact model (HSCM; Walton & Braun 1986, as in EDEM).

Normal force with overlap delta [m] and residual (plastic) overlap delta0 [m]:

    F = K1 delta               on the loading branch, i.e. while K1 delta <= K2 (delta - delta0)
    F = K2 (delta - delta0)    unloading or reloading, for delta > delta0
    F = 0                      for delta <= delta0 (the contact is slack)

    K1 = 5 R* min(Y1, Y2)      R* effective radius [m], Y yield strength [Pa]
    K2 = K1 / e^2              so that a load-unload cycle rebounds with restitution e

delta0 follows the loading branch as delta0 = delta (1 - K1/K2), is kept while unloading,
and follows delta when the contact is slack. Energy is dissipated only by the difference
between the loading and unloading stiffness (no viscous damping). After a pure load to
delta_max and unload the residual overlap is delta_max (1 - e^2).

Sources: Walton & Braun (1986) J. Rheol. 30:949; EDEM Theory Reference Guide
("Hysteretic Spring"); the reference study, section 2.
"""


import soilbin.numba_setup  # noqa: F401  (threading layer and cache before numba)

from numba import njit  # noqa: E402  isort: skip



@njit(error_model="numpy", cache=True)
def hscm_stiffness(r_eff, yield_min):
    """Loading stiffness K1 = 5 R* min(Y1, Y2) [N/m] from R* [m] and min(Y1, Y2) [Pa]."""
    return 5.0 * r_eff * yield_min


@njit(error_model="numpy", cache=True)
def hscm_normal(overlap, delta0, r_eff, yield_min, unload_ratio):
    """Normal force of the hysteretic spring model and the updated residual overlap.

    Parameters
    ----------
    overlap : float
        Overlap delta > 0 [m].
    delta0 : float
        Residual overlap carried by the contact [m].
    r_eff : float
        Effective radius R* [m].
    yield_min : float
        min(Y1, Y2), the smaller yield strength of the two materials [Pa].
    unload_ratio : float
        K2 / K1 = 1 / e^2 [-].

    Returns
    -------
    force : float
        Normal force magnitude, >= 0 [N].
    delta0 : float
        Updated residual overlap [m].
    stiffness : float
        Loading stiffness K1 [N/m] (the scale for the tangential and rolling springs).
    """
    k1 = hscm_stiffness(r_eff, yield_min)
    k2 = k1 * unload_ratio
    loading = k1 * overlap
    unloading = k2 * (overlap - delta0)
    if loading <= unloading:
        force = loading
        delta0 = overlap * (1.0 - 1.0 / unload_ratio)
    elif overlap > delta0:
        force = unloading
    else:
        force = 0.0
        delta0 = overlap
    return force, delta0, k1
