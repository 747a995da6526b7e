"""Trajectory-frame kinematics of the vehicle's rigid bodies on a circular, canted track (paper Eqs. 6-10).

**Frames.** Each body i has a trajectory frame at arc length s_i = s_vehicle(t) + d_i + x_i, with s_vehicle
= s0 + V t the nominal position of the car-body centre, d_i the body's nominal offset (+ ahead) and x_i its
longitudinal DOF. The frame is the **canted track-plane frame** (t, n', u'): t the forward tangent, n' the
lateral axis in the plane of the rails (+ to the left of t), u' the normal to that plane (up). On the
circular curve the cant is a constant roll alpha of the frame about t: alpha = -cant on a left-hand curve
(curvature > 0; the outer right rail raised, u' leans towards the centre), +cant on a right-hand one.
A straight track (curvature 0) uses alpha = -cant as the limit of a left-hand curve.

With c the plan curvature, the frame turns with s as dt/ds = c_y n' + c_z u', dn'/ds = -c_y t,
du'/ds = -c_z t, where c_y = c cos(alpha) and c_z = -c sin(alpha) (the curvature components in and out of
the rail plane).

**Translation (exact).** A body's centre of mass sits at r = R(s) + y n' + (h + z) u' (h its nominal height
above the rail plane). With k = 1 - c_y y - c_z (h + z) and s' = V + x':

v = k s' t + y' n' + z' u',
a = L u'' + gamma_R, L = diag(k, 1, 1) on (x, y, z),
gamma_R = (-2 s' (c_y y' + c_z z'), c_y k s'^2, c_z k s'^2).

**Rotation (first order in the relative angles).** Car body and bogies (roll phi, pitch theta, yaw psi
relative to the frame, all small); the frame turns at s' (0, -c_z, c_y):

omega = (phi' - s'(c_y theta + c_z psi), theta' + s'(phi c_y - c_z), psi' + s'(c_y + phi c_z)),
alpha = H u'' + gamma_alpha, gamma_alpha = (-s'(c_y theta' + c_z psi'), s' c_y phi', s' c_z phi').

Wheelsets (roll phi, yaw psi; pitch = the rolling rotation s / r_w, no DOF): axisymmetric, so they are
written in the non-spinning intermediate frame with angular velocity
Omega = (phi' - s' c_z psi, s'(phi c_y - c_z), psi' + s'(c_y + phi c_z)); the wheelset's own is
omega = Omega + (0, s'/r_w, 0), and Eq. (10)'s omega x I omega becomes Omega x I omega (Resal), which keeps
the gyroscopic roll/yaw coupling I_yy (s'/r_w) (psi', phi').

With c -> 0 every term reduces to the straight-track model (L = I, gamma_R = gamma_alpha = 0).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._constants import GRAVITY


def frame_curvatures(track) -> tuple[Float[Array, ""], Float[Array, ""], Float[Array, ""]]:
    """(alpha, c_y, c_z): the frame's cant roll (rad) and the in-plane / out-of-plane curvatures (1/m)."""
    c = jnp.asarray(track.curvature, dtype=float)
    cant = jnp.asarray(track.cant, dtype=float)
    alpha = jnp.where(c < 0.0, cant, -cant)
    return alpha, c * jnp.cos(alpha), -c * jnp.sin(alpha)


def _rot_x(a):
    ca, sa = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.array([[o, z, z], [z, ca, -sa], [z, sa, ca]])


def _rot_z(a):
    ca, sa = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.array([[ca, -sa, z], [sa, ca, z], [z, z, o]])


def relative_frame(track, ds: Float[ArrayLike, ""]) -> tuple[Float[Array, "3 3"], Float[Array, "3"]]:
    """Exact pose of the trajectory frame at s + ds in the frame at s (both canted), on the circular curve.

    Returns (R, p): a vector with components v in the frame at s + ds has components R v in the frame at s,
    and that frame's origin is at p (m). Smooth through curvature 0 (sinc forms)."""
    c = jnp.asarray(track.curvature, dtype=float)
    alpha, _, _ = frame_curvatures(track)
    th = c * ds
    # sin(c ds)/c and (1 - cos(c ds))/c without the 1/c singularity
    px = ds * jnp.sinc(th / jnp.pi)
    py = 0.5 * c * ds * ds * jnp.sinc(th / (2.0 * jnp.pi)) ** 2
    Rx = _rot_x(alpha)
    R = Rx.T @ _rot_z(th) @ Rx
    p = Rx.T @ jnp.stack([px, py, jnp.zeros_like(px)])
    return R, p


def global_to_frame(track, s: Float[ArrayLike, ""], heading_reference_s) -> Float[Array, "3 3"]:
    """Rows t, n', u' of the trajectory frame at arc length `s` (m) in global (X, Y, Z): multiplies a global
    vector into frame components. The tangent's heading from global X is c (s - `heading_reference_s`), so
    at s = heading_reference_s the track runs along +X (for the reference bridge 103.5 m, its midpoint)."""
    c = jnp.asarray(track.curvature, dtype=float)
    alpha, _, _ = frame_curvatures(track)
    th = c * (s - heading_reference_s)
    ct, st = jnp.cos(th), jnp.sin(th)
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    t = jnp.stack([ct, st, 0.0 * ct])
    n = jnp.stack([-st, ct, 0.0 * ct])
    u = jnp.stack([0.0 * ct, 0.0 * ct, 1.0 + 0.0 * ct])
    return jnp.stack([t, ca * n + sa * u, -sa * n + ca * u])


def gravity_in_frame(track, g: float = GRAVITY) -> Float[Array, "3"]:
    """Gravitational acceleration (m/s^2) in the canted frame: (0, -g sin(alpha), -g cos(alpha)); on a
    left-hand curve its in-plane part g sin(cant) points to the centre (+n')."""
    alpha, _, _ = frame_curvatures(track)
    return jnp.stack([0.0 * alpha, -g * jnp.sin(alpha), -g * jnp.cos(alpha)])


def body_kinematics(q: Float[Array, "6"], qd: Float[Array, "6"], speed, height, cy, cz):
    """Car body or bogie, u = (x, y, z, phi, theta, psi). Returns L (3, 6), gamma_R (3,), H (3, 6),
    gamma_alpha (3,), omega (3,), and the frame angular velocity for the gyroscopic term (= omega)."""
    x, y, z, ph, th, ps = q
    xd, yd, zd, phd, thd, psd = qd
    sd = speed + xd
    k = 1.0 - cy * y - cz * (height + z)
    zero = 0.0 * k
    one = 1.0 + zero
    L = jnp.array(
        [[k, zero, zero, zero, zero, zero], [zero, one, zero, zero, zero, zero], [zero, zero, one, zero, zero, zero]]
    )
    gR = jnp.stack([-2.0 * sd * (cy * yd + cz * zd), cy * k * sd * sd, cz * k * sd * sd])
    hx = jnp.stack([-(cy * th + cz * ps), ph * cy - cz, cy + ph * cz])
    H = jnp.concatenate([hx[:, None], jnp.zeros((3, 2)), jnp.eye(3)], axis=1)
    omega = jnp.stack([phd, thd, psd]) + sd * hx
    gA = jnp.stack([-sd * (cy * thd + cz * psd), sd * cy * phd, sd * cz * phd])
    return L, gR, H, gA, omega, omega


def wheelset_kinematics(q: Float[Array, "5"], qd: Float[Array, "5"], speed, radius, cy, cz):
    """Wheelset, u = (x, y, z, phi, psi), centre at height `radius` (the wheel radius r_w, m). Returns L
    (3, 5), gamma_R, H (3, 5), gamma_alpha, omega (with the spin s'/r_w) and the non-spinning frame's Omega."""
    x, y, z, ph, ps = q
    xd, yd, zd, phd, psd = qd
    sd = speed + xd
    k = 1.0 - cy * y - cz * (radius + z)
    zero = 0.0 * k
    one = 1.0 + zero
    L = jnp.array([[k, zero, zero, zero, zero], [zero, one, zero, zero, zero], [zero, zero, one, zero, zero]])
    gR = jnp.stack([-2.0 * sd * (cy * yd + cz * zd), cy * k * sd * sd, cz * k * sd * sd])
    hx_frame = jnp.stack([-cz * ps, ph * cy - cz, cy + ph * cz])
    hx = hx_frame + jnp.stack([zero, 1.0 / radius, zero])
    H = jnp.stack(
        [
            jnp.stack([hx[0], zero, zero, one, zero]),
            jnp.stack([hx[1], zero, zero, zero, zero]),
            jnp.stack([hx[2], zero, zero, zero, one]),
        ]
    )
    Omega = jnp.stack([phd, zero, psd]) + sd * hx_frame
    omega = Omega + jnp.stack([zero, sd / radius, zero])
    gA = jnp.stack([-sd * cz * psd, sd * cy * phd, sd * cz * phd])
    return L, gR, H, gA, omega, Omega


def body_rotation(angles: Float[Array, "3"]) -> Float[Array, "3 3"]:
    """Exact rotation of a body relative to its trajectory frame for (roll phi, pitch theta, yaw psi) (rad):
    R = R_z(psi) R_y(theta) R_x(phi); body-axis components v map to frame components R v. To first order
    R v = v + (phi, theta, psi) x v, the small-angle kinematics of the mass matrix."""
    ph, th, ps = angles[0], angles[1], angles[2]
    ct, st = jnp.cos(th), jnp.sin(th)
    Ry = jnp.array([[ct, 0.0 * ct, st], [0.0 * ct, 1.0 + 0.0 * ct, 0.0 * ct], [-st, 0.0 * ct, ct]])
    return _rot_z(ps) @ Ry @ _rot_x(ph)


def point_in_frame(q6: Float[Array, "6"], rho: Float[Array, "3"], height) -> Float[Array, "3"]:
    """Position (m), in the body's own trajectory frame, of the body point with nominal offset `rho` from
    the centre of mass, for the pose q6 = (x, y, z, phi, theta, psi), with the exact rotation
    (`body_rotation`): the second-order terms carry the suspension's preload geometric stiffness."""
    return jnp.stack([0.0 * q6[0], q6[1], height + q6[2]]) + body_rotation(q6[3:6]) @ rho
