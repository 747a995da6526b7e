"""A train of identical, dynamically independent vehicles; steady curving; linear stability (hunting)."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import VbiInputError, check_positive
from ..track import Track
from ._bodies import body_offsets
from ._dynamics import (
    ContactForces,
    RailInput,
    constrained_accelerations,
    contact_constraint,
    tangential_forces,
    vehicle_forces,
)
from ._dofs import N_DOF, N_WHEELS, WHEELSET_OF_WHEEL, WHEELSET_X, WHEELSET_Y
from ._params import VehicleParameters


class Train(eqx.Module):
    """`n_vehicles` identical vehicles (static) at a constant `spacing` (m, car-centre to car-centre) running
    at `speed` (m/s). `front_axle_arc_length` (m) is the arc length of the first vehicle's leading axle at
    t = 0 (0: it enters the deck, s = 0 at the deck start). Vehicle j = 0 is the front one."""

    vehicle: VehicleParameters
    spacing: Float[Array, ""]
    speed: Float[Array, ""]
    front_axle_arc_length: Float[Array, ""]
    n_vehicles: int = eqx.field(static=True, default=10)

    @classmethod
    def make(
        cls,
        vehicle: VehicleParameters | None = None,
        n_vehicles: int = 10,
        spacing: float = 25.0,
        speed: float = 120.0 / 3.6,
        front_axle_arc_length: float = 0.0,
    ) -> "Train":
        """Validated constructor (defaults: 10 CRH380A-type vehicles, 25 m, 120 km/h)."""
        vehicle = VehicleParameters() if vehicle is None else vehicle
        vehicle.validate()
        if not isinstance(n_vehicles, (int, np.integer)) or n_vehicles < 1:
            raise VbiInputError(f"expected an integer >= 1, got {n_vehicles!r}", source="Train", field="n_vehicles")
        spacing = check_positive(spacing, "spacing", source="Train")
        check_speed(speed, "Train")
        if n_vehicles > 1 and spacing < float(vehicle.vehicle_length):
            raise VbiInputError(
                f"spacing {spacing} m is shorter than the vehicle length {float(vehicle.vehicle_length)} m",
                source="Train",
                field="spacing",
            )
        return cls(
            vehicle,
            jnp.asarray(spacing),
            jnp.asarray(float(speed)),
            jnp.asarray(float(front_axle_arc_length)),
            int(n_vehicles),
        )


def check_speed(speed, source: str) -> float:
    """Raise `VbiInputError` unless the speed (m/s) is > 0 (creepages divide by it)."""
    return check_positive(speed, "speed", source=source)


def vehicle_arc_lengths(train: Train, t) -> Float[Array, " n"]:
    """Nominal arc length (m) of each vehicle's car-body centre at time t (s)."""
    p = train.vehicle
    front = train.front_axle_arc_length - (p.half_bogie_spacing + p.half_wheelbase)
    return front - train.spacing * jnp.arange(train.n_vehicles) + train.speed * t


def wheel_arc_lengths(train: Train, t, q: Float[Array, "n 38"] | None = None) -> Float[Array, "n 8"]:
    """Arc length (m) of every wheel's contact point, (n_vehicles, 8), at time t: nominal, plus each
    wheelset's longitudinal DOF when the states `q` are given."""
    d = body_offsets(train.vehicle)[3:][WHEELSET_OF_WHEEL]
    s = vehicle_arc_lengths(train, t)[:, None] + d[None, :]
    if q is not None:
        s = s + q[:, WHEELSET_X][:, WHEELSET_OF_WHEEL]
    return s


# ---------------------------------------------------------------------------------------- steady state

#: the largest change of a wheelset's lateral position in one Newton step of `steady_state` with the profile
#: contact model, m (a full step from the centred start lands beyond the flange's contact on S1002 / 60E1,
#: where the linearisation overshoots; the knife-edge model's steps are not limited)
PROFILE_NEWTON_STEP = 1.0e-3


def limited_newton_step(params: VehicleParameters, dz: Float[Array, "46"]) -> Float[Array, "46"]:
    """A Newton step `dz` on (q, lambda) of a steady-state solve, scaled so that no wheelset moves more than
    `PROFILE_NEWTON_STEP` laterally with the profile contact model (whose geometry is nonlinear); the
    knife-edge model's step as it is."""
    if params.contact.model != "profile":
        return dz
    return dz * jnp.minimum(1.0, PROFILE_NEWTON_STEP / jnp.max(jnp.abs(dz[WHEELSET_Y])))


def steady_state(
    params: VehicleParameters, track, speed, n_iter: int = 25, ground_acc=None
) -> tuple[Float[Array, "38"], ContactForces]:
    """Steady curving at constant `speed` (m/s) on the smooth `track` (irregularity ignored).

    q with q' = q'' = 0 solves F(q, 0) + W_N lambda = 0, g_N(q) = 0 by Newton's method on (q, lambda) (jacfwd,
    `n_iter` fixed iterations, jittable and differentiable). On a straight level track this is the static
    equilibrium under gravity.

    Arguments:
        params: the `VehicleParameters`.
        track: the `Track` (its irregularity ignored).
        speed: the constant speed (m/s).
        n_iter: the number of Newton iterations (fixed).
        ground_acc: (3,) a constant global ground acceleration (m/s^2, a quasi-static load case; heading
            reference at the car-body centre), or None for none.

    Returns:
        (q, ContactForces): the steady state q (38,) and the contact forces there."""
    rail = RailInput.smooth()
    qd0 = jnp.zeros(N_DOF)

    def residual(z):
        q, lam = z[:N_DOF], z[N_DOF:]
        F, _ = vehicle_forces(
            params, track, q, qd0, rail, speed, 0.0, ground_acc, heading_reference_s=0.0, normal_load=lam
        )
        ck = contact_constraint(params, track, q, qd0, rail, speed)
        # scale the constraint rows to forces so the Jacobian is balanced
        return jnp.concatenate([F + ck.W @ lam, 1e6 * ck.gap])

    z0 = jnp.concatenate([jnp.zeros(N_DOF), params.nominal_wheel_load * jnp.ones(N_WHEELS)])

    def step(_, z):
        r = residual(z)
        J = jax.jacfwd(residual)(z)
        return z - limited_newton_step(params, jnp.linalg.solve(J, r))

    z = jax.lax.fori_loop(0, n_iter, step, z0)
    q, lam = z[:N_DOF], z[N_DOF:]
    return q, steady_contact_forces(params, track, speed, q, lam)


def steady_contact_forces(params: VehicleParameters, track, speed, q: Float[Array, "38"], normal) -> ContactForces:
    """The wheel forces of the vehicle at rest in its frames at state `q` (m, rad) on the smooth `track` at
    `speed` (m/s) with the tread's normal forces `normal` (8,) (N): a steady state's contact forces (of
    `steady_state`, and of the linearisation's, `LinearVehicle.lateral_ref` and `vertical_ref`)."""
    rail, qd = RailInput.smooth(), jnp.zeros(N_DOF)
    gap = contact_constraint(params, track, q, qd, rail, speed).gap
    _, tf = tangential_forces(params, track, q, qd, rail, speed, normal)
    return ContactForces.assemble(params, normal, tf, gap)


def bogie_lateral_forces(cf: ContactForces) -> Float[Array, "2"]:
    """Net lateral force (N, + left) of the rails on each bogie's four wheels: creep, flange and the in-plane
    part of the normal forces (`ContactForces.lateral` summed per bogie). The track receives the opposite."""
    return jnp.stack([jnp.sum(cf.lateral[:4]), jnp.sum(cf.lateral[4:])])


# ---------------------------------------------------------------------------------------- stability


def state_derivative(params: VehicleParameters, track, y: Float[Array, "76"], speed) -> Float[Array, "76"]:
    """y' = (q', q'') on the smooth `track` without ground motion (for linearisation)."""
    q, qd = y[:N_DOF], y[N_DOF:]
    qdd, _, _ = constrained_accelerations(params, track, q, qd, RailInput.smooth(), speed, heading_reference_s=0.0)
    return jnp.concatenate([qd, qdd])


_steady_jit = jax.jit(steady_state)


@jax.jit
def _linearised(params, track, speed, q0):
    y0 = jnp.concatenate([q0, jnp.zeros(N_DOF)])
    return jax.jacfwd(lambda y: state_derivative(params, track, y, speed))(y0)


def _jit_jac(params, track, speed):
    """State matrix (76, 76) of the system linearised about steady running at `speed`."""
    q0, _ = _steady_jit(params, track, speed)
    return _linearised(params, track, speed, q0)


# the wheelsets' longitudinal modes are undamped (pitch = s / r_w: no longitudinal creep from x'), so the
# largest real part is 0 up to round-off below the critical speed; growth above this counts as unstable
_NEUTRAL = 1e-6


def max_growth_rate(params: VehicleParameters, track, speed) -> float:
    """Largest real part (1/s) of the eigenvalues of the system linearised about steady running at `speed`
    (m/s) (jax.jacfwd of the state derivative; eigenvalues with NumPy). > 0: unstable (hunting)."""
    A = np.asarray(_jit_jac(params, track, jnp.asarray(float(speed))))
    return float(np.max(np.linalg.eigvals(A).real))


def critical_hunting_speed(
    params: VehicleParameters | None = None,
    track=None,
    v_low: float = 20.0,
    v_high: float = 250.0,
    tol: float = 0.5,
) -> float:
    """Linear critical (hunting) speed, m/s, of a vehicle about steady running.

    It is the lowest speed in [v_low, v_high] at which the largest real part of the eigenvalues about steady
    running crosses zero, found by a scan then bisection. Neutral modes (the undamped longitudinal wheelset
    modes, real part 0) do not count: a growth rate above 1e-6 1/s does.

    Arguments:
        params: the `VehicleParameters` (default `VehicleParameters()`).
        track: the `Track` (default a straight smooth track).
        v_low, v_high: the speed range searched (m/s).
        tol: the width the bisection narrows the crossing to (m/s).

    Returns:
        The critical speed (m/s), a float; inf if stable up to v_high (and v_low if unstable there)."""
    params = VehicleParameters() if params is None else params
    track = Track.straight() if track is None else track
    grid = np.linspace(v_low, v_high, 12)
    rates = [max_growth_rate(params, track, v) for v in grid]
    if rates[0] > _NEUTRAL:
        return float(v_low)
    idx = next((i for i, r in enumerate(rates) if r > _NEUTRAL), None)
    if idx is None:
        return float("inf")
    lo, hi = grid[idx - 1], grid[idx]
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if max_growth_rate(params, track, mid) > _NEUTRAL:
            hi = mid
        else:
            lo = mid
    return float(0.5 * (lo + hi))
