"""Kalker's linear creep coefficients (Kalker 1990, Table E.3, nu = 0.25)."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from .._errors import VbiInputError
from ._hertz import hertz_ellipse
from ._params import ContactParameters

# Rows: a/b = 0.1 ... 1.0, then b/a = 0.9 ... 0.1. Columns: C11, C22, C23, C33 (Kalker numbering).
KALKER_TABLE_NU025 = np.array(
    [
        [3.31, 2.52, 0.473, 8.28],
        [3.37, 2.63, 0.603, 4.27],
        [3.44, 2.75, 0.715, 2.96],
        [3.53, 2.88, 0.823, 2.32],
        [3.62, 3.01, 0.929, 1.93],
        [3.72, 3.14, 1.03, 1.68],
        [3.81, 3.28, 1.14, 1.50],
        [3.91, 3.41, 1.25, 1.37],
        [4.01, 3.54, 1.36, 1.27],
        [4.12, 3.67, 1.47, 1.19],
        [4.22, 3.81, 1.59, 1.11],
        [4.36, 3.99, 1.75, 1.04],
        [4.54, 4.21, 1.95, 0.965],
        [4.78, 4.50, 2.23, 0.892],
        [5.10, 4.90, 2.62, 0.819],
        [5.57, 5.48, 3.24, 0.747],
        [6.34, 6.40, 4.32, 0.674],
        [7.78, 8.14, 6.63, 0.601],
        [11.7, 12.8, 14.6, 0.526],
    ]
)
# Table abscissa t: t = a/b for a <= b, t = 2 - b/a for a > b, so the rows sit at t = 0.1, 0.2, ..., 1.9.
_T_NODES = np.round(np.arange(1, 20) * 0.1, 12)


class KalkerCoefficients(eqx.Module):
    """Kalker's linear creep coefficients of one wheel, in **Kalker's numbering**.

    - `f11`: longitudinal, N (= G a b C11);
    - `f22`: lateral, N (= G a b C22);
    - `f23`: lateral/spin, N m (= G (a b)^(3/2) C23);
    - `f33`: spin, N m^2 (= G (a b)^2 C33).

    The paper's Eq. (18) uses another numbering; see `to_paper_numbering`.
    """

    f11: Float[Array, "*wheels"]
    f22: Float[Array, "*wheels"]
    f23: Float[Array, "*wheels"]
    f33: Float[Array, "*wheels"]


def _ratio_abscissa(a, b):
    return jnp.where(a <= b, a / b, 2.0 - b / a)


def kalker_table_values(a_over_b: Float[ArrayLike, "*batch"]) -> Float[Array, "*batch 4"]:
    """Kalker's (C11, C22, C23, C33) for nu = 0.25 at the semi-axis ratio a/b (a along rolling), by linear
    interpolation of Kalker's table (exact at its rows; clamped to the end rows outside 0.1 <= a/b <= 10)."""
    g = jnp.asarray(a_over_b, dtype=float)
    t = _ratio_abscissa(g, jnp.ones_like(g))
    nodes = jnp.asarray(_T_NODES)
    table = jnp.asarray(KALKER_TABLE_NU025)
    return jnp.stack([jnp.interp(t, nodes, table[:, j]) for j in range(4)], axis=-1)


def _check_nu(nu, source):
    if isinstance(nu, jax.core.Tracer):
        return
    values = np.asarray(nu, dtype=float)
    if not np.all(np.abs(values - 0.25) < 1e-6):
        raise VbiInputError(
            f"Kalker's table is built in for nu = 0.25 only, got nu = {values!r}", source=source, field="nu"
        )


def kalker_coefficients(
    a: Float[ArrayLike, "*batch"],
    b: Float[ArrayLike, "*batch"],
    G: Float[ArrayLike, "*batch"],
    nu: float = 0.25,
) -> KalkerCoefficients:
    """Kalker's creep coefficients for the contact ellipse with semi-axes `a` (rolling) and `b` (lateral), m,
    and shear modulus `G`, Pa: f11 = G ab C11, f22 = G ab C22, f23 = G (ab)^(3/2) C23, f33 = G (ab)^2 C33,
    with C_ij interpolated in Kalker's table for `nu` = 0.25 (other values raise `VbiInputError`)."""
    _check_nu(nu, "kalker_coefficients")
    a = jnp.asarray(a, dtype=float)
    b = jnp.asarray(b, dtype=float)
    G = jnp.asarray(G, dtype=float)
    C = kalker_table_values(a / b)
    ab = a * b
    return KalkerCoefficients(
        f11=G * ab * C[..., 0],
        f22=G * ab * C[..., 1],
        f23=G * ab**1.5 * C[..., 2],
        f33=G * ab**2 * C[..., 3],
    )


def to_paper_numbering(k: KalkerCoefficients) -> dict[str, Float[Array, "*wheels"]]:
    """The coefficients in the paper's Eq. (18) numbering: paper f33 = Kalker f11 (longitudinal),
    paper f11 = Kalker f22 (lateral), paper f12 = Kalker f23 (lateral/spin), paper f22 = Kalker f33 (spin)."""
    return dict(f33=k.f11, f11=k.f22, f12=k.f23, f22=k.f33)


def kalker_from_load(normal_load: Float[ArrayLike, "*wheels"], params: ContactParameters) -> KalkerCoefficients:
    """Kalker coefficients for the wheel load `normal_load` (N, usually the nominal static wheel load, kept fixed
    as in the paper) with the wheel, rail and steel of `params`: `hertz_ellipse` then `kalker_coefficients`."""
    a, b = hertz_ellipse(normal_load, params.wheel_radius, params.rail_crown_radius, params.E, params.nu)
    return kalker_coefficients(a, b, params.G, params.nu)
