"""Smooth aggregates for gradients of peak measures."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float


def ks_max(x: Float[ArrayLike, "..."], rho: float, axis: int | tuple[int, ...] | None = None) -> Float[Array, "..."]:
    """Kreisselmeier-Steinhauser smooth maximum (1/rho) ln sum exp(rho x) over `axis` (all axes if None).

    Bound: max(x) <= KS <= max(x) + ln(n)/rho, n the number of entries reduced. Computed as a shifted
    log-sum-exp, so it is stable for large rho; its gradient is the softmax weights (sum 1). Units of x.
    """
    x = jnp.asarray(x, dtype=float)
    return jax.nn.logsumexp(rho * x, axis=axis) / rho


def pnorm_max(x: Float[ArrayLike, "..."], p: float, axis: int | tuple[int, ...] | None = None) -> Float[Array, "..."]:
    """p-norm smooth maximum of |x|: (sum |x|^p)^(1/p) over `axis` (all if None).

    Bound: max|x| <= P <= n^(1/p) max|x|. Scaled by max|x| (held out of the gradient path's singular
    point by a safe denominator) so large p does not overflow; zero input gives 0.
    """
    ax = jnp.abs(jnp.asarray(x, dtype=float))
    m = jax.lax.stop_gradient(jnp.max(ax, axis=axis, keepdims=True))
    m_safe = jnp.where(m > 0, m, 1.0)
    total = jnp.sum((ax / m_safe) ** p, axis=axis, keepdims=True)
    total = jnp.where(m > 0, total, 1.0)  # keeps the gradient of total^(1/p) finite at x = 0
    out = m_safe * total ** (1.0 / p)
    out = jnp.where(m > 0, out, 0.0)
    if axis is None:
        return out.reshape(())
    return jnp.squeeze(out, axis=axis)


def smooth_exceedance(
    x: Float[ArrayLike, "..."], limit: float | Float[ArrayLike, "..."], width: float
) -> Float[Array, "..."]:
    """Sigmoid relaxation of the indicator 1[x > limit]: sigmoid((x - limit) / width), `width` in units of x.
    Equals 1/2 at the limit and is within exp(-d/width) of the indicator at a distance d from it."""
    return jax.nn.sigmoid((jnp.asarray(x, dtype=float) - limit) / width)


def smooth_abs(x: Float[ArrayLike, "..."], eps: float) -> Float[Array, "..."]:
    """sqrt(x^2 + eps^2) - eps: |x| to within eps, differentiable at 0 (units of x)."""
    x = jnp.asarray(x, dtype=float)
    return jnp.sqrt(x * x + eps * eps) - eps
