"""Quaternion algebra and the rigid-body rotation integrator against closed forms."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from soilbin.dem.clumps import (
    quat_from_axis_angle,
    quat_multiply,
    quat_normalise,
    quat_rotate,
    quat_rotate_inverse,
    rigid_angular_momentum,
    rigid_angular_velocity,
    rigid_free_rotation,
    rigid_rotation_step,
)


def as_scipy(q):
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def test_quaternion_algebra_matches_scipy():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = quat_normalise(*rng.normal(size=4))
        b = quat_normalise(*rng.normal(size=4))
        v = rng.normal(size=3)
        ab = quat_multiply(*a, *b)
        # round-off only: 1e-13
        np.testing.assert_allclose(as_scipy(ab).apply(v), (as_scipy(a) * as_scipy(b)).apply(v),
                                   atol=1e-13)
        np.testing.assert_allclose(quat_rotate(*a, *v), as_scipy(a).apply(v), atol=1e-13)
        np.testing.assert_allclose(quat_rotate_inverse(*a, *quat_rotate(*a, *v)), v,
                                   atol=1e-13)
    q = quat_from_axis_angle(0.0, 0.0, 1.0, math.pi / 2)
    np.testing.assert_allclose(quat_rotate(*q, 1.0, 0.0, 0.0), [0.0, 1.0, 0.0], atol=1e-15)
    assert quat_normalise(0.0, 0.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)


def integrate(q, L, inertia, dt, steps, record=None):
    out = []
    for s in range(steps):
        *q, lx, ly, lz = rigid_free_rotation(*q, *L, *inertia, dt)
        L = (lx, ly, lz)
        if record is not None and s % record == 0:
            out.append((tuple(q), L))
    return tuple(q), L, out


def kinetic_energy(q, L, inertia):
    b = quat_rotate_inverse(*q, *L)
    return 0.5 * sum(bi * bi / ii for bi, ii in zip(b, inertia, strict=True))


def test_symmetric_top_precession_frequency():
    # prolate symmetric top, I1 = I2 = 2, I3 = 1 [kg m^2], spinning mostly about e3
    inertia = (2.0, 2.0, 1.0)
    w_body = np.array([0.3, 0.0, 5.0])
    q = (1.0, 0.0, 0.0, 0.0)
    L = tuple(np.array(inertia) * w_body)
    Lnorm = float(np.linalg.norm(L))
    space_rate = Lnorm / inertia[0]                           # e3 precesses about L
    body_rate = (inertia[2] - inertia[0]) / inertia[0] * w_body[2]  # L about e3 in body
    dt = 2 * math.pi / space_rate / 2000.0
    steps = 6000
    _, _, rec = integrate(q, L, inertia, dt, steps, record=1)
    t = dt * (np.arange(len(rec)) + 1)
    Lhat = np.array(L) / Lnorm
    e1 = np.cross(Lhat, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(Lhat, e1)
    e3w = np.array([quat_rotate(*qq, 0.0, 0.0, 1.0) for qq, _ in rec])
    phase = np.unwrap(np.arctan2(e3w @ e2, e3w @ e1))
    measured_space = abs(np.polyfit(t, phase, 1)[0])
    Lb = np.array([quat_rotate_inverse(*qq, *LL) for qq, LL in rec])
    measured_body = np.polyfit(t, np.unwrap(np.arctan2(Lb[:, 1], Lb[:, 0])), 1)[0]
    # second-order scheme at 2000 steps per precession period: error ~ (2 pi/2000)^2 ~ 1e-5;
    # 1e-4 (relative) allows the phase fit
    assert measured_space == pytest.approx(space_rate, rel=1e-4)
    # Euler's equations with I1 = I2: (w1, w2) turns at (I3 - I1)/I1 w3 in the body frame
    assert measured_body == pytest.approx(body_rate, rel=1e-4)


def test_asymmetric_body_conserves_energy_and_momentum_and_follows_euler():
    inertia = (1.0, 2.0, 3.0)
    w_body = np.array([1.0, 0.2, 0.8])  # near the intermediate axis: tumbling motion
    q0 = quat_normalise(0.9, 0.1, -0.3, 0.2)
    L0 = quat_rotate(*q0, *(np.array(inertia) * w_body))
    E0 = kinetic_energy(q0, L0, inertia)
    dt = 1e-3
    q, L, rec = integrate(q0, L0, inertia, dt, 100_000, record=100)
    energies = np.array([kinetic_energy(qq, LL, inertia) for qq, LL in rec])
    # bounded O(dt^2) energy error of a symplectic scheme: measured ~5e-7; 1e-5 rejects
    # drift over 1e5 steps (a first-order scheme drifts by ~1e-2 here)
    assert np.max(np.abs(energies / E0 - 1)) < 1e-5
    # world angular momentum is preserved by construction: round-off over 1e5 steps
    np.testing.assert_allclose(L, L0, rtol=1e-10)

    # orientation against an accurate solution of the Euler + quaternion equations
    def rhs(_t, y):
        qq = y[:4] / np.linalg.norm(y[:4])
        wb = np.array(quat_rotate_inverse(*qq, *L0)) / inertia
        dq = 0.5 * np.array(quat_multiply(*qq, 0.0, *wb))
        return dq

    T = 2.0
    ref = solve_ivp(rhs, (0, T), np.array(q0), rtol=1e-12, atol=1e-12).y[:, -1]
    qT, _, _ = integrate(q0, L0, inertia, dt, int(round(T / dt)))
    angle = (as_scipy(qT) * as_scipy(ref / np.linalg.norm(ref)).inv()).magnitude()
    # second-order global error ~ (w dt)^2 * w T ~ 1e-6 rad; 1e-5 rad tolerance
    assert angle < 1e-5


def test_rotation_integrator_is_second_order():
    inertia = (1.0, 2.0, 3.0)
    q0 = (1.0, 0.0, 0.0, 0.0)
    L0 = (1.0, 0.4, 2.4)
    E0 = kinetic_energy(q0, L0, inertia)
    errors = []
    for dt in (0.02, 0.01):
        _, _, rec = integrate(q0, L0, inertia, dt, int(20 / dt), record=1)
        errors.append(max(abs(kinetic_energy(qq, LL, inertia) / E0 - 1) for qq, LL in rec))
    # halving dt divides a second-order energy error by ~4; accept 3..5
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_constant_torque_spins_up_like_closed_form():
    # sphere (isotropic inertia I) under a constant torque T about z, from rest:
    # L(t) = T t and angle(t) = T t^2 / (2 I)
    inertia = (0.5, 0.5, 0.5)
    torque = 2.0
    dt, steps = 1e-3, 1000
    q = (1.0, 0.0, 0.0, 0.0)
    L = (0.0, 0.0, 0.0)
    for _ in range(steps):
        *q, lx, ly, lz = rigid_rotation_step(*q, *L, 0.0, 0.0, torque, *inertia, dt)
        L = (lx, ly, lz)
    t = dt * steps
    angle = 2 * math.atan2(q[3], q[0])
    assert L[2] == pytest.approx(torque * t, rel=1e-12)
    # leap-frog with L at half steps: angle = T dt^2 sum(k) / I = T t (t + dt) / (2 I),
    # i.e. the closed form to O(dt / t) = 1e-3
    assert angle == pytest.approx(torque * t * t / (2 * inertia[0]), rel=1.5e-3)


def test_angular_velocity_momentum_round_trip():
    q = quat_normalise(0.3, -0.5, 0.2, 0.7)
    inertia = (1.0, 2.5, 4.0)
    w = (0.3, -1.2, 2.0)
    L = rigid_angular_momentum(*q, *w, *inertia)
    np.testing.assert_allclose(rigid_angular_velocity(*q, *L, *inertia), w, atol=1e-14)
    # L = R I R^T w checked against the matrix form
    R = as_scipy(q).as_matrix()
    np.testing.assert_allclose(L, R @ np.diag(inertia) @ R.T @ np.array(w), atol=1e-13)


@pytest.mark.parametrize("dt_close, dt_drift", [(0.0, 2e-5), (1e-5, 2e-5), (1e-5, 0.0)])
def test_clump_pass_matches_one_clump_at_a_time_to_the_bit(dt_close, dt_drift):
    """The CPU clump pass stages clumps in chunks and steps them as one vector loop with
    Taylor cosines, doing again with the library those that turn past SMALL_ANGLE. Its
    result must be the plain scalar sequence (kick, free rotation, angular velocity, rigid
    placement), bit for bit: over a partial last chunk, and with fast spinners."""
    from soilbin.dem.clumps import SMALL_ANGLE, rigid_kick
    from soilbin.dem.kernels_cpu import CLUMP_CHUNK, clump_kick_drift

    rng = np.random.default_rng(3)
    n = 2 * CLUMP_CHUNK + 3  # a partial last chunk
    mass = rng.uniform(1e-4, 2e-4, n)
    inertia = rng.uniform(1e-10, 3e-10, (n, 3))
    quaternion = np.array([quat_normalise(*q) for q in rng.normal(size=(n, 4))])
    momentum = rng.normal(scale=1e-8, size=(n, 3))
    momentum[::5] *= 2000.0  # turns of about 1 rad per step: the library path
    centre = rng.normal(scale=0.01, size=(n, 3))
    velocity = rng.normal(size=(n, 3))
    sphere_start = np.arange(0, 2 * n + 1, 2)
    sphere_index = rng.permutation(2 * n)
    body_offset = rng.normal(scale=1e-3, size=(2 * n, 3))
    position = rng.normal(scale=0.01, size=(2 * n, 3))
    force = rng.normal(scale=1e-3, size=(2 * n, 3))
    torque = rng.normal(scale=1e-6, size=(2 * n, 3))
    gravity = np.array([0.0, 0.0, -9.81])
    dt_kick = 1e-5

    args = [a.copy() for a in (centre, velocity, quaternion, momentum)]
    spheres = [position.copy(), np.zeros((2 * n, 3)), np.zeros((2 * n, 3))]
    clump_kick_drift(*args, mass, inertia, sphere_start, sphere_index, body_offset,
                     *spheres, force, torque, gravity, dt_close, dt_kick, dt_drift)

    fast = 0
    for c in range(n):
        f = list(mass[c] * gravity)
        t = [0.0, 0.0, 0.0]
        for k in range(2 * c, 2 * c + 2):  # the kernel's order of sums
            s = sphere_index[k]
            (rx, ry, rz), (fx, fy, fz) = position[s] - centre[c], force[s]
            f = [f[0] + fx, f[1] + fy, f[2] + fz]
            t = [t[0] + (torque[s, 0] + ry * fz - rz * fy),
                 t[1] + (torque[s, 1] + rz * fx - rx * fz),
                 t[2] + (torque[s, 2] + rx * fy - ry * fx)]
        v, L = tuple(velocity[c]), tuple(momentum[c])
        if dt_close != 0.0:
            *v, lx, ly, lz = rigid_kick(*v, *L, *f, *t, mass[c], dt_close)
            L = (lx, ly, lz)
        *v, lx, ly, lz = rigid_kick(*v, *L, *f, *t, mass[c], dt_kick)
        q, L = tuple(quaternion[c]), (lx, ly, lz)
        x = centre[c].copy()
        if dt_drift > 0.0:
            x = x + dt_drift * np.array(v)
            *q, lx, ly, lz = rigid_free_rotation(*q, *L, *inertia[c], dt_drift)
            L = (lx, ly, lz)
            b = quat_rotate_inverse(*quaternion[c], *momentum[c])
            fast += bool(np.max(np.abs(np.array(b) / inertia[c])) * dt_drift > 2 * SMALL_ANGLE)
        w = rigid_angular_velocity(*q, *L, *inertia[c])
        assert tuple(args[1][c]) == tuple(v)
        assert tuple(args[2][c]) == tuple(q)
        assert tuple(args[3][c]) == L
        assert tuple(args[0][c]) == tuple(x)
        for k in range(2 * c, 2 * c + 2):
            s = sphere_index[k]
            o = quat_rotate(*q, *body_offset[k])
            assert tuple(spheres[0][s]) == tuple(x + np.array(o))
            assert tuple(spheres[2][s]) == tuple(w)
    assert dt_drift == 0.0 or fast > 10  # the library path was taken
