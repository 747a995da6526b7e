"""Interpolation of deck nodal DOFs to a point of the deck section at an arc length (JAX side).

One interpolation serves the mode shapes (`deck_point_modes`, the coupled solver's rail tables through
`deck_interp_element`) and displacement vectors (`BridgeModel.deck_displacement`): each chord element
interpolates in its own axes, then the result is turned into the deck frame at s. SI units: m, rad.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp


def _deck_interp(deck_dofs, deck_s, deck_psi, s, lateral, height):
    """(k, 4): (u_t, u_n, u_z, rot_t) at arc length `s` of a point at (lateral, height) on the section, for
    deck nodal DOFs `deck_dofs` (k, nd, 6) in the deck frames.

    Each chord element interpolates in its own axes (axial and torsion linear, flexure cubic Hermitian from the
    nodal rotations, rotations from the slopes), then the result is turned into the deck frame at s."""
    nd = deck_s.shape[0]
    e = jnp.clip(jnp.searchsorted(deck_s, s, side="right") - 1, 0, nd - 2)
    xi = (s - deck_s[e]) / (deck_s[e + 1] - deck_s[e])
    out = deck_interp_element(deck_dofs, deck_s, deck_psi, e, xi, lateral, height)
    inside = (s >= deck_s[0]) & (s <= deck_s[-1])
    return jnp.where(inside, out, 0.0)


def deck_interp_element(deck_dofs, deck_s, deck_psi, e, xi, lateral, height):
    """`_deck_interp` (the deck point modes at arc length s) inside chord element `e` at local coordinate `xi` in [0,
    1] (no range check)."""
    h = deck_s[e + 1] - deck_s[e]
    pi_, pj = deck_psi[e], deck_psi[e + 1]
    pc = 0.5 * (pi_ + pj)

    def to_chord(d, a):
        # nodal frame turned by a about z relative to the chord axes
        c, sn = jnp.cos(a), jnp.sin(a)
        tr = jnp.stack([c * d[:, 0] - sn * d[:, 1], sn * d[:, 0] + c * d[:, 1], d[:, 2]], -1)
        ro = jnp.stack([c * d[:, 3] - sn * d[:, 4], sn * d[:, 3] + c * d[:, 4], d[:, 5]], -1)
        return tr, ro

    ti, ri = to_chord(deck_dofs[:, e], pi_ - pc)
    tj, rj = to_chord(deck_dofs[:, e + 1], pj - pc)
    h1, h2, h3, h4 = 1 - 3 * xi**2 + 2 * xi**3, xi - 2 * xi**2 + xi**3, 3 * xi**2 - 2 * xi**3, -(xi**2) + xi**3
    d1, d2, d3, d4 = -6 * xi + 6 * xi**2, 1 - 4 * xi + 3 * xi**2, 6 * xi - 6 * xi**2, -2 * xi + 3 * xi**2
    u = (1 - xi) * ti[:, 0] + xi * tj[:, 0]
    rx = (1 - xi) * ri[:, 0] + xi * rj[:, 0]
    v = h1 * ti[:, 1] + h2 * h * ri[:, 2] + h3 * tj[:, 1] + h4 * h * rj[:, 2]
    rz = (d1 * ti[:, 1] + d3 * tj[:, 1]) / h + d2 * ri[:, 2] + d4 * rj[:, 2]
    w = h1 * ti[:, 2] - h2 * h * ri[:, 1] + h3 * tj[:, 2] - h4 * h * rj[:, 1]
    ry = -((d1 * ti[:, 2] + d3 * tj[:, 2]) / h) + d2 * ri[:, 1] + d4 * rj[:, 1]
    # chord axes -> deck frame at s (plan angle linear in s on the arc)
    a = pi_ + xi * (pj - pi_) - pc
    c, sn = jnp.cos(a), jnp.sin(a)
    ut, un = c * u + sn * v, -sn * u + c * v
    rt, rn = c * rx + sn * ry, -sn * rx + c * ry
    # rigid section: u_point = u_axis + rot x (0, lateral, height)
    return jnp.stack([ut + rn * height - rz * lateral, un - rt * height, w + rt * lateral, rt], -1)


# many arc lengths at once, for NumPy-side post-processing (BridgeModel.deck_displacement)
_deck_interp_many = eqx.filter_jit(jax.vmap(_deck_interp, in_axes=(None, None, None, 0, None, None)))
