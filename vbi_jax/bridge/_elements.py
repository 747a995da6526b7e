"""Element matrices of the 3D Euler-Bernoulli frame (NumPy) and their turn into the nodal frames.

Element axes: ex along the element, DOFs (u, v, w, rx, ry, rz) at each end. `EIy` bends in the x-z plane
(w, ry), `EIz` in the x-y plane (v, rz). Consistent mass: axial and torsion linear, flexure cubic Hermitian,
no rotary inertia of bending. The nodal frames and the deck frame are those of `vbi_jax.bridge._fe`.
SI units: N, m, kg.
"""

from __future__ import annotations

import numpy as np


def frame_stiffness(EA, GJ, EIy, EIz, L) -> np.ndarray:
    """Element stiffness (ne, 12, 12) in element axes (x along the element), DOFs (u, v, w, rx, ry, rz) x 2.

    `EIy` bends in the x-z plane (w, ry), `EIz` in the x-y plane (v, rz). Units N, m."""
    EA, GJ, EIy, EIz, L = (np.atleast_1d(np.asarray(a, float)) for a in (EA, GJ, EIy, EIz, L))
    k = np.zeros((L.size, 12, 12))
    _pair(k, (0, 6), EA / L)
    _pair(k, (3, 9), GJ / L)
    _bend(k, (1, 5, 7, 11), EIz, L, +1.0)
    _bend(k, (2, 4, 8, 10), EIy, L, -1.0)
    return k


def frame_mass(m, Im, L) -> np.ndarray:
    """Consistent element mass (ne, 12, 12): `m` kg/m, `Im` torsional kg m^2/m; no rotary inertia of bending."""
    m, Im, L = (np.atleast_1d(np.asarray(a, float)) for a in (m, Im, L))
    out = np.zeros((L.size, 12, 12))
    for idx, c in (((0, 6), m * L), ((3, 9), Im * L)):
        i, j = idx
        out[:, i, i] = out[:, j, j] = c / 3.0
        out[:, i, j] = out[:, j, i] = c / 6.0
    for idx, sg in (((1, 5, 7, 11), 1.0), ((2, 4, 8, 10), -1.0)):
        Ll = L[:, None, None]
        h = np.array(
            [
                [156, 22 * sg, 54, -13 * sg],
                [22 * sg, 4, 13 * sg, -3],
                [54, 13 * sg, 156, -22 * sg],
                [-13 * sg, -3, -22 * sg, 4],
            ],
            float,
        )
        lp = np.array([0, 1, 0, 1])  # powers of L per row/col (rotation DOFs carry L)
        block = h[None] * Ll ** (lp[None, :, None] + lp[None, None, :])
        block *= (m * L / 420.0)[:, None, None]
        out[:, np.array(idx)[:, None], np.array(idx)[None, :]] += block
    return out


def _pair(k, idx, c):
    i, j = idx
    k[:, i, i] += c
    k[:, j, j] += c
    k[:, i, j] -= c
    k[:, j, i] -= c


def _bend(k, idx, EI, L, sg):
    Ll = L[:, None, None]
    h = np.array(
        [[12, 6 * sg, -12, 6 * sg], [6 * sg, 4, -6 * sg, 2], [-12, -6 * sg, 12, -6 * sg], [6 * sg, 2, -6 * sg, 4]],
        float,
    )
    lp = np.array([0, 1, 0, 1])
    block = h[None] * Ll ** (lp[None, :, None] + lp[None, None, :]) * (EI / L**3)[:, None, None]
    k[:, np.array(idx)[:, None], np.array(idx)[None, :]] += block


def line_mass_matrix(mu: float, ey: float, ez: float, L) -> np.ndarray:
    """Consistent mass (ne, 12, 12) in element axes of a line mass `mu` (kg/m) rigidly linked at offset
    (0, ey, ez) (m) from the element axis: u_p = u_axis + rot x e, Hermitian flexure, linear axial/torsion."""
    L = np.atleast_1d(np.asarray(L, float))
    xg, wg = np.polynomial.legendre.leggauss(6)
    xi, wg = 0.5 * (xg + 1.0), 0.5 * wg
    out = np.zeros((L.size, 12, 12))
    for x, w in zip(xi, wg):
        h1, h2, h3, h4 = 1 - 3 * x**2 + 2 * x**3, x - 2 * x**2 + x**3, 3 * x**2 - 2 * x**3, -(x**2) + x**3
        d1, d2, d3, d4 = -6 * x + 6 * x**2, 1 - 4 * x + 3 * x**2, 6 * x - 6 * x**2, -2 * x + 3 * x**2
        for e, Le in enumerate(L):
            Nu = np.zeros(12)
            Nu[0], Nu[6] = 1 - x, x
            Nrx = np.zeros(12)
            Nrx[3], Nrx[9] = 1 - x, x
            Nv = np.zeros(12)
            Nv[1], Nv[5], Nv[7], Nv[11] = h1, h2 * Le, h3, h4 * Le
            Nrz = np.zeros(12)
            Nrz[1], Nrz[5], Nrz[7], Nrz[11] = d1 / Le, d2, d3 / Le, d4
            Nw = np.zeros(12)
            Nw[2], Nw[4], Nw[8], Nw[10] = h1, -h2 * Le, h3, -h4 * Le
            Nry = np.zeros(12)
            Nry[2], Nry[4], Nry[8], Nry[10] = -d1 / Le, d2, -d3 / Le, d4
            P = np.stack([Nu + Nry * ez - Nrz * ey, Nv - Nrx * ez, Nw + Nrx * ey])
            out[e] += mu * Le * w * (P.T @ P)
    return out


def _tangent_frames(psi: np.ndarray) -> np.ndarray:
    """Rows t, n, z (global components) of the deck's local frame at plan angles `psi` (rad)."""
    c, s = np.cos(psi), np.sin(psi)
    z0 = np.zeros_like(psi)
    return np.stack(
        [np.stack([c, s, z0], -1), np.stack([-s, c, z0], -1), np.stack([z0, z0, np.ones_like(psi)], -1)], -2
    )


def _element_axes(xi: np.ndarray, xj: np.ndarray, ref_y: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Element axes (ne, 3, 3) rows ex, ey, ez and lengths. Horizontal elements: ez = global Z, ey = Z x ex.
    Vertical elements need `ref_y` (the element's ey)."""
    d = xj - xi
    L = np.linalg.norm(d, axis=-1)
    ex = d / L[:, None]
    if ref_y is None:
        ez = np.broadcast_to(np.array([0.0, 0.0, 1.0]), ex.shape)
        ey = np.cross(ez, ex)
        ey /= np.linalg.norm(ey, axis=-1)[:, None]
        ez = np.cross(ex, ey)
    else:
        ey = ref_y
        ez = np.cross(ex, ey)
    return np.stack([ex, ey, ez], -2), L


def _to_nodal(k_local, axes, frames_i, frames_j) -> np.ndarray:
    """k_nodal = T^T k_local T, with T = blockdiag(axes F_i^T, axes F_i^T, axes F_j^T, axes F_j^T)."""
    ne = k_local.shape[0]
    Ti = np.einsum("eab,ecb->eac", axes, frames_i)
    Tj = np.einsum("eab,ecb->eac", axes, frames_j)
    T = np.zeros((ne, 12, 12))
    for b, Tb in enumerate((Ti, Ti, Tj, Tj)):
        T[:, 3 * b : 3 * b + 3, 3 * b : 3 * b + 3] = Tb
    return np.einsum("eji,ejk,ekl->eil", T, k_local, T)
