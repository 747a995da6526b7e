"""The coupled train-bridge-earthquake system: the modal bridge and the train's vehicles, coupled only through
the wheel-rail normal-contact constraints at the moving contact points (paper Section 2.3, Eqs. 12-37).

**Coordinates.** Every vehicle's 38 DOFs (see `vbi_jax.vehicle`) and the bridge's modal coordinates q_B are
relative to the moving ground, so the earthquake enters as the inertial loads -m L^T a_g on the vehicles
(Eq. 9) and -Gamma a_g on the modes (Eq. 2); the embankment, rigid and moving with the ground, is the zero
of the rail motion. The track (line 1) has arc length sigma along its own centre line, sigma = 0 at the deck
entry; the deck axis arc length under a contact point is s = sigma R / (R + e) (e the track's outward offset).

**The constraint.** Wheel k of vehicle i has the gap g = W_V^T q_V + W_B^T q_B + ... (the vehicle's own part
from `vbi_jax.vehicle.contact_constraint`, the deck's part from the mode shapes of the rail's contact point,
`deck_point_modes`, projected on the canted track plane). With M_B = I (mass-normalised modes), the
acceleration-level constraint (Eq. 29, Baumgarte-stabilised) and the equations of motion give the normal
forces from one Schur complement,

    G lambda = -(W_V^T M_V^-1 F_V + W_B^T F_B + w_bar + 2 a g' + a^2 g),
    G = blockdiag_i(W_Vi^T M_Vi^-1 W_Vi) + W_B^T W_B        (8 n x 8 n),

so no matrix of the size of the whole system is ever factorised: 38 x 38 per vehicle (independent, vmapped)
and one 8n x 8n solve. w_bar holds the terms of the moving contact point, 2 v W_B'^T q_B' + v^2 W_B''^T q_B
(errata 1: W' in the damping, W'' in the stiffness term), with v each wheelset's own s-dot (errata 2).
The wheel's creep and flange forces act on the deck as reactions through the rail's modal vectors.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import VbiInputError, check_positive
from ..bridge import BridgeSpec, ModalBridge, assemble_bridge, deck_point_modes, modal_reduction
from ..ground import GroundMotion, ground_acceleration
from ..track import TabulatedIrregularity, Track, sample_irregularity, tabulate_irregularity
from ..vehicle import (
    N_DOF,
    N_WHEELS,
    Train,
    VehicleParameters,
    contact_constraint,
    rail_on_embankment,
    steady_state,
    vehicle_arc_lengths,
    vehicle_mass_matrix,
    wheel_arc_lengths,
)
from ..vehicle import LinearVehicle, body_frame_ground_acceleration, linear_body_forces, linearised_steady_curving
from ..vehicle import (
    ContactForces,
    body_forces,
    contact_algebra,
    contact_parts,
    dofs,
    frame_curvatures,
    global_to_frame,
    kalker_nominal,
    tangential_forces,
    tangential_wheel_forces,
)
from ._rail import RailTable, build_rail_table, rail_nodal_contact, rail_table_contact, rail_table_modes


class CoupledState(eqx.Module):
    """State of the coupled system: vehicle DOFs `qv`, `qv_dot` (n, 38) (m, rad, m/s, rad/s) and modal
    coordinates `qb`, `qb_dot` (m,) (m kg^1/2 for mass-normalised modes)."""

    # *b: the members of a shared-schedule batch (`simulate_shared`)
    qv: Float[Array, "*b n 38"]
    qv_dot: Float[Array, "*b n 38"]
    qb: Float[Array, "*b m"]
    qb_dot: Float[Array, "*b m"]


class CoupledSystem(eqx.Module):
    """The train, the track it runs on and the modal bridge under it. A pytree: every array is a leaf (one
    compiled function serves many parameter values); the counts (vehicles, modes, deck sample points) are
    static through the array shapes.

    - `modal`: the `ModalBridge` (mass-normalised modes, modal damping, participation Phi^T M r);
    - `train`: `vbi_jax.vehicle.Train` (vehicle parameters, count, spacing, speed, front axle position);
    - `track`: line 1 as a `vbi_jax.track.Track` (curvature 1 / (R + e), cant, irregularities);
    - `deck_scale`: R / (R + e), deck-axis arc length per track arc length (1 on a straight bridge);
    - `rail_lateral`, `rail_height`: (2,) offsets (m) of the left and right rail contact points from the
      deck axis in the deck's (n, z) section axes (track centre at -e, rail head height h, +-b along the
      canted track plane);
    - `heading_reference_s`: track arc length at which the track runs along global X (the deck midpoint);
    - `deck_grid`: (ng,) deck arc lengths at which the deck's vertical displacement is watched for peaks;
    - `baumgarte`: constraint stabilisation rate a (1/s);
    - `approach_length`: embankment run (m) of the first axle before it reaches the deck: the run starts at
      t = -approach_length / V on smooth rails, the irregularity fades in over the first 20 m, and peaks
      count from t = 0 (the first axle at the deck entry). Every vehicle thus meets the deck in the
      steady state of running on the irregular embankment.
    - `rail_table`: the rails' modal vectors fitted per deck element (`RailTable`), what the run evaluates.
    """

    modal: ModalBridge
    train: Train
    track: Track
    deck_scale: Float[Array, ""]
    rail_lateral: Float[Array, "2"]
    rail_height: Float[Array, "2"]
    heading_reference_s: Float[Array, ""]
    deck_grid: Float[Array, " ng"]
    baumgarte: Float[Array, ""]
    approach_length: Float[Array, ""]
    rail_table: RailTable

    @property
    def n_vehicles(self) -> int:
        return self.train.n_vehicles

    @property
    def n_modes(self) -> int:
        return int(self.modal.omega.shape[0])

    @property
    def track_deck_length(self):
        """Length of the deck measured along the track (m)."""
        return self.modal.length / self.deck_scale

    def start_time(self):
        """Start of the run (s, <= 0): the settling run on the approach embankment."""
        return -self.approach_length / self.train.speed

    def passage_time(self):
        """Time (s) from the first axle entering the deck to the last axle leaving it."""
        p = self.train.vehicle
        axle_span = 2.0 * (p.half_bogie_spacing + p.half_wheelbase)
        return (
            self.track_deck_length
            - self.train.front_axle_arc_length
            + self.train.spacing * (self.n_vehicles - 1)
            + axle_span
        ) / self.train.speed


def build_coupled_system(
    spec: BridgeSpec | None = None,
    *,
    modal: ModalBridge | None = None,
    vehicle: VehicleParameters | None = None,
    n_vehicles: int = 10,
    spacing: float = 25.0,
    speed: float = 120.0 / 3.6,
    front_axle_arc_length: float = 0.0,
    n_modes: int | None = None,
    f_max: float | None = 30.0,
    irregularity: bool | object = True,
    irregularity_seed: int = 0,
    spectrum: str = "low",
    deck_grid_step: float = 3.0,
    baumgarte: float = 60.0,
    approach_length: float = 60.0,
    taper_length: float = 20.0,
    rail_transition_length: float = 3.0,
) -> CoupledSystem:
    """Assemble the coupled system (set-up: FE assembly, eigen-solution, validation; NumPy, once).

    **Arguments** (SI units)

    - `spec`: the bridge (default the reference bridge, effective stiffness); or give `modal` directly;
    - `vehicle`, `n_vehicles`, `spacing` (m), `speed` (m/s): the train (default 10 CRH380A-type, 25 m,
      120 km/h); `front_axle_arc_length` (m): the first axle's track arc length at t = 0 (0 = at the deck
      entry; negative = still on the approach embankment);
    - `n_modes` / `f_max` (Hz): modal truncation (default all modes up to 30 Hz);
    - `irregularity`: `True` for a German-spectrum sample (`spectrum`, `irregularity_seed`), `False` for
      smooth rails, or an `Irregularity` object;
    - `deck_grid_step` (m): spacing of the deck points watched for the largest deck displacement;
    - `baumgarte` (1/s): constraint stabilisation rate (60: keeps the residual gap of the 10-vehicle
      reference case below 1e-5 m; at 20 it settles near 2.5e-5 m, a sign of a small term missing from the
      deck part of the acceleration-level constraint: the peaks change by < 1e-4 between the two);
    - `approach_length` (m): settling run of the first axle on the embankment before the deck (see
      `CoupledSystem`); `taper_length` (m): length over which the irregularity fades in at its start;
    - `rail_transition_length` (m): beyond each deck end the rail's displacement blends smoothly to the
      embankment's zero over this length (value, slope and curvature continuous; `build_rail_table`), as the
      continuous rail does over the abutment. 3 m is about pi times the characteristic length
      (4 EI / k)^(1/4) = 0.85 m of a UIC60 rail (EI = 6.4 MN m^2) on a track support of k = 50 MN/m^2;
      0 keeps the kink of the rotating deck end, which the constrained wheel can follow only with an
      impulsive force (the residual gap then grows in proportion to 1 / `baumgarte`).
    """
    spec = BridgeSpec() if spec is None else spec
    if modal is None:
        modal = modal_reduction(assemble_bridge(spec), n_modes=n_modes, f_max=None if n_modes is not None else f_max)
    if not isinstance(modal, ModalBridge):
        raise VbiInputError(f"expected a ModalBridge, got {type(modal).__name__}", field="modal")
    check_positive(baumgarte, "baumgarte")
    check_positive(deck_grid_step, "deck_grid_step")
    tr = spec.track
    e = float(tr.outward_offset)
    b = 0.5 * float(tr.contact_distance)
    R = float(spec.radius)
    if not math.isinf(R) and R <= e:
        raise VbiInputError(f"radius {R} m must exceed the track offset {e} m", field="radius")
    scale = 1.0 if math.isinf(R) else R / (R + e)
    probe = Train.make(
        vehicle, n_vehicles=n_vehicles, spacing=spacing, speed=speed, front_axle_arc_length=front_axle_arc_length
    )
    p = probe.vehicle
    axle_span = 2.0 * float(p.half_bogie_spacing + p.half_wheelbase)
    if isinstance(irregularity, bool):
        irr = sample_irregularity(irregularity_seed, spectrum=spectrum, half_gauge=b) if irregularity else None
    else:
        irr = irregularity
    if irr is not None and not isinstance(irr, TabulatedIrregularity):
        approach = check_positive(approach_length, "approach_length", allow_zero=True)
        irr = _tabulate_for_run(
            irr,
            float(modal.length) / scale,
            front_axle_arc_length,
            approach,
            n_vehicles,
            spacing,
            axle_span,
            taper_length,
        )
    if math.isinf(R):
        track = Track.straight(half_gauge=b, irregularity=irr, cant=tr.cant)
    else:
        track = Track.curve(radius=R + e, cant=tr.cant, half_gauge=b, irregularity=irr)
    train = Train.make(
        vehicle, n_vehicles=n_vehicles, spacing=spacing, speed=speed, front_axle_arc_length=front_axle_arc_length
    )
    alpha, _, _ = frame_curvatures(track)
    sig = np.array([1.0, -1.0])
    ca, sa = math.cos(float(alpha)), math.sin(float(alpha))
    # contact points at +-b along the canted plane's n' = ca n + sa z (see vehicle._kinematics)
    lat = -e + sig * b * ca
    hgt = float(tr.rail_height) + sig * b * sa
    length = float(modal.length)
    ng = max(int(round(length / deck_grid_step)), 2) + 1
    table = build_rail_table(
        modal, lat, hgt, float(alpha), check_positive(rail_transition_length, "rail_transition_length", allow_zero=True)
    )
    return CoupledSystem(
        modal=modal,
        train=train,
        track=track,
        deck_scale=jnp.asarray(scale),
        rail_lateral=jnp.asarray(lat),
        rail_height=jnp.asarray(hgt),
        heading_reference_s=jnp.asarray(0.5 * length / scale),
        deck_grid=jnp.linspace(0.0, length, ng),
        baumgarte=jnp.asarray(float(baumgarte)),
        approach_length=jnp.asarray(float(approach_length)),
        rail_table=table,
    )


def _tabulate_for_run(
    irr, track_deck_length, front_axle_arc_length, approach, n_vehicles, spacing, axle_span, taper_length
):
    """The irregularity tabulated once over every arc length a wheel can reach: O(1) per wheel and step."""
    front0 = front_axle_arc_length - approach
    s_lo = front0 - (n_vehicles - 1) * spacing - axle_span - 10.0
    s_hi = track_deck_length + max(0.0, -front_axle_arc_length) + (n_vehicles - 1) * spacing + axle_span + 60.0
    return tabulate_irregularity(irr, s_lo, s_hi, ds=0.05, taper_start=front0 + 1.0, taper_length=taper_length)


def with_irregularity_seed(
    system: CoupledSystem, seed: int, *, spectrum: str | None = None, taper_length: float = 20.0
) -> CoupledSystem:
    """`system` with another sample of its track irregularity (seed `seed`; spectrum as the system's unless
    given), tabulated over the same arc-length range, so the arrays keep their shapes (set-up, NumPy: no
    FE, modal or rail-table work). A system built with smooth rails gets the sample as well."""
    train = system.train
    p = train.vehicle
    old = system.track.irregularity
    spectrum = spectrum or (old.spectrum if isinstance(old, TabulatedIrregularity) else "low")
    b = float(system.track.half_gauge)
    irr = sample_irregularity(int(seed), spectrum=spectrum, half_gauge=b)
    axle_span = 2.0 * float(p.half_bogie_spacing + p.half_wheelbase)
    tab = _tabulate_for_run(
        irr,
        float(system.track_deck_length),
        float(train.front_axle_arc_length),
        float(system.approach_length),
        system.n_vehicles,
        float(train.spacing),
        axle_span,
        taper_length,
    )
    return eqx.tree_at(lambda s: s.track.irregularity, system, tab, is_leaf=lambda x: x is None)


# ------------------------------------------------------------------------------------------ the rail


class RailModes(eqx.Module):
    """Modal vectors of the rail under each wheel (n, 8, m): lateral `Y`, normal `N` (canted track plane) and
    tangential `T` displacement per unit modal coordinate, with the s-derivatives `dY`, `dN` (1/m) and
    `d2Y`, `d2N` (1/m^2) along the TRACK arc length."""

    Y: Float[Array, "n 8 m"]
    N: Float[Array, "n 8 m"]
    T: Float[Array, "n 8 m"]
    dY: Float[Array, "n 8 m"]
    dN: Float[Array, "n 8 m"]
    d2Y: Float[Array, "n 8 m"]
    d2N: Float[Array, "n 8 m"]


def rail_modes(system: CoupledSystem, sigma: Float[Array, "n 8"]) -> RailModes:
    """Rail modal vectors at the wheels' track arc lengths `sigma` (n, 8) (m), from the fitted
    `system.rail_table` (what the run uses)."""
    rail = jnp.asarray((np.asarray(dofs.SIDE_SIGN) < 0).astype(np.int32))
    return RailModes(*rail_table_modes(system.rail_table, sigma * system.deck_scale, rail, system.deck_scale))


def rail_modes_exact(system: CoupledSystem, sigma: Float[Array, "n 8"]) -> RailModes:
    """Rail modal vectors at the wheels' track arc lengths `sigma` (n, 8) (m), from the nodal mode shapes
    through `deck_point_modes` and forward-mode derivatives (the check of `rail_modes`)."""
    alpha, _, _ = frame_curvatures(system.track)
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    side = jnp.asarray(dofs.SIDE_SIGN) > 0
    lat = jnp.where(side, system.rail_lateral[0], system.rail_lateral[1])
    hgt = jnp.where(side, system.rail_height[0], system.rail_height[1])
    c = system.deck_scale

    def one(sg, lt, ht):
        def phi(x):  # x: track arc length
            return deck_point_modes(system.modal, x * c, lt, ht)

        def d1(x):
            return jax.jvp(phi, (x,), (jnp.ones_like(x),))

        (p, dp), (_, ddp) = jax.jvp(d1, (sg,), (jnp.ones_like(sg),))
        proj = lambda a: (ca * a[:, 1] + sa * a[:, 2], -sa * a[:, 1] + ca * a[:, 2])  # noqa: E731
        y0, n0 = proj(p)
        y1, n1 = proj(dp)
        y2, n2 = proj(ddp)
        return y0, n0, p[:, 0], y1, n1, y2, n2

    f = jax.vmap(jax.vmap(one, in_axes=(0, 0, 0)), in_axes=(0, None, None))
    return RailModes(*f(sigma, lat, hgt))


# ------------------------------------------------------------------------------------------ dynamics


class CoupledAux(eqx.Module):
    """What the metrics need at one time: per wheel (n, 8) the total vertical wheel force `P` (N, tread
    normal force + the flange's upward component; EN 14363's Q), the total lateral force `Q` (N, in the rail
    plane, + left; EN 14363's Y), longitudinal creep `Fx` (N), gap (m); per vehicle (n,) car-body accelerations
    (m/s^2) normal to and in the track plane (relative to steady curving, ground acceleration included)."""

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
    `vbi_jax.vehicle.ContactAlgebra`; formed here if None): the contact Jacobian varies only in its
    irregularity-slope entries x, so M^-1 W = P0 + P1 diag(x) and W^T M^-1 W = A + B diag(x) + diag(x) B^T
    + diag(x) C diag(x); the body forces' accelerations are one product with [q - q_s, q', a_g]; the creep
    and flange forces act through M^-1's 5 columns per wheel. The same equations as
    `_coupled_accelerations_reference`, reassociated (equal to round-off)."""
    if linear is None:
        return _coupled_accelerations_reference(system, t, state, motion, None)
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
    cols, gap, rate_rail, bias = jax.vmap(lambda q, qd, rail: contact_parts(params, tr, q, qd, rail, V))(qv, qvd, rails)
    x = cols[..., 0]  # (n, 8): the irregularity slopes, W's only varying entries
    qd_w = qvd[:, rows]  # (n, 8, 5)
    rate = jnp.sum(cols * qd_w, axis=-1) + rate_rail

    G_v = alg.a + alg.b * x[:, None, :] + x[:, :, None] * alg.b.T + x[:, :, None] * alg.c * x[:, None, :]  # (n, 8, 8)
    agf = jax.vmap(lambda s: body_frame_ground_acceleration(params, tr, s, ag, system.heading_reference_s))(arc)
    z = jnp.concatenate([qv - linear.q_ref, qvd, agf.reshape(n, -1)], axis=1)  # (n, 97)
    MiFb = alg.acc_ref + z @ alg.body_map
    kalker = linear.kalker
    xr = jnp.asarray(dofs.WHEEL_ROWS[:, 0])

    def w_transpose(X):  # W^T X per vehicle (n, 8)
        return X @ alg.w0 + x * X[:, xr]

    a = system.baumgarte
    stab = bias + 2.0 * a * rate + a * a * gap  # (n, 8)
    sig = jnp.asarray(dofs.SIDE_SIGN)
    lam_c = params.contact.conicity
    vw = rc.value_weights  # (n, 4, 2, 3, 14): the rows' weights in the wheels' (Y, N, T)
    w_wb = sig.reshape(4, 2)[None, :, :, None] * lam_c * vw[..., 0, :] - vw[..., 1, :]  # dg/dq_B = -N + s lam Y
    WB = jnp.einsum("nwsj,nwjm->nwsm", w_wb, rc.rows).reshape(n, N_WHEELS, -1)  # (n, 8, m)
    WBf = WB.reshape(n * N_WHEELS, -1)
    F_B0 = -2.0 * modal.zeta * modal.omega * qbd - modal.omega**2 * qb - modal.participation @ ag
    # G = blockdiag(G_v) + WB WB^T: the vehicle blocks added into the deck's part in one scatter
    iv = jnp.arange(n)
    G = (WBf @ WBf.T).reshape(n, N_WHEELS, n, N_WHEELS).at[iv, :, iv, :].add(G_v).reshape(n * N_WHEELS, -1)
    cho = jax.scipy.linalg.cho_factor(G)  # symmetric positive definite; factorised once for both passes

    def solve(normal_load):
        def forces(q, qd, rail, nl):
            return tangential_wheel_forces(params, tr, q, qd, rail, V, nl, kalker)

        gen, tf = jax.vmap(forces)(qv, qvd, rails, normal_load)  # gen (n, 8, 5) on each wheel's wheelset
        creep = tf.creep
        MiF = MiFb + jnp.einsum("dka,nka->nd", alg.mi_wheel, gen)
        lat = creep[..., 1] + tf.flange  # on the wheel, + left, in the rail plane
        # the deck takes the reactions (lateral, longitudinal creep, the flange's upward component) through
        # the rail's (Y, N, T) vectors: summed on the window rows first, then one product with the rows
        react = jnp.stack([lat, tf.flange_vertical, creep[..., 0]], axis=-1).reshape(n, 4, 2, 3)  # on (Y, N, T)
        rr = jnp.einsum("nwscj,nwsc->nwj", vw, react)  # (n, 4, 14): the reactions on the window rows
        F_B = F_B0 - rr.reshape(-1) @ rc.rows.reshape(-1, rc.rows.shape[-1])
        r = w_transpose(MiF) + stab
        rhs = r.reshape(-1) + WBf @ F_B
        lam = -jax.scipy.linalg.cho_solve(cho, rhs).reshape(n, N_WHEELS)
        qvdd = MiF + lam @ alg.p0.T + (x * lam) @ alg.p1.T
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
        Fx=tf.creep[..., 0],
        gap=gap,
        car_acc_vertical=qvdd[:, dofs.car_body_dof("z")] + ag_f[:, 2],
        car_acc_lateral=qvdd[:, dofs.car_body_dof("y")] + ag_f[:, 1],
    )
    return qvdd, qbdd, aux


def _coupled_accelerations_reference(
    system: CoupledSystem, t, state: CoupledState, motion: GroundMotion | None, linear: LinearVehicle | None = None
):
    """`coupled_accelerations` as first written (the check of the restructured production path, and the
    exact-vehicle path): (q_V'', q_B'', aux) at time t (s).

    `linear`: the vehicle linearised about steady curving (`vehicle_linearisation(system)`, the production
    model: constant mass matrix, linear suspension and inertial forces, nonlinear creep, flange and contact);
    None evaluates the exact nonlinear vehicle kinematics (mass matrix factorised per vehicle and call).

    With `linear`, the constant M^-1 is applied through the sparsity of the contact: wheel k's gap and its
    creep forces involve only its wheelset's 5 DOFs, so M^-1 W is M^-1's 5 columns per wheel times the
    wheel's 5 entries of W (and W^T M^-1 W a 5 x 5 block per wheel pair), instead of dense 38 x 38 x 8
    products."""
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

    if linear is None:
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
    else:
        Mi = linear.mass_inverse
        rows = jnp.asarray(_WHEEL_ROWS)
        cols = ck.W[:, rows, jnp.arange(N_WHEELS)[:, None]]  # (n, 8, 5): W's entries at each wheel's DOFs
        Mi_c = Mi[:, rows]  # (38, 8, 5)
        MiW = jnp.einsum("dka,nka->ndk", Mi_c, cols)
        G_v = jnp.einsum("nka,kajb,njb->nkj", cols, Mi_c[rows], cols)
        agf = jax.vmap(lambda s: body_frame_ground_acceleration(params, tr, s, ag, system.heading_reference_s))(arc)
        F_base = jax.vmap(lambda q, qd, a: linear_body_forces(linear, q, qd, a))(qv, qvd, agf)
        kalker = linear.kalker
        MiFb = jnp.einsum("de,ne->nd", Mi, F_base)
        ws = jnp.asarray(_WHEELSET_ROWS)
        Mi_ws = Mi[:, ws]  # creep and flange forces act on the wheelsets' DOFs only
        mi_tangential = lambda F: jnp.einsum("de,ne->nd", Mi_ws, F[:, ws])  # noqa: E731
        w_transpose = lambda X: jnp.einsum("nka,nka->nk", cols, X[:, rows])  # noqa: E731
    a = system.baumgarte
    stab = ck.bias + 2.0 * a * ck.rate + a * a * ck.gap  # (n, 8)
    sig = jnp.asarray(dofs.SIDE_SIGN)
    lam_c = params.contact.conicity
    WB = -rN + sig[None, :, None] * lam_c * rY  # dg/dq_B (n, 8, m)
    WBf = WB.reshape(n * N_WHEELS, -1)
    F_B0 = -2.0 * modal.zeta * modal.omega * qbd - modal.omega**2 * qb - modal.participation @ ag
    eye = jnp.eye(n)
    G = (G_v[:, :, None, :] * eye[:, None, :, None]).reshape(n * N_WHEELS, n * N_WHEELS) + WBf @ WBf.T
    cho = jax.scipy.linalg.cho_factor(G)  # symmetric positive definite; factorised once for both passes

    def solve(normal_load):
        def forces(q, qd, rail, nl):
            return tangential_forces(params, tr, q, qd, rail, V, nl, kalker)

        Ft, tf = jax.vmap(forces)(qv, qvd, rails, normal_load)
        creep = tf.creep
        MiF = MiFb + mi_tangential(Ft)
        lat = creep[..., 1] + tf.flange  # on the wheel, + left, in the rail plane
        # the deck takes the reactions: lateral, longitudinal creep, the flange's upward component
        F_B = (
            F_B0
            - jnp.einsum("nkm,nk->m", rY, lat)
            - jnp.einsum("nkm,nk->m", rT, creep[..., 0])
            - jnp.einsum("nkm,nk->m", rN, tf.flange_vertical)
        )
        r = w_transpose(MiF) + stab
        rhs = r.reshape(-1) + WBf @ F_B
        lam = -jax.scipy.linalg.cho_solve(cho, rhs).reshape(n, N_WHEELS)
        qvdd = MiF + jnp.einsum("ndk,nk->nd", MiW, lam)
        qbdd = F_B + jnp.einsum("nkm,nk->m", WB, lam)
        return qvdd, qbdd, lam, tf

    # the first pass saturates the creep at steady curving's tread loads (the linearised vehicle's), so that
    # steady running reproduces the self-consistent steady state; the exact path at the nominal load
    first = params.nominal_wheel_load if linear is None else linear.wheel_load_ref
    _, _, lam1, _ = solve(first + jnp.zeros((n, N_WHEELS)))
    qvdd, qbdd, lam, tf = solve(lam1)
    cf = jax.vmap(lambda l, t, g: ContactForces.assemble(params, l, t, g))(lam, tf, ck.gap)
    # car-body acceleration in its track frame: relative + ground (quasi-static curving terms excluded)
    Rg = jax.vmap(lambda s: global_to_frame(tr, s, system.heading_reference_s))(arc)  # (n, 3, 3)
    ag_f = jnp.einsum("nij,j->ni", Rg, ag)
    aux = CoupledAux(
        P=cf.wheel_load,
        Q=cf.lateral,
        Fx=tf.creep[..., 0],
        gap=ck.gap,
        car_acc_vertical=qvdd[:, dofs.car_body_dof("z")] + ag_f[:, 2],
        car_acc_lateral=qvdd[:, dofs.car_body_dof("y")] + ag_f[:, 1],
    )
    return qvdd, qbdd, aux


def vehicle_linearisation(system: CoupledSystem) -> LinearVehicle:
    """The train's vehicle linearised about steady curving at the train's speed on the system's track
    (`vbi_jax.vehicle.linearise_vehicle`). Pure jnp: call it inside the jitted run, so it is differentiable
    with respect to the vehicle parameters and the speed."""
    train = system.train
    lin, q = linearised_steady_curving(train.vehicle, system.track, train.speed)
    # re-anchor the (same) linear forces at the linear model's own equilibrium q
    lin = eqx.tree_at(lambda m: (m.q_ref, m.force_ref), lin, (q, lin.force_ref - lin.stiffness @ (q - lin.q_ref)))
    # M^-1's products with the constant contact and force matrices, once per run (the field's algebra)
    return eqx.tree_at(
        lambda m: m.algebra, lin, contact_algebra(lin, train.vehicle, system.track), is_leaf=lambda x: x is None
    )


@eqx.filter_jit
def initial_state(system: CoupledSystem, linear: LinearVehicle | None = None) -> CoupledState:
    """Every vehicle in steady curving at the train's speed on the curved canted embankment (the paper's
    vehicles enter the deck with this initial deformation), the bridge at rest: the steady state of
    `linear` (a `LinearVehicle`, its `q_ref`) or, if None, of the exact vehicle model (`steady_state`).

    The steady state is solved on smooth rails; then each wheelset's vertical and roll DOFs (and their rates)
    are corrected so that the contact constraint and its rate hold on the irregular rails at t = 0, so the
    run does not start with a constraint violation."""
    train = system.train
    q0 = steady_state(train.vehicle, system.track, train.speed)[0] if linear is None else linear.q_ref
    return initial_state_from(system, q0)


def initial_state_from(system: CoupledSystem, q0: Float[Array, "38"]) -> CoupledState:
    """`initial_state` from a given steady vehicle state `q0` (38,) (pure jnp, not jitted)."""
    train, tr = system.train, system.track
    params = train.vehicle
    n, m = system.n_vehicles, system.n_modes
    qv = jnp.tile(q0[None], (n, 1))
    qvd = jnp.zeros((n, N_DOF))
    sigma = wheel_arc_lengths(train, system.start_time(), qv)
    rails = jax.vmap(lambda s: rail_on_embankment(tr, s))(sigma)
    # wheelset z and phi of each of the 4 wheelsets: the 8 DOFs that make the 8 x 8 block of W_N regular
    idx = jnp.asarray(
        np.array([[dofs.wheelset_dof(w, "z"), dofs.wheelset_dof(w, "roll")] for w in range(4)]).reshape(-1)
    )

    def fix(q, qd, rail):
        ck = contact_constraint(params, tr, q, qd, rail, train.speed)
        A = ck.W[idx, :].T  # (8 wheels, 8 DOFs)
        q = q.at[idx].add(-jnp.linalg.solve(A, ck.gap))
        ck = contact_constraint(params, tr, q, qd, rail, train.speed)
        qd = qd.at[idx].add(-jnp.linalg.solve(A, ck.rate))
        return q, qd

    for _ in range(2):  # the constraint is linear in these DOFs up to the x-column terms: two passes
        qv, qvd = jax.vmap(fix)(qv, qvd, rails)
    return CoupledState(qv=qv, qv_dot=qvd, qb=jnp.zeros(m), qb_dot=jnp.zeros(m))
