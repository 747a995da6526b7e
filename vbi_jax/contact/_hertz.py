"""Hertz contact ellipse between a wheel and a rail head."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import ArrayLike, Float, Array

_AGM_STEPS = 12
_BISECTION_STEPS = 64
_K_MIN = 1e-3  # smallest minor/major axis ratio searched (curvature ratio about 1e5)


def _complete_elliptic(m):
    """Complete elliptic integrals K(m), E(m) (parameter m = e^2) by the arithmetic-geometric mean."""

    def step(n, carry):
        a, b, csum = carry
        c = 0.5 * (a - b)
        # c_{n+1}^2 enters with the weight 2^n
        return 0.5 * (a + b), jnp.sqrt(a * b), csum + 2.0**n * c * c

    a, _, csum = jax.lax.fori_loop(0, _AGM_STEPS, step, (jnp.ones_like(m), jnp.sqrt(1.0 - m), 0.5 * m))
    K = jnp.pi / (2.0 * a)
    return K, K * (1.0 - csum)


def _k_minus_e_over_m(m):
    """(K(m) - E(m)) / m, accurate down to m = 0 (limit pi/4)."""
    small = m < 1e-4
    m_big = jnp.where(small, 0.5, m)
    K, E = _complete_elliptic(m_big)
    series = 0.25 * jnp.pi * (1.0 + 3.0 * m / 8.0 + 15.0 * m * m / 64.0)
    return jnp.where(small, series, (K - E) / m_big)


def _curvature_ratio(k):
    """B / A (large over small relative curvature) of the ellipse with axis ratio k = minor / major."""
    m = 1.0 - k * k
    _, E = _complete_elliptic(m)
    return E / (k * k * _k_minus_e_over_m(m)) - 1.0


def _axis_ratio(rho):
    """Minor/major axis ratio k for the curvature ratio rho >= 1: bisection, then one Newton step for gradients."""
    rho0 = jax.lax.stop_gradient(rho)

    def body(_, bounds):
        lo, hi = bounds
        mid = 0.5 * (lo + hi)
        # the curvature ratio falls as k grows
        too_small = _curvature_ratio(mid) > rho0
        return jnp.where(too_small, mid, lo), jnp.where(too_small, hi, mid)

    lo, hi = jax.lax.fori_loop(0, _BISECTION_STEPS, body, (jnp.full_like(rho0, _K_MIN), jnp.ones_like(rho0)))
    k0 = 0.5 * (lo + hi)
    # implicit-function step: exact value, correct first derivative with respect to rho
    slope = jax.jvp(_curvature_ratio, (k0,), (jnp.ones_like(k0),))[1]
    return k0 - (_curvature_ratio(k0) - rho) / jax.lax.stop_gradient(slope)


def hertz_ellipse(
    normal_load: Float[ArrayLike, "*batch"],
    wheel_radius: Float[ArrayLike, "*batch"] = 0.43,
    rail_crown_radius: Float[ArrayLike, "*batch"] = 0.30,
    E: Float[ArrayLike, "*batch"] = 206e9,
    nu: Float[ArrayLike, "*batch"] = 0.25,
) -> tuple[Float[Array, "*batch"], Float[Array, "*batch"]]:
    """Semi-axes `(a, b)` (m) of the Hertz contact ellipse, `a` along the rolling direction.

    The wheel (conical tread, so flat across) curves with `wheel_radius` (m) in the rolling direction, the
    rail head with `rail_crown_radius` (m) across it (flat along it); both bodies are steel with Young's
    modulus `E` (Pa) and Poisson ratio `nu`. `normal_load` in N, > 0.

    Hertz theory (Johnson, *Contact Mechanics*, Section 4.2): with relative curvatures A = 1/(2 r_w),
    B = 1/(2 r_c), the axis ratio k = minor/major solves
    B'/A' = E(e) / (k^2 (K(e) - E(e)) / e^2) - 1 (A' <= B', e^2 = 1 - k^2), and the major semi-axis is
    major^3 = 3 N (K - E) / (2 pi E* e^2 A'), with 1/E* = 2 (1 - nu^2) / E. The eccentricity depends only
    on the radii; it is found by bisection with one final Newton step (so gradients with respect to the
    radii are exact); K and E by the arithmetic-geometric mean. Pure jnp, vmappable, differentiable.
    For equal curvatures it reduces to a = b = (3 N R* / (4 E*))^(1/3).
    """
    args = (normal_load, wheel_radius, rail_crown_radius, E, nu)
    return _hertz_ellipse(*(jnp.asarray(x, dtype=float) for x in args))


@jax.jit  # compiled once per shape: the bisection is not re-traced on every set-up call
def _hertz_ellipse(N, wheel_radius, rail_crown_radius, E, nu):
    A_roll = 0.5 / wheel_radius
    B_cross = 0.5 / rail_crown_radius
    A_small = jnp.minimum(A_roll, B_cross)
    A_large = jnp.maximum(A_roll, B_cross)
    k = _axis_ratio(A_large / A_small)
    E_star = E / (2.0 * (1.0 - nu**2))
    major = jnp.cbrt(3.0 * N * _k_minus_e_over_m(1.0 - k * k) / (2.0 * jnp.pi * E_star * A_small))
    minor = k * major
    # the major axis lies along the direction of smaller curvature
    roll_is_major = A_roll <= B_cross
    a = jnp.where(roll_is_major, major, minor)
    b = jnp.where(roll_is_major, minor, major)
    return a, b
