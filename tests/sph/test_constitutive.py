"""Constitutive model: Jaumann rate, yield surfaces, return mapping, tension cut-off."""

import math

import numpy as np
import pytest

from soilbin.sph.constitutive import (
    LODE_MOHR_COULOMB,
    LODE_WILLAM_WARNKE,
    MODEL_DRUCKER_PRAGER,
    MODEL_MAT147,
    jaumann_trial,
    lode_factor,
    return_map,
    stress_invariants,
    yield_function,
)
from soilbin.sph.model import drucker_prager_constants

K, G = 2.0e6, 1.0e6
PHI = math.radians(30.0)
C = 5.0e3


def _voigt(m):
    return (m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[1, 2], m[2, 0])


def _matrix(s):
    return np.array([[s[0], s[3], s[5]], [s[3], s[1], s[4]], [s[5], s[4], s[2]]])


def test_elastic_trial_uniaxial_strain():
    # L = diag(e_rate, 0, 0): d sigma_xx = (K + 4G/3) e dt, d sigma_yy = (K - 2G/3) e dt
    e, dt = 1e-3, 0.5
    s = jaumann_trial(0, 0, 0, 0, 0, 0, e, 0, 0, 0, 0, 0, 0, 0, 0, dt, K, G)
    assert s[0] == pytest.approx((K + 4 * G / 3) * e * dt, rel=1e-12)
    assert s[1] == pytest.approx((K - 2 * G / 3) * e * dt, rel=1e-12)
    assert s[2] == pytest.approx((K - 2 * G / 3) * e * dt, rel=1e-12)
    assert s[3] == s[4] == s[5] == 0.0


def test_jaumann_rigid_rotation_rotates_the_stress():
    # spin about z at rate w: sigma(t) = R sigma0 R^T; integrate with small steps
    w = 2.0
    sig = np.array([[3.0, 0.5, 0.2], [0.5, -1.0, 0.1], [0.2, 0.1, 0.7]])
    s = _voigt(sig)
    n, t_end = 20000, 0.4
    dt = t_end / n
    for _ in range(n):
        # L = W with W_xy = -w, W_yx = w  (v = w z x r)
        s = jaumann_trial(*s, 0, -w, 0, w, 0, 0, 0, 0, 0, dt, K, G)
    c, sn = math.cos(w * t_end), math.sin(w * t_end)
    rot = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
    expected = rot @ sig @ rot.T
    # forward Euler of a rotation: error ~ (w dt)^2 n ~ 3e-5 relative growth
    assert np.allclose(_matrix(s), expected, atol=1e-3), _matrix(s) - expected


def _mc_surface_state(rng):
    """A random principal stress state on the Mohr-Coulomb surface (tension positive)."""
    s3 = -rng.uniform(1e3, 5e4)  # most compressive
    # (s1 - s3)/2 = -(s1 + s3)/2 sin(phi) + c cos(phi)  ->  solve for s1
    s1 = (s3 * (1 - math.sin(PHI)) + 2 * C * math.cos(PHI)) / (1 + math.sin(PHI))
    s2 = rng.uniform(s3, s1)
    q_rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return _voigt(q_rot @ np.diag([s1, s2, s3]) @ q_rot.T)


def test_mat147_with_mohr_coulomb_lode_and_zero_ahyp_is_mohr_coulomb():
    rng = np.random.default_rng(1)
    for _ in range(200):
        s = _mc_surface_state(rng)
        p, q, th = stress_invariants(*s)
        f = yield_function(MODEL_MAT147, LODE_MOHR_COULOMB, p, q, th, math.sin(PHI),
                           math.cos(PHI), C, 0.0, 0.0, 0.0)
        # exact identity up to round-off of stresses ~ 5e4 Pa
        assert abs(f) < 1e-6 * 5e4, f"F = {f} Pa on the Mohr-Coulomb surface"


def test_willam_warnke_matches_mohr_coulomb_on_both_meridians():
    sp = math.sin(PHI)
    for th in (-math.pi / 6, math.pi / 6):
        assert lode_factor(LODE_WILLAM_WARNKE, th, sp) == pytest.approx(
            lode_factor(LODE_MOHR_COULOMB, th, sp), rel=1e-12)
    # convex and smooth in between: lies between the meridian values
    ks = [lode_factor(LODE_WILLAM_WARNKE, t, sp) for t in np.linspace(-0.52, 0.52, 41)]
    assert min(ks) >= lode_factor(LODE_MOHR_COULOMB, math.pi / 6, sp) - 1e-12


def _args(model, lode, ahyp=0.0, psi=0.0, cutoff=0.0, match="plane_strain"):
    a, k = drucker_prager_constants(friction_angle=PHI, cohesion=C, match=match)
    a_psi, _ = drucker_prager_constants(friction_angle=psi, cohesion=0.0, match=match)
    return (model, lode, K, G, math.sin(PHI), math.cos(PHI), math.sin(psi), C, ahyp, a, k,
            a_psi, cutoff)


@pytest.mark.parametrize("model,lode,ahyp", [(MODEL_DRUCKER_PRAGER, 0, 0.0),
                                             (MODEL_MAT147, LODE_MOHR_COULOMB, 0.0),
                                             (MODEL_MAT147, LODE_WILLAM_WARNKE, 2000.0)])
@pytest.mark.parametrize("psi_deg", [0.0, 10.0])
def test_return_map_lands_on_the_surface_and_dissipates(model, lode, ahyp, psi_deg):
    rng = np.random.default_rng(7)
    args = _args(model, lode, ahyp=ahyp, psi=math.radians(psi_deg), cutoff=1e9)
    for _ in range(300):
        p0 = -rng.uniform(1e3, 1e5)
        dev = rng.normal(size=(3, 3)) * rng.uniform(1e3, 2e5)
        dev = 0.5 * (dev + dev.T)
        dev -= np.trace(dev) / 3 * np.eye(3)
        s = _voigt(p0 * np.eye(3) + dev)
        out = return_map(*s, *args)
        p, q, th = stress_invariants(*out[:6])
        f = yield_function(model, lode, p, q, th, args[4], args[5], C, ahyp, args[9],
                           args[10])
        p_tr, q_tr, th_tr = stress_invariants(*s)
        f_tr = yield_function(model, lode, p_tr, q_tr, th_tr, args[4], args[5], C, ahyp,
                              args[9], args[10])
        if f_tr <= 0:
            assert np.allclose(out[:6], s) and out[6] == 0.0  # elastic: untouched
        else:
            # on the surface to solver precision (Pa), or at the apex
            assert f <= 1e-6 * (abs(p_tr) + q_tr) or q == 0.0, f"F = {f} after return"
            assert abs(f) < 1e-6 * (abs(p_tr) + q_tr) or q == 0.0
            assert out[6] >= -1e-12 * (p_tr ** 2 / K + q_tr ** 2 / G), "negative dissipation"


def test_dp_closed_form_return_and_apex():
    args = _args(MODEL_DRUCKER_PRAGER, 0)
    a, k = args[9], args[10]
    # pure shear trial at moderate pressure: q reduced, p kept (psi = 0)
    p0, tau = -2.0e4, 5.0e4
    out = return_map(p0, p0, p0, tau, 0.0, 0.0, *args)
    p, q, _ = stress_invariants(*out[:6])
    assert p == pytest.approx(p0, rel=1e-12)
    assert q == pytest.approx(k - 3 * a * p0, rel=1e-12)
    # tension beyond the apex: returns to the apex p = k / (3 alpha) capped by the cut-off 0
    out = return_map(1e4, 1e4, 1e4, 1e3, 0, 0, *args)
    assert max(abs(v) for v in out[:6]) < 1e-9


@pytest.mark.parametrize("model,lode,ahyp", [(MODEL_DRUCKER_PRAGER, 0, 0.0),
                                             (MODEL_MAT147, LODE_MOHR_COULOMB, 2000.0),
                                             (MODEL_MAT147, LODE_WILLAM_WARNKE, 2000.0)])
@pytest.mark.parametrize("psi_deg", [0.0, 10.0])
def test_tension_beyond_the_apex_returns_to_the_apex(model, lode, ahyp, psi_deg):
    # a cut-off above the apex (not 0): the apex itself must come back, not a capped p
    # that would hide a wrong apex value
    args = _args(model, lode, ahyp=ahyp, psi=math.radians(psi_deg), cutoff=2.0e4)
    apex = C / math.tan(PHI) - ahyp  # F(p, 0) = 0 (DP plane-strain fit: k / (3 alpha))
    out = return_map(1e4, 1e4, 1e4, 1e3, 0.0, 0.0, *args)
    p, q, th = stress_invariants(*out[:6])
    assert q == 0.0 and out[3:6] == (0.0, 0.0, 0.0)
    assert out[:3] == pytest.approx((apex, apex, apex), rel=1e-12)
    assert p == pytest.approx(apex, rel=1e-12)
    f = yield_function(model, lode, p, 0.0, th, args[4], args[5], C, ahyp, args[9], args[10])
    assert abs(f) < 1e-9 * C
    assert out[6] > 0  # the return dissipates


def test_tension_cutoff_caps_mean_stress():
    args = _args(MODEL_MAT147, LODE_WILLAM_WARNKE, ahyp=1000.0, cutoff=500.0)
    out = return_map(3000.0, 2500.0, 2000.0, 100.0, 0.0, 0.0, *args)
    p, _, _ = stress_invariants(*out[:6])
    assert p <= 500.0 + 1e-9
