"""Lateral flange contact (Lee and Cheng 2005) and knife-edge wheel-rail geometry."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._errors import VbiInputError
from ._params import ContactParameters


def flange_force(
    y_rel: Float[ArrayLike, "*batch"],
    clearance: float | Float[ArrayLike, "*#batch"] = 9.1e-3,
    stiffness: float | Float[ArrayLike, "*#batch"] = 1.823e7,
    smoothing: float | Float[ArrayLike, "*#batch"] = 0.5e-3,
) -> Float[Array, "*batch"]:
    """Lateral flange force on the wheelset, N, for its lateral displacement `y_rel` relative to the track, m.

    Dead zone then linear spring (Lee and Cheng 2005): the piecewise law is
    F_pw = -k (y - delta) for y > delta, 0 for |y| <= delta, -k (y + delta) for y < -delta,
    with delta = `clearance` (m) and k = `stiffness` (N/m). The sign is that of the **restoring** force
    (opposite to `y_rel`). Here each corner is rounded with a softplus of width w = `smoothing` (m):
    F = -k w [softplus((y - delta)/w) - softplus((-y - delta)/w)].
    Deviation bound: each softplus exceeds its ramp by log(1 + exp(-|x|)) in (0, ln 2], and the two excesses
    subtract, so |F - F_pw| < k w ln 2 everywhere (about 6.3 kN with the defaults), nearly reached at the
    corners y = +-delta; at a distance d from the nearest corner it is below k w exp(-d / w).
    F(0) = 0 exactly; F is odd and infinitely differentiable, with slope -k/2 at the corners.
    """
    y = jnp.asarray(y_rel, dtype=float)
    w = smoothing
    push = jax.nn.softplus((y - clearance) / w) - jax.nn.softplus((-y - clearance) / w)
    return -stiffness * w * push


def _side_sign(side):
    if isinstance(side, str):
        if side == "left":
            return 1.0
        if side == "right":
            return -1.0
        raise VbiInputError(f"expected 'left' or 'right' (or +1 / -1), got {side!r}", field="side")
    return jnp.asarray(side, dtype=float)


def rolling_radius(
    y_rel: Float[ArrayLike, "*batch"],
    side: str | float | Float[ArrayLike, "*#batch"],
    params: ContactParameters,
) -> Float[Array, "*batch"]:
    """Rolling radius of a wheel on a knife-edge rail, m: r0 + conicity y for the left wheel and
    r0 - conicity y for the right one, with r0 = `params.wheel_radius` and `y_rel` (m) the lateral
    displacement of the wheelset relative to the track, positive to the **left** (+n). `side` is "left" /
    "right" or +1.0 (left) / -1.0 (right), which may be an array (one entry per wheel)."""
    return params.wheel_radius + _side_sign(side) * params.conicity * jnp.asarray(y_rel, dtype=float)


def contact_angle(side: str | float | Float[ArrayLike, "*#batch"], params: ContactParameters) -> Float[Array, "*batch"]:
    """Contact angle of a wheel on a knife-edge rail, rad: the tread slope, equal to the conicity
    (small-angle), the same on both wheels. The contact normal of each wheel leans towards the track centre
    (the left wheel's normal has a -n component, the right wheel's a +n one). `side` as in `rolling_radius`;
    returned with its shape."""
    return params.conicity * jnp.ones_like(_side_sign(side))
