"""Nonlinear creep forces: Kalker's linear law saturated after Shen, Hedrick and Elkins (paper Eqs. 16-20)."""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._kalker import KalkerCoefficients

_TINY_FORCE2 = 1e-20  # N^2, keeps the norm of the creep force differentiable at zero creepage


def she_saturation(beta: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch"]:
    """Shen-Hedrick-Elkins saturation factor epsilon(beta) (paper Eq. 19), dimensionless.

    epsilon = (beta - beta^2/3 + beta^3/27) / beta for beta <= 3 (written as the polynomial
    1 - beta/3 + beta^2/27, so epsilon(0) = 1), epsilon = 1/beta for beta > 3. Both branches meet with equal
    value (1/3) and slope (-1/9) at beta = 3; a safe argument keeps the unused branch free of NaN gradients.
    """
    beta = jnp.asarray(beta, dtype=float)
    low = beta <= 3.0
    beta_high = jnp.where(low, 3.0, beta)
    return jnp.where(low, 1.0 - beta / 3.0 + beta * beta / 27.0, 1.0 / beta_high)


def smooth_positive_part(x: Float[ArrayLike, "*batch"], scale: float | Float[ArrayLike, ""]) -> Float[Array, "*batch"]:
    """x^3 / (x^2 + scale^2) for x > 0, exactly 0 for x <= 0: twice differentiable, below x by at most
    scale^2 / x for x >> scale (same units as x)."""
    x = jnp.asarray(x, dtype=float)
    p = jnp.where(x > 0.0, x, 0.0)
    return p**3 / (p * p + scale * scale)


def creep_forces(
    creepage: Float[ArrayLike, "*wheels 3"],
    normal_force: Float[ArrayLike, "*wheels"],
    coeffs: KalkerCoefficients,
    mu: float | Float[ArrayLike, "*#wheels"],  # one for all wheels (broadcast), or one each
    normal_force_smoothing: float = 1.0,
) -> Float[Array, "*wheels 3"]:
    """Saturated creep forces `(F_x, F_y, M_z)` (N, N, N m) on the **wheel**, from the creepages
    `(xi_x, xi_y, xi_spin)` (-, -, 1/m) and the normal force `normal_force` (N).

    Linear Kalker law (Kalker numbering, forces oppose the creepage):
    F_x = -f11 xi_x, F_y = -f22 xi_y - f23 xi_spin, M_z = f23 xi_y - f33 xi_spin (paper Eqs. 16-18).
    Saturation (Shen-Hedrick-Elkins, paper Eqs. 19-20 with the linear forces, errata item 3):
    beta = |(F_x, F_y)| / (mu N+), all three components multiplied by `she_saturation(beta)`, so
    |(F_x, F_y)| <= mu N+ <= mu N. N+ is a smooth positive part of the normal force (`smooth_positive_part`
    with scale `normal_force_smoothing`, N): a normal force <= 0 (wheel lifting) gives exactly zero creep
    forces. The force norm is sqrt(F_x^2 + F_y^2 + 1e-20 N^2), so gradients are finite at zero creepage.
    Broadcasts over leading wheel axes (vmappable).
    """
    xi = jnp.asarray(creepage, dtype=float)
    xi_x, xi_y, xi_sp = xi[..., 0], xi[..., 1], xi[..., 2]
    fx = -coeffs.f11 * xi_x
    fy = -coeffs.f22 * xi_y - coeffs.f23 * xi_sp
    mz = coeffs.f23 * xi_y - coeffs.f33 * xi_sp
    norm = jnp.sqrt(fx * fx + fy * fy + _TINY_FORCE2)
    limit = mu * smooth_positive_part(normal_force, normal_force_smoothing)
    # beta <= 3 <=> norm <= 3 limit; in that branch limit >= norm / 3 > 0, so the division is safe
    low = norm <= 3.0 * limit
    limit_low = jnp.where(low, limit, 1.0)
    beta_low = norm / limit_low
    eps_low = 1.0 - beta_low / 3.0 + beta_low * beta_low / 27.0
    eps_high = limit / norm  # = 1 / beta
    eps = jnp.where(low, eps_low, eps_high)
    return jnp.stack([eps * fx, eps * fy, eps * mz], axis=-1)
