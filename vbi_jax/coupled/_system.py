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
The wheel's creep and flange forces act on the deck as reactions through the rail's modal vectors. The
vehicle's contact model (the knife edge or the profiles' tables, `ContactParameters.model`) chooses the
constraint's entries, the tangential forces and the rail the lateral forces act on (`_contact_model`).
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
from ..track import TabulatedIrregularity, Track, sample_irregularity, tabulate_irregularity
from ..vehicle import (
    N_DOF,
    Train,
    VehicleParameters,
    contact_constraint,
    rail_on_embankment,
    steady_state,
    wheel_arc_lengths,
)
from ..vehicle import LinearVehicle, linear_vehicle_zeros, linearised_steady_curving, steady_contact_forces
from ..vehicle import (
    contact_algebra,
    dofs,
    frame_curvatures,
)
from ._rail import RailTable, build_rail_table, rail_table_modes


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

    Arguments:
        spec: the bridge (default the reference bridge, effective stiffness); or give `modal` directly.
        modal: the `ModalBridge` (default None: `modal_reduction(assemble_bridge(spec))` with `n_modes` or
            `f_max`).
        vehicle, n_vehicles, spacing, speed: the train (default 10 CRH380A-type vehicles, 25 m apart (m), at
            120 km/h (m/s)).
        front_axle_arc_length: the first axle's track arc length at t = 0 (m; 0 = at the deck entry; negative
            = still on the approach embankment).
        n_modes, f_max: modal truncation (f_max in Hz; default all modes up to 30 Hz).
        irregularity: `True` for a German-spectrum sample (`spectrum`, `irregularity_seed`), `False` for
            smooth rails, or an `Irregularity` object.
        irregularity_seed: the sample's seed (`sample_irregularity`).
        spectrum: the German spectrum, "low" (default) or "high" interference.
        deck_grid_step: spacing of the deck points watched for the largest deck displacement (m).
        baumgarte: constraint stabilisation rate (1/s; 60: keeps the residual gap of the 10-vehicle reference
            case below 1e-5 m; at 20 it settles near 2.5e-5 m, a sign of a small term missing from the deck part
            of the acceleration-level constraint: the peaks change by < 1e-4 between the two).
        approach_length: settling run of the first axle on the embankment before the deck (m; see
            `CoupledSystem`).
        taper_length: length over which the irregularity fades in at its start (m).
        rail_transition_length: beyond each deck end the rail's displacement blends smoothly to the
            embankment's zero over this length (m; value, slope and curvature continuous; `build_rail_table`),
            as the continuous rail does over the abutment. 3 m is about pi times the characteristic length
            (4 EI / k)^(1/4) = 0.85 m of a UIC60 rail (EI = 6.4 MN m^2) on a track support of k = 50 MN/m^2;
            0 keeps the kink of the rotating deck end, which the constrained wheel can follow only with an
            impulsive force (the residual gap then grows in proportion to 1 / `baumgarte`).

    Returns:
        The `CoupledSystem`. Raises `VbiInputError` if `modal` is not a `ModalBridge`, `baumgarte` or
        `deck_grid_step` not finite and > 0, `approach_length` or `rail_transition_length` negative, or the
        curve's radius not larger than the track's offset from the deck axis, or an invalid vehicle
        (`VehicleParameters.validate`: its contact model one of "knife-edge" and "profile", the latter with
        its tables; both run on every evaluation of the field, `vbi_jax.coupled._contact_model`).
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


def vehicle_linearisation(system: CoupledSystem) -> LinearVehicle:
    """The train's vehicle linearised about steady curving at the train's speed on the system's track.

    The linearisation is `vbi_jax.vehicle.linearise_vehicle`'s. Pure jnp: call it inside the jitted run, so it
    is differentiable with respect to the vehicle parameters and the speed.

    Arguments:
        system: the `CoupledSystem` (its train's vehicle and speed, and its track).

    Returns:
        The `LinearVehicle`, anchored at its own steady-curving equilibrium `q_ref`, with its contact algebra
        (M^-1's products with the constant contact and force matrices)."""
    return linearisation_of(*linearisation_inputs(system))


def linearisation_inputs(system: CoupledSystem) -> tuple:
    """What `vehicle_linearisation` depends on: (the vehicle, the track without its irregularities, the speed);
    steady curving is solved on smooth rails, so a program of `linearisation_of` is the same for every bridge,
    mode count, train length and irregularity sample."""
    return system.train.vehicle, system.track.smooth(), system.train.speed


def linearisation_of(vehicle: VehicleParameters, track: Track, speed) -> LinearVehicle:
    """`vehicle_linearisation` of a vehicle at `speed` (m/s) on `track` (`linearisation_inputs`)."""
    lin, q = linearised_steady_curving(vehicle, track, speed)
    # re-anchor the (same) linear forces at the linear model's own equilibrium q
    lin = eqx.tree_at(lambda m: (m.q_ref, m.force_ref), lin, (q, lin.force_ref - lin.stiffness @ (q - lin.q_ref)))
    return _completed(lin, vehicle, track, speed)


def linearisation_shape_of(vehicle: VehicleParameters, track: Track, speed) -> LinearVehicle:
    """A function with `linearisation_of`'s output structure, shapes and dtypes, a twentieth as costly to
    trace (no Jacobians, no steady-state iterations: `linear_vehicle_zeros`): for `jax.eval_shape`."""
    return _completed(linear_vehicle_zeros(vehicle), vehicle, track, speed)


def _completed(lin: LinearVehicle, vehicle: VehicleParameters, track: Track, speed) -> LinearVehicle:
    """`lin` with M^-1's products with the constant contact and force matrices, once per run (the field's
    algebra), and its steady state's wheel forces (what the check before compute reads,
    `vbi_jax.scenario.steady_curving`)."""
    cf = steady_contact_forces(vehicle, track, speed, lin.q_ref, lin.wheel_load_ref)
    return eqx.tree_at(
        lambda m: (m.algebra, m.lateral_ref, m.vertical_ref),
        lin,
        (contact_algebra(lin, vehicle, track), cf.lateral, cf.wheel_load),
        is_leaf=lambda x: x is None,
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

    for _ in range(2):  # the constraint is linear in these DOFs up to the x-column and roll's second-order terms
        qv, qvd = jax.vmap(fix)(qv, qvd, rails)
    return CoupledState(qv=qv, qv_dot=qvd, qb=jnp.zeros(m), qb_dot=jnp.zeros(m))
