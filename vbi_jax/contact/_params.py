"""Wheel-rail contact parameters."""

from __future__ import annotations

import equinox as eqx
import jax
from jaxtyping import ArrayLike

from .._errors import VbiInputError, check_positive


class ContactParameters(eqx.Module):
    """Wheel-rail contact parameters (SI units).

    **Fields** (defaults in brackets):

    - `mu`: wheel-rail friction coefficient, - [0.3, a common dry-rail value; the paper leaves it open].
    - `E`: Young's modulus of wheel and rail steel, Pa [206e9].
    - `nu`: Poisson ratio of steel, - [0.25, the value of Kalker's table used here].
    - `wheel_radius`: nominal rolling radius r0, m [0.43].
    - `rail_crown_radius`: transverse crown radius of the rail head, m [0.30, UIC60].
    - `conicity`: effective wheel conicity (tread slope), - [0.05, paper Section 3.1].
    - `flange_clearance`: lateral dead zone delta before flange contact, m [9.1e-3].
    - `flange_stiffness`: lateral flange spring k_f, N/m [1.823e7].
    - `flange_smoothing`: width of the smooth corners of the flange dead zone, m [0.5e-3].
    - `normal_force_smoothing`: force scale of the smooth positive part of the normal force in the creep
      law, N [1.0].

    The shear modulus is the property `G = E / (2 (1 + nu))`, Pa.

    As in the paper, the Kalker creep coefficients are kept fixed per wheel during a simulation: they are
    computed once from the nominal static wheel load (`kalker_from_load`), not updated with the dynamic normal
    force. Only the saturation (Shen-Hedrick-Elkins) uses the dynamic normal force.

    Knife-edge rails (paper Section 3.1): the contact point does not move on the rail head, the rolling
    radius varies linearly with the lateral wheelset displacement through the conicity.
    """

    mu: float | jax.Array = 0.3
    E: float | jax.Array = 206e9
    nu: float | jax.Array = 0.25
    wheel_radius: float | jax.Array = 0.43
    rail_crown_radius: float | jax.Array = 0.30
    conicity: float | jax.Array = 0.05
    flange_clearance: float | jax.Array = 9.1e-3
    flange_stiffness: float | jax.Array = 1.823e7
    flange_smoothing: float | jax.Array = 0.5e-3
    normal_force_smoothing: float | jax.Array = 1.0

    @property
    def G(self) -> ArrayLike:
        """Shear modulus E / (2 (1 + nu)), Pa."""
        return self.E / (2.0 * (1.0 + self.nu))

    def validate(self, source: str = "ContactParameters") -> "ContactParameters":
        """Raise `VbiInputError` for non-physical values; return `self` (call before any compute)."""
        for name in (
            "mu",
            "E",
            "wheel_radius",
            "rail_crown_radius",
            "flange_stiffness",
            "flange_smoothing",
            "normal_force_smoothing",
        ):
            check_positive(getattr(self, name), name, source=source)
        check_positive(self.conicity, "conicity", source=source, allow_zero=True)
        check_positive(self.flange_clearance, "flange_clearance", source=source, allow_zero=True)
        nu = check_positive(self.nu, "nu", source=source)
        if not nu < 0.5:
            raise VbiInputError(f"expected a Poisson ratio in (0, 0.5), got {nu!r}", source=source, field="nu")
        if float(self.mu) > 2.0:
            raise VbiInputError(
                f"expected a friction coefficient <= 2 (dry steel about 0.3), got {float(self.mu)!r}",
                source=source,
                field="mu",
            )
        if float(self.conicity) > 1.0:
            raise VbiInputError(
                f"expected a conicity (tread slope) well below 1, got {float(self.conicity)!r}",
                source=source,
                field="conicity",
            )
        if float(self.flange_smoothing) > 0.5 * float(self.flange_clearance) and float(self.flange_clearance) > 0:
            raise VbiInputError(
                f"expected flange_smoothing <= flange_clearance / 2 = {0.5 * float(self.flange_clearance)!r} m "
                f"so the dead zone survives the smoothing, got {float(self.flange_smoothing)!r}",
                source=source,
                field="flange_smoothing",
            )
        return self
