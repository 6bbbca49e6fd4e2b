"""Elasto-plastic soil: Jaumann stress rate, yield surfaces and the return mapping.

Scalar ``@njit`` functions, the one source of truth for the constitutive physics (the CPU
driver calls them; a CUDA driver can call the same functions). Stresses are tension
positive, stored in Voigt order ``(xx, yy, zz, xy, yz, zx)`` [Pa].

Invariants (tension positive)::

    p = I1 / 3 = tr(sigma) / 3,   s = sigma - p I,   J2 = s:s / 2,   J3 = det(s),
    q = sqrt(J2),   sin(3 theta) = -(3 sqrt(3) / 2) J3 / J2^(3/2),   |theta| <= pi/6

(theta = +pi/6 on the triaxial-compression meridian, -pi/6 on the extension meridian.)

Yield surfaces (``model_id``):

0. Drucker-Prager (Bui et al. 2008, eq. 22)::

       f = 3 alpha_phi p + q - k_c

   matched to Mohr-Coulomb in plane strain
   ``alpha_phi = tan(phi) / sqrt(9 + 12 tan^2 phi)``, ``k_c = 3 c / sqrt(9 + 12 tan^2 phi)``,
   or to the compression / extension corners of the Mohr-Coulomb pyramid
   ``alpha_phi = 2 sin(phi) / (sqrt(3) (3 -/+ sin phi))``,
   ``k_c = 6 c cos(phi) / (sqrt(3) (3 -/+ sin phi))`` (see :mod:`soilbin.sph.model`).
   Plastic potential ``g = 3 alpha_psi p + q`` with alpha_psi from the dilatancy angle.

1. Hyperbolic modified Mohr-Coulomb of LS-DYNA MAT 147 (Lewis 2004, FHWA-HRT-04-095,
   eq. 2; Abbo & Sloan 1995)::

       F = p sin(phi) + sqrt(J2 K(theta)^2 + ahyp^2 sin^2(phi)) - c cos(phi)

   (p tension positive, i.e. ``-P sin(phi)`` with the compression-positive pressure P of
   the manual). ``lode_id`` 0: the Mohr-Coulomb Lode function
   ``K = cos(theta) - sin(theta) sin(phi) / sqrt(3)`` (Zienkiewicz & Pande 1977), with
   which F = 0 is exactly Mohr-Coulomb for ahyp = 0; ``lode_id`` 1: the smooth
   Willam-Warnke function with eccentricity ``e = (3 - sin phi) / (3 + sin phi)``, scaled
   to equal the Mohr-Coulomb K on both meridians. Plastic potential
   ``g = p sin(psi) + q K(theta_trial)`` (Lode angle frozen at the trial state).

Return mapping (backward Euler along the flow direction, one scalar unknown dlambda)::

    p = p_tr - K_b b dlambda,   q = q_tr - G a dlambda,   F(p, q) = 0

with ``b = 3 alpha_psi, a = 1`` (DP) or ``b = sin psi, a = K(theta_tr)`` (MAT 147); the
deviatoric stress is scaled by ``q / q_tr``. DP has the closed form
``dlambda = f_tr / (3 alpha_phi K_b b + G)``; MAT 147 is solved by safeguarded Newton.
If no root with q >= 0 exists the stress returns to the apex (s = 0, F(p, 0) = 0).
Finally the tension cut-off caps the mean stress: ``p <= sigma_t`` (Bui et al. 2008,
eq. 25: the hydrostatic part is shifted, the deviatoric part kept).

The plastic work of a step is not computed here: the rate pass
(:func:`soilbin.sph.equations.stress_update`) books, for a particle that yielded, the
stress work minus the change of its stored elastic energy,
``V^n sigma^n : L dt - (V^{n+1} psi(sigma^{n+1}) - V^n psi(sigma^n))``, with the elastic
energy density ``psi = p^2 / (2 K_b) + J2 / (2 G)`` (docs/sph.md, section 7).
"""

from __future__ import annotations

import math

from soilbin.numba_setup import numba  # configured: TBB threading layer, cache dir

njit = numba.njit

MODEL_DRUCKER_PRAGER = 0
MODEL_MAT147 = 1
LODE_MOHR_COULOMB = 0
LODE_WILLAM_WARNKE = 1


@njit(error_model="numpy", cache=True, inline="always")
def jaumann_trial(sxx, syy, szz, sxy, syz, szx,
                  l00, l01, l02, l10, l11, l12, l20, l21, l22,
                  dt, bulk_modulus, shear_modulus):
    """Elastic trial stress after one step of the Jaumann rate.

    ``dsigma/dt = 2 G dev(D) + K_b tr(D) I + W sigma - sigma W`` with
    ``D = (L + L^T) / 2`` and ``W = (L - L^T) / 2`` (Bui et al. 2008, eq. 18).

    Parameters
    ----------
    sxx, syy, szz, sxy, syz, szx : float
        Stress at the start of the step, tension positive [Pa].
    l00 ... l22 : float
        Velocity gradient ``L_ab = d v_a / d x_b`` [1/s].
    dt : float
        Time step [s].
    bulk_modulus, shear_modulus : float
        Elastic moduli K_b and G [Pa].

    Returns
    -------
    tuple of 6 float
        Trial stress in Voigt order [Pa].
    """
    d00 = l00
    d11 = l11
    d22 = l22
    d01 = 0.5 * (l01 + l10)
    d12 = 0.5 * (l12 + l21)
    d20 = 0.5 * (l20 + l02)
    w01 = 0.5 * (l01 - l10)
    w12 = 0.5 * (l12 - l21)
    w20 = 0.5 * (l20 - l02)
    # W sigma - sigma W, with W antisymmetric: W10 = -w01, W21 = -w12, W02 = -w20
    # (W s)_ab = W_ac s_cb
    ws00 = w01 * sxy - w20 * szx
    ws11 = -w01 * sxy + w12 * syz
    ws22 = w20 * szx - w12 * syz
    ws01 = w01 * syy - w20 * syz
    ws12 = -w01 * szx + w12 * szz
    ws20 = w20 * sxx - w12 * sxy
    ws10 = -w01 * sxx + w12 * szx
    ws21 = w20 * sxy - w12 * syy
    ws02 = w01 * syz - w20 * szz
    # (s W)_ab = s_ac W_cb = -(W s)_ba for symmetric s
    r00 = 2.0 * ws00
    r11 = 2.0 * ws11
    r22 = 2.0 * ws22
    r01 = ws01 + ws10
    r12 = ws12 + ws21
    r20 = ws20 + ws02
    tr = d00 + d11 + d22
    third = tr / 3.0
    g2 = 2.0 * shear_modulus
    kv = bulk_modulus * tr
    return (sxx + dt * (g2 * (d00 - third) + kv + r00),
            syy + dt * (g2 * (d11 - third) + kv + r11),
            szz + dt * (g2 * (d22 - third) + kv + r22),
            sxy + dt * (g2 * d01 + r01),
            syz + dt * (g2 * d12 + r12),
            szx + dt * (g2 * d20 + r20))


@njit(error_model="numpy", cache=True, inline="always")
def stress_invariants(sxx, syy, szz, sxy, syz, szx):
    """Mean stress p [Pa], q = sqrt(J2) [Pa] and Lode angle theta [rad] (|theta| <= pi/6)."""
    p = (sxx + syy + szz) / 3.0
    a = sxx - p
    b = syy - p
    c = szz - p
    j2 = 0.5 * (a * a + b * b + c * c) + sxy * sxy + syz * syz + szx * szx
    q = math.sqrt(max(j2, 0.0))
    if q < 1e-12 * (abs(p) + 1e-30) or q == 0.0:
        return p, q, 0.0
    j3 = a * (b * c - syz * syz) - sxy * (sxy * c - syz * szx) + szx * (sxy * syz - b * szx)
    arg = -1.5 * math.sqrt(3.0) * j3 / (q * q * q)
    arg = min(1.0, max(-1.0, arg))
    return p, q, math.asin(arg) / 3.0


@njit(error_model="numpy", cache=True, inline="always")
def lode_factor(lode_id, theta, sin_phi):
    """Lode-angle function K(theta) of the MAT 147 surface [-].

    Parameters
    ----------
    lode_id : int
        0 Mohr-Coulomb ``cos(theta) - sin(theta) sin(phi)/sqrt(3)``; 1 Willam-Warnke.
    theta : float
        Lode angle in [-pi/6, pi/6] [rad].
    sin_phi : float
        Sine of the friction angle [-].
    """
    if lode_id == 0:
        return math.cos(theta) - math.sin(theta) * sin_phi / math.sqrt(3.0)
    e = (3.0 - sin_phi) / (3.0 + sin_phi)
    k_comp = (3.0 - sin_phi) / (2.0 * math.sqrt(3.0))
    t = theta + math.pi / 6.0  # 0 on the extension, pi/3 on the compression meridian
    ct = math.cos(t)
    ee = 1.0 - e * e
    num = 2.0 * ee * ct + (2.0 * e - 1.0) * math.sqrt(max(4.0 * ee * ct * ct + 5.0 * e * e
                                                           - 4.0 * e, 0.0))
    den = 4.0 * ee * ct * ct + (2.0 * e - 1.0) ** 2
    radius = num / den  # r / r_compression: e on extension, 1 on compression
    return k_comp / radius


@njit(error_model="numpy", cache=True, inline="always")
def yield_function(model_id, lode_id, p, q, theta, sin_phi, cos_phi, cohesion, ahyp,
                   dp_alpha, dp_k):
    """Yield function value [Pa] (negative inside the elastic domain).

    Parameters
    ----------
    model_id : int
        0 Drucker-Prager, 1 MAT 147 hyperbolic Mohr-Coulomb.
    lode_id : int
        Lode function of MAT 147 (see :func:`lode_factor`).
    p, q : float
        Mean stress (tension positive) and sqrt(J2) [Pa].
    theta : float
        Lode angle [rad].
    sin_phi, cos_phi : float
        Sine and cosine of the friction angle [-].
    cohesion, ahyp : float
        Cohesion c and the MAT 147 apex-rounding parameter [Pa].
    dp_alpha, dp_k : float
        Drucker-Prager alpha_phi [-] and k_c [Pa].
    """
    if model_id == 0:
        return 3.0 * dp_alpha * p + q - dp_k
    kf = lode_factor(lode_id, theta, sin_phi)
    return (p * sin_phi + math.sqrt(q * q * kf * kf + ahyp * ahyp * sin_phi * sin_phi)
            - cohesion * cos_phi)


@njit(error_model="numpy", cache=True, inline="always")
def elastic_energy_density(sxx, syy, szz, sxy, syz, szx, bulk_modulus, shear_modulus):
    """Elastic strain energy per unit volume ``p^2/(2 K_b) + J2/(2 G)`` [J/m^3]."""
    p, q, _ = stress_invariants(sxx, syy, szz, sxy, syz, szx)
    return p * p / (2.0 * bulk_modulus) + q * q / (2.0 * shear_modulus)


@njit(error_model="numpy", cache=True)
def return_map(sxx, syy, szz, sxy, syz, szx, model_id, lode_id, bulk_modulus,
               shear_modulus, sin_phi, cos_phi, sin_psi, cohesion, ahyp, dp_alpha, dp_k,
               dp_alpha_psi, tension_cutoff):
    """Return a trial stress to the yield surface and apply the tension cut-off.

    Parameters
    ----------
    sxx, syy, szz, sxy, syz, szx : float
        Elastic trial stress, tension positive [Pa].
    model_id, lode_id : int
        Yield surface and Lode function (module docstring).
    bulk_modulus, shear_modulus : float
        K_b and G [Pa].
    sin_phi, cos_phi, sin_psi : float
        Sines / cosine of the friction and dilatancy angles [-].
    cohesion, ahyp : float
        c and ahyp [Pa].
    dp_alpha, dp_k, dp_alpha_psi : float
        Drucker-Prager alpha_phi [-], k_c [Pa], alpha_psi [-].
    tension_cutoff : float
        Largest allowed mean stress sigma_t >= 0 [Pa].

    Returns
    -------
    tuple of 7 float
        Returned stress (Voigt, [Pa]) and the energy the return removed,
        ``psi(trial) - psi(new)`` [J/m^3].
    """
    p_tr, q_tr, theta = stress_invariants(sxx, syy, szz, sxy, syz, szx)
    f_tr = yield_function(model_id, lode_id, p_tr, q_tr, theta, sin_phi, cos_phi, cohesion,
                          ahyp, dp_alpha, dp_k)
    p = p_tr
    q = q_tr
    if f_tr > 0.0:
        if model_id == 0:
            b = 3.0 * dp_alpha_psi
            a = 1.0
            dl = f_tr / (3.0 * dp_alpha * bulk_modulus * b + shear_modulus)
            if q_tr - shear_modulus * a * dl >= 0.0:
                p = p_tr - bulk_modulus * b * dl
                q = q_tr - shear_modulus * a * dl
            else:
                q = 0.0
                p = dp_k / (3.0 * dp_alpha) if dp_alpha > 0.0 else p_tr
        else:
            b = sin_psi
            a = lode_factor(lode_id, theta, sin_phi)
            dl_max = q_tr / (shear_modulus * a)
            f_max = yield_function(model_id, lode_id, p_tr - bulk_modulus * b * dl_max, 0.0,
                                   theta, sin_phi, cos_phi, cohesion, ahyp, dp_alpha, dp_k)
            if f_max > 0.0:
                q = 0.0
                p = (cohesion * cos_phi - ahyp * sin_phi) / sin_phi
            else:
                lo = 0.0
                hi = dl_max
                dl = 0.5 * (lo + hi)
                for _ in range(60):
                    pp = p_tr - bulk_modulus * b * dl
                    qq = q_tr - shear_modulus * a * dl
                    root = math.sqrt(qq * qq * a * a + ahyp * ahyp * sin_phi * sin_phi)
                    f = pp * sin_phi + root - cohesion * cos_phi
                    if f > 0.0:
                        lo = dl
                    else:
                        hi = dl
                    df = -bulk_modulus * b * sin_phi
                    if root > 0.0:
                        df -= qq * a * a * shear_modulus * a / root
                    step = dl - f / df if df < 0.0 else 0.5 * (lo + hi)
                    if step <= lo or step >= hi:
                        step = 0.5 * (lo + hi)
                    if abs(step - dl) <= 1e-14 * (dl_max + 1e-300):
                        dl = step
                        break
                    dl = step
                p = p_tr - bulk_modulus * b * dl
                q = q_tr - shear_modulus * a * dl
    if p > tension_cutoff:
        p = tension_cutoff
    scale = q / q_tr if q_tr > 0.0 else 0.0
    nxx = p + scale * (sxx - p_tr)
    nyy = p + scale * (syy - p_tr)
    nzz = p + scale * (szz - p_tr)
    nxy = scale * sxy
    nyz = scale * syz
    nzx = scale * szx
    dissipated = ((p_tr * p_tr - p * p) / (2.0 * bulk_modulus)
                  + (q_tr * q_tr - q * q) / (2.0 * shear_modulus))
    return nxx, nyy, nzz, nxy, nyz, nzx, dissipated
