"""The rail's modal vectors under the wheels, tabulated once per coupled system.

The rail follows the deck: per mode, its lateral and normal displacement in the canted track plane (and the
tangential one) at the contact point. The deck's FE interpolation (`deck_point_modes`) is cubic Hermite in
flexure but linear in torsion inside each chord element, so the rail's vertical displacement w + e theta_t
(e the rail's offset from the deck axis) has a kink at every deck node. A wheel held on the rail by a
kinematic constraint can follow a kink only with an impulsive contact force: the constraint drifts at each
node crossing, in proportion to 1 / (Baumgarte rate). The continuous rail has no such kinks, so the run
replaces the twist's linear interpolation by the C2 cubic spline through the same nodal twists (not-a-knot
ends); the flexural part keeps the FE interpolant exactly (fitted per element by a polynomial of degree 5:
it is cubic times the cosine and sine of a plan angle that turns by h / R inside the element, a fit error
of order (h / R)^4, below 1e-10 relative on the reference bridge). Smooth transitions beyond the deck ends
follow (`build_rail_table`). The run evaluates the polynomials and their two arc-length derivatives at all
wheels at once: one row gather and a small contraction per wheel (`rail_table_contact`). The production
field evaluates the same table in nodal space (`NodalRail`, `rail_nodal_contact`): each element's
coefficients are a fixed linear map of 14 nodal rows, shared by every element of equal length and turn, so a
wheelset gathers 14 rows instead of its two wheels' 2 x 6 x 3.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from scipy.interpolate import CubicSpline

from ..bridge import ModalBridge, deck_interp_element

_DEGREE = 5
_N_FIT = 10


class RailTable(eqx.Module):
    """Piecewise polynomials of the rail contact point's modal displacement, per deck element.

    - `deck_s`: (ne + 1,) element end arc lengths along the deck axis (m), the rail transitions beyond the
      deck ends included;
    - `inv_h`: (ne,) 1 / element length (1/m);
    - `coeffs`: (2 ne, 6, 3 m): per element and rail (row 2 e + r, rail r = 0 left, 1 right), power of the
      local coordinate xi in [0, 1] (0..5), then component (lateral Y and normal N in the canted track plane,
      tangential T) and mode (m per unit modal coordinate), flattened component-major;
    - `inv_cell`, `cell_element`: a uniform grid of cells no longer than half the shortest element, and the
      element at each cell's start, so the element under a wheel is found in O(1) (one lookup and one
      comparison) instead of by a search;
    - `nodal`: the same table in nodal space (`NodalRail`), what the coupled field evaluates.
    """

    deck_s: Float[Array, " ne1"]
    inv_h: Float[Array, " ne"]
    coeffs: Float[Array, "ne2 6 cm"]
    inv_cell: Float[Array, ""]
    cell_element: Int[Array, " nc"]
    nodal: "NodalRail"


class NodalRail(eqx.Module):
    """The same table in nodal space, what the coupled field evaluates (`rail_nodal_contact`): element e's
    coefficients are linear in the 14 nodal rows of its window (the 6 deck DOFs at its two end nodes, then
    the twist spline's second derivatives there; the transitions use the end element's window),

        coeffs[e, rail] = weights[weight_class[e], rail] @ windows[e]      (6 powers x 3 components x m),

    and elements of equal length and plan-angle turn share their weights, so the field gathers 14 rows per
    WHEELSET (both wheels on one element) instead of 2 x 6 x 3 per wheelset, from a table 14 / 36 the size.

    - `windows` (ne, 14, m): per element, its window's nodal rows (m per unit modal coordinate; 1/m^2 for
      the second derivatives);
    - `weights` (nw, 2, 6, 3, 14): per weight class and rail (0 left, 1 right), power of xi, component (Y, N,
      T) and window row;
    - `weight_class` (ne,): each element's class;
    - `node_jumps` (ne + 1, 12, m): per node, the jumps of the rails' (Y, N) modal slope, curvature and
      third derivative along the deck arc length from the element before the node to the one after it
      (rows: derivative 1-3, then left Y, left N, right Y, right N; m^-(j-1) per unit modal coordinate;
      at the table's two ends, from and to zero). The interpolant is continuous in value only: on the
      curved deck its slope jumps by up to 0.3 % of a mode's slope at a node (adjacent elements' chord
      frames), its curvature as the FE bending interpolant's. Shared-schedule batches need them for a member
      whose wheel lies across a node from its shared position (`rail_node_jumps`).
    """

    windows: Float[Array, "ne 14 m"]
    weights: Float[Array, "nw 2 6 3 14"]
    weight_class: Int[Array, " ne"]
    node_jumps: Float[Array, "ne1 12 m"]


def _transition(p0, p1, p2, h, entry: bool):
    """Quintic coefficients (6, ...) in xi in [0, 1] over a transition of length h (m) joining zero (value,
    slope, curvature) to the deck end's (p0, p1, p2) (per unit deck arc length): at xi = 1 for the entry
    side, at xi = 0 for the exit side."""
    d0, d1, d2 = p0, p1 * h, p2 * h * h
    if entry:  # c0 = c1 = c2 = 0; c3 + c4 + c5 = d0, 3 c3 + 4 c4 + 5 c5 = d1, 6 c3 + 12 c4 + 20 c5 = d2
        c3 = 10 * d0 - 4 * d1 + 0.5 * d2
        c4 = -15 * d0 + 7 * d1 - d2
        c5 = 6 * d0 - 3 * d1 + 0.5 * d2
        z = np.zeros_like(d0)
        return np.stack([z, z, z, c3, c4, c5])
    # exit: q(xi) = mirror of the entry polynomial with the slope sign turned
    e = _transition(p0, -p1, p2, h, True)  # in eta = 1 - xi
    # expand sum_k e_k (1 - xi)^k in powers of xi
    from math import comb

    out = np.zeros_like(e)
    for k in range(6):
        for j in range(k + 1):
            out[j] += e[k] * comb(k, j) * (-1) ** j
    return out


@jax.jit
def _deck_points(deck_dofs, deck_s, deck_psi, xi, lateral, height):
    """The FE interpolant (`deck_interp_element`) of the point (`lateral`, `height`) (m) of the deck section
    for the mode shapes `deck_dofs` (m', nd, 6) at the local coordinates `xi` (k,) of every element: (ne, k,
    m', 4). The arrays are arguments, not constants of the program, so that one compiled program (in the
    persistent cache) serves every bridge of the same size: the modes differ in their last bits between
    two solves of the same model."""
    elements = jnp.arange(deck_s.shape[0] - 1)
    point = lambda e, x: deck_interp_element(deck_dofs, deck_s, deck_psi, e, x, lateral, height)  # noqa: E731
    return jax.vmap(jax.vmap(point, in_axes=(None, 0)), in_axes=(0, None))(elements, xi)


def _fit_deck(modal: ModalBridge, deck_dofs, rail_lateral, rail_height, cant_angle):
    """The degree-5 fit per element of the FE interpolant (Y, N, T) of the rail contact point for the mode
    shapes `deck_dofs` (m', nd, 6): (ne, 2 rails, 6 powers, 3, m')."""
    deck_s = np.asarray(modal.deck_s)
    ne = deck_s.size - 1
    ca, sa = float(np.cos(cant_angle)), float(np.sin(cant_angle))
    xi = 0.5 - 0.5 * np.cos(np.pi * (np.arange(_N_FIT) + 0.5) / _N_FIT)  # Chebyshev points in (0, 1)
    V = np.vander(xi, _DEGREE + 1, increasing=True)  # (N_FIT, 6)
    out = []
    for r in range(2):
        lt, ht = float(rail_lateral[r]), float(rail_height[r])
        p = np.asarray(_deck_points(deck_dofs, modal.deck_s, modal.deck_psi, xi, lt, ht))  # (ne, N_FIT, m, 4)
        comps = np.stack([ca * p[..., 1] + sa * p[..., 2], -sa * p[..., 1] + ca * p[..., 2], p[..., 0]], -1)
        cf, *_ = np.linalg.lstsq(V, np.moveaxis(comps, 1, 0).reshape(_N_FIT, -1), rcond=None)
        out.append(np.moveaxis(cf.reshape(_DEGREE + 1, ne, -1, 3), 1, 0).transpose(0, 1, 3, 2))  # (ne, 6, 3, m)
    return np.stack(out, axis=1)


def _levers(rail_lateral, rail_height, cant_angle):
    """(2, 3): the rails' (Y, N, T) displacement per unit deck twist (m/rad): a twist theta moves the rail by
    (-h theta, e theta) in (n, z), projected on the canted plane."""
    ca, sa = float(np.cos(cant_angle)), float(np.sin(cant_angle))
    return np.array(
        [
            [-ca * float(ht) + sa * float(lt), sa * float(ht) + ca * float(lt), 0.0]
            for lt, ht in zip(rail_lateral, rail_height)
        ]
    )


def _ends(c, x):
    """Value and two derivatives in xi of the polynomial c (6, ...) at xi = x."""
    k = np.arange(_DEGREE + 1).reshape((-1,) + (1,) * (c.ndim - 1))
    v = np.sum(c * x**k, 0)
    d1 = np.sum(np.where(k >= 1, c * k * x ** np.maximum(k - 1, 0), 0.0), 0)
    d2 = np.sum(np.where(k >= 2, c * k * (k - 1) * x ** np.maximum(k - 2, 0), 0.0), 0)
    return v, d1, d2


def _with_transitions(coeffs, deck_s, lt):
    """`coeffs` (ne, 2, 6, 3, ...) with the entry and exit transitions of length `lt` (m) added (linear in
    the first and last element's coefficients, whatever the trailing axes hold)."""
    h0, h1 = deck_s[1] - deck_s[0], deck_s[-1] - deck_s[-2]
    first, last = np.moveaxis(coeffs[0], 1, 0), np.moveaxis(coeffs[-1], 1, 0)  # (6, 2, 3, ...)
    v0, a0, b0 = _ends(first, 0.0)
    v1, a1, b1 = _ends(last, 1.0)
    entry = np.moveaxis(_transition(v0, a0 / h0, b0 / h0**2, lt, True), 0, 1)
    exit_ = np.moveaxis(_transition(v1, a1 / h1, b1 / h1**2, lt, False), 0, 1)
    return np.concatenate([entry[None], coeffs, exit_[None]], 0)


def _nodal_rail(
    modal: ModalBridge, rail_lateral, rail_height, cant_angle, transition_length, coeffs, deck_s_ext, tol: float = 1e-13
) -> NodalRail:
    """The table `coeffs` (ne', 2, 6, 3, m) on the element ends `deck_s_ext` (ne' + 1,) (m, the transitions
    included) in nodal space (`NodalRail`), built by the same fit applied to unit nodal mode shapes; checked
    against `coeffs` (relative `tol`)."""
    deck_s = np.asarray(modal.deck_s)
    nd, ne = deck_s.size, deck_s.size - 1
    h = np.diff(deck_s)
    modes = np.asarray(modal.deck_modes)  # (m, nd, 6)
    # unit shapes: pseudo-mode j < 6 is DOF j at the even nodes, j >= 6 DOF j - 6 at the odd nodes, so each
    # element sees 12 distinct unit inputs, its first node's on one half
    unit = np.zeros((12, nd, 6))
    for j in range(12):
        unit[j, (j // 6) :: 2, j % 6] = 1.0
    w = _fit_deck(modal, unit, rail_lateral, rail_height, cant_angle)  # (ne, 2, 6, 3, 12)
    odd = np.arange(ne) % 2 == 1
    w[odd] = np.concatenate([w[odd][..., 6:], w[odd][..., :6]], axis=-1)  # -> (node e, node e + 1)
    # the twist spline minus its linear interpolant, from the second derivatives M at the element's nodes:
    # h^2 / 6 ((1 - xi)^3 - (1 - xi)) M_e + h^2 / 6 (xi^3 - xi) M_e+1
    base = np.array([[0.0, -2.0, 3.0, -1.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0, 0.0, 0.0]]).T  # (6, 2)
    tw = (h[:, None, None] ** 2 / 6.0) * base[None]  # (ne, 6, 2)
    lever = _levers(rail_lateral, rail_height, cant_angle)  # (2, 3)
    w = np.concatenate([w, tw[:, None, :, None, :] * lever[None, :, None, :, None]], axis=-1)  # (ne, 2, 6, 3, 14)
    spline = CubicSpline(deck_s, modes[:, :, 3].T, axis=0)
    M2 = spline(deck_s, 2)  # (nd, m): the twist spline's second derivatives at the nodes
    win = np.concatenate(
        [modes[:, :-1].transpose(1, 2, 0), modes[:, 1:].transpose(1, 2, 0), M2[:-1, None], M2[1:, None]], axis=1
    )  # (ne, 14, m)
    if transition_length > 0.0:
        w = _with_transitions(w, deck_s, float(transition_length))
        win = np.concatenate([win[:1], win, win[-1:]], 0)
    # weight classes: elements whose weights agree to round-off share one (uniform spans, equal turns)
    scale = np.max(np.abs(w), axis=(0, 1, 2, 3), keepdims=True)[0]  # per window row
    classes, cls = [], np.zeros(w.shape[0], np.int32)
    for e in range(w.shape[0]):
        for i, c in enumerate(classes):
            if np.max(np.abs(w[e] - c) / np.maximum(scale, 1e-300)) <= tol:
                cls[e] = i
                break
        else:
            cls[e] = len(classes)
            classes.append(w[e])
    weights = np.stack(classes)
    rec = np.einsum("erkcj,ejm->erkcm", weights[cls], win)
    ref = coeffs.reshape(rec.shape)
    err = np.max(np.abs(rec - ref)) / max(np.max(np.abs(ref)), 1e-300)
    if (
        not err <= 1e3 * tol
    ):  # (`not <=`: NaN fails too) the factorisation is exact: a failure is a bug, not a tolerance
        raise RuntimeError(f"nodal rail table differs from the fitted table by {err:.2e} (relative)")
    return NodalRail(
        windows=jnp.asarray(win),
        weights=jnp.asarray(weights),
        weight_class=jnp.asarray(cls),
        node_jumps=jnp.asarray(_node_jumps(ref, np.asarray(deck_s_ext))),
    )


#: the derivative orders of the rail's jumps at the deck nodes (`NodalRail.node_jumps`)
_JUMP_ORDERS = (1, 2, 3)


def _node_jumps(coeffs, deck_s):
    """`NodalRail.node_jumps` from the table's coefficients `coeffs` (ne, 2, 6, 3, m) on the element ends
    `deck_s` (ne + 1,) (m): the derivatives at the start of element e minus those at the end of element
    e - 1 (zero before the first element and after the last)."""
    h = np.diff(deck_s)[:, None, None, None]
    k = np.arange(coeffs.shape[2])
    yn = coeffs[:, :, :, :2]  # (ne, 2, 6, 2, m): Y and N
    ne = yn.shape[0]
    jumps = np.zeros((ne + 1, len(_JUMP_ORDERS)) + yn.shape[1:2] + yn.shape[3:])
    for i, j in enumerate(_JUMP_ORDERS):
        falling = np.prod([k - q for q in range(j)], axis=0).astype(float)  # k! / (k - j)!
        start = falling[j] * yn[:, :, j] / h**j  # at xi = 0 only the x^j term remains
        end = np.einsum("k,erkcm->ercm", falling, yn) / h**j
        jumps[:-1, i] += start
        jumps[1:, i] -= end
    return jumps.reshape(ne + 1, -1, yn.shape[-1])


def build_rail_table(
    modal: ModalBridge, rail_lateral, rail_height, cant_angle, transition_length: float = 0.0
) -> RailTable:
    """The table for the two rails at section offsets `rail_lateral`, `rail_height` (2,) (m) on a track
    canted by `cant_angle` (rad): the FE interpolant with the twist's spline (NumPy / SciPy, once, at set-up).

    `transition_length` (m, >= 0): beyond each deck end the rail's displacement blends to zero over this
    length (quintic, continuous in value, slope and curvature), as the continuous rail does over the
    abutment: a deck end that moves or rotates (elastic bearings, simply supported end spans) then does not
    put a kink into the rail, which the wheel could only follow with an impulsive contact force. 0 keeps
    the kink (the rail profile is the deck's, cut off at the ends)."""
    deck_s = np.asarray(modal.deck_s)
    ne = deck_s.size - 1
    h = np.diff(deck_s)
    ca, sa = float(np.cos(cant_angle)), float(np.sin(cant_angle))
    xi = 0.5 - 0.5 * np.cos(np.pi * (np.arange(_N_FIT) + 0.5) / _N_FIT)  # Chebyshev points in (0, 1)
    V = np.vander(xi, _DEGREE + 1, increasing=True)  # (N_FIT, 6)
    # torsion: C2 spline through the nodal twist minus the FE's linear interpolation, per element, in xi
    rt = np.asarray(modal.deck_modes[:, :, 3]).T  # (nd, m)
    c = CubicSpline(deck_s, rt, axis=0).c  # (4, ne, m), highest power first, in (s - s_e)
    twist = np.zeros((ne, _DEGREE + 1, rt.shape[1]))
    for k in range(4):
        twist[:, k] = c[3 - k] * h[:, None] ** k
    twist[:, 0] -= rt[:-1]
    twist[:, 1] -= rt[1:] - rt[:-1]
    out = []
    for r in range(2):
        lt, ht = float(rail_lateral[r]), float(rail_height[r])
        p = np.asarray(_deck_points(modal.deck_modes, modal.deck_s, modal.deck_psi, xi, lt, ht))  # (ne, N_FIT, m, 4)
        comps = np.stack([ca * p[..., 1] + sa * p[..., 2], -sa * p[..., 1] + ca * p[..., 2], p[..., 0]], -1)
        cf, *_ = np.linalg.lstsq(V, np.moveaxis(comps, 1, 0).reshape(_N_FIT, -1), rcond=None)
        poly = np.moveaxis(cf.reshape(_DEGREE + 1, ne, -1, 3), 1, 0).transpose(0, 1, 3, 2)  # (ne, 6, 3, m)
        # a twist theta moves the rail by (-h theta, e theta) in (n, z): project on the canted plane
        lever = np.array([-ca * ht + sa * lt, sa * ht + ca * lt, 0.0])
        out.append(poly + twist[:, :, None, :] * lever[None, None, :, None])
    coeffs = np.stack(out, axis=1)  # (ne, 2, 6, 3, m)
    lt = float(transition_length)
    if lt > 0.0:

        def ends(c, x):  # value and two derivatives per unit arc length of polynomial c (6, ...) at x
            k = np.arange(_DEGREE + 1).reshape((-1,) + (1,) * (c.ndim - 1))
            v = np.sum(c * x**k, 0)
            d1 = np.sum(np.where(k >= 1, c * k * x ** np.maximum(k - 1, 0), 0.0), 0)
            d2 = np.sum(np.where(k >= 2, c * k * (k - 1) * x ** np.maximum(k - 2, 0), 0.0), 0)
            return v, d1, d2

        h0, h1 = deck_s[1] - deck_s[0], deck_s[-1] - deck_s[-2]
        first, last = coeffs[0].transpose(1, 0, 2, 3), coeffs[-1].transpose(1, 0, 2, 3)  # (6, 2, 3, m)
        v0, a0, b0 = ends(first, 0.0)
        v1, a1, b1 = ends(last, 1.0)
        entry = _transition(v0, a0 / h0, b0 / h0**2, lt, True).transpose(1, 0, 2, 3)
        exit_ = _transition(v1, a1 / h1, b1 / h1**2, lt, False).transpose(1, 0, 2, 3)
        coeffs = np.concatenate([entry[None], coeffs, exit_[None]], 0)
        deck_s = np.concatenate([[deck_s[0] - lt], deck_s, [deck_s[-1] + lt]])
    coeffs = coeffs.reshape(coeffs.shape[0] * 2, _DEGREE + 1, -1)
    cell = 0.5 * float(np.min(np.diff(deck_s)))
    n_cell = int(np.ceil((deck_s[-1] - deck_s[0]) / cell)) + 1
    starts = deck_s[0] + cell * np.arange(n_cell)
    cell_element = np.clip(np.searchsorted(deck_s, starts, side="right") - 1, 0, deck_s.size - 2)
    nodal = _nodal_rail(modal, rail_lateral, rail_height, cant_angle, float(transition_length), coeffs, deck_s)
    return RailTable(
        deck_s=jnp.asarray(deck_s),
        inv_h=jnp.asarray(1.0 / np.diff(deck_s)),
        coeffs=jnp.asarray(coeffs),
        inv_cell=jnp.asarray(1.0 / cell),
        cell_element=jnp.asarray(cell_element.astype(np.int32)),
        nodal=nodal,
    )


def _element_coordinates(table: RailTable, s):
    """(element index, local coordinate xi in [0, 1], 1 / h, inside the table) at deck arc lengths `s`: the
    element at the start of s's cell, or the next one if s is past its end (a cell holds at most one
    element end)."""
    ne, nc = table.inv_h.shape[0], table.cell_element.shape[0]
    c = jnp.clip(jnp.floor((s - table.deck_s[0]) * table.inv_cell).astype(jnp.int32), 0, nc - 1)
    e0 = table.cell_element[c]
    e = jnp.clip(e0 + (s >= table.deck_s[e0 + 1]).astype(jnp.int32), 0, ne - 1)
    ih = table.inv_h[e]
    inside = (s >= table.deck_s[0]) & (s <= table.deck_s[-1])
    return e, (s - table.deck_s[e]) * ih, ih, inside


def _power_rows(x, d1, inside, nk, nd: int = 3):
    """The polynomial's basis and its first `nd` - 1 derivatives per unit track arc length (..., nd, nk),
    zero off the table."""
    k = np.arange(nk)
    powers = [jnp.ones_like(x)]
    for _ in range(nk - 1):  # products, not pow (exp and log)
        powers.append(powers[-1] * x)
    xp = jnp.stack(powers, axis=-1)
    out, dj = [xp], None
    for j in range(1, nd):
        lower = jnp.concatenate([jnp.zeros_like(xp[..., :j]), xp[..., :-j]], axis=-1)  # x^(k-j)
        falling = np.prod([k - i for i in range(j)], axis=0)  # k! / (k - j)!
        dj = d1 if j == 1 else dj * d1
        out.append(jnp.asarray(falling, float) * lower * dj[..., None])
    pw = jnp.stack(out, axis=-2)
    return jnp.where(inside[..., None, None], pw, 0.0)


def rail_table_modes(table: RailTable, s: Float[Array, "n 8"], rail: Int[Array, " 8"], scale):
    """Rail modal vectors at deck arc lengths `s` (n, 8) (m) for wheels on rail `rail` (8,) (0 left, 1 right):
    (Y, N, T, dY, dN, d2Y, d2N), each (n, 8, m), derivatives along the TRACK arc length (deck arc length
    per track arc length `scale`). Zero off the deck."""
    nk = table.coeffs.shape[1]
    nc, m = 3, table.coeffs.shape[2] // 3
    e, x, ih, inside = _element_coordinates(table, s)
    C = table.coeffs[e * 2 + rail[None, :]]  # (n, 8, 6, 3 m): one contiguous row per (element, rail)
    pw = _power_rows(x, ih * scale, inside, nk)  # (n, 8, 3, 6)
    out = jnp.einsum("nwdk,nwkq->nwdq", pw, C).reshape(s.shape + (3, nc, m))
    return (
        out[:, :, 0, 0],
        out[:, :, 0, 1],
        out[:, :, 0, 2],
        out[:, :, 1, 0],
        out[:, :, 1, 1],
        out[:, :, 2, 0],
        out[:, :, 2, 1],
    )


def rail_table_contact(table: RailTable, s: Float[Array, "n 8"], rail: Int[Array, " 8"], scale, Q: Float[Array, "m j"]):
    """What the coupled field needs of the rail under the wheels, with one gather of the table rows:
    `vals` (n, 8, 3, m), the modal vectors (lateral Y, normal N, tangential T) at deck arc lengths `s`, and
    `proj` (n, 8, 3, 2, j), the projections on the columns of `Q` (m, j) (e.g. q_B and its rate) of (Y, N)
    and their first two derivatives along the TRACK arc length (axis 2: derivative order 0, 1, 2; axis 3:
    Y, N). Same values as `rail_table_modes` (tested); the derivative vectors themselves are never formed,
    only their projections."""
    nk = table.coeffs.shape[1]
    nc, m = 3, table.coeffs.shape[2] // 3
    e, x, ih, inside = _element_coordinates(table, s)
    C = table.coeffs[e * 2 + rail[None, :]]  # (n, 8, 6, 3 m)
    pw = _power_rows(x, ih * scale, inside, nk)  # (n, 8, 3, 6)
    C4 = C.reshape(s.shape + (nk, nc, m))
    vals = jnp.einsum("nwk,nwkq->nwq", pw[:, :, 0], C).reshape(s.shape + (nc, m))
    # all three components projected (T's unused): slicing C first would copy it
    Cq = jnp.einsum("nwkcm,mj->nwkcj", C4, Q)[..., :2, :]  # (n, 8, 6, 2, j)
    # a sum of 6 products, not a dot_general: XLA's CPU dots are slow for thousands of 3 x 6 @ 6 x 4 products
    proj = sum(pw[:, :, :, k, None, None] * Cq[:, :, None, k] for k in range(nk))  # (n, 8, 3, 2, j)
    return vals, proj


#: at most this many columns of Q: matrix-vector products instead of one narrow dot
_NARROW = 4


def _project(rows: Float[Array, "n w r m"], Q: Float[Array, "m j"]) -> Float[Array, "n w r j"]:
    """Gathered table rows times the deck columns `Q`: for a few columns (one run) matrix-vector products,
    2.6x faster than XLA's narrow dot on the CPU; one contraction otherwise."""
    if Q.shape[1] <= _NARROW:
        return jnp.stack([rows @ Q[:, c] for c in range(Q.shape[1])], axis=-1)
    return jnp.einsum("nwjm,mq->nwjq", rows, Q)


class RailContact(eqx.Module):
    """The rail under the wheels in nodal space (`rail_nodal_contact`), per vehicle and wheelset (n, 4).

    - `rows` (n, 4, 14, m): the nodal rows of the window of the element under the wheelset;
    - `value_weights` (n, 4, 2, 3, 14): per wheel (left, right) the weights of the rows in its rail's (Y, N,
      T) modal vectors: Y = value_weights[..., 0, :] @ rows (m per unit modal coordinate), and so on;
    - `proj` (n, 8, nd, 2, j): as `rail_table_contact`'s, the projections on the columns of Q of (Y, N) and
      their first nd - 1 derivatives along the track arc length (nd = 3 but in shared batches);
    - `slope_weights` (n, 4, 2, 3, 14): the weights of the vectors' derivatives along the track arc length
      (1/m), as `value_weights`.
    """

    rows: Float[Array, "n 4 14 m"]
    value_weights: Float[Array, "n 4 2 3 14"]
    proj: Float[Array, "n 8 nd 2 j"]
    slope_weights: Float[Array, "n 4 2 3 14"]


def rail_nodal_contact(
    table: RailTable, s: Float[Array, "n 4"], scale, Q: Float[Array, "m j"], n_derivatives: int = 3
) -> RailContact:
    """`rail_table_contact` in nodal space (`NodalRail`): the wheelsets at deck arc lengths `s` (n, 4) (m; both
    wheels of a wheelset share the element), their left and right wheels on rails 0 and 1. One gather of 14
    rows per wheelset; the modal vectors themselves are never formed, only their weights on the rows (the
    caller contracts with `rows` what it needs: the constraint's deck part, the reactions). `proj` holds
    the derivatives up to order `n_derivatives` - 1 (static; 3: r, r', r''; up to 6, the polynomial's
    degree + 1)."""
    nr = table.nodal
    nk = nr.weights.shape[2]
    e, x, ih, inside = _element_coordinates(table, s)
    rows = nr.windows[e]  # (n, 4, 14, m): one contiguous block per wheelset
    Wc = nr.weights[nr.weight_class[e]]  # (n, 4, 2, 6, 3, 14), from a table of a few classes
    pw = _power_rows(x, ih * scale, inside, nk, n_derivatives)  # (n, 4, nd, 6)
    # the basis against the weights: a sum of 6 products (thousands of tiny dots are slow on XLA's CPU)
    K = sum(pw[:, :, None, :, k, None, None] * Wc[:, :, :, None, k] for k in range(nk))  # (n, 4, 2, nd, 3, 14)
    Rq = _project(rows, Q)  # (n, 4, 14, j)
    proj = jnp.einsum("nwrdcj,nwjq->nwrdcq", K[..., :2, :], Rq)
    n = s.shape[0]
    return RailContact(
        rows=rows, value_weights=K[:, :, :, 0], proj=proj.reshape((n, 8) + proj.shape[3:]), slope_weights=K[:, :, :, 1]
    )


def rail_node_jumps(table: RailTable, s: Float[Array, "n 4"], scale, Q: Float[Array, "m j"]):
    """At the node nearest each wheelset (deck arc lengths `s` (n, 4), m): (the node's deck arc length
    (n, 4) (m), the jumps of the rails' (Y, N) derivatives of orders 1-3 there projected on the columns of
    `Q` (m, j), (n, 8, 3, 2, j): wheel, order, Y / N, column; per unit TRACK arc length to the order's power
    (deck arc length per track arc length `scale`)). `NodalRail.node_jumps`: 12 rows per wheelset."""
    e, x, _, _ = _element_coordinates(table, s)
    node = e + (x >= 0.5).astype(e.dtype)
    rows = table.nodal.node_jumps[node]  # (n, 4, 12, m)
    J = _project(rows, Q)
    no = len(_JUMP_ORDERS)
    J = J.reshape(s.shape + (no, 2, 2, Q.shape[1]))
    J = J * jnp.stack([scale**j for j in _JUMP_ORDERS]).reshape(1, 1, no, 1, 1, 1)
    return table.deck_s[node], jnp.moveaxis(J, 3, 2).reshape((s.shape[0], 8, no, 2, Q.shape[1]))
