"""Running safety and ride comfort measures (paper Section 3; limits from the paper)."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float


@dataclasses.dataclass(frozen=True)
class SafetyLimits:
    """Limits used by the paper: derailment factor Q/P 0.8, offload factor 0.6 (both dimensionless), peak
    car-body accelerations 2.0 m/s^2 vertical and 1.5 m/s^2 lateral (radial)."""

    derailment_factor: float = 0.8
    offload_factor: float = 0.6
    car_body_acc_vertical: float = 2.0
    car_body_acc_lateral: float = 1.5


def derailment_factor(
    Q: Float[ArrayLike, "*batch"], P: Float[ArrayLike, "*batch"], p_floor: float = 1.0
) -> Float[Array, "*batch"]:
    """Derailment factor |Q| / P per wheel, from the lateral contact force Q and the vertical one P (N).
    A wheel with P <= `p_floor` (N, lifted or nearly so) is divided by `p_floor` instead: a large value,
    never inf or NaN."""
    Q = jnp.asarray(Q, dtype=float)
    P = jnp.asarray(P, dtype=float)
    return jnp.abs(Q) / jnp.where(P > p_floor, P, p_floor)


def offload_factor(P: Float[ArrayLike, "*batch"], P0: Float[ArrayLike, "*#batch"]) -> Float[Array, "*batch"]:
    """Offload factor (P0 - P) / P0 per wheel: P the dynamic vertical wheel force, P0 the static one (N,
    the nominal static wheel load, vehicle weight / 8; or the quasi-static load at speed)."""
    P0 = jnp.asarray(P0, dtype=float)
    return (P0 - jnp.asarray(P, dtype=float)) / P0


def peak_metrics(
    Q: Float[ArrayLike, "*batch"],
    P: Float[ArrayLike, "*batch"],
    P0: Float[ArrayLike, "*#batch"],  # the static wheel load: one for all wheels (broadcast) or one each
    acc_v: Float[ArrayLike, "*t"],
    acc_l: Float[ArrayLike, "*t"],
    limits: SafetyLimits = SafetyLimits(),
) -> dict[str, Float[Array, ""]]:
    """Peaks over all entries (time steps and wheels) of the safety measures.

    `Q`, `P` (N) of matching shape, e.g. (n_t, n_wheels), `P0` broadcastable to them; `acc_v`, `acc_l` car-body
    accelerations (m/s^2). Returns `derailment_factor` (max |Q|/P), `offload_factor` (max (P0 - P)/P0),
    `car_body_acc_vertical` and `car_body_acc_lateral` (max |a|), and for each the ratio to its limit in
    `limits` under the key `<name>_ratio` (> 1: the limit is exceeded).
    """
    peaks = dict(
        derailment_factor=jnp.max(derailment_factor(Q, P)),
        offload_factor=jnp.max(offload_factor(P, P0)),
        car_body_acc_vertical=jnp.max(jnp.abs(jnp.asarray(acc_v, dtype=float))),
        car_body_acc_lateral=jnp.max(jnp.abs(jnp.asarray(acc_l, dtype=float))),
    )
    for name in list(peaks):
        peaks[name + "_ratio"] = peaks[name] / getattr(limits, name)
    return peaks
