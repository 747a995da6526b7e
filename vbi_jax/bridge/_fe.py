"""3D Euler-Bernoulli frame model of the bridge: assembly of K, M, C (NumPy/SciPy, once per bridge).

Frames and conventions (documented choice):

- Global axes: X along the chord from abutment A0 to A5, Y horizontal, Z up. The deck axis is the circular arc
  theta(s) = (s - L/2)/R, X = R sin(theta), Y = R (1 - cos(theta)), Z = 0 (centre of curvature at (0, R, 0)).
- Every node carries 6 DOFs in its own *nodal frame*. A deck node's frame is the deck's local frame at its arc
  length: t (arc tangent, direction of increasing s), n (horizontal, toward the centre of curvature, "left" of
  t), z (up). A pier node takes the frame of the deck node on top of its pier. Local DOF order: translations
  (t, n, z), then rotations about (t, n, z). So the abutment bearings are plain eliminations and the deck mode
  shapes come out in the track frame.
- Deck elements are straight chords between deck nodes (nodes at the abutments, at the piers, and at most
  `max_deck_element` apart); piers are vertical from a fixed base at Z = -H to the deck node (monolithic).
- Consistent mass: axial and torsion linear, flexure cubic Hermitian, no rotary inertia of bending.
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from jaxtyping import Float, Int

from .._errors import VbiInputError, check_positive
from ._deck import _deck_interp_many
from ._elements import _element_axes, _tangent_frames, _to_nodal, frame_mass, frame_stiffness, line_mass_matrix
from ._spec import BridgeSpec

LOCAL_DOFS = ("t", "n", "z", "rot_t", "rot_n", "rot_z")


# ---------------------------------------------------------------------------------------------- model
@dataclasses.dataclass(frozen=True, eq=False)
class BridgeModel:
    """An assembled (or imported) bridge FE model, NumPy side.

    Matrices on the free DOFs (rows of `dofs`): `K` (N/m), `M` (kg), `C` = a0 M + a1 K (N s/m). The "full"
    matrices include the restrained DOFs (pier bases, bearings) for mass bookkeeping; `free` indexes them.

    - `dofs`: (n_free, 2) int, (node index, local DOF 0..5) of each free row, in that node's frame.
    - `full_dofs`: (n_full, 2), likewise for the full matrices.
    - `node_ids`: external node number of each node index; `node_xyz`: (nn, 3) coordinates (m);
      `node_frames`: (nn, 3, 3), rows = the node's DOF axes in global XYZ.
    - `deck_nodes`: node indices along the deck in increasing arc length; `deck_s`: their arc lengths (m);
      `deck_psi`: plan angle of the deck tangent there (rad): t = (cos psi, sin psi, 0).
    - `pier_nodes`: one array per pier, base to top; `is_deck`: (nn,) bool.
    - `influence`: (n_free, 3), rigid-body translation of the free DOFs by a unit ground displacement in
      X, Y, Z, in the nodal frames (r_X, r_Y, r_Z).
    - `rayleigh`: (a0 in 1/s, a1 in s); `damping_ratio`, `damping_modes`.
    - `deck_extraction`: (n_deck*6, n_free), maps a free-DOF vector to the deck nodes' DOFs in the deck frame.
    """

    K: Float[np.ndarray, "n n"]
    M: Float[np.ndarray, "n n"]
    C: Float[np.ndarray, "n n"]
    full_K: Float[np.ndarray, "nf nf"]
    full_M: Float[np.ndarray, "nf nf"]
    free: Int[np.ndarray, " n"]
    dofs: Int[np.ndarray, "n 2"]
    full_dofs: Int[np.ndarray, "nf 2"]
    node_ids: Int[np.ndarray, " nn"]
    node_xyz: Float[np.ndarray, "nn 3"]
    node_frames: Float[np.ndarray, "nn 3 3"]
    deck_nodes: Int[np.ndarray, " nd"]
    deck_s: Float[np.ndarray, " nd"]
    deck_psi: Float[np.ndarray, " nd"]
    pier_nodes: tuple
    influence: Float[np.ndarray, "n 3"]
    rayleigh: tuple[float, float]
    damping_ratio: float
    damping_modes: tuple[int, int]
    deck_extraction: Float[np.ndarray, "nd6 n"]
    spec: BridgeSpec | None = None

    # -------------------------------------------------------------- construction from full matrices
    @classmethod
    def from_full(
        cls,
        full_K,
        full_M,
        full_dofs,
        restrained,
        node_xyz,
        node_frames,
        deck_nodes,
        deck_s,
        pier_nodes=(),
        damping_ratio=0.05,
        damping_modes=(1, 2),
        node_ids=None,
        spec=None,
        rayleigh=None,
        deck_psi=None,
    ) -> "BridgeModel":
        """Build from full matrices and a boolean `restrained` mask of their rows (fits Rayleigh damping
        to `damping_modes` unless `rayleigh` = (a0, a1) is given)."""
        full_K = np.asarray(full_K, float)
        full_M = np.asarray(full_M, float)
        full_dofs = np.asarray(full_dofs, int)
        free = np.flatnonzero(~np.asarray(restrained, bool))
        K = full_K[np.ix_(free, free)]
        M = full_M[np.ix_(free, free)]
        dofs = full_dofs[free]
        node_xyz = np.asarray(node_xyz, float)
        node_frames = np.asarray(node_frames, float)
        deck_nodes = np.asarray(deck_nodes, int)
        deck_s = np.asarray(deck_s, float)
        deck_psi = _deck_plan_angles(node_xyz[deck_nodes]) if deck_psi is None else np.asarray(deck_psi, float)
        nn = node_xyz.shape[0]
        infl = _influence(dofs, node_frames)
        # deck extraction: deck-frame components = T_k F_a^T (node components), per translation/rotation
        T = _tangent_frames(deck_psi)
        row_of = {(int(a), int(j)): r for r, (a, j) in enumerate(dofs)}
        E = np.zeros((deck_nodes.size * 6, dofs.shape[0]))
        for k, a in enumerate(deck_nodes):
            R = T[k] @ node_frames[a].T
            for blk in (0, 3):
                for j in range(3):
                    r = row_of.get((int(a), blk + j))
                    if r is not None:
                        E[k * 6 + blk : k * 6 + blk + 3, r] = R[:, j]
        if rayleigh is None:
            rayleigh = _rayleigh(K, M, damping_ratio, damping_modes)
        a0, a1 = rayleigh
        return cls(
            K=K,
            M=M,
            C=a0 * M + a1 * K,
            full_K=full_K,
            full_M=full_M,
            free=free,
            dofs=dofs,
            full_dofs=full_dofs,
            node_ids=np.arange(nn) if node_ids is None else np.asarray(node_ids),
            node_xyz=node_xyz,
            node_frames=node_frames,
            deck_nodes=deck_nodes,
            deck_s=deck_s,
            deck_psi=deck_psi,
            pier_nodes=tuple(np.asarray(p, int) for p in pier_nodes),
            influence=infl,
            rayleigh=(float(a0), float(a1)),
            damping_ratio=float(damping_ratio),
            damping_modes=tuple(damping_modes),
            deck_extraction=E,
            spec=spec,
        )

    # -------------------------------------------------------------- queries
    @property
    def n_dofs(self) -> int:
        """Number of free DOFs."""
        return int(self.K.shape[0])

    @property
    def length(self) -> float:
        """Deck length (m)."""
        return float(self.deck_s[-1] - self.deck_s[0])

    @property
    def is_deck(self) -> np.ndarray:
        out = np.zeros(self.node_xyz.shape[0], bool)
        out[self.deck_nodes] = True
        return out

    @property
    def r_X(self) -> np.ndarray:
        return self.influence[:, 0]

    @property
    def r_Y(self) -> np.ndarray:
        return self.influence[:, 1]

    @property
    def r_Z(self) -> np.ndarray:
        return self.influence[:, 2]

    def dof_index(self, node: int, dof: int) -> int:
        """Free row of (node index, local DOF 0..5), or -1 where that DOF is restrained or absent."""
        hit = np.flatnonzero((self.dofs[:, 0] == node) & (self.dofs[:, 1] == dof))
        return int(hit[0]) if hit.size else -1

    def total_mass(self, include_restrained: bool = False) -> np.ndarray:
        """r^T M r for unit ground translations X, Y, Z (kg), shape (3,).

        On the free DOFs by default (what the seismic load sees); `include_restrained=True` uses the full
        matrices, which gives the whole structural mass (deck, superimposed load, piers)."""
        if not include_restrained:
            return np.einsum("id,ij,jd->d", self.influence, self.M, self.influence)
        r = _influence(self.full_dofs, self.node_frames)
        return np.einsum("id,ij,jd->d", r, self.full_M, r)

    def eigen(self, n_modes: int | None = None, f_max: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Natural circular frequencies omega (rad/s, (m,)) and mass-normalised modes Phi (n_free, m),
        the lowest `n_modes` or all with f <= `f_max` (Hz). Sign: the first deck entry (deck frame, nodes
        by s) above half the largest is positive."""
        n = self.n_dofs
        if f_max is not None:
            f_max = check_positive(f_max, "f_max")
            lim = (2 * np.pi * f_max) ** 2
            k = min(n, 16 if n_modes is None else int(n_modes))
            while True:
                w2, phi = _lowest_modes(self.K, self.M, k)
                if w2[-1] > lim or k >= n or (n_modes is not None and k >= n_modes):
                    break
                k = min(n, 2 * k)
            keep = w2 <= lim
            w2, phi = w2[keep], phi[:, keep]
        else:
            m = n if n_modes is None else int(n_modes)
            if not 1 <= m <= n:
                raise VbiInputError(f"expected 1 <= n_modes <= {n}, got {n_modes!r}", field="n_modes")
            w2, phi = _lowest_modes(self.K, self.M, m)
        if w2.size:
            _check_no_mechanism(w2[0], self.K, self.M)
        # deterministic sign: the first deck entry above half the largest is positive (robust to ties)
        ref = self.deck_extraction @ phi if self.deck_extraction.size else phi
        big = np.argmax(np.abs(ref) > 0.5 * np.abs(ref).max(axis=0, keepdims=True), axis=0)
        phi = phi * np.sign(ref[big, np.arange(phi.shape[1])])[None, :]
        return np.sqrt(w2), phi

    def deck_dofs(self, u) -> np.ndarray:
        """Deck-node DOFs (..., n_deck, 6) in the deck frame (t, n, z, rot_t, rot_n, rot_z) of free-DOF
        vectors `u` (..., n_free) (m, rad)."""
        u = np.asarray(u, float)
        return np.einsum("ij,...j->...i", self.deck_extraction, u).reshape(u.shape[:-1] + (-1, 6))

    def deck_displacement(self, u, s, lateral: float = 0.0, height: float = 0.0) -> np.ndarray:
        """Displacement (u_t, u_n, u_z, rot_t) of the deck-section point at arc length(s) `s` (m), offset
        `lateral` (m along n) and `height` (m) from the axis, for free-DOF vector(s) `u` (..., n_free).
        Returns (..., len(s), 4) (m, rad); zero outside the deck. Same interpolation as `deck_point_modes`."""
        u = np.asarray(u, float)
        d = self.deck_dofs(u.reshape(-1, u.shape[-1]))
        s = np.atleast_1d(np.asarray(s, float))
        out = np.asarray(
            _deck_interp_many(
                jnp.asarray(d),
                jnp.asarray(self.deck_s),
                jnp.asarray(self.deck_psi),
                jnp.asarray(s),
                float(lateral),
                float(height),
            )
        )  # (ns, k, 4)
        out = np.moveaxis(out, 0, 1)
        return out.reshape(u.shape[:-1] + (s.size, 4))

    # -------------------------------------------------------------- modifications
    def with_restraints(self, restraints) -> "BridgeModel":
        """A new model with the extra `restraints` (an iterable of (node index, local DOF 0..5), in the
        nodal frames) fixed, e.g. an intermediate bearing; Rayleigh damping refitted."""
        row_of = {(int(a), int(j)): r for r, (a, j) in enumerate(self.full_dofs)}
        restrained = np.ones(self.full_dofs.shape[0], bool)
        restrained[self.free] = False
        for a, j in restraints:
            r = row_of.get((int(a), int(j)))
            if r is None:
                raise VbiInputError(f"no DOF {j} at node {a}", field="restraints")
            restrained[r] = True
        return BridgeModel.from_full(
            self.full_K,
            self.full_M,
            self.full_dofs,
            restrained,
            self.node_xyz,
            self.node_frames,
            self.deck_nodes,
            self.deck_s,
            self.pier_nodes,
            self.damping_ratio,
            self.damping_modes,
            self.node_ids,
            self.spec,
            deck_psi=self.deck_psi,
        )

    def with_line_mass(
        self, kg_per_m: float, lateral: float = 0.0, height: float = 0.0, *, refit_damping: bool = True
    ) -> "BridgeModel":
        """A new model with a line mass `kg_per_m` along the whole deck at `lateral` (m, along n, toward the
        centre of curvature; track 1 is at -2.5) and `height` (m above the deck axis), rigidly linked to the
        deck axis (consistent mass with translation, rotary and coupling terms). E.g. EC8's 0.3 Q_k on
        track 1: `model.with_line_mass(0.3 * q, -2.5, 2.0)`. Rayleigh damping is refitted to the same two
        modes unless `refit_damping=False`."""
        mu = check_positive(kg_per_m, "kg_per_m", allow_zero=True)
        nodes = self.deck_nodes
        xyz = self.node_xyz[nodes]
        axes, L = _element_axes(xyz[:-1], xyz[1:])
        # offset taken in the chord axes: they differ from the deck frame by half an element's angle
        me = line_mass_matrix(mu, lateral, height, L)
        mn = _to_nodal(me, axes, self.node_frames[nodes[:-1]], self.node_frames[nodes[1:]])
        row_of = {(int(a), int(j)): r for r, (a, j) in enumerate(self.full_dofs)}
        full_M = self.full_M.copy()
        for e in range(nodes.size - 1):
            rows = [row_of.get((int(nodes[e + b // 6]), b % 6), -1) for b in range(12)]
            rows = np.array(rows)
            ok = rows >= 0
            full_M[np.ix_(rows[ok], rows[ok])] += mn[e][np.ix_(ok, ok)]
        restrained = np.ones(self.full_dofs.shape[0], bool)
        restrained[self.free] = False
        return BridgeModel.from_full(
            self.full_K,
            full_M,
            self.full_dofs,
            restrained,
            self.node_xyz,
            self.node_frames,
            self.deck_nodes,
            self.deck_s,
            self.pier_nodes,
            self.damping_ratio,
            self.damping_modes,
            self.node_ids,
            self.spec,
            rayleigh=None if refit_damping else self.rayleigh,
            deck_psi=self.deck_psi,
        )


def _influence(dofs, node_frames):
    # translation row j of node a sees F_a[j, d] of a unit global translation e_d; rotations see 0
    infl = np.zeros((dofs.shape[0], 3))
    tr = dofs[:, 1] < 3
    infl[tr] = node_frames[dofs[tr, 0], dofs[tr, 1], :]
    return infl


def _deck_plan_angles(xyz: np.ndarray) -> np.ndarray:
    """Plan angle of the deck tangent at each deck node, from the node polyline (exact for a circular arc)."""
    d = np.diff(xyz[:, :2], axis=0)
    chord = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    L = np.linalg.norm(d, axis=1)
    psi = np.empty(xyz.shape[0])
    # on an arc a chord's direction is the tangent at its middle: interpolate by length
    psi[1:-1] = chord[:-1] + (chord[1:] - chord[:-1]) * L[:-1] / (L[:-1] + L[1:])
    if chord.size == 1:
        psi[0] = psi[1] = chord[0]
    else:
        # ends: a circular arc continues at the same turning rate per length
        k0 = (chord[1] - chord[0]) / (0.5 * (L[0] + L[1]))
        k1 = (chord[-1] - chord[-2]) / (0.5 * (L[-1] + L[-2]))
        psi[0] = chord[0] - 0.5 * k0 * L[0]
        psi[-1] = chord[-1] + 0.5 * k1 * L[-1]
    return psi


def _lowest_modes(K, M, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest m eigenpairs of K phi = w2 M phi, phi mass-normalised: sparse shift-invert Lanczos for a few
    modes of a large model, dense LAPACK otherwise."""
    n = K.shape[0]
    if n > 400 and m <= n // 5:
        Ks, Ms = scipy.sparse.csc_matrix(K), scipy.sparse.csc_matrix(M)
        try:
            w2, phi = scipy.sparse.linalg.eigsh(Ks, k=m, M=Ms, sigma=0.0, which="LM", tol=0.0)
        except Exception:  # singular K or no convergence: let the dense solver decide
            w2 = None
        if w2 is not None:
            order = np.argsort(w2)
            w2, phi = w2[order], phi[:, order]
            phi = phi / np.sqrt(np.einsum("im,ij,jm->m", phi, M, phi))[None, :]
            return w2, phi
    return scipy.linalg.eigh(K, M, subset_by_index=(0, m - 1))


def _check_no_mechanism(w2_min: float, K, M) -> None:
    # relative to the matrices' scale: a mechanism shows up as a round-off eigenvalue of either sign
    scale = np.abs(np.diag(K)).max() / np.abs(np.diag(M)).max()
    if not w2_min > 1e-10 * scale:
        raise VbiInputError(
            f"K is singular on the free DOFs (lowest eigenvalue {w2_min:.3e} 1/s^2): the "
            "supports leave a mechanism (e.g. a deck free to slide along its axis)",
            field="K",
        )


def _rayleigh(K, M, zeta, modes) -> tuple[float, float]:
    """a0, a1 of C = a0 M + a1 K with ratio `zeta` in the two (1-based) `modes`."""
    i, j = int(modes[0]), int(modes[1])
    n = max(i, j)
    if n > K.shape[0]:
        raise VbiInputError(f"damping modes {modes} exceed the {K.shape[0]} DOFs", field="damping_modes")
    w2 = _lowest_modes(K, M, n)[0]
    _check_no_mechanism(w2[0], K, M)
    wi, wj = math.sqrt(w2[i - 1]), math.sqrt(w2[j - 1])
    return 2 * zeta * wi * wj / (wi + wj), 2 * zeta / (wi + wj)


# ---------------------------------------------------------------------------------------------- builder
def _deck_stations(spec: BridgeSpec) -> np.ndarray:
    L = spec.length
    breaks = sorted(set([0.0, L] + list(spec.pier_positions)))
    out = [0.0]
    for a, b in zip(breaks[:-1], breaks[1:]):
        n = max(1, math.ceil((b - a) / spec.max_deck_element - 1e-9))
        out += list(a + (b - a) * np.arange(1, n + 1) / n)
    out[-1] = L
    return np.array(out)


def assemble_bridge(spec: BridgeSpec | None = None, *, extra_restraints=()) -> BridgeModel:
    """Assemble the 3D frame model of a bridge: K, M on the free DOFs, Rayleigh C, DOF map, influence vectors.

    Straight bridges (`radius = inf`) come out of the same builder.

    Arguments:
        spec: the `BridgeSpec` (default None: the reference bridge).
        extra_restraints: (arc length s in m, local DOF 0..5 = t, n, z, rot_t, rot_n, rot_z) pairs fixed at the
            deck node nearest s (within 1 mm), e.g. an intermediate bearing or a clamped end (default: none).

    Returns:
        The `BridgeModel`. Raises `VbiInputError` if `spec` is not a `BridgeSpec`, or if an extra restraint
        has no deck node within 1 mm of its s or a DOF outside 0..5."""
    spec = BridgeSpec() if spec is None else spec
    if not isinstance(spec, BridgeSpec):
        raise VbiInputError(f"expected a BridgeSpec, got {type(spec).__name__}", field="spec")
    L, R = spec.length, spec.radius
    s = _deck_stations(spec)
    theta = (s - 0.5 * L) / R if math.isfinite(R) else np.zeros_like(s)
    if math.isfinite(R):
        deck_xyz = np.stack([R * np.sin(theta), R * (1 - np.cos(theta)), np.zeros_like(s)], -1)
    else:
        deck_xyz = np.stack([s - 0.5 * L, np.zeros_like(s), np.zeros_like(s)], -1)
    nd = s.size
    xyz = [deck_xyz]
    frames = [_tangent_frames(theta)]
    eff = spec.stiffness == "effective"

    # deck elements
    dm, pm = spec.deck_material, spec.pier_material
    axes_d, Ld = _element_axes(deck_xyz[:-1], deck_xyz[1:])
    ne = nd - 1
    gj = dm.shear_modulus * spec.deck.torsion_constant * (spec.effective_deck_torsion_factor if eff else 1.0)
    k_d = frame_stiffness(
        np.full(ne, dm.youngs_modulus * spec.deck.area),
        np.full(ne, gj),
        np.full(ne, dm.youngs_modulus * spec.deck.inertia_vertical),
        np.full(ne, dm.youngs_modulus * spec.deck.inertia_horizontal),
        Ld,
    )
    m_d = frame_mass(np.full(ne, spec.deck_mass_per_length), np.full(ne, spec.deck_torsional_mass), Ld)
    conn = [np.stack([np.arange(ne), np.arange(1, nd)], -1)]
    ks, ms, axes_all = [k_d], [m_d], [axes_d]

    # piers: base node first, top = deck node
    pier_nodes = []
    next_node = nd
    ffac = spec.effective_pier_flexure_factor if eff else 1.0
    for p, (pier, sp) in enumerate(zip(spec.piers, spec.pier_positions)):
        top = int(np.argmin(np.abs(s - sp)))
        n_el = spec.pier_elements
        z = -pier.height + pier.height * np.arange(n_el + 1) / n_el
        nodes = list(range(next_node, next_node + n_el)) + [top]
        next_node += n_el
        xyz.append(np.stack([np.full(n_el, deck_xyz[top, 0]), np.full(n_el, deck_xyz[top, 1]), z[:-1]], -1))
        frames.append(np.repeat(frames[0][top][None], n_el, 0))
        zm = 0.5 * (z[:-1] + z[1:]) + pier.height  # mid-height above the base
        secs = [pier.section_at(zz) for zz in zm]
        A = np.array([c.area for c in secs])
        It = np.array([c.inertia_tangential for c in secs])
        Ir = np.array([c.inertia_radial for c in secs])
        J = np.array([c.torsion_constant for c in secs])
        Le = np.full(n_el, pier.height / n_el)
        # pier axes: ex up, ey = deck tangent (bending along t uses I_tangential as EIz), ez = n
        t_dir = np.repeat(frames[0][top][0][None], n_el, 0)
        pxyz = np.concatenate([xyz[-1], deck_xyz[top][None]])
        ax, _ = _element_axes(pxyz[:-1], pxyz[1:], ref_y=t_dir)
        ks.append(
            frame_stiffness(
                pm.youngs_modulus * A,
                pm.shear_modulus * J,
                ffac * pm.youngs_modulus * Ir,
                ffac * pm.youngs_modulus * It,
                Le,
            )
        )
        ms.append(frame_mass(pm.density * A, pm.density * (It + Ir), Le))
        axes_all.append(ax)
        conn.append(np.stack([nodes[:-1], nodes[1:]], -1))
        pier_nodes.append(np.array(nodes))

    xyz = np.concatenate(xyz)
    frames = np.concatenate(frames)
    conn = np.concatenate(conn)
    k_loc, m_loc, axes = np.concatenate(ks), np.concatenate(ms), np.concatenate(axes_all)
    k_n = _to_nodal(k_loc, axes, frames[conn[:, 0]], frames[conn[:, 1]])
    m_n = _to_nodal(m_loc, axes, frames[conn[:, 0]], frames[conn[:, 1]])
    nn = xyz.shape[0]
    ndof = 6 * nn
    idx = (6 * conn[:, :, None] + np.arange(6)[None, None, :]).reshape(-1, 12)
    full_K = np.zeros((ndof, ndof))
    full_M = np.zeros((ndof, ndof))
    ii = np.broadcast_to(idx[:, :, None], k_n.shape)
    jj = np.broadcast_to(idx[:, None, :], k_n.shape)
    np.add.at(full_K, (ii, jj), k_n)
    np.add.at(full_M, (ii, jj), m_n)
    full_K = 0.5 * (full_K + full_K.T)
    full_M = 0.5 * (full_M + full_M.T)

    restrained = np.zeros(ndof, bool)
    for nodes in pier_nodes:
        restrained[6 * nodes[0] : 6 * nodes[0] + 6] = True
    for a in (0, nd - 1):
        for j in spec.bearings.restrained_local_dofs():
            restrained[6 * a + j] = True
    for s_r, j in extra_restraints:
        a = int(np.argmin(np.abs(s - float(s_r))))
        if abs(s[a] - float(s_r)) > 1e-3 or int(j) not in range(6):
            raise VbiInputError(f"no deck node at s = {s_r} m or DOF {j} not in 0..5", field="extra_restraints")
        restrained[6 * a + int(j)] = True
    full_dofs = np.stack([np.repeat(np.arange(nn), 6), np.tile(np.arange(6), nn)], -1)
    return BridgeModel.from_full(
        full_K,
        full_M,
        full_dofs,
        restrained,
        xyz,
        frames,
        np.arange(nd),
        s,
        pier_nodes,
        spec.damping_ratio,
        spec.damping_modes,
        spec=spec,
        deck_psi=theta,
    )
