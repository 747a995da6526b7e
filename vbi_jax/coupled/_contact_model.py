"""The wheel-rail contact model's parts of the coupled field, chosen by `ContactParameters.model` (static: a
Python choice at trace time): the knife edge under the conical wheel (the paper's) or the contact from the
wheel and rail profiles' tables (`vbi_jax.vehicle.with_profile_contact`).

Both models give the tread constraint's entries of W_N at each wheel's wheelset DOFs (x, y, z, phi, psi),
its z and psi entries constant (1 and 0: what the precomputed `vbi_jax.vehicle.ContactAlgebra` takes), and
each wheel's generalised tangential forces; the deck takes the reactions (`deck_reactions`): the knife
edge's creep and flange forces at its one contact, the profile model's tread creep force (inclined with the
contact angle) and its flange's normal and creep forces summed, the forces of its wheel forces Q and P
(`vbi_jax.vehicle.ProfileTangentialForces`).

The knife edge's gap follows its own rail's lateral position, the profile model's the track centre line's,
the mean of the wheelset's two rails (its gauge rigid). On the deck the two are the same: the rails lie on
the canted track plane of a rigid deck section, so a section's rotation about the deck axis moves both in
that plane alike and their lateral modal vectors are equal (`rail_modes`' Y of the two rails; the field's
acceleration-level constraint holds to rounding with either model, tests/test_profile_bridge.py). The
deck's part of the contact Jacobian, -N + s Y with s = -(W_N's y entry), is the same expression for both.
"""

from __future__ import annotations

from ..vehicle import (
    contact_parts,
    profile_contact_parts,
    profile_tangential_wheel_forces,
    tangential_wheel_forces,
)


def is_profile(params) -> bool:
    """Whether the vehicle `params` runs the profile contact model (static)."""
    return params.contact.model == "profile"


def wheel_contact_parts(params, track, q, qd, rail, speed):
    """The tread constraint of one vehicle in its sparse form, (cols (8, 5), gap (8,) m, rate_rail (8,) m/s,
    bias (8,) m/s^2), of the vehicle's contact model.

    Arguments:
        params: the `VehicleParameters`.
        track, q, qd, rail, speed: the track, the vehicle's DOFs and rates (38,), its `RailInput` and the
            train's speed (m/s).

    Returns:
        `vbi_jax.vehicle.contact_parts`' tuple (the knife edge) or `profile_contact_parts`' (profiles)."""
    parts = profile_contact_parts if is_profile(params) else contact_parts
    return parts(params, track, q, qd, rail, speed)


def wheel_tangential_forces(params, track, q, qd, rail, speed, normal_load, kalker):
    """Each wheel's generalised tangential forces on its wheelset's DOFs (x, y, z, phi, psi), of the vehicle's
    contact model.

    Arguments:
        params, track, q, qd, rail, speed: as `wheel_contact_parts`.
        normal_load: the treads' normal forces (8,) (N) at which the creep forces saturate.
        kalker: the knife edge's Kalker coefficients (the linearised vehicle's, `LinearVehicle.kalker`); the
            profile model takes its own from its tables.

    Returns:
        (gen (8, 5) N / N m, `TangentialForces` or `ProfileTangentialForces`)."""
    if is_profile(params):
        return profile_tangential_wheel_forces(params, track, q, qd, rail, speed, normal_load)
    return tangential_wheel_forces(params, track, q, qd, rail, speed, normal_load, kalker)


def deck_reactions(params, tf):
    """The tangential forces on each wheel (N, on the wheel) that the deck takes reversed: (lateral (+ left,
    in the rail plane), normal to the track plane (+ up), longitudinal), each (..., 8).

    Arguments:
        params: the `VehicleParameters`.
        tf: `wheel_tangential_forces`' second value (batched as its callers map it).

    Returns:
        The knife edge's (creep F_y + flange, the flange's and creep force's upward parts, creep F_x), or
        the profile model's (its tread creep force's and its flange's lateral parts, their parts normal to
        the track plane, the two points' longitudinal creep forces)."""
    if is_profile(params):
        lateral = tf.tread_lateral + tf.flange
        return lateral, tf.tread_vertical + tf.flange_vertical, tf.creep[..., 0] + tf.flange_creep[..., 0]
    creep = tf.creep
    return creep[..., 1] + tf.flange, tf.vertical, creep[..., 0]
