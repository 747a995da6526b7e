"""The 38-DOF vehicle: mass matrix, generalised forces, wheel-rail contact constraint and the constrained
accelerations with the normal forces as Lagrange multipliers (paper Eqs. 5-11, 16-35).

**DOF order** (38, named in `vbi_jax.vehicle.dofs`): car body, front bogie, rear bogie, each (x, y, z, phi,
theta, psi); then wheelsets 1-4 from the front, each (x, y, z, phi, psi). x is the longitudinal
deviation from the nominal position (s_i = s_vehicle + d_i + x_i), y lateral in the rail plane (+ left),
z normal to it (+ up) from the nominal height, angles about t, n', u' (right-handed; roll + lifts the left
side, yaw + turns to the left). All DOFs are relative to the ground-fixed track (paper Eq. 6): on the
embankment the ground motion acts as the inertial load -m L^T a_g (Eq. 9) and the rails do not move.

**Wheels** (8): k = 2 w + side, side 0 the left wheel (sigma = +1), 1 the right one (sigma = -1).

**Contact** (knife-edge rails, conical wheels of conicity lambda, nominal radius r0, half gauge b): the gap
of wheel k is g = z_w + sigma b phi_w - sigma lambda (y_w + r0 phi_w - y_R) - z_R (first order; the roll
slides the tread over the rail by r0 phi), with y_R, z_R the lateral and normal position of its rail
(structure motion + irregularity at the wheelset's arc length). The normal force P (the multiplier) acts
along W_N = dg/dq: up on z_w, the lateral part -sigma lambda P of the conical tread's normal (towards the
track centre on both wheels) and its moment sigma (b - lambda r0) P about the wheelset centre.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._constants import GRAVITY
from ..contact import creep_forces, flange_force, kalker_from_load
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
    N_DOF,
    N_WHEELS,
    SIDE_SIGN,
    WHEEL_ROWS,
    WHEELSET_OF_WHEEL,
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


class RailInput(eqx.Module):
    """The rail under each of the 8 wheels at the current time: the caller's input to the contact.

    **Structure motion** of the rail at the contact point, in the track frame of that wheelset (m, m/s,
    m/s^2, rad, rad/s), each (8,): `lateral` (+ left), `lateral_rate`, `lateral_acc`, `normal` (+ up),
    `normal_rate`, `normal_acc`, `roll`, `roll_rate`. On the embankment all zero (DOFs are relative to the
    ground); on a bridge the deck's Phi_B(s)^T q_B and its total time derivatives. `roll` is carried for
    the caller: knife-edge rails take the deck torsion only through `lateral` and `normal` at the contact.

    **Irregularity** at the wheelset's arc length, each (8, 3) = (r, r', r'') with the s-derivatives (m,
    -, 1/m): `irregularity_lateral` (+ left) and `irregularity_vertical` (+ up), as returned per rail by
    `vbi_jax.track.rail_irregularities`. Time derivatives follow with the wheelset's own s' (errata 2).
    """

    lateral: Float[Array, "8"]
    lateral_rate: Float[Array, "8"]
    lateral_acc: Float[Array, "8"]
    normal: Float[Array, "8"]
    normal_rate: Float[Array, "8"]
    normal_acc: Float[Array, "8"]
    roll: Float[Array, "8"]
    roll_rate: Float[Array, "8"]
    irregularity_lateral: Float[Array, "8 3"]
    irregularity_vertical: Float[Array, "8 3"]

    @classmethod
    def smooth(cls) -> "RailInput":
        """Rigid, perfect rails."""
        z = jnp.zeros(N_WHEELS)
        z3 = jnp.zeros((N_WHEELS, 3))
        return cls(z, z, z, z, z, z, z, z, z3, z3)


def _smoothstep(u):
    """C2 ramp 0 -> 1 on [0, 1] (quintic) and its first two derivatives."""
    u = jnp.clip(u, 0.0, 1.0)
    w = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    dw = 30.0 * u * u * (1.0 - u) ** 2
    ddw = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    return w, dw, ddw


def rail_on_embankment(track, wheel_s: Float[Array, "8"], ramp_start=None, ramp_length=0.0) -> RailInput:
    """Rails on the rigid embankment: no structure motion, the track's irregularity at the wheels' arc
    lengths `wheel_s` (m, one per wheel; both wheels of a wheelset share it).

    With `ramp_start` (8,) and `ramp_length` L > 0 (m) the irregularity under each wheel fades in smoothly
    (C2 quintic) over the first L metres after `ramp_start`, with consistent s-derivatives, so a simulation
    started in steady curving on the smooth track meets the irregularity without a jolt."""
    from ..track import rail_irregularities

    left, right = rail_irregularities(track.irregularity, wheel_s)  # each (8, 2, 3)
    side = jnp.asarray(SIDE_SIGN) > 0
    per = jnp.where(side[:, None, None], left, right)
    if ramp_start is not None:
        L = jnp.maximum(ramp_length, 1e-9)
        w, dw, ddw = _smoothstep((wheel_s - ramp_start) / L)
        dw, ddw = dw / L, ddw / (L * L)
        r, r1, r2 = per[..., 0], per[..., 1], per[..., 2]
        w_, dw_, ddw_ = w[:, None], dw[:, None], ddw[:, None]
        per = jnp.stack([w_ * r, dw_ * r + w_ * r1, ddw_ * r + 2.0 * dw_ * r1 + w_ * r2], axis=-1)
    r = RailInput.smooth()
    return eqx.tree_at(lambda x: (x.irregularity_lateral, x.irregularity_vertical), r, (per[:, 0, :], per[:, 1, :]))


class ContactForces(eqx.Module):
    """Forces between each wheel and its rail (on the wheel, N / N m), each (8,) unless noted.

    - `normal`: the tread's normal contact force (the multiplier lambda_N; <= 0 means the tread would lift).
    - `lateral`: Q (Y in EN 14363), the total lateral force in the rail plane (+ left): creep F_y + flange
      + the in-plane part -sigma lambda P of the normal force.
    - `creep`: (8, 3) saturated creep forces (F_x, F_y, M_z) in the contact frame (Kalker numbering).
    - `flange`: lateral flange force (+ left).
    - `flange_vertical`: the flange reaction's component normal to the rail plane (+ up on the wheel): the
      inclined flange face turns part of the flange force upward, |flange| / tan(flange angle).
    - `wheel_load`: P (Q in EN 14363), the total vertical wheel force, tread + flange: what the derailment
      and offload factors divide by.
    - `creepage`: (8, 3) (xi_x, xi_y, xi_spin) (-, -, 1/m).
    - `gap`: g_N, m (the constraint residual).
    """

    normal: Float[Array, "8"]
    lateral: Float[Array, "8"]
    creep: Float[Array, "8 3"]
    flange: Float[Array, "8"]
    flange_vertical: Float[Array, "8"]
    wheel_load: Float[Array, "8"]
    creepage: Float[Array, "8 3"]
    gap: Float[Array, "8"]

    @classmethod
    def assemble(cls, params: VehicleParameters, normal, tangential: "TangentialForces", gap) -> "ContactForces":
        """The wheel forces from the tread's normal forces `normal` (8,) (N) and `tangential_forces`' output."""
        sig = jnp.asarray(SIDE_SIGN)
        t = tangential
        lateral = t.creep[..., 1] + t.flange - sig * params.contact.conicity * normal
        return cls(
            normal=normal,
            lateral=lateral,
            creep=t.creep,
            flange=t.flange,
            flange_vertical=t.flange_vertical,
            wheel_load=normal + t.flange_vertical,
            creepage=t.creepage,
            gap=gap,
        )


class TangentialForces(eqx.Module):
    """Per wheel (8,) or (8, 3): `creepage` (xi_x, xi_y, xi_spin) (-, -, 1/m), saturated `creep` (F_x, F_y,
    M_z) (N, N, N m), lateral `flange` force (N, + left) and its upward component `flange_vertical` (N)."""

    creepage: Float[Array, "8 3"]
    creep: Float[Array, "8 3"]
    flange: Float[Array, "8"]
    flange_vertical: Float[Array, "8"]


class ContactKinematics(eqx.Module):
    """The normal-contact constraint of one vehicle: `W` (38, 8) = dg_N/dq, `gap` g_N (8,), m, `rate`
    dg_N/dt (8,), m/s, and `bias` (8,), m/s^2: g_N'' = W^T q'' + bias (the velocity- and rail-dependent part,
    paper Eq. 32's w-bar with errata 1-2, including the rail's given normal and lateral accelerations)."""

    W: Float[Array, "38 8"]
    gap: Float[Array, "8"]
    rate: Float[Array, "8"]
    bias: Float[Array, "8"]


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


# ---------------------------------------------------------------------------------------- contact


def _wheel_state(params, track, q, qd, rail: RailInput, speed):
    sig = jnp.asarray(SIDE_SIGN)
    wq = wheelset_poses(q)[WHEELSET_OF_WHEEL]
    wqd = wheelset_poses(qd)[WHEELSET_OF_WHEEL]
    yR = rail.lateral + rail.irregularity_lateral[:, 0]
    zR = rail.normal + rail.irregularity_vertical[:, 0]
    return sig, wq, wqd, yR, zR


def contact_constraint(params: VehicleParameters, track, q, qd, rail: RailInput, speed) -> ContactKinematics:
    """The normal-contact constraint g_N(q, t) = 0 of the 8 wheels (paper Eqs. 28-32, errata 1-2): W_N,
    the gap, its rate and the acceleration bias, for the rail state `rail` and forward speed `speed` (m/s).
    Each wheelset's own s' = speed + x' carries the irregularity's s-derivatives into the time derivatives;
    the x column of W_N is the irregularity slope (the wheel climbing the profile as it moves)."""
    cols, gap, rate_rail, bias = contact_parts(params, track, q, qd, rail, speed)
    W = jnp.zeros((N_DOF, N_WHEELS))
    rows = jnp.asarray(WHEEL_ROWS)  # (8, 5)
    W = W.at[rows, jnp.arange(N_WHEELS)[:, None]].set(cols)
    rate = W.T @ qd + rate_rail
    return ContactKinematics(W=W, gap=gap, rate=rate, bias=bias)


def contact_parts(params: VehicleParameters, track, q, qd, rail: RailInput, speed):
    """`contact_constraint` in its sparse form: (cols, gap, rate_rail, bias), with `cols` (8, 5) the entries
    of W_N at each wheel's wheelset DOFs (x, y, z, phi, psi; `WHEEL_ROWS`), and the gap's rate
    W_N^T q' + `rate_rail` (8,) (m/s). Only the x entry, the irregularity slope, varies with the rail; the
    others are constant (what the coupled field's precomputed vehicle algebra relies on)."""
    lam = params.contact.conicity
    b = track.half_gauge
    sig, wq, wqd, yR, zR = _wheel_state(params, track, q, qd, rail, speed)
    iy, iz = rail.irregularity_lateral, rail.irregularity_vertical
    r0 = params.wheel_radius
    cols = jnp.stack(
        [-(iz[:, 1] - sig * lam * iy[:, 1]), -sig * lam + 0.0 * sig, 1.0 + 0.0 * sig, sig * (b - lam * r0), 0.0 * sig],
        axis=1,
    )
    gap = wq[:, 2] + sig * b * wq[:, 3] - sig * lam * (wq[:, 1] + r0 * wq[:, 3] - yR) - zR
    sd = speed + wqd[:, 0]
    rate_rail = -(rail.normal_rate + iz[:, 1] * speed) + sig * lam * (rail.lateral_rate + iy[:, 1] * speed)
    bias = -(rail.normal_acc + iz[:, 2] * sd * sd) + sig * lam * (rail.lateral_acc + iy[:, 2] * sd * sd)
    return cols, gap, rate_rail, bias


def kalker_nominal(params: VehicleParameters):
    """Kalker coefficients of every wheel at the nominal static wheel load P0 = weight / 8, kept fixed (as in
    the paper)."""
    return kalker_from_load(params.nominal_wheel_load, params.contact)


def tangential_forces(params: VehicleParameters, track, q, qd, rail: RailInput, speed, normal_load, coeffs=None):
    """Creepages, saturated creep and flange forces and their generalised forces (38,) on the wheelsets:
    `tangential_wheel_forces` with the wheels' forces added into the 38-vector. Returns (F,
    `TangentialForces`)."""
    gen, tf = tangential_wheel_forces(params, track, q, qd, rail, speed, normal_load, coeffs)
    return jnp.zeros(N_DOF).at[jnp.asarray(WHEEL_ROWS)].add(gen), tf


def tangential_wheel_forces(params: VehicleParameters, track, q, qd, rail: RailInput, speed, normal_load, coeffs=None):
    """Creepages (Eqs. 21-25, divided by each wheelset's s'), saturated creep forces, flange forces and
    each wheel's generalised forces on its wheelset's DOFs (x, y, z, phi, psi; `WHEEL_ROWS`), (8, 5) (N,
    N m). `coeffs`: Kalker coefficients (default `kalker_nominal(params)`, computed here). Returns (gen,
    `TangentialForces`).

    The lateral creepage is the wheel's sliding velocity over the rail's material point divided by s':
    xi_y = (y' + r phi' - y_R,structure') / s' - psi, where y_R,structure' (`rail.lateral_rate`) is the
    rail's own velocity (zero on the embankment). A wheelset following a fixed rail inclined by theta
    (y' = theta s', psi = theta) rolls without lateral creepage."""
    cp = params.contact
    lam, r0, b = cp.conicity, params.wheel_radius, track.half_gauge
    _, cy, cz = frame_curvatures(track)
    sig, wq, wqd, yR, zR = _wheel_state(params, track, q, qd, rail, speed)
    x, y, z, ph, ps = wq.T
    xd, yd, zd, phd, psd = wqd.T
    sd = speed + xd
    yrel = y - yR
    r = r0 + sig * lam * (yrel + r0 * ph)  # rolling radius: the roll moves the tread over the rail by r0 phi
    k = 1.0 - cy * y - cz * (r0 + z)
    om_x = phd - sd * cz * ps
    om_y = sd * (1.0 / r0 + ph * cy - cz)
    om_z = psd + sd * (cy + ph * cz)
    v_x = k * sd - r * om_y - sig * b * om_z
    v_y = yd + r * om_x
    # sliding over the rail's MATERIAL point: its velocity is the structure's rate alone. The irregularity
    # (and the deck's deflected shape, which the coupled path feeds into the same channel) is a fixed
    # geometry; its slope enters only through the yaw psi, relative to which the wheel rolls.
    xi = jnp.stack([v_x / sd, (v_y - rail.lateral_rate) / sd - ps, (om_z - sig * lam * om_y) / sd], axis=1)
    coeffs = kalker_nominal(params) if coeffs is None else coeffs
    creep = creep_forces(xi, normal_load, coeffs, cp.mu, cp.normal_force_smoothing)
    ff = flange_force(yrel, cp.flange_clearance, cp.flange_stiffness, cp.flange_smoothing)
    # each wheel takes the flange force of its own flange: the left one when the wheelset moves left
    share = jax.nn.sigmoid(sig * yrel / (0.1 * cp.flange_clearance))
    fl = ff * share
    # the flange face is inclined (flange angle gamma): its reaction N has the lateral part fl = N sin(gamma)
    # and lifts the wheel by N cos(gamma) (what Nadal's condition weighs against the wheel load)
    fl_v = -sig * fl / jnp.tan(cp.flange_angle)
    Fx, Fy, Mz = creep.T
    lat = Fy + fl
    # on (x, y, z, phi, psi): forces at the contact point, r below the axle, sigma b beside it
    gen = jnp.stack([Fx, lat, fl_v, r * lat + sig * b * fl_v, -sig * b * Fx + Mz], axis=1)
    return gen, TangentialForces(creepage=xi, creep=creep, flange=fl, flange_vertical=fl_v)


def vehicle_forces(
    params: VehicleParameters,
    track,
    q: Float[Array, "38"],
    qd: Float[Array, "38"],
    rail: RailInput,
    speed,
    arc_length=0.0,
    ground_acc=None,
    *,
    heading_reference_s,
    normal_load=None,
) -> tuple[Float[Array, "38"], TangentialForces]:
    """All generalised forces on the vehicle except the normal-contact multipliers (N, N m), (38,):
    suspension (springs, dampers, yaw dampers), speed holding, gravity, the quadratic-velocity inertial
    forces (Eq. 10), the seismic forces -m L^T a_g (Eq. 9), creep and flange forces.

    `speed` V (m/s); `arc_length` the car-body centre's nominal arc length at this time (m; it fixes each
    body's heading for the ground acceleration); `ground_acc` (3,) global (X, Y, Z) m/s^2 or None;
    `normal_load` (8,) N for the creep saturation (default the nominal static wheel load).
    `heading_reference_s` (m): the arc length at which the track runs along global X (required: it fixes
    how a global ground acceleration projects on each body; a bridge's `CoupledSystem.heading_reference_s`).
    Returns (F, `TangentialForces`)."""
    z8 = jnp.zeros(N_WHEELS)
    nl = params.nominal_wheel_load + z8 if normal_load is None else normal_load
    F = body_forces(params, track, q, qd, speed, arc_length, ground_acc, heading_reference_s)
    Ft, tf = tangential_forces(params, track, q, qd, rail, speed, nl)
    return F + Ft, tf


def body_forces(params, track, q, qd, speed, arc_length, ground_acc, heading_reference_s):
    """The part of `vehicle_forces` that does not depend on the normal forces."""
    ag = jnp.zeros(3) if ground_acc is None else jnp.asarray(ground_acc, dtype=float)
    agf = body_frame_ground_acceleration(params, track, arc_length, ag, heading_reference_s, q)
    return _body_forces_frames(params, track, q, qd, speed, agf)


def _body_forces_frames(params, track, q, qd, speed, ag):
    """`body_forces` with the ground acceleration given in each body's frame, `ag` (7, 3)."""
    F = _inertial_forces_frames(params, track, q, qd, speed, ag)
    Fs, _ = suspension_forces(params, track, q, qd)
    om = 2.0 * jnp.pi * params.traction_frequency
    mt = params.total_mass
    trac = (
        jnp.zeros(N_DOF)
        .at[CAR_X]
        .set(-mt * om * om * q[CAR_X] - 2.0 * params.traction_damping_ratio * om * mt * qd[CAR_X])
    )
    return F + Fs + trac


def constrained_accelerations(
    params: VehicleParameters,
    track,
    q: Float[Array, "38"],
    qd: Float[Array, "38"],
    rail: RailInput,
    speed,
    arc_length=0.0,
    ground_acc=None,
    *,
    heading_reference_s,
    baumgarte=20.0,
    first_pass_load=None,
) -> tuple[Float[Array, "38"], Float[Array, "8"], ContactForces]:
    """q'' and the normal forces lambda_N (N) for a given rail (paper Eqs. 33-35):
    M q'' = F + W lambda, W^T q'' + bias + 2 a g' + a^2 g = 0 (Baumgarte, a = `baumgarte` 1/s),
    lambda = -G^-1 (W^T M^-1 F + bias + 2 a g' + a^2 g), G = W^T M^-1 W (8 x 8).

    The creep saturation needs the normal force: a first pass saturates at `first_pass_load` (8,) (N;
    default the nominal static load; the steady-curving tread loads make steady running reproduce the
    self-consistent `steady_state`), the second at the first pass's lambda (its smooth positive part), and
    the second gives the result.
    Returns (q'', lambda_N, ContactForces)."""
    M = vehicle_mass_matrix(params, track, q)
    ck = contact_constraint(params, track, q, qd, rail, speed)
    W = ck.W
    stab = ck.bias + 2.0 * baumgarte * ck.rate + baumgarte * baumgarte * ck.gap
    Fb = body_forces(params, track, q, qd, speed, arc_length, ground_acc, heading_reference_s)
    # every factorisation and solve in one chain of data dependencies: jaxlib's batched CPU LAPACK kernels
    # share XLA's intra-op pool, and two of them running side by side (vmapped) can deadlock it
    lu = jax.scipy.linalg.lu_factor(M)
    nl1 = params.nominal_wheel_load + jnp.zeros(N_WHEELS) if first_pass_load is None else first_pass_load
    Ft1, _ = tangential_forces(params, track, q, qd, rail, speed, nl1)
    X = jax.scipy.linalg.lu_solve(lu, jnp.concatenate([W, (Fb + Ft1)[:, None]], axis=1))
    MiW, MiF1 = X[:, :N_WHEELS], X[:, N_WHEELS]
    cho = jax.scipy.linalg.cho_factor(W.T @ MiW)  # G = W^T M^-1 W, symmetric positive definite
    lam1 = -jax.scipy.linalg.cho_solve(cho, W.T @ MiF1 + stab)
    Ft, tf = tangential_forces(params, track, q, qd, rail, speed, lam1)
    MiF = jax.scipy.linalg.lu_solve(lu, Fb + Ft)
    lam = -jax.scipy.linalg.cho_solve(cho, W.T @ MiF + stab)
    return MiF + MiW @ lam, lam, ContactForces.assemble(params, lam, tf, ck.gap)
