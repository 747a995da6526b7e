"""Kinematics against exact geometry; static equilibrium; steady curving against hand calculations."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vbi_jax  # noqa: F401
from vbi_jax.track import Track, balance_speed
from vbi_jax.vehicle import (
    bogie_lateral_forces,
    steady_state,
    suspension_deflections,
    vehicle_mass_matrix,
    vehicle_parameters,
)
from vbi_jax.vehicle._dynamics import _body_arrays, body_heights
from vbi_jax.vehicle._kinematics import body_kinematics, frame_curvatures, global_to_frame

G = 9.81
P = vehicle_parameters("crh380a")
CURVE = Track.curve(750.0, 0.105)
steady = jax.jit(steady_state)


def _masses_heights():
    m = np.concatenate([np.asarray(_body_arrays(P)[0]), [float(P.wheelset_mass)] * 4])
    return m, np.asarray(body_heights(P))


# ------------------------------------------------------------------ kinematics vs exact global geometry


def _exact_position(track, s, y, hz):
    """Global position of a point at lateral y, height hz in the canted frame at arc length s."""
    c = float(track.curvature)
    E = global_to_frame(track, s, 0.0)  # rows t, n', u'
    R = jnp.stack([jnp.sin(c * s) / c, (1.0 - jnp.cos(c * s)) / c, 0.0])
    return R + y * E[1] + hz * E[2]


def test_translational_kinematics_is_exact_on_the_canted_curve():
    tr = Track.curve(300.0, 0.1)
    V, h = 40.0, 1.7
    # an arbitrary smooth motion of the DOFs
    qf = lambda t: jnp.array([0.3 * t**2, 0.02 * jnp.sin(3 * t), 0.01 * jnp.cos(2 * t), 0.0, 0.0, 0.0])
    t = 0.37
    r = lambda t: _exact_position(tr, V * t + qf(t)[0], qf(t)[1], h + qf(t)[2])
    a_glob = jax.jacfwd(jax.jacfwd(r))(t)
    q, qd, qdd = qf(t), jax.jacfwd(qf)(t), jax.jacfwd(jax.jacfwd(qf))(t)
    _, cy, cz = frame_curvatures(tr)
    L, gR, *_ = body_kinematics(q, qd, V, h, cy, cz)
    a_frame = global_to_frame(tr, V * t + q[0], 0.0) @ a_glob
    np.testing.assert_allclose(np.asarray(L @ qdd + gR), np.asarray(a_frame), rtol=0, atol=1e-10)
    # and it is not trivially satisfied: the curve terms are large here
    assert float(jnp.linalg.norm(gR)) > 4.0


def test_angular_velocity_first_order_in_the_relative_angles():
    tr = Track.curve(300.0, 0.1)
    V = 40.0
    _, cy, cz = frame_curvatures(tr)

    def error(amp):
        qf = lambda t: jnp.array([0.0, 0.0, 0.0, amp * jnp.sin(5 * t), amp * jnp.cos(4 * t), amp * jnp.sin(3 * t + 1)])

        def Q(t):
            ph, th, ps = qf(t)[3:]
            E = global_to_frame(tr, V * t, 0.0).T  # columns t, n', u'
            cx, sx, cyy, sy, cz_, sz = jnp.cos(ph), jnp.sin(ph), jnp.cos(th), jnp.sin(th), jnp.cos(ps), jnp.sin(ps)
            Rx = jnp.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
            Ry = jnp.array([[cyy, 0, sy], [0, 1, 0], [-sy, 0, cyy]])
            Rz = jnp.array([[cz_, -sz, 0], [sz, cz_, 0], [0, 0, 1]])
            return E @ Rz @ Ry @ Rx

        t = 0.21
        W = Q(t).T @ jax.jacfwd(Q)(t)  # skew(omega) in body axes
        exact = jnp.array([W[2, 1], W[0, 2], W[1, 0]])
        *_, omega, _ = body_kinematics(qf(t), jax.jacfwd(qf)(t), V, 1.0, cy, cz)
        return float(jnp.max(jnp.abs(omega - exact))), float(exact[2])

    e1, wz = error(1e-3)
    e2, _ = error(1e-4)
    assert wz == pytest.approx(V / 300.0 * np.cos(0.1), rel=0.01)
    assert e1 < 10 * (1e-3) ** 2  # second order in the angles (rates ~ 5 x angle)
    assert e1 / e2 == pytest.approx(100.0, rel=0.1)  # and it scales as amp^2: the first order is exact


def test_mass_matrix_symmetric_positive_and_straight_limit():
    q = jnp.linspace(-1e-3, 1e-3, 38)
    M = np.asarray(vehicle_mass_matrix(P, CURVE, q))
    assert np.allclose(M, M.T, atol=1e-9)
    assert np.linalg.eigvalsh(M).min() > 0
    M0 = np.asarray(vehicle_mass_matrix(P, Track.straight(), jnp.zeros(38)))
    # straight track: diagonal masses and inertias; wheelset x carries m + I_yy / r_w^2 (the rolling spin)
    assert M0[0, 0] == pytest.approx(43862.5) and M0[5, 5] == pytest.approx(1.561e6)
    assert M0[18, 18] == pytest.approx(1850.0 + 123.0 / 0.43**2)
    assert np.count_nonzero(M0 - np.diag(np.diag(M0))) == 0


# ------------------------------------------------------------------ static equilibrium


def test_static_equilibrium_wheel_loads():
    q, cf = steady(P, Track.straight(), 30.0)
    Pn = np.asarray(cf.normal)
    W = float(P.total_mass) * G
    assert Pn.sum() == pytest.approx(W, rel=1e-9)
    np.testing.assert_allclose(Pn[0::2], Pn[1::2], rtol=1e-9)  # left = right
    np.testing.assert_allclose(Pn, W / 8, rtol=1e-6)  # symmetric vehicle
    assert np.abs(np.asarray(cf.gap)).max() < 1e-12
    # car-body sag = its weight on the secondary plus the bogie's on the primary springs (hand calc)
    sag_car = 43862.5 * G / (4 * 0.19e6) + (43862.5 + 2 * 2400) * G / (8 * 1.176e6)
    assert float(-q[2]) == pytest.approx(sag_car, rel=1e-6)


def test_quasistatic_lateral_load_moment_balance():
    """A constant lateral ground acceleration on straight track: the wheel-load transfer equals the rigid
    moment sum m_i a h_i / (8 b) per wheel (linear suspension: no P-delta term), the lateral forces m a."""
    a = 0.4
    q, cf = steady(P, Track.straight(), 30.0, ground_acc=jnp.array([0.0, a, 0.0]))
    m, h = _masses_heights()
    Pn, Q = np.asarray(cf.normal), np.asarray(cf.lateral)
    assert Q.sum() == pytest.approx(m.sum() * a, rel=1e-6)
    assert np.abs(np.asarray(cf.gap)).max() < 1e-10
    half_transfer = 0.5 * (Pn[1::2].mean() - Pn[0::2].mean())  # inertial force to the right: right loaded
    assert half_transfer == pytest.approx((m * h).sum() * a / (8 * 0.75), rel=1e-4)


# ------------------------------------------------------------------ steady curving


def test_balance_speed_net_lateral_forces_vanish():
    vb = float(balance_speed(CURVE))
    assert vb * 3.6 == pytest.approx(100.245, abs=0.01)
    q, cf = steady(P, CURVE, vb)
    Fb = np.asarray(bogie_lateral_forces(cf))
    bogie_weight = 0.5 * float(P.total_mass) * G
    # per bogie a small residue from the creep yaw moments, vs 12.5 kN at 120 km/h; the vehicle's sum ~0
    assert np.abs(Fb).max() < 2e-3 * bogie_weight
    assert abs(Fb.sum()) < 1e-4 * bogie_weight
    sec = np.asarray(suspension_deflections(P, CURVE, q))[8:12, 1]
    assert np.abs(sec).max() < 1.5e-3  # m; 30 mm at 120 km/h
    # single wheelsets are not free of lateral force: leading and trailing ones opposite (primary yaw)
    Qws = np.asarray(cf.lateral).reshape(4, 2).sum(axis=1)
    assert Qws[0] * Qws[1] < 0 and abs(Qws[0]) > 0.01 * float(P.nominal_wheel_load)


@pytest.mark.parametrize("kmh", [120.0, 70.0])
def test_cant_deficiency_hand_calculation(kmh):
    v = kmh / 3.6
    q, cf = steady(P, CURVE, v)
    c, phi = 1 / 750.0, 0.105
    a = v * v * c * np.cos(phi) - G * np.sin(phi)  # unbalanced lateral acceleration, + outward
    m, h = _masses_heights()
    Fb = np.asarray(bogie_lateral_forces(cf))
    # lateral: the rails push each bogie's wheels inward by half the vehicle's m a (+ left = inward)
    np.testing.assert_allclose(Fb, 0.5 * m.sum() * a, rtol=0.02)
    assert Fb.sum() == pytest.approx(m.sum() * a, rel=2e-3)
    # normal: total = weight component + centripetal component normal to the canted plane
    Pn = np.asarray(cf.normal)
    assert Pn.sum() == pytest.approx(m.sum() * (G * np.cos(phi) + v * v * c * np.sin(phi)), rel=1e-3)
    # load transfer to the outer (right) wheels: rigid moment of m a plus the wheelsets' gyroscopic moment
    gyro = 4 * 123.0 * (v / 0.43) * (v * c * np.cos(phi))
    expected = ((m * h).sum() * a + gyro) / (8 * 0.75)
    half_transfer = 0.5 * (Pn[1::2].mean() - Pn[0::2].mean())
    assert half_transfer == pytest.approx(expected, rel=0.03)
    assert np.sign(half_transfer) == np.sign(a)


def test_large_radius_agrees_with_straight_track():
    v = 50.0
    q0, cf0 = steady(P, Track.straight(), v)
    q1, cf1 = steady(P, Track.curve(1e8, 0.0), v)
    np.testing.assert_allclose(np.asarray(cf1.normal), np.asarray(cf0.normal), rtol=2e-5)
    assert np.abs(np.asarray(q1 - q0)).max() < 1e-5
    assert np.abs(np.asarray(cf1.lateral - cf0.lateral)).max() < 5.0  # N; it vanishes as 1/R
