"""The vehicle's seven bodies (car body, two bogies, four wheelsets) apart from the wheel-rail contact:
their nominal positions and poses, the mass matrix, kinetic energy and inertial, gravity and seismic forces
(paper Eqs. 8-10), and the primary and secondary suspension (springs, deflections, preloads, forces,
potential energy). DOF order and frames as in `vbi_jax.vehicle._dynamics`. SI units: m, kg, s, N, rad.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._constants import GRAVITY
from ._kinematics import (
    body_kinematics,
    body_rotation,
    frame_curvatures,
    global_to_frame,
    gravity_in_frame,
    point_in_frame,
    relative_frame,
    wheelset_kinematics,
)
from ._params import VehicleParameters

from ._dofs import (
    BODY_DOFS,
    bogie_dofs,
    car_body_dof,
    sprung_poses,
    wheelset_dof,
    wheelset_poses,
)

CAR_X = car_body_dof("x")
# index of each body's 6-pose in q; the wheelset's pitch slot (-1, its rolling angle) is not a DOF
_POSE_INDEX = np.array(
    [list(range(BODY_DOFS))]
    + [list(bogie_dofs(b)) for b in range(2)]
    + [[wheelset_dof(w, a) for a in ("x", "y", "z", "roll")] + [-1, wheelset_dof(w, "yaw")] for w in range(4)]
)


def body_offsets(params: VehicleParameters) -> Float[Array, "7"]:
    """Nominal longitudinal offsets d_i (m, + ahead of the car-body centre) of car, bogies 1-2, wheelsets 1-4."""
    hs, hw = params.half_bogie_spacing, params.half_wheelbase
    return jnp.stack([0.0 * hs, hs, -hs, hs + hw, hs - hw, -hs + hw, -hs - hw])


def body_heights(params: VehicleParameters) -> Float[Array, "7"]:
    """Nominal heights (m) of the centres of mass above the rail plane."""
    hb, r = params.bogie_height, params.wheel_radius
    return jnp.stack([params.car_height, hb, hb, r, r, r, r])


def poses(q: Float[Array, "38"]) -> Float[Array, "7 6"]:
    """Each body's (x, y, z, phi, theta, psi); wheelset theta (the rolling angle) reads 0 here."""
    qp = jnp.concatenate([q, jnp.zeros(1, q.dtype)])
    return qp[_POSE_INDEX]


# ---------------------------------------------------------------------------------------- inertia


def sprung_body_inertia(params: VehicleParameters):
    """(masses (3,) kg, inertias (3, 3) kg m^2) of the car body and the two bogies."""
    m = jnp.stack([params.car_mass, params.bogie_mass, params.bogie_mass])
    inertia = jnp.stack([params.car_inertia, params.bogie_inertia, params.bogie_inertia])
    return m, inertia


def vehicle_mass_matrix(params: VehicleParameters, track, q: Float[Array, "38"]) -> Float[Array, "38 38"]:
    """M(q) = blockdiag_i (L_i^T m_i L_i + H_i^T I_i H_i) (paper Eq. 8), kg / kg m / kg m^2. Depends on q
    through k_i = 1 - c_y y_i - c_z (h_i + z_i) and the angles in H; velocity-independent."""
    _, cy, cz = frame_curvatures(track)
    heights = body_heights(params)
    m, inertia = sprung_body_inertia(params)
    zero6 = jnp.zeros(6)

    def blk_body(qi, mi, Ii, hi):
        L, _, H, _, _, _ = body_kinematics(qi, zero6, 0.0, hi, cy, cz)
        return mi * L.T @ L + H.T @ (Ii[:, None] * H)

    def blk_ws(qi):
        L, _, H, _, _, _ = wheelset_kinematics(qi, jnp.zeros(5), 0.0, params.wheel_radius, cy, cz)
        Ii = params.wheelset_inertia
        return params.wheelset_mass * L.T @ L + H.T @ (Ii[:, None] * H)

    qb = sprung_poses(q)
    qw = wheelset_poses(q)
    Mb = jax.vmap(blk_body)(qb, m, inertia, heights[:3])
    Mw = jax.vmap(blk_ws)(qw)
    return jax.scipy.linalg.block_diag(Mb[0], Mb[1], Mb[2], Mw[0], Mw[1], Mw[2], Mw[3])


def body_frame_ground_acceleration(
    params: VehicleParameters, track, arc_length, ground_acc, heading_reference_s, q=None
) -> Float[Array, "7 3"]:
    """The global ground acceleration `ground_acc` (3,) (m/s^2) in the trajectory frame of each of the 7
    bodies (car, bogies, wheelsets) of the vehicle whose car-body centre is at nominal arc length
    `arc_length` (m); with `q` the bodies' longitudinal deviations are included."""
    d = body_offsets(params)
    if q is not None:
        d = d + jnp.concatenate([sprung_poses(q)[:, 0], wheelset_poses(q)[:, 0]])
    return jax.vmap(lambda s: global_to_frame(track, s, heading_reference_s) @ ground_acc)(arc_length + d)


def _inertial_forces_frames(params, track, q, qd, speed, ag):
    """Quadratic-velocity (Eq. 10), gravity and seismic (Eq. 9) generalised forces, (38,), with the ground
    acceleration given in each body's frame, `ag` (7, 3) (`body_frame_ground_acceleration`)."""
    _, cy, cz = frame_curvatures(track)
    heights = body_heights(params)
    gvec = gravity_in_frame(track)
    m, inertia = sprung_body_inertia(params)
    qb, qdb = sprung_poses(q), sprung_poses(qd)
    qw, qdw = wheelset_poses(q), wheelset_poses(qd)

    def one(kin, mi, Ii, agi):
        L, gR, H, gA, om, Om = kin
        f_trans = mi * (gvec - agi - gR)
        return L.T @ f_trans - H.T @ (Ii * gA + jnp.cross(Om, Ii * om))

    Fb = jax.vmap(lambda qi, qdi, mi, Ii, hi, agi: one(body_kinematics(qi, qdi, speed, hi, cy, cz), mi, Ii, agi))(
        qb, qdb, m, inertia, heights[:3], ag[:3]
    )
    Fw = jax.vmap(
        lambda qi, qdi, agi: one(
            wheelset_kinematics(qi, qdi, speed, params.wheel_radius, cy, cz),
            params.wheelset_mass,
            params.wheelset_inertia,
            agi,
        )
    )(qw, qdw, ag[3:])
    return jnp.concatenate([Fb.reshape(-1), Fw.reshape(-1)])


def kinetic_energy(params: VehicleParameters, track, q, qd, speed) -> Float[Array, ""]:
    """T = sum_i 1/2 m_i |v_i|^2 + 1/2 omega_i^T I_i omega_i with the absolute velocities of the frames
    above (J). On a straight track 1/2 q'^T M q' is the part that, with the potential, is conserved."""
    _, cy, cz = frame_curvatures(track)
    heights = body_heights(params)
    m, inertia = sprung_body_inertia(params)
    qb, qdb = sprung_poses(q), sprung_poses(qd)
    qw, qdw = wheelset_poses(q), wheelset_poses(qd)

    def t_of(kin, udot, sd, mi, Ii):
        L, _, _, _, om, _ = kin
        v = L @ udot + jnp.stack([L[0, 0] * (sd - udot[0]), 0.0, 0.0])
        return 0.5 * mi * v @ v + 0.5 * om @ (Ii * om)

    Tb = jax.vmap(
        lambda qi, qdi, mi, Ii, hi: t_of(body_kinematics(qi, qdi, speed, hi, cy, cz), qdi, speed + qdi[0], mi, Ii)
    )(qb, qdb, m, inertia, heights[:3])
    Tw = jax.vmap(
        lambda qi, qdi: t_of(
            wheelset_kinematics(qi, qdi, speed, params.wheel_radius, cy, cz),
            qdi,
            speed + qdi[0],
            params.wheelset_mass,
            params.wheelset_inertia,
        )
    )(qw, qdw)
    return jnp.sum(Tb) + jnp.sum(Tw)


# ---------------------------------------------------------------------------------------- suspension


def suspension_springs(params: VehicleParameters):
    """Attachment list: body A, body B (static ints) and per spring rho_A, rho_B (m, body axes), K, C (3,)."""
    hs, hw = params.half_bogie_spacing, params.half_wheelbase
    bp, bs, by = params.primary_half_span, params.secondary_half_span, params.yaw_damper_half_span
    hb, hc = params.bogie_height, params.car_height
    A, B, rA, rB, K, C = [], [], [], [], [], []
    z3 = jnp.zeros(3)
    for w in range(4):  # primary: bogie (A) to axle box (B)
        a = hw if w % 2 == 0 else -hw
        for sg in (1.0, -1.0):
            A.append(1 + w // 2)
            B.append(3 + w)
            rA.append(jnp.stack([a, sg * bp, params.primary_height - hb]))
            rB.append(jnp.stack([0.0 * a, sg * bp, 0.0 * a]))
            K.append(params.primary_stiffness)
            C.append(params.primary_damping)
    for b in range(2):  # secondary: car (A) to bogie (B)
        a = hs if b == 0 else -hs
        for sg in (1.0, -1.0):
            A.append(0)
            B.append(1 + b)
            rA.append(jnp.stack([a, sg * bs, params.secondary_top_height - hc]))
            rB.append(jnp.stack([0.0 * a, sg * bs, params.secondary_bottom_height - hb]))
            K.append(params.secondary_stiffness)
            C.append(params.secondary_damping)
    for b in range(2):  # yaw dampers: longitudinal, at the bogie centre height
        a = hs if b == 0 else -hs
        for sg in (1.0, -1.0):
            A.append(0)
            B.append(1 + b)
            rA.append(jnp.stack([a, sg * by, hb - hc]))
            rB.append(jnp.stack([0.0 * a, sg * by, 0.0 * a]))
            K.append(z3)
            C.append(jnp.stack([params.yaw_damper_damping, 0.0, 0.0]))
    return np.array(A), np.array(B), jnp.stack(rA), jnp.stack(rB), jnp.stack(K), jnp.stack(C)


def suspension_deflections(params: VehicleParameters, track, q: Float[Array, "38"]) -> Float[Array, "16 3"]:
    """Deflection (m) of each suspension element, measured in the body axes of its LOWER body (the axle box's
    wheelset for the primary, the bogie for the secondary and the yaw dampers), from the exact relative pose
    of the two bodies on the curve: 8 primary (wheelset-major, left then right), 4 secondary, 4 yaw dampers.
    Zero for every element when all DOFs are zero on a straight track (the springs' free geometry); on a
    curve the bogie chords and wheelset yaw offsets load them.

    The attachment points follow the exact body rotations (`point_in_frame`) and the deflection is read in
    the lower body's axes, so a rigid motion of the whole vehicle loads no spring, and a preloaded spring
    acts through its deflected geometry: the weight it carries (the static sag) gives the geometric
    (P-delta) stiffness. A car body rolling by phi over springs h1 below its centre of mass loses
    m g h1 of roll stiffness, and a body shifted sideways over its springs moves its weight's line of action
    onto the body below (the wheel-load transfer of the centre of gravity's shift)."""
    A, B, rA, rB, _, _ = suspension_springs(params)
    d = body_offsets(params)
    h = body_heights(params)
    P = poses(q)
    straight = eqx.tree_at(lambda t: (t.curvature, t.cant), track, (0.0 * track.curvature, 0.0 * track.cant))

    def one(ia, ib, ra, rb, pa, pb, tr):
        R, p = relative_frame(tr, d[ib] + pb[0] - d[ia] - pa[0])
        RB = R @ body_rotation(pb[3:6])  # the lower body's axes in the upper body's trajectory frame
        return RB.T @ (p + R @ point_in_frame(pb, rb, h[ib]) - point_in_frame(pa, ra, h[ia]))

    PA, PB = P[A], P[B]
    dq = jax.vmap(lambda ia, ib, ra, rb, pa, pb: one(ia, ib, ra, rb, pa, pb, track))(A, B, rA, rB, PA, PB)
    Z = jnp.zeros_like(PA)
    d0 = jax.vmap(lambda ia, ib, ra, rb, pa, pb: one(ia, ib, ra, rb, pa, pb, straight))(A, B, rA, rB, Z, Z)
    # the free spring bends with the relative rotation of its ends: to first order it turns with their mean
    # rotation (the lateral spring acts at its mid-height); depends on the relative rotation only
    return dq - d0 - jnp.cross(0.5 * (PA[:, 3:6] - PB[:, 3:6]), d0)


def suspension_preloads(params: VehicleParameters) -> Float[Array, "16 3"]:
    """Static force (N) each suspension element carries at the nominal configuration, in its lower body's
    axes (+ z compresses it): the nominal heights are the loaded heights on level track, so each primary
    spring carries (car + 2 bogies) g / 8 and each secondary spring the car's g / 4; yaw dampers nothing."""
    g = GRAVITY
    prim = (params.car_mass + 2.0 * params.bogie_mass) * g / 8.0
    sec = params.car_mass * g / 4.0
    fz = jnp.concatenate([jnp.full(8, 1.0) * prim, jnp.full(4, 1.0) * sec, jnp.zeros(4)])
    return jnp.stack([0.0 * fz, 0.0 * fz, fz], axis=1)


def suspension_forces(params: VehicleParameters, track, q, qd) -> tuple[Float[Array, "38"], Float[Array, ""]]:
    """Generalised suspension forces -dV/dq - J^T C J q' (N, N m) and the elastic energy V (J) of the preloaded
    springs, V = sum (1/2 K d^2 + F_pre d) (`suspension_preloads`; the preload's work through the second-order
    geometry of `suspension_deflections` is the geometric stiffness)."""
    _, _, _, _, K, C = suspension_springs(params)
    pre = suspension_preloads(params)
    fn = lambda qq: suspension_deflections(params, track, qq)
    dfl, lin = jax.linearize(fn, q)
    rate = lin(qd)
    (f,) = jax.linear_transpose(lin, q)(K * dfl + pre + C * rate)
    return -f, jnp.sum(0.5 * K * dfl * dfl + pre * dfl)


def potential_energy(params: VehicleParameters, track, q) -> Float[Array, ""]:
    """Elastic suspension and speed-holding energy plus gravity (J) relative to the nominal configuration."""
    _, e = suspension_forces(params, track, q, jnp.zeros_like(q))
    g = gravity_in_frame(track)
    P = poses(q)
    m = jnp.concatenate([sprung_body_inertia(params)[0], jnp.full(4, 1.0) * params.wheelset_mass])
    om = 2.0 * jnp.pi * params.traction_frequency
    e_trac = 0.5 * params.total_mass * om * om * q[CAR_X] ** 2
    return e + e_trac - jnp.sum(m * (P[:, 1] * g[1] + P[:, 2] * g[2]))
