"""Materials and cross-sections of the bridge (set-up objects, NumPy side).

Values default to the reference bridge of `reference/bridge.md` (SI: m, kg, s, N, Pa).
"""

from __future__ import annotations

import dataclasses

from .._errors import VbiInputError, check_positive


@dataclasses.dataclass(frozen=True)
class Material:
    """Isotropic linear elastic material.

    - `youngs_modulus`: E (Pa). Default 34.5 GPa (C50 concrete, assumed).
    - `poisson_ratio`: nu (-). Default 0.2, so G = E / 2.4.
    - `density`: rho (kg/m^3). Default 2600.
    """

    youngs_modulus: float = 34.5e9
    poisson_ratio: float = 0.2
    density: float = 2600.0

    def __post_init__(self):
        object.__setattr__(self, "youngs_modulus", check_positive(self.youngs_modulus, "youngs_modulus"))
        object.__setattr__(self, "density", check_positive(self.density, "density"))
        try:
            nu = float(self.poisson_ratio)
        except (TypeError, ValueError):
            raise VbiInputError(f"expected a number, got {self.poisson_ratio!r}", field="poisson_ratio") from None
        if not (-1.0 < nu < 0.5):
            raise VbiInputError(f"expected -1 < nu < 0.5, got {nu!r}", field="poisson_ratio")
        object.__setattr__(self, "poisson_ratio", nu)

    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) (Pa)."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclasses.dataclass(frozen=True)
class DeckSection:
    """Deck cross-section (the paper's continuous prestressed box girder).

    - `area`: A (m^2), default 13.2.
    - `torsion_constant`: J (m^4), default 48.81 (paper's I_p).
    - `inertia_vertical`: I for bending in the vertical plane (m^4), default 29.87 (paper's I_yy).
    - `inertia_horizontal`: I for bending in the horizontal plane (m^4), default 205.66 (paper's I_zz).
    """

    area: float = 13.2
    torsion_constant: float = 48.81
    inertia_vertical: float = 29.87
    inertia_horizontal: float = 205.66

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_positive(getattr(self, f.name), f.name))


@dataclasses.dataclass(frozen=True)
class HollowRectangle:
    """Properties of a single-cell hollow rectangle (outer `tangential` x `radial`, wall `wall`), all in m.

    `inertia_tangential` is the I for bending that moves the section along the tangent (about the radial axis),
    `inertia_radial` the I for bending that moves it radially; `torsion_constant` is Bredt's
    J = 4 A_m^2 t / p_m.
    """

    tangential: float
    radial: float
    wall: float

    @property
    def area(self) -> float:
        b, d, t = self.tangential, self.radial, self.wall
        return b * d - (b - 2 * t) * (d - 2 * t)

    @property
    def inertia_tangential(self) -> float:
        b, d, t = self.tangential, self.radial, self.wall
        return (d * b**3 - (d - 2 * t) * (b - 2 * t) ** 3) / 12.0

    @property
    def inertia_radial(self) -> float:
        b, d, t = self.tangential, self.radial, self.wall
        return (b * d**3 - (b - 2 * t) * (d - 2 * t) ** 3) / 12.0

    @property
    def torsion_constant(self) -> float:
        b, d, t = self.tangential, self.radial, self.wall
        am = (b - t) * (d - t)
        pm = 2.0 * (b - t + d - t)
        return 4.0 * am**2 * t / pm


def hollow_rectangle(tangential: float, radial: float, wall: float) -> HollowRectangle:
    """A `HollowRectangle`, validated: positive sizes and 2 * wall < both outer dimensions (m)."""
    b = check_positive(tangential, "tangential")
    d = check_positive(radial, "radial")
    t = check_positive(wall, "wall_thickness")
    if 2 * t >= min(b, d):
        raise VbiInputError(
            f"wall thickness {t} m too large for a {b} x {d} m section (need 2 t < {min(b, d)} m)",
            field="wall_thickness",
        )
    return HollowRectangle(b, d, t)
