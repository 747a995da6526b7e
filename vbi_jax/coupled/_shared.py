"""Shared-schedule batches: the scenarios of one group (same system, linearised vehicle and time grid; ground
motion free) integrated together, with everything that depends only on where the wheels are computed once
per evaluation for the whole batch.

Every member's wheels run at s0 + V t + x, x its wheelsets' longitudinal DOFs. The batch evaluates the rail
(the nodal rows under every wheelset, the deck's part of the contact Jacobian W_B and its slope, the Schur
complement's deck part and the Cholesky factor of G0 = blockdiag(G_v0) + W_B W_B^T) once, at *shared*
positions s0 + V t + x_s(t): member 0's wheelsets (`shared_positions`). In a campaign member 0 is the
group's earthquake-free run, integrated in the batch, so the positions are the same for every batch and
every member's own until its earthquake arrives. Per member remain: its ground acceleration, the
irregularity at its own wheels, the deck's displacement under them (one (rows x m) @ (m x 2b) product for
the batch), gaps and rates, the body forces as one product, creep and flange forces, and the normal forces
from the shared factor with `REFINEMENT_STEPS` refinement steps for the member's own blocks (G = G0 +
blockdiag(dG_v) + the change of W_B W_B^T; relative corrections of about 1e-3, so the refined solve is
exact to rounding; the first pass, whose normal forces only saturate the second pass's creep forces, takes
`FIRST_PASS_REFINEMENT_STEPS`, with profiles `PROFILE_FIRST_PASS_REFINEMENT_STEPS`). The rails' modal
vectors and their slopes at the shared positions are formed once per evaluation; W_B, its slope and the
reactions' map to the deck are their combinations.

The approximation: each member's deck is seen from the shared positions. The deck's displacement under
its own wheels (r, r', r'') is the shared element's quintic evaluated there by its Taylor series (exact
within the element) plus, for a wheel across a node from its shared position, the jumps of slope,
curvature and third derivative at the node (the two elements' difference to third order in the distance
past it; `member_deck`). The contact Jacobian W_B and the reactions' point of action are corrected to
first order (their slopes are known at the shared position), and W_B's lateral weight s
(the tread's slope, rolled with the wheelset) to first order in the member's roll from member 0's. The
distance x - x_s is a few centimetres under shaking, up to about 0.2 m
(`schedule_offset` records its maximum per member). Member 0 itself (x_s its own x) sees the exact
production field. The constraint drift and contact-loss flags are those of the field as evaluated.
"""

from __future__ import annotations

from typing import ClassVar

import diffrax as dfx
import numpy as np
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..ground import GroundMotion, ground_acceleration
from ..vehicle import LinearVehicle, N_WHEELS, body_frame_ground_acceleration, vehicle_arc_lengths, wheel_arc_lengths
from ..vehicle import ContactForces, contact_algebra, dofs, wheelset_product
from ._rail import rail_node_jumps, rail_nodal_contact
from .._errors import VbiInputError
from .._traces import cached_eval_shape
from ..integrate import ScanRungeKutta
from ._contact_model import deck_reactions, is_profile, wheel_contact_parts, wheel_tangential_forces
from ._field import CoupledAux, _add_wheelset_blocks, _rail_inputs, wheel_rate
from ._loop import AbstractField, CoupledField, Run, RunCarry, StepGrid, drive, quiet_steps, start, start_state
from ._observers import AbstractObserver
from ._simulate import (
    SimulationResult,
    arrival_time,
    default_time_step,
    jitted_linearisation,
    production_observers,
    production_result,
    run_en14363_setup,
    run_window,
)
from ._system import CoupledState, CoupledSystem
from ._window import PeakWindow, as_peak_window

#: refinement steps of the shared Schur solve (each one more factor of about 1e-3 on its error; a third
#: step changed the peaks of the bench's timing chunks, members up to 0.17 m off the schedule, by 3.8e-12)
REFINEMENT_STEPS = 2
#: those of the first pass, whose normal forces only saturate the creep forces of the second
FIRST_PASS_REFINEMENT_STEPS = 1
#: those of the first pass with the profile contact model, whose members' blocks differ more (the tread's
#: slope and arm change steeply with the shift on the gauge corner): with one step member 0 of the test's batch
#: (tests/test_profile_bridge.py) is 6e-8 from the production field, with two 2e-11
PROFILE_FIRST_PASS_REFINEMENT_STEPS = 2
#: derivatives of the deck's displacement formed at the shared positions: all six of the rail table's
#: quintics, so that a member's deck is its shared element's polynomial evaluated exactly at its wheels
DECK_DERIVATIVES = 6


def shared_positions(qv: Float[Array, "b n 38"]) -> Float[Array, "n 4"]:
    """Where a batch evaluates its rail: member 0's wheelset longitudinal DOFs (n, 4) (m)."""
    return qv[0][:, dofs.WHEELSET_X]


def member_deck(
    system: CoupledSystem, s_shared: Float[Array, "n 4"], Q: Float[Array, "m j"], ds: Float[Array, "b n 4"]
):
    """The deck under each member's own wheels, seen from the shared positions: (`RailContact` at the shared
    wheelset positions `s_shared` (n, 4) (track arc length, m), the members' projections (b, n, 8, 3, 2, 2):
    member, vehicle, wheel, r / r' / r'' (along the track arc length), Y / N, column q_B / q_B').

    `Q` (m, 2b): member b's [q_B, q_B'] at columns 2b, 2b + 1; `ds` (b, n, 4) (m): each member's wheelsets
    past the shared positions. The shared element's quintic is evaluated at the member's wheels by its
    Taylor series from the shared position (`DECK_DERIVATIVES` derivatives, exact within the element); a
    member across the nearest node from its shared position gets the difference of the two elements'
    polynomials from the jumps of orders 1-3 there (`rail_node_jumps`). Where a member's deck is only a
    second-order Taylor step from the shared position (r, r', r''), the curvature r'' it leaves at zeroth
    order enters the constraint's bias as V^2 r'' and made the constraint drift above 1e-5 m 0.18 m from
    the schedule."""
    B = ds.shape[0]
    nd = DECK_DERIVATIVES
    table, scale = system.rail_table, system.deck_scale
    rc = rail_nodal_contact(table, s_shared * scale, scale, Q, nd)
    # the series in the projections' own layout [n, wheel, derivative, Y / N, member, column] (the
    # members' axis inner: read in order), moved to the members' axis first once at the end
    pd = rc.proj.reshape(rc.proj.shape[:-1] + (B, 2))  # (n, 8, nd, 2, b, 2)

    def per_wheel(x):  # (b, n, 4) per wheelset -> (n, 8, 1, b, 1) per wheel, in the projections' layout
        return jnp.moveaxis(x[..., dofs.WHEELSET_OF_WHEEL], 0, -1)[:, :, None, :, None]

    dw = per_wheel(ds)

    def taylor(d):  # sum_k ds^k / k! r^(d + k), by Horner's rule
        acc = pd[:, :, nd - 1]
        for j in range(nd - 1, d, -1):
            acc = pd[:, :, j - 1] + (dw / (j - d)) * acc
        return acc

    proj = jnp.stack([taylor(0), taylor(1), taylor(2)], axis=2)  # (n, 8, 3, 2, b, 2)
    node_s, jump = rail_node_jumps(table, s_shared * scale, scale, Q)
    d_sh = s_shared - node_s / scale  # (n, 4): the shared position past its nearest node (track, m)
    d_b = d_sh + ds  # (b, n, 4): each member's wheelsets past it
    side = per_wheel(jnp.where((d_b > 0.0) != (d_sh > 0.0), jnp.sign(d_b), 0.0))
    db = per_wheel(d_b)
    jb = side[:, :, None] * jump.reshape(jump.shape[:-1] + (B, 2))  # (n, 8, 3, 2, b, 2)
    j1, j2, j3 = jb[:, :, 0], jb[:, :, 1], jb[:, :, 2]
    proj = proj + jnp.stack(
        [db * (j1 + db * (0.5 * j2 + db * j3 / 6.0)), j1 + db * (j2 + 0.5 * db * j3), j2 + db * j3], axis=2
    )
    proj = jnp.moveaxis(proj, 4, 0)  # (b, n, 8, 3, 2, 2)
    return rc, proj


def shared_accelerations(
    system: CoupledSystem,
    t,
    state: CoupledState,
    motion: GroundMotion | None,
    linear: LinearVehicle,
    x_shared: Float[Array, "n 4"],
):
    """(q_V'' (b, n, 38), q_B'' (b, m), `CoupledAux` with a leading batch axis) at time `t` (s) for a batch of
    states (`CoupledState` with a leading axis b) under their ground motions (`GroundMotion` with a leading
    axis, or None), the rail evaluated at the shared wheelset DOFs `x_shared` (n, 4) (m). The equations of
    `coupled_accelerations` with `linear` (its algebra precomputed); see the module's docstring."""
    tr, train = system.track, system.train
    params = train.vehicle
    alg = contact_algebra(linear, params, tr) if linear.algebra is None else linear.algebra
    V = train.speed
    n = system.n_vehicles
    qv, qvd, qb, qbd = state.qv, state.qv_dot, state.qb, state.qb_dot
    B, m = qb.shape
    modal = system.modal
    ag = jnp.zeros((B, 3)) if motion is None else jax.vmap(ground_acceleration, (0, None))(motion, t)

    sigma = jax.vmap(lambda q: wheel_arc_lengths(train, t, q))(qv)  # (b, n, 8): each member's own wheels
    sigma_dot = V + qvd[..., dofs.WHEELSET_X][..., dofs.WHEELSET_OF_WHEEL]
    q_shared = jnp.zeros((n, qv.shape[-1])).at[:, dofs.WHEELSET_X].set(x_shared)
    s_shared = wheel_arc_lengths(train, t, q_shared)[:, ::2]  # (n, 4): the wheelsets' shared arc lengths
    Q = jnp.stack([qb, qbd], axis=-1).transpose(1, 0, 2).reshape(m, 2 * B)  # member b's [q_B, q_B'] at 2b, 2b+1
    ds = (qv[..., dofs.WHEELSET_X] - x_shared)[..., dofs.WHEELSET_OF_WHEEL][..., None, None]  # (b, n, 8, 1, 1)
    rc, proj = member_deck(system, s_shared, Q, ds[..., ::2, 0, 0])
    rails = jax.vmap(lambda s, sd, p: _rail_inputs(system, s, sd, p))(sigma, sigma_dot, proj)
    arc = vehicle_arc_lengths(train, t)
    rows = jnp.asarray(dofs.WHEEL_ROWS)
    parts = jax.vmap(jax.vmap(lambda q, qd, rail: wheel_contact_parts(params, tr, q, qd, rail, V)))
    cols, gap, rate_rail, bias = parts(qv, qvd, rails)
    d = alg.increments(cols)  # (b, n, 8, 3): W's varying entries (irregularity and deck slope, roll, arm)
    rate = wheel_rate(cols, qvd[:, :, rows]) + rate_rail

    G_v = alg.wheelset_blocks(d)  # (b, n, 4, 2, 2): W^T M^-1 W is block diagonal per wheelset
    G_v0 = alg.wheelset_blocks(jnp.mean(d, axis=0))  # the batch's nominal blocks (the member's own for a batch of one)
    dG = G_v - G_v0
    agf = jax.vmap(
        lambda a: jax.vmap(lambda s: body_frame_ground_acceleration(params, tr, s, a, system.heading_reference_s))(arc)
    )(ag)
    z = jnp.concatenate([qv - linear.q_ref, qvd, agf.reshape(B, n, -1)], axis=-1)  # (b, n, 97)
    MiFb = alg.acc_ref + z @ alg.body_map
    kalker = linear.kalker

    a = system.baumgarte
    stab = bias + 2.0 * a * rate + a * a * gap  # (b, n, 8)
    vw, vw1 = rc.value_weights, rc.slope_weights  # (n, 4, 2, 3, 14), shared
    # dg/dy_R, the tread's slope: at member 0's wheelset rolls in the shared W_B, each member's own
    # difference from them a first-order correction (`wb`, `wb_t`), as for its distance from the positions
    slope = -cols[..., 1]  # (b, n, 8): dg/dy_R, the tread's slope
    slope_shared = slope[0].reshape(n, 4, 2, 1)
    dslope = (slope - slope[0]).reshape(B, -1)  # (b, 8n)

    def wb_rows(v):  # dg/dq_B = -N + s Y, s the tread's slope, on the window rows
        return slope_shared * v[..., 0, :] - v[..., 1, :]

    # the rails' (Y, N, T) modal vectors and their slopes at the shared positions, (n, 4, 2, 3, m) each, once
    # per evaluation: W_B's rows and the reactions' map to the deck are their combinations
    VR = jnp.einsum("nwvscj,nwjm->nwvscm", jnp.stack([vw, vw1], axis=2), rc.rows)  # (n, 4, 2, 2, 3, m)
    WB = wb_rows(VR[:, :, 0]).reshape(n * N_WHEELS, m)  # (8n, m), shared
    WB1 = wb_rows(VR[:, :, 1]).reshape(n * N_WHEELS, m)  # its slope (1/m)
    VRf = jnp.moveaxis(VR, 2, 0).reshape(2 * n * N_WHEELS * 3, m)  # rows (value/slope, n, w, side, Y/N/T)
    # the lateral rows of a wheelset's two rails are equal to rounding (both lie in the canted track plane of
    # a rigid deck section: -cos(a) h + sin(a) l is the same at both), so the left rail's serve the pair
    WB1Y = jnp.concatenate([WB1, VR[:, :, 0, 0, 0].reshape(n * 4, m)])  # (12n, m): W_B's slope, the Y rows
    dsw = ds[..., 0, 0].reshape(B, -1)  # (b, 8n): each wheel's distance from the shared position (m)
    # member b's W_B = WB + diag(ds_b) WB1 + diag(dslope_b) Y (first order in both); G_b = G0 +
    # blockdiag(dG_v) + (W_B W_B^T - WB WB^T)
    F_B0 = -2.0 * modal.zeta * modal.omega * qbd - modal.omega**2 * qb - ag @ modal.participation.T
    G0 = _add_wheelset_blocks(WB @ WB.T, G_v0)
    cho = jax.scipy.linalg.cho_factor(G0)

    def wb_t_increment(y):  # (W_B - WB)^T y per member (b, m)
        sy = dslope * y
        return jnp.concatenate([dsw * y, sy[:, 0::2] + sy[:, 1::2]], axis=1) @ WB1Y

    def wb_increment(u):  # (W_B - WB) u per member (b, 8n)
        v = u @ WB1Y.T
        vy = v[:, n * N_WHEELS :, None]
        return dsw * v[:, : n * N_WHEELS] + dslope * jnp.concatenate([vy, vy], axis=-1).reshape(B, -1)

    def wb_t(y):  # W_B^T y per member (b, m)
        return y @ WB + wb_t_increment(y)

    def wb(u):  # W_B u per member (b, 8n)
        return u @ WB.T + wb_increment(u)

    def schur_solve(rhs, steps):  # G_b y = rhs per member (b, 8n): refined from G0's factor
        y = jax.scipy.linalg.cho_solve(cho, rhs.T).T
        for _ in range(steps):
            # (W_B W_B^T - WB WB^T) y without forming WB WB^T y: E (W_B^T y) + WB (E^T y), E = W_B - WB
            du = wb_t_increment(y)
            corr = (
                wheelset_product(dG, y.reshape(B, n, N_WHEELS)).reshape(B, -1) + wb_increment(y @ WB + du) + du @ WB.T
            )
            y = jax.scipy.linalg.cho_solve(cho, (rhs - corr).T).T
        return y

    def solve(normal_load, steps):
        forces = jax.vmap(
            jax.vmap(lambda q, qd, rail, nl: wheel_tangential_forces(params, tr, q, qd, rail, V, nl, kalker))
        )
        gen, tf = forces(qv, qvd, rails, normal_load)  # gen (b, n, 8, 5)
        MiF = MiFb + jnp.einsum("dka,bnka->bnd", alg.mi_wheel, gen)
        react = jnp.stack(deck_reactions(params, tf), axis=-1).reshape(B, n, 4, 2, 3)
        # at each member's own wheels: the weights to first order in its distance from the shared position
        F_B = (
            F_B0
            - jnp.concatenate([react.reshape(B, -1), (ds.reshape(B, n, 4, 2, 1) * react).reshape(B, -1)], axis=1) @ VRf
        )
        r = alg.transpose_product(MiF, d) + stab
        rhs = r.reshape(B, -1) + wb(F_B)
        lam = -schur_solve(rhs, steps)  # (b, 8n)
        lam_w = lam.reshape(B, n, N_WHEELS)
        qvdd = MiF + alg.mass_weighted(lam_w, d)
        qbdd = F_B + wb_t(lam)
        return qvdd, qbdd, lam_w, tf

    first_steps = PROFILE_FIRST_PASS_REFINEMENT_STEPS if is_profile(params) else FIRST_PASS_REFINEMENT_STEPS
    _, _, lam1, _ = solve(linear.wheel_load_ref + jnp.zeros((B, n, N_WHEELS)), first_steps)
    qvdd, qbdd, lam, tf = solve(lam1, REFINEMENT_STEPS)
    cf = jax.vmap(jax.vmap(lambda l, t, g: ContactForces.assemble(params, l, t, g)))(lam, tf, gap)
    ag_f = agf[:, :, 0]
    aux = CoupledAux(
        P=cf.wheel_load,
        Q=cf.lateral,
        Fx=deck_reactions(params, tf)[2],
        gap=gap,
        car_acc_vertical=qvdd[..., dofs.car_body_dof("z")] + ag_f[..., 2],
        car_acc_lateral=qvdd[..., dofs.car_body_dof("y")] + ag_f[..., 1],
    )
    return qvdd, qbdd, aux


class SharedScheduleField(AbstractField):
    """A shared-schedule batch's field (`shared_accelerations`): the members' states carry a leading axis,
    each under its own ground motion (`motions`, a `GroundMotion` with a leading batch axis), the rail
    evaluated once for the batch at member 0's wheelsets (`shared_positions`)."""

    system: CoupledSystem
    motions: GroundMotion | None
    linear: LinearVehicle
    batched: ClassVar[bool] = True

    def __call__(self, t, state):
        qvdd, qbdd, aux = shared_accelerations(
            self.system, t, state, self.motions, self.linear, shared_positions(state.qv)
        )
        return CoupledState(state.qv_dot, qvdd, state.qb_dot, qbdd), aux


def schedule_offset(state: CoupledState, x_shared) -> Float[Array, " b"]:
    """Per member (b,), the largest distance (m) between its wheelsets' longitudinal DOFs and the shared
    ones `x_shared` (n, 4): how far from its wheels its rail was evaluated."""
    return jnp.max(jnp.abs(state.qv[..., dofs.WHEELSET_X] - x_shared), axis=(-2, -1))


class ScheduleOffsetObserver(AbstractObserver):
    """Per member of a shared-schedule batch (b,), the largest schedule offset (m, `schedule_offset`) over
    the run: how far its wheels strayed from the positions its rail was evaluated at."""

    batch_level: ClassVar[bool] = True

    def init(self, run, t, state, aux):
        return schedule_offset(state, shared_positions(state.qv))

    def update(self, run, value, k, t, state, aux):
        return jnp.maximum(value, schedule_offset(state, shared_positions(state.qv)))

    def finalise(self, run, value):
        return value


def _member(tree, i):
    return jax.tree_util.tree_map(lambda v: v[i], tree)


def _broadcast(tree, b: int):
    return jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (b,) + jnp.shape(v)), tree)


def quiet_motion(motions: GroundMotion) -> GroundMotion:
    """The first of a batch's motions with its accelerations zeroed: no earthquake, in the same pytree."""
    m = _member(motions, 0)
    return eqx.tree_at(lambda g: (g.acc, g.vel, g.disp), m, (m.acc * 0.0, m.vel * 0.0, m.disp * 0.0))


@eqx.filter_jit
def shared_production_run(
    system: CoupledSystem,
    motions: GroundMotion,
    linear: LinearVehicle,
    grid: StepGrid,
    solver: dfx.AbstractSolver,
    *,
    k_start,
    t_stop=jnp.inf,
    drift_tolerance=1e-5,
    en14363=None,
    reference: bool = True,
    prefix: RunCarry | None = None,
    window: PeakWindow = PeakWindow(),
):
    """A shared-schedule batch of one group of scenarios (one system and linearised vehicle, ground motions
    free), jitted.

    With `reference` (the default schedule), the batch's member 0 is the group's earthquake-free run and the
    rail follows its wheelsets; it runs alone (the production field) for the first `k_start` steps (traced;
    every member's motion is zero before), then the batch continues its carry to the grid's end (from the
    start, with the members' own first evaluation, when `k_start` is 0). Without, member 0 is the first
    scenario and the batch starts at step 0.

    Arguments:
        system, linear: the group's system and linearised vehicle.
        motions: the members' `GroundMotion`s (leading batch axis).
        grid: the `StepGrid` (its `n_steps` traced: one program for any length).
        solver: the explicit fixed-step solver.
        k_start: the earthquake-free prefix's step count (traced).
        t_stop, drift_tolerance, en14363, window: the observers' (`production_observers`; the
            earthquake-free prefix's observers the same, so its peaks obey the same windows).
        reference: the earthquake-free schedule (True) or member 0's own.
        prefix: with `reference`, the group's earthquake-free carry after `prefix.k` steps from an earlier
            batch (the third value returned), continued instead of starting again when `prefix.k` <= `k_start`
            (otherwise, e.g. `prefix_placeholder`'s, ignored): the same steps by the same program, so the
            same result.

    Returns:
        (`SimulationResult` with a leading batch axis over `motions`, the schedule offsets (b,) (m)), and with
        `prefix` the earthquake-free carry after `k_start` steps."""
    observers = production_observers(system, t_stop, en14363, drift_tolerance, window)
    batch_observers = observers + (ScheduleOffsetObserver(),)
    y0 = start_state(system, linear, None)
    if reference:
        motions = jax.tree_util.tree_map(lambda q, m: jnp.concatenate([q[None], m]), quiet_motion(motions), motions)
    b = jax.tree_util.tree_leaves(motions)[0].shape[0]
    batch = Run(SharedScheduleField(system, motions, linear), grid.t0, grid.dt, solver)
    carry = start(batch, batch_observers, _broadcast(y0, b), lazy=True)
    pre = None
    if reference:
        alone = Run(CoupledField(system, None, linear), grid.t0, grid.dt, solver)
        begin = start(alone, observers, y0, lazy=True)
        if prefix is not None:
            use = prefix.k <= k_start
            begin = jax.tree_util.tree_map(lambda p, f: jnp.where(use, p, f).astype(f.dtype), prefix, begin)
        pre, _ = drive(alone, observers, begin, until=k_start)
        rep = _broadcast((pre.state, pre.solver_state, pre.observed), b)
        cont = RunCarry(pre.k, rep[0], rep[1], rep[2] + (jnp.zeros(b),), pre.fresh)
        carry = jax.tree_util.tree_map(lambda f, c: jnp.where(k_start > 0, c, f), carry, cont)
    end, _ = drive(batch, batch_observers, carry, until=grid.n_steps)
    res = jax.vmap(lambda st, ss, ob, a: production_result(batch, observers, RunCarry(end.k, st, ss, ob), arrival=a))(
        end.state, end.solver_state, end.observed[:-1], arrival_time(motions)
    )
    offset = end.observed[-1]
    if reference:
        res, offset = jax.tree_util.tree_map(lambda v: v[1:], (res, offset))
        return (res, offset) if prefix is None else (res, offset, pre)
    return res, offset


def _prefix_start(system, linear, t0, dt, solver, t_stop, drift_tolerance, en14363, window) -> RunCarry:
    """The earthquake-free run's start carry (what `prefix_placeholder` takes the shape of)."""
    observers = production_observers(system, t_stop, en14363, drift_tolerance, window)
    alone = Run(CoupledField(system, None, linear), t0, dt, solver)
    return start(alone, observers, start_state(system, linear, None), lazy=True)


def prefix_placeholder(
    system, linear, grid: StepGrid, solver, *, t_stop, drift_tolerance=1e-5, en14363=None, window=PeakWindow()
) -> RunCarry:
    """A `prefix` for `shared_production_run` that it ignores (its step count is the largest integer): the
    shape of the earthquake-free carry (its observers those of `window`, `production_observers`), as NumPy
    zeros (traced, not compiled; the trace kept across processes, `vbi_jax._traces.cached_eval_shape`)."""
    shape = cached_eval_shape(
        "prefix_start",
        _prefix_start,
        system,
        linear,
        grid.t0,
        grid.dt,
        solver,
        jnp.asarray(t_stop),
        jnp.asarray(drift_tolerance),
        en14363,
        window,
    )
    out = jax.tree_util.tree_map(lambda x: np.zeros(x.shape, x.dtype), shape)
    return eqx.tree_at(lambda c: c.k, out, np.asarray(np.iinfo(out.k.dtype).max, out.k.dtype))


def simulate_shared(
    system: CoupledSystem,
    motions: GroundMotion,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    drift_tolerance: float = 1e-5,
    linear: LinearVehicle | None = None,
    share_prefix: bool = True,
    schedule: str = "earthquake-free",
    solver: dfx.AbstractSolver | None = None,
    en14363_evaluation=None,
    peak_window: PeakWindow | str | None = None,
) -> tuple[SimulationResult, Float[Array, " b"]]:
    """A batch of runs of one system under several ground motions, integrated as a shared-schedule batch
    (see the module's docstring): the production path's equations and step, the rail evaluated once per
    evaluation for the whole batch.

    Arguments:
        system: the `CoupledSystem`.
        motions: a `GroundMotion` with a leading batch axis (e.g.
            `jax.tree_util.tree_map(lambda *a: jnp.stack(a), *records)`).
        t_end, dt, drift_tolerance, solver, en14363_evaluation, peak_window: as `simulate` (EN 14363's
            evaluation None by default here).
        linear: the linearised vehicle (default: `jitted_linearisation(system)`).
        share_prefix: start the batch from the earthquake-free run at the earliest step at which some
            member's motion is non-zero (`quiet_steps`) instead of the start (equal results to rounding).
        schedule: `"earthquake-free"` (default: the rail follows the wheelsets of the system's
            earthquake-free run, integrated in the batch as one more member, the same for every batch) or
            `"member"` (member 0's own: a batch of one is `simulate`'s run).

    Returns:
        (`SimulationResult` whose leaves have a leading batch axis, the schedule offsets (b,) (m): each
        member's largest distance between its wheelsets and the shared positions)."""
    if schedule not in ("earthquake-free", "member"):
        raise VbiInputError(f"expected schedule 'earthquake-free' or 'member', got {schedule!r}", field="schedule")
    dt = default_time_step(system) if dt is None else float(dt)
    t0, t_end = run_window(system, t_end, None)
    grid = StepGrid.spanning(t0, t_end, dt)
    k_start = 0
    if share_prefix and schedule == "earthquake-free":
        arrivals = np.atleast_1d(np.asarray(motions.t_start))
        k_start = min(quiet_steps(t0, dt, float(a), grid.n_steps) for a in arrivals)
    solver = ScanRungeKutta.rk4() if solver is None else solver
    return shared_production_run(
        system,
        motions,
        jitted_linearisation(system) if linear is None else linear,
        StepGrid(grid.t0, grid.dt, jnp.asarray(grid.n_steps)),
        solver,
        k_start=jnp.asarray(k_start),
        t_stop=jnp.asarray(jnp.inf),
        drift_tolerance=jnp.asarray(drift_tolerance),
        en14363=run_en14363_setup(system, dt, en14363_evaluation),
        reference=schedule == "earthquake-free",
        window=as_peak_window(peak_window),
    )
