"""The coupled system's vector field, one per vehicle model: the accelerations of every vehicle's DOFs and of the
modal coordinates, and the wheel forces, at one time (paper Section 2.3, Eqs. 12-37).

- `coupled_accelerations` with a `LinearVehicle`: the production model (the vehicle linearised about steady
  curving; the products of its constant inverse mass matrix precomputed);
- `exact_vehicle_accelerations`: the exact nonlinear vehicle kinematics (`coupled_accelerations` with
  `linear=None` dispatches to it).

Both solve the normal forces from one 8n x 8n Schur complement (see `vbi_jax.coupled._system`'s docstring),
with the vehicle's contact model, the knife edge or the profiles' tables (`_contact_model`).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..ground import GroundMotion, ground_acceleration
from ..vehicle import (
    N_WHEELS,
    ContactForces,
    LinearVehicle,
    body_forces,
    body_frame_ground_acceleration,
    contact_algebra,
    contact_constraint,
    dofs,
    global_to_frame,
    kalker_nominal,
    rail_on_embankment,
    tangential_forces,
    vehicle_arc_lengths,
    vehicle_mass_matrix,
    wheel_arc_lengths,
)
from ._contact_model import deck_reactions, wheel_contact_parts, wheel_tangential_forces
from ._rail import rail_nodal_contact, rail_table_contact
from ._system import CoupledState, CoupledSystem


class CoupledAux(eqx.Module):
    """What the metrics need at one time: per wheel (n, 8) the total vertical wheel force `P` (N, normal to the
    track plane: tread normal force + the flange's and the creep force's upward components; EN 14363's Q), the
    total lateral force `Q` (N, in the rail plane, + left; EN 14363's Y), longitudinal creep `Fx` (N; with the
    profile contact model the tread's and the flange's), gap (m);
    per vehicle (n,) car-body accelerations (m/s^2) normal to and in the track plane (relative to steady
    curving, ground acceleration included)."""

    # *b: the members of a shared-schedule batch (`shared_accelerations`)
    P: Float[Array, "*b n 8"]
    Q: Float[Array, "*b n 8"]
    Fx: Float[Array, "*b n 8"]
    gap: Float[Array, "*b n 8"]
    car_acc_vertical: Float[Array, "*b n"]
    car_acc_lateral: Float[Array, "*b n"]


_WHEEL_ROWS = dofs.WHEEL_ROWS  # (8, 5): the DOFs each wheel's gap uses
_WHEELSET_ROWS = dofs.WHEELSET_ROWS  # (20,)


def _rail_inputs(system: CoupledSystem, sigma, sigma_dot, proj):
    """Per-vehicle `RailInput` from the projections `proj` of `rail_table_contact`
    (Q = [q_B, q_B']). The deck's displacement under the contact point is a profile in the track
    arc length, like an irregularity: r = Phi q_B, r' = Phi' q_B, r'' = Phi'' q_B go into the irregularity
    channels (so the vehicle's constraint carries every s-derivative term, the wheelset's own s-dot and
    s-double-dot included: errata 1-2), and the structure channels get the parts at fixed s: rate Phi q_B'
    and the known acceleration 2 s' Phi' q_B' (the Phi q_B'' part is solved jointly with the vehicles)."""
    v = sigma_dot
    emb = jax.vmap(lambda s: rail_on_embankment(system.track, s))(sigma)
    deck_lat, deck_nor = proj[:, :, :, 0, 0], proj[:, :, :, 1, 0]  # (n, 8, 3): r, r', r'' of the deck
    return eqx.tree_at(
        lambda r: (
            r.lateral_rate,
            r.lateral_acc,
            r.normal_rate,
            r.normal_acc,
            r.irregularity_lateral,
            r.irregularity_vertical,
        ),
        emb,
        (
            proj[:, :, 0, 0, 1],
            2.0 * v * proj[:, :, 1, 0, 1],
            proj[:, :, 0, 1, 1],
            2.0 * v * proj[:, :, 1, 1, 1],
            emb.irregularity_lateral + deck_lat,
            emb.irregularity_vertical + deck_nor,
        ),
    )


def coupled_accelerations(
    system: CoupledSystem, t, state: CoupledState, motion: GroundMotion | None, linear: LinearVehicle | None = None
):
    """(q_V'', q_B'', aux) at time t (s). Pure jnp; jit and vmap over systems, states and motions.

    `linear`: the vehicle linearised about steady curving (`vehicle_linearisation(system)`, the production
    model: constant mass matrix, linear suspension and inertial forces, nonlinear creep, flange and contact);
    None evaluates the exact nonlinear vehicle kinematics (mass matrix factorised per vehicle and call).

    With `linear`, the products of the constant M^-1 are precomputed (`linear.algebra`, a
    `vbi_jax.vehicle.ContactAlgebra`; formed here if None): the contact Jacobian varies only in three
    entries per wheel (the irregularity slope, the roll's tilt of the tread's normal and the contact point's
    arm), so M^-1 W and W^T M^-1 W are the precomputed constant parts plus the products with those
    increments; the body forces' accelerations are one product with [q - q_s, q', a_g]; the creep and flange
    forces act through M^-1's 5 columns per wheel. The same equations as
    `exact_vehicle_accelerations` with the vehicle's kinematics linearised."""
    if linear is None:
        return exact_vehicle_accelerations(system, t, state, motion)
    tr, train = system.track, system.train
    params = train.vehicle
    alg = contact_algebra(linear, params, tr) if linear.algebra is None else linear.algebra
    V = train.speed
    n = system.n_vehicles
    qv, qvd, qb, qbd = state.qv, state.qv_dot, state.qb, state.qb_dot
    modal = system.modal
    ag = jnp.zeros(3) if motion is None else ground_acceleration(motion, t)

    sigma = wheel_arc_lengths(train, t, qv)  # (n, 8)
    sigma_dot = V + qvd[:, dofs.WHEELSET_X][:, dofs.WHEELSET_OF_WHEEL]
    # the rail in nodal space: both wheels of a wheelset share the element, one gather of 14 rows
    rc = rail_nodal_contact(
        system.rail_table, sigma[:, ::2] * system.deck_scale, system.deck_scale, jnp.stack([qb, qbd], axis=1)
    )
    rails = _rail_inputs(system, sigma, sigma_dot, rc.proj)
    arc = vehicle_arc_lengths(train, t)
    rows = jnp.asarray(_WHEEL_ROWS)
    parts = jax.vmap(lambda q, qd, rail: wheel_contact_parts(params, tr, q, qd, rail, V))
    cols, gap, rate_rail, bias = parts(qv, qvd, rails)
    d = alg.increments(cols)  # (n, 8, 3): W's varying entries (irregularity slope, roll, contact arm)
    qd_w = qvd[:, rows]  # (n, 8, 5)
    rate = wheel_rate(cols, qd_w) + rate_rail

    G_v = alg.wheelset_blocks(d)  # (n, 4, 2, 2): W^T M^-1 W is block diagonal per wheelset
    agf = jax.vmap(lambda s: body_frame_ground_acceleration(params, tr, s, ag, system.heading_reference_s))(arc)
    z = jnp.concatenate([qv - linear.q_ref, qvd, agf.reshape(n, -1)], axis=1)  # (n, 97)
    MiFb = alg.acc_ref + z @ alg.body_map
    kalker = linear.kalker

    a = system.baumgarte
    stab = bias + 2.0 * a * rate + a * a * gap  # (n, 8)
    vw = rc.value_weights  # (n, 4, 2, 3, 14): the rows' weights in the wheels' (Y, N, T)
    slope = -cols[..., 1].reshape(n, 4, 2, 1)  # dg/dy_R, the tread's slope
    w_wb = slope * vw[..., 0, :] - vw[..., 1, :]  # dg/dq_B = -N + s Y, s the tread's slope
    WB = jnp.einsum("nwsj,nwjm->nwsm", w_wb, rc.rows).reshape(n, N_WHEELS, -1)  # (n, 8, m)
    WBf = WB.reshape(n * N_WHEELS, -1)
    F_B0 = -2.0 * modal.zeta * modal.omega * qbd - modal.omega**2 * qb - modal.participation @ ag
    # G = blockdiag(G_v) + WB WB^T: the vehicle blocks added into the deck's part in one scatter
    G = _add_wheelset_blocks(WBf @ WBf.T, G_v)
    cho = jax.scipy.linalg.cho_factor(G)  # symmetric positive definite; factorised once for both passes

    def solve(normal_load):
        def forces(q, qd, rail, nl):
            return wheel_tangential_forces(params, tr, q, qd, rail, V, nl, kalker)

        gen, tf = jax.vmap(forces)(qv, qvd, rails, normal_load)  # gen (n, 8, 5) on each wheel's wheelset
        MiF = MiFb + jnp.einsum("dka,nka->nd", alg.mi_wheel, gen)
        # the deck takes the reactions (lateral, longitudinal creep, the tangential forces' normal part) through
        # the rail's (Y, N, T) vectors: summed on the window rows first, then one product with the rows
        react = jnp.stack(deck_reactions(params, tf), axis=-1).reshape(n, 4, 2, 3)  # on (Y, N, T)
        rr = jnp.einsum("nwscj,nwsc->nwj", vw, react)  # (n, 4, 14): the reactions on the window rows
        F_B = F_B0 - rr.reshape(-1) @ rc.rows.reshape(-1, rc.rows.shape[-1])
        r = alg.transpose_product(MiF, d) + stab
        rhs = r.reshape(-1) + WBf @ F_B
        lam = -jax.scipy.linalg.cho_solve(cho, rhs).reshape(n, N_WHEELS)
        qvdd = MiF + alg.mass_weighted(lam, d)
        qbdd = F_B + lam.reshape(-1) @ WBf
        return qvdd, qbdd, lam, tf

    # the first pass saturates the creep at steady curving's tread loads, so that steady running reproduces
    # the self-consistent steady state
    _, _, lam1, _ = solve(linear.wheel_load_ref + jnp.zeros((n, N_WHEELS)))
    qvdd, qbdd, lam, tf = solve(lam1)
    cf = jax.vmap(lambda l, t, g: ContactForces.assemble(params, l, t, g))(lam, tf, gap)
    # car-body acceleration in its track frame: relative + ground (quasi-static curving terms excluded); the
    # ground acceleration in the car body's frame is the first of the body-frame ones (offset 0)
    ag_f = agf[:, 0]
    aux = CoupledAux(
        P=cf.wheel_load,
        Q=cf.lateral,
        Fx=deck_reactions(params, tf)[2],
        gap=gap,
        car_acc_vertical=qvdd[:, dofs.car_body_dof("z")] + ag_f[:, 2],
        car_acc_lateral=qvdd[:, dofs.car_body_dof("y")] + ag_f[:, 1],
    )
    return qvdd, qbdd, aux


def wheel_rate(cols: Float[Array, "*n 8 5"], qd_w: Float[Array, "*n 8 5"]) -> Float[Array, "*n 8"]:
    """W_N^T q' at each wheel (..., 8) from its entries `cols` and its wheelset's rates `qd_w` (..., 8, 5): the
    five products summed in one elementwise loop (as a reduction over 5 XLA's CPU made it a library call of
    its own: 43 us of a shared batch of 32's 1100 us)."""
    return sum(cols[..., a] * qd_w[..., a] for a in range(cols.shape[-1]))


def _add_wheelset_blocks(G: Float[Array, "k k"], blocks: Float[Array, "n 4 2 2"]) -> Float[Array, "k k"]:
    """`G` (8n, 8n) with the wheelset blocks `blocks` (n, 4, 2, 2) added on its diagonal, in one scatter."""
    n = blocks.shape[0]
    iv, iw = jnp.arange(n)[:, None], jnp.arange(4)[None, :]
    return G.reshape(n, 4, 2, n, 4, 2).at[iv, iw, :, iv, iw, :].add(blocks).reshape(G.shape)


def exact_vehicle_accelerations(system: CoupledSystem, t, state: CoupledState, motion: GroundMotion | None):
    """The field of the exact vehicle model: (q_V'' (n, 38), q_B'' (m,), `CoupledAux`) at time `t` (s).

    The nonlinear trajectory-frame kinematics at every evaluation: the mass matrix formed and factorised per
    vehicle and call, the body forces from the nonlinear frames, the normal forces from the same Schur
    complement as `coupled_accelerations`. Several times slower than the linearised vehicle's field."""
    tr, train = system.track, system.train
    params = train.vehicle
    V = train.speed
    n = system.n_vehicles
    qv, qvd, qb, qbd = state.qv, state.qv_dot, state.qb, state.qb_dot
    modal = system.modal
    ag = jnp.zeros(3) if motion is None else ground_acceleration(motion, t)

    sigma = wheel_arc_lengths(train, t, qv)  # (n, 8)
    sigma_dot = V + qvd[:, dofs.WHEELSET_X][:, dofs.WHEELSET_OF_WHEEL]
    rail_side = jnp.asarray((np.asarray(dofs.SIDE_SIGN) < 0).astype(np.int32))
    vals, proj = rail_table_contact(
        system.rail_table, sigma * system.deck_scale, rail_side, system.deck_scale, jnp.stack([qb, qbd], axis=1)
    )
    rY, rN, rT = vals[:, :, 0], vals[:, :, 1], vals[:, :, 2]  # (n, 8, m)
    rails = _rail_inputs(system, sigma, sigma_dot, proj)
    arc = vehicle_arc_lengths(train, t)
    ck = jax.vmap(lambda q, qd, rail: contact_constraint(params, tr, q, qd, rail, V))(qv, qvd, rails)

    # exact kinematics: mass matrix factorised per vehicle, forces from the nonlinear frames
    lu = jax.vmap(lambda q: jax.scipy.linalg.lu_factor(vehicle_mass_matrix(params, tr, q)))(qv)
    minv = lambda F: jax.vmap(jax.scipy.linalg.lu_solve)(lu, F)  # noqa: E731  (n, 38) or (n, 38, k)
    F_base = jax.vmap(lambda q, qd, s: body_forces(params, tr, q, qd, V, s, ag, system.heading_reference_s))(
        qv, qvd, arc
    )
    kalker = kalker_nominal(params)
    # one solve for both right-hand sides: two batched LAPACK calls side by side can deadlock the pool
    X = minv(jnp.concatenate([ck.W, F_base[..., None]], axis=-1))
    MiW, MiFb = X[..., :N_WHEELS], X[..., N_WHEELS]  # (n, 38, 8), (n, 38)
    G_v = jnp.einsum("nda,ndb->nab", ck.W, MiW)  # (n, 8, 8)
    mi_tangential = minv
    w_transpose = lambda X: jnp.einsum("nda,nd->na", ck.W, X)  # noqa: E731
    a = system.baumgarte
    stab = ck.bias + 2.0 * a * ck.rate + a * a * ck.gap  # (n, 8)
    slope = -ck.W[:, _WHEEL_ROWS[:, 1], np.arange(N_WHEELS)]  # (n, 8): dg/dy_R, the tread's slope
    WB = -rN + slope[:, :, None] * rY  # dg/dq_B (n, 8, m)
    WBf = WB.reshape(n * N_WHEELS, -1)
    F_B0 = -2.0 * modal.zeta * modal.omega * qbd - modal.omega**2 * qb - modal.participation @ ag
    eye = jnp.eye(n)
    G = (G_v[:, :, None, :] * eye[:, None, :, None]).reshape(n * N_WHEELS, n * N_WHEELS) + WBf @ WBf.T
    cho = jax.scipy.linalg.cho_factor(G)  # symmetric positive definite; factorised once for both passes

    def solve(normal_load):
        def forces(q, qd, rail, nl):
            return tangential_forces(params, tr, q, qd, rail, V, nl, kalker)

        Ft, tf = jax.vmap(forces)(qv, qvd, rails, normal_load)
        MiF = MiFb + mi_tangential(Ft)
        # the deck takes the reactions: lateral (+ left, in the rail plane), longitudinal creep, the tangential
        # forces' normal part
        lat, vertical, longitudinal = deck_reactions(params, tf)
        F_B = (
            F_B0
            - jnp.einsum("nkm,nk->m", rY, lat)
            - jnp.einsum("nkm,nk->m", rT, longitudinal)
            - jnp.einsum("nkm,nk->m", rN, vertical)
        )
        r = w_transpose(MiF) + stab
        rhs = r.reshape(-1) + WBf @ F_B
        lam = -jax.scipy.linalg.cho_solve(cho, rhs).reshape(n, N_WHEELS)
        qvdd = MiF + jnp.einsum("ndk,nk->nd", MiW, lam)
        qbdd = F_B + jnp.einsum("nkm,nk->m", WB, lam)
        return qvdd, qbdd, lam, tf

    # the first pass saturates the creep at the nominal wheel load
    _, _, lam1, _ = solve(params.nominal_wheel_load + jnp.zeros((n, N_WHEELS)))
    qvdd, qbdd, lam, tf = solve(lam1)
    cf = jax.vmap(lambda l, t, g: ContactForces.assemble(params, l, t, g))(lam, tf, ck.gap)
    # car-body acceleration in its track frame: relative + ground (quasi-static curving terms excluded)
    Rg = jax.vmap(lambda s: global_to_frame(tr, s, system.heading_reference_s))(arc)  # (n, 3, 3)
    ag_f = jnp.einsum("nij,j->ni", Rg, ag)
    aux = CoupledAux(
        P=cf.wheel_load,
        Q=cf.lateral,
        Fx=deck_reactions(params, tf)[2],
        gap=ck.gap,
        car_acc_vertical=qvdd[:, dofs.car_body_dof("z")] + ag_f[:, 2],
        car_acc_lateral=qvdd[:, dofs.car_body_dof("y")] + ag_f[:, 1],
    )
    return qvdd, qbdd, aux
