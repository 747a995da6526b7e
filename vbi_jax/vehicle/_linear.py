"""The vehicle linearised about steady curving: the production model of the coupled runs.

In the moving trajectory frames the vehicle's DOFs stay small (mm and mrad) about the steady curving state
q_s at the train's speed, so its suspension, gravity, speed-holding and inertial forces (the centrifugal and
Coriolis terms of Eq. 10 included) are linear in (q - q_s, q') to high accuracy:

    F_body(q, q', a_g) = F_s - K (q - q_s) - C q' + sum_b S_b a_g,b,

with K = -dF/dq and C = -dF/dq' at (q_s, 0) (forward-mode Jacobians of the exact forces, so C holds the
gyroscopic terms of the moving frames), S_b the seismic load per unit ground acceleration in body b's frame,
and the mass matrix M(q_s) constant (it depends on q only through 1 - c y, a relative change of 1e-6).
What stays nonlinear is what matters: creep saturation, flange contact and the contact constraint.

`linearise_vehicle` is pure jnp: call it inside the jitted run (once per run, not per step) and the result is
differentiable with respect to the vehicle parameters and the speed (as the sensitivities need).
The linearisation's error against the exact model is checked in the tests (a second method).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..contact import KalkerCoefficients
from ._bodies import body_frame_ground_acceleration, vehicle_mass_matrix
from ._dynamics import (
    RailInput,
    _body_forces_frames,
    contact_constraint,
    kalker_nominal,
    tangential_forces,
)
from ._dofs import N_BODIES, N_DOF, N_WHEELS, SIDE_SIGN, WHEEL_ROWS
from ._params import VehicleParameters
from ._profile_contact import profile_contact_parts
from ._train import limited_newton_step


class LinearVehicle(eqx.Module):
    """One vehicle's forces linearised about steady curving (see the module docstring).

    - `q_ref` (38,): the steady curving state q_s (m, rad);
    - `force_ref` (38,): F_body(q_s, 0) without ground motion (N, N m);
    - `stiffness`, `damping` (38, 38): K = -dF/dq (N/m ...) and C = -dF/dq' (N s/m ...);
    - `mass_inverse` (38, 38): M(q_s)^-1;
    - `seismic` (38, 7, 3): generalised force per unit ground acceleration in each body's frame (kg, kg m);
    - `kalker`: the Kalker coefficients at the nominal wheel load (fixed, as in the paper; the knife edge's:
      the profile contact model takes its own from its tables);
    - `wheel_load_ref` (8,): the tread normal forces of steady curving (N), at which the first of the two
      passes of the normal-force solve saturates the creep forces (the second saturates at the first's
      result), so that steady running reproduces the self-consistent steady state.
    - `algebra`: the products of M^-1 with the constant parts of the contact Jacobian and of the linear
      forces (`ContactAlgebra`, `contact_algebra`), or None (the coupled field then forms them per call).
    - `lateral_ref`, `vertical_ref` (8,): the wheel forces Q and P of steady curving (N, `ContactForces`'
      `lateral` and `wheel_load`, `steady_contact_forces`), or None.
    """

    q_ref: Float[Array, "38"]
    force_ref: Float[Array, "38"]
    stiffness: Float[Array, "38 38"]
    damping: Float[Array, "38 38"]
    mass_inverse: Float[Array, "38 38"]
    seismic: Float[Array, "38 7 3"]
    kalker: KalkerCoefficients
    wheel_load_ref: Float[Array, "8"]
    algebra: "ContactAlgebra | None" = None
    lateral_ref: Float[Array, "8"] | None = None
    vertical_ref: Float[Array, "8"] | None = None


def linearise_vehicle(params: VehicleParameters, track, speed, q_ref: Float[Array, "38"]) -> LinearVehicle:
    """Linearise the vehicle's body forces about `q_ref` (steady curving at `speed`, m/s, on `track`)."""

    # one forward-mode Jacobian over u = [q, q', a_g] (38 + 38 + 21) rather than three: the body forces
    # appear once in the traced program (with their tangents), not three times, which halves the
    # linearisation's share of the compiled run (and more of its derivatives' programs)
    def f(u):
        return _body_forces_frames(params, track, u[:N_DOF], u[N_DOF : 2 * N_DOF], speed, u[2 * N_DOF :].reshape(7, 3))

    u0 = jnp.concatenate([q_ref, jnp.zeros(N_DOF), jnp.zeros((7, 3)).reshape(-1)])
    tangents = jnp.eye(u0.shape[0], dtype=u0.dtype)
    F0, J = jax.vmap(lambda t: jax.jvp(f, (u0,), (t,)), out_axes=(None, 1))(tangents)
    K, C, S = -J[:, :N_DOF], -J[:, N_DOF : 2 * N_DOF], J[:, 2 * N_DOF :].reshape(N_DOF, 7, 3)
    M = vehicle_mass_matrix(params, track, q_ref)
    return LinearVehicle(
        q_ref=q_ref,
        force_ref=F0,
        stiffness=K,
        damping=C,
        mass_inverse=jnp.linalg.inv(M),
        seismic=S,
        kalker=kalker_nominal(params),
        wheel_load_ref=params.nominal_wheel_load + jnp.zeros(N_WHEELS),
    )


def linear_vehicle_zeros(params: VehicleParameters) -> LinearVehicle:
    """A `LinearVehicle` with `linearise_vehicle`'s structure, shapes and dtypes, its linear forces' arrays
    zeros (its Kalker coefficients and reference wheel loads as `linearise_vehicle` gives them): what a
    program that takes a linearisation needs to be traced, without tracing the Jacobians."""
    n, z = N_DOF, jnp.zeros
    return LinearVehicle(
        q_ref=z(n),
        force_ref=z(n),
        stiffness=z((n, n)),
        damping=z((n, n)),
        mass_inverse=z((n, n)),
        seismic=z((n, N_BODIES, 3)),
        kalker=kalker_nominal(params),
        wheel_load_ref=params.nominal_wheel_load + z(N_WHEELS),
    )


def steady_state_linear(
    lin: LinearVehicle, params: VehicleParameters, track, speed, q0=None, n_iter: int = 10
) -> Float[Array, "38"]:
    """Steady curving of the linearised vehicle: `_steady_linear` without the normal forces."""
    return _steady_linear(lin, params, track, speed, q0, n_iter)[0]


def _steady_linear(lin: LinearVehicle, params: VehicleParameters, track, speed, q0=None, n_iter: int = 10):
    """(q, lambda): steady curving of the linearised vehicle (its linear body forces, the exact creep,
    flange and contact on smooth rails): Newton's method on (q, lambda) with `n_iter` fixed iterations from
    `q0` (default `lin.q_ref`). Cheap to compile: the Jacobian is of the linear forces and the 8 wheels'
    contact."""
    rail = RailInput.smooth()
    qd0 = jnp.zeros(N_DOF)
    q0 = lin.q_ref if q0 is None else q0

    def residual(z):
        q, lam = z[:N_DOF], z[N_DOF:]
        Ft, _ = tangential_forces(params, track, q, qd0, rail, speed, lam, lin.kalker)
        ck = contact_constraint(params, track, q, qd0, rail, speed)
        F = linear_body_forces(lin, q, qd0) + Ft
        return jnp.concatenate([F + ck.W @ lam, 1e6 * ck.gap])

    z0 = jnp.concatenate([q0, params.nominal_wheel_load * jnp.ones(N_WHEELS)])

    def step(_, z):
        return z - limited_newton_step(params, jnp.linalg.solve(jax.jacfwd(residual)(z), residual(z)))

    z = jax.lax.fori_loop(0, n_iter, step, z0)
    return z[:N_DOF], z[N_DOF:]


def linearised_steady_curving(params: VehicleParameters, track, speed, n_outer: int = 4):
    """(LinearVehicle, q_s): the vehicle linearised about its steady curving state q_s at `speed` (m/s) on the
    smooth `track`, found by alternating linearisation and the linear model's steady state (`n_outer` times
    from q = 0; the outer iteration is Newton's method on the exact forces, so it converges quadratically:
    the last linearisation point differs from q_s by round-off). q_s is the linear model's own equilibrium,
    so a run started there starts at rest. Pure jnp, differentiable; far cheaper to compile than Newton on
    the exact model (`steady_state`), since the exact forces' Jacobian appears once, inside a loop."""

    def outer(_, carry):
        q, _, _ = carry
        lin = linearise_vehicle(params, track, speed, q)
        q, lam = _steady_linear(lin, params, track, speed)
        return q, lam, lin

    q0 = jnp.zeros(N_DOF)
    lin0 = jax.eval_shape(lambda: linearise_vehicle(params, track, speed, q0))
    lin0 = jax.tree_util.tree_map(lambda x: jnp.zeros(x.shape, x.dtype), lin0)
    q, lam, lin = jax.lax.fori_loop(0, n_outer, outer, (q0, jnp.zeros(N_WHEELS), lin0))
    return eqx.tree_at(lambda m: m.wheel_load_ref, lin, lam), q


def linear_body_forces(
    lin: LinearVehicle,
    q: Float[Array, "38"],
    qd: Float[Array, "38"],
    ground_acc_frames: Float[Array, "7 3"] | None = None,
) -> Float[Array, "38"]:
    """F_s - K (q - q_s) - C q' + S a_g (N, N m); `ground_acc_frames` (7, 3) from
    `body_frame_ground_acceleration` (m/s^2) or None."""
    F = lin.force_ref - lin.stiffness @ (q - lin.q_ref) - lin.damping @ qd
    if ground_acc_frames is not None:
        F = F + jnp.einsum("dbi,bi->d", lin.seismic, ground_acc_frames)
    return F


class ContactAlgebra(eqx.Module):
    """What the coupled field needs of M^-1, precomputed once per run (`contact_algebra`).

    In the linearised model the contact Jacobian is W = W0 + sum_j E_j diag(d_j) (`contact_parts`): W0
    (38, 8) its constant part (conicity, wheel radius, half gauge), E_j (38, 8) the unit entries at each
    wheel's wheelset DOF j of the three that vary (`VARYING_ENTRIES`: x, y, phi) and d_j (8,) their state
    and rail dependent parts (the irregularity slope, the roll's tilt of the normal, the contact point's arm). So

        M^-1 W = P0 + sum_j P_j diag(d_j),
        W^T M^-1 W = A + sum_j (B_j diag(d_j) + diag(d_j) B_j^T) + sum_jl diag(d_j) C_jl diag(d_l),

    with P0 = M^-1 W0, P_j = M^-1 E_j, A = W0^T P0, B_j = W0^T P_j, C_jl = E_j^T P_l (units of M^-1).
    M is block diagonal per body (paper Eq. 8, `vehicle_mass_matrix`) and a wheel's column of W has entries
    only at its wheelset's DOFs, so W^T M^-1 W is block diagonal per wheelset: A, B_j and C_jl are kept as
    their four 2 x 2 wheelset blocks (the other entries are zero).

    - `w0` (38, 8): W0 (m/m, m/rad); `w0_varying` (3, 8): W0's entries at the varying DOFs, [j, k];
    - `p0` (38, 8); `p1` (3, 4, 38): P_j's columns per wheelset (the two wheels of a wheelset load the same
      DOFs), [j, w, :]; `a` (4, 2, 2), `b` (3, 4, 2, 2), `c` (3, 3, 4, 2, 2): the wheelset blocks of A, B_j
      and C_jl, [..., w, side, side];
    - `mi_wheel` (38, 8, 5): M^-1's columns at each wheel's wheelset DOFs (`WHEEL_ROWS`): the creep and
      flange forces act there;
    - `acc_ref` (38,): M^-1 F_s (m/s^2, rad/s^2);
    - `body_map` (97, 38): the linear body forces' accelerations, M^-1 F_body - `acc_ref` =
      [q - q_s, q', a_g (7 x 3, body frames)] @ `body_map` (rows: -(M^-1 K)^T, -(M^-1 C)^T, (M^-1 S)^T).

    The increments d are laid out (..., 3, 8), [j, k], and the products are sums of a few elementwise terms
    on the (..., 4, 2, 2) blocks: on batches of small blocks XLA runs those as one fused loop, where
    contractions (einsum) over the 3 entries become batched dots with transposes, some 5x slower.
    """

    w0: Float[Array, "38 8"]
    w0_varying: Float[Array, "3 8"]
    p0: Float[Array, "38 8"]
    p1: Float[Array, "3 4 38"]
    a: Float[Array, "4 2 2"]
    b: Float[Array, "3 4 2 2"]
    c: Float[Array, "3 3 4 2 2"]
    mi_wheel: Float[Array, "38 8 5"]
    acc_ref: Float[Array, "38"]
    body_map: Float[Array, "97 38"]

    def increments(self, cols: Float[Array, "*n 8 5"]) -> Float[Array, "*n 3 8"]:
        """d (..., 3, 8), [j, k]: the varying parts of `contact_parts`' columns `cols` (..., 8, 5)."""
        return jnp.swapaxes(cols[..., VARYING_ENTRIES], -1, -2) - self.w0_varying

    def wheelset_blocks(self, d: Float[Array, "*n 3 8"]) -> Float[Array, "*n 4 2 2"]:
        """W^T M^-1 W's wheelset blocks (..., 4, 2, 2), [w, side, side], for the increments `d` (..., 3, 8)."""
        dw = d.reshape(d.shape[:-1] + (4, 2))  # (..., 3, 4, 2): [j, w, side]
        out = self.a
        for j in range(len(VARYING_ENTRIES)):
            # B_j diag(d_j) + diag(d_j) (B_j^T + sum_l C_jl diag(d_l))
            right = jnp.swapaxes(self.b[j], -1, -2) + sum(
                self.c[j, l] * dw[..., l, :, None, :] for l in range(len(VARYING_ENTRIES))
            )
            out = out + self.b[j] * dw[..., j, :, None, :] + dw[..., j, :, :, None] * right
        return out

    def schur_blocks(self, d: Float[Array, "*n 3 8"]) -> Float[Array, "*n 8 8"]:
        """W^T M^-1 W (..., 8, 8) for the increments `d` (..., 3, 8): `wheelset_blocks` on the diagonal."""
        return block_diagonal(self.wheelset_blocks(d))

    def transpose_product(self, X: Float[Array, "*n 38"], d: Float[Array, "*n 3 8"]) -> Float[Array, "*n 8"]:
        """W^T X (..., 8) for vectors X (..., 38) and the increments `d`."""
        Xv = X[..., _VARYING_ROWS.T]  # (..., 3, 8)
        return X @ self.w0 + sum(d[..., j, :] * Xv[..., j, :] for j in range(len(VARYING_ENTRIES)))

    def mass_weighted(self, lam: Float[Array, "*n 8"], d: Float[Array, "*n 3 8"]) -> Float[Array, "*n 38"]:
        """M^-1 W lam (..., 38) for the normal forces `lam` (..., 8) and the increments `d`."""
        dl = d * lam[..., None, :]
        per_wheelset = (dl[..., 0::2] + dl[..., 1::2]).reshape(lam.shape[:-1] + (-1,))  # (..., 12): [j, w]
        p = jnp.concatenate([self.p0.T, self.p1.reshape(-1, N_DOF)], axis=0)  # (20, 38)
        return jnp.concatenate([lam, per_wheelset], axis=-1) @ p


def block_diagonal(blocks: Float[Array, "*n 4 2 2"]) -> Float[Array, "*n 8 8"]:
    """The (..., 8, 8) matrices with the wheelset blocks `blocks` (..., 4, 2, 2) on their diagonal."""
    eye = jnp.eye(4)[:, None, :, None]  # [w, side, v, side]
    return (blocks[..., :, :, None, :] * eye).reshape(blocks.shape[:-3] + (N_WHEELS, N_WHEELS))


def wheelset_product(blocks: Float[Array, "*n 4 2 2"], y: Float[Array, "*n 8"]) -> Float[Array, "*n 8"]:
    """The block-diagonal matrices of the wheelset blocks `blocks` (..., 4, 2, 2) times `y` (..., 8)."""
    yw = y.reshape(y.shape[:-1] + (4, 1, 2))
    return jnp.sum(blocks * yw, axis=-1).reshape(y.shape)


#: the entries of W_N that vary (`contact_parts`): the x, y and phi columns of `WHEEL_ROWS`
VARYING_ENTRIES = np.array([0, 1, 3])
_VARYING_ROWS = WHEEL_ROWS[:, VARYING_ENTRIES]  # (8, 3): those DOFs of each wheel's wheelset


def contact_algebra(lin: LinearVehicle, params: VehicleParameters, track) -> ContactAlgebra:
    """The `ContactAlgebra` of `lin` for the vehicle `params` on `track` (its half gauge). Pure jnp:
    differentiable with respect to the vehicle parameters and the speed through `lin`. With the profile
    contact model W0 is its W_N at the centred pose (`profile_centred_columns`)."""
    sig = jnp.asarray(SIDE_SIGN)
    lam, r0, b = params.contact.conicity, params.wheel_radius, track.half_gauge
    z = 0.0 * sig
    # W0's entries at (x, y, z, phi, psi): `contact_parts`' columns at u = phi = 0 on smooth rails
    cols0 = jnp.stack([z, -sig * lam + z, 1.0 + z, sig * (b - lam * r0), z], axis=1)
    if params.contact.model == "profile":  # its W_N at the centred pose (`profile_centred_columns`)
        cols0 = profile_centred_columns(params, track)
    rows = jnp.asarray(WHEEL_ROWS)
    k = jnp.arange(N_WHEELS)
    w0 = jnp.zeros((N_DOF, N_WHEELS)).at[rows, k[:, None]].set(cols0)
    Mi = lin.mass_inverse
    p0 = Mi @ w0
    vr = jnp.asarray(_VARYING_ROWS.T)  # (3, 8)
    p1 = jnp.moveaxis(Mi[:, vr], 0, -1)  # (3, 8, 38): P_j's columns, [j, k, :]
    body_map = jnp.concatenate(
        [-(Mi @ lin.stiffness).T, -(Mi @ lin.damping).T, jnp.einsum("de,ebi->bid", Mi, lin.seismic).reshape(-1, N_DOF)],
        axis=0,
    )
    return ContactAlgebra(
        w0=w0,
        w0_varying=cols0[:, VARYING_ENTRIES].T,
        p0=p0,
        p1=p1[:, ::2],
        a=_wheelset_diagonal(w0.T @ p0),
        b=_wheelset_diagonal(jnp.swapaxes(p0[vr], -1, -2)),
        c=_wheelset_diagonal(Mi[vr[:, None, :, None], vr[None, :, None, :]]),  # M^-1 at (row_j(k), row_l(i))
        mi_wheel=Mi[:, rows],
        acc_ref=Mi @ lin.force_ref,
        body_map=body_map,
    )


def _wheelset_diagonal(x: Float[Array, "*j 8 8"]) -> Float[Array, "*j 4 2 2"]:
    """The four 2 x 2 wheelset blocks on the diagonal of (..., 8, 8) matrices."""
    xw = x.reshape(x.shape[:-2] + (4, 2, 4, 2))
    w = jnp.arange(4)
    return jnp.moveaxis(xw[..., w, :, w, :], 0, -3)


def profile_centred_columns(params: VehicleParameters, track) -> Float[Array, "8 5"]:
    """W0's entries of the profile contact model (`ContactParameters.model = "profile"`): its W_N at each
    wheel's wheelset DOFs (x, y, z, phi, psi) at the centred pose, the wheelset at u = 0 and phi = 0 on
    smooth rails (`profile_contact_parts`). Its z and psi entries, 1 and 0, are those of every state, so
    that `ContactAlgebra.increments` holds the state-dependent parts of the x, y and phi entries.

    Arguments:
        params: the `VehicleParameters` with the profile contact model's tables.
        track: the `Track`.

    Returns:
        The entries (8, 5) (m/m, m/rad)."""
    zero = jnp.zeros(N_DOF)
    return profile_contact_parts(params, track, zero, zero, RailInput.smooth(), 0.0)[0]


__all__ = [
    "ContactAlgebra",
    "LinearVehicle",
    "contact_algebra",
    "body_frame_ground_acceleration",
    "linear_body_forces",
    "linearise_vehicle",
    "linearised_steady_curving",
    "profile_centred_columns",
    "steady_state_linear",
    "wheelset_product",
]
