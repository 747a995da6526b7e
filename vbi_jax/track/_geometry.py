"""Track geometry: plan curvature, cant and gauge."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from .._constants import GRAVITY
from .._errors import VbiInputError, check_positive
from ._irregularity import Irregularity


class Track(eqx.Module):
    """A track of constant plan curvature with cant and (optionally) irregularities.

    **Fields**:

    - `curvature`: plan curvature, 1/m, signed: + when the track turns left (centre of curvature on the +n
      side), 0 straight.
    - `cant`: cant angle, rad, >= 0: the **outer** rail (the right rail of a left-hand curve) is raised, so
      the track plane is rolled towards the centre of curvature [0.105, paper Section 3.1].
    - `half_gauge`: half the distance b between the contact points on the two rails, m [0.75].
    - `irregularity`: an `Irregularity` sample, or None for a perfect track.
    """

    curvature: float | Float[Array, ""] = 0.0
    cant: float | Float[Array, ""] = 0.105
    half_gauge: float | Float[Array, ""] = 0.75
    irregularity: Irregularity | None = None

    @classmethod
    def curve(
        cls,
        radius: float = 750.0,
        cant: float = 0.105,
        half_gauge: float = 0.75,
        irregularity: Irregularity | None = None,
        turns: str = "left",
    ) -> "Track":
        """A curve of plan `radius` (m, > 0) turning `turns` = "left" (curvature + 1/radius) or "right"
        (curvature - 1/radius), with `cant` (rad) and `half_gauge` (m)."""
        radius = check_positive(radius, "radius", source="Track.curve")
        if turns not in ("left", "right"):
            raise VbiInputError(f"expected 'left' or 'right', got {turns!r}", source="Track.curve", field="turns")
        sign = 1.0 if turns == "left" else -1.0
        # array leaves: one compiled function serves every curvature, cant and gauge
        return cls(
            jnp.asarray(sign / radius), jnp.asarray(float(cant)), jnp.asarray(float(half_gauge)), irregularity
        ).validate("Track.curve")

    @classmethod
    def straight(cls, half_gauge: float = 0.75, irregularity: Irregularity | None = None, cant: float = 0.0) -> "Track":
        """A straight track (curvature 0), by default without cant."""
        return cls(jnp.asarray(0.0), jnp.asarray(float(cant)), jnp.asarray(float(half_gauge)), irregularity).validate(
            "Track.straight"
        )

    @property
    def radius(self) -> Float[Array, ""]:
        """Plan radius 1/|curvature|, m (inf for a straight track)."""
        k = jnp.abs(jnp.asarray(self.curvature, dtype=float))
        return jnp.where(k > 0, 1.0 / jnp.where(k > 0, k, 1.0), jnp.inf)

    def smooth(self) -> "Track":
        """The same curve, cant and gauge without irregularities (the rails steady curving is solved on)."""
        return dataclasses.replace(self, irregularity=None)

    def validate(self, source: str = "Track") -> "Track":
        """Raise `VbiInputError` for non-physical values; return `self`."""
        check_positive(self.half_gauge, "half_gauge", source=source)
        cant = float(self.cant)
        if not (0.0 <= cant < 0.3):
            raise VbiInputError(f"expected a cant angle in [0, 0.3) rad, got {cant!r}", source=source, field="cant")
        k = float(self.curvature)
        if not abs(k) < 0.05:
            raise VbiInputError(
                f"expected |curvature| < 0.05 1/m (radius > 20 m), got {k!r}", source=source, field="curvature"
            )
        return self


def balance_speed(track: Track, g: float = GRAVITY) -> Float[Array, ""]:
    """Speed, m/s, at which the cant balances the centripetal acceleration: sqrt(g R tan(cant)), R = 1/|curvature|.

    Arguments:
        track: the `Track` (its `curvature`, 1/m, and `cant`, rad).
        g: the gravitational acceleration (m/s^2; default `vbi_jax.GRAVITY`).

    Returns:
        The balance speed (m/s), a scalar JAX array (inf on a straight track with cant, 0 without)."""
    k = jnp.abs(jnp.asarray(track.curvature, dtype=float))
    k_safe = jnp.where(k > 0, k, 1.0)
    v2 = g * jnp.tan(jnp.asarray(track.cant, dtype=float)) / k_safe
    return jnp.where(k > 0, jnp.sqrt(v2), jnp.where(v2 > 0, jnp.inf, 0.0))


def unbalanced_acceleration(
    track: Track, speed: Float[ArrayLike, "*batch"], g: float = GRAVITY
) -> Float[Array, "*batch"]:
    """Quasi-static lateral acceleration in the track plane, m/s^2, towards the outside of the curve.

    It is v^2 |curvature| cos(cant) - g sin(cant) (> 0 above the balance speed, cant deficiency).

    Arguments:
        track: the `Track` (its `curvature`, 1/m, and `cant`, rad).
        speed: the speed v (m/s), a scalar or an array of any shape.
        g: the gravitational acceleration (m/s^2; default `vbi_jax.GRAVITY`).

    Returns:
        The unbalanced acceleration (m/s^2), a JAX array of the shape of `speed`."""
    v = jnp.asarray(speed, dtype=float)
    c = jnp.asarray(track.cant, dtype=float)
    return v * v * jnp.abs(jnp.asarray(track.curvature, dtype=float)) * jnp.cos(c) - g * jnp.sin(c)
