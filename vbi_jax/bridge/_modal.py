"""Modal reduction of the bridge and evaluation of mode shapes at points of the deck (JAX side).

`modal_reduction` solves K phi = omega^2 M phi once (SciPy), keeps mass-normalised modes, and packs what the
time integration needs into `ModalBridge`, an `equinox.Module` pytree. `deck_point_modes` evaluates the mode
shapes at a point rigidly attached to the deck section: pure jnp, jittable, vmappable and differentiable in s.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from jaxtyping import Array, Float

from .._errors import VbiInputError
from ._deck import _deck_interp
from ._fe import BridgeModel

DIRECTIONS = ("longitudinal", "radial", "vertical", "torsional")


class ModalBridge(eqx.Module):
    """The bridge reduced to its lowest modes (mass-normalised, Phi^T M Phi = I).

    - `omega`: natural circular frequencies (rad/s), (m,), ascending.
    - `zeta`: modal damping ratios of the Rayleigh damping, zeta_i = a0/(2 w_i) + a1 w_i/2, (m,).
    - `deck_modes`: mode shapes at the deck nodes in the deck frame, (m, n_deck, 6): translations
      (t, n, z) in m and rotations about (t, n, z) in rad per unit modal coordinate (kg^-1/2 units).
    - `deck_s`: deck node arc lengths (m); `deck_psi`: plan angle of the deck tangent there (rad).
    - `participation`: Phi^T M r for unit ground translations X, Y, Z, (m, 3) (kg^1/2); the modal seismic load
      is `-participation @ a_g`.
    - `effective_mass`: participation^2 (kg), (m, 3); `total_mass`: r^T M r on the free DOFs (kg), (3,).
    - `direction_fractions`: share of each mode's deck kinetic energy in (longitudinal, radial, vertical,
      torsional) motion, (m, 4).
    - `length`: deck length (m).
    """

    omega: Float[Array, " m"]
    zeta: Float[Array, " m"]
    deck_modes: Float[Array, "m nd 6"]
    deck_s: Float[Array, " nd"]
    deck_psi: Float[Array, " nd"]
    participation: Float[Array, "m 3"]
    effective_mass: Float[Array, "m 3"]
    total_mass: Float[Array, " 3"]
    direction_fractions: Float[Array, "m 4"]
    length: Float[Array, ""]

    @property
    def n_modes(self) -> int:
        return self.omega.shape[0]

    @property
    def periods(self) -> Float[Array, " m"]:
        """Natural periods (s)."""
        return 2 * jnp.pi / self.omega

    @property
    def frequencies(self) -> Float[Array, " m"]:
        """Natural frequencies (Hz)."""
        return self.omega / (2 * jnp.pi)

    @property
    def mass_fractions(self) -> Float[Array, "m 3"]:
        """Effective modal mass over the total mass, per direction X, Y, Z."""
        return self.effective_mass / self.total_mass[None, :]

    @property
    def cumulative_mass_fractions(self) -> Float[Array, "m 3"]:
        return jnp.cumsum(self.mass_fractions, axis=0)


def modal_reduction(
    model: BridgeModel,
    n_modes: int | None = None,
    f_max: float | None = None,
    *,
    keep_full: bool = False,
    torsion_radius: float | None = None,
):
    """Reduce `model` to its lowest `n_modes` modes, or to all modes up to `f_max` (Hz) (default: 30 modes).

    Arguments:
        model: the `BridgeModel`.
        n_modes: the number of modes kept (with `f_max` also None: default 30, or all DOFs if fewer).
        f_max: keep all modes up to this frequency (Hz).
        keep_full: also return the full mode matrix.
        torsion_radius: weights torsion against translation in `direction_fractions` (m; default from the
            spec: sqrt(torsional mass / mass), else 3 m).

    Returns:
        A `ModalBridge`; with `keep_full=True`, the tuple `(ModalBridge, Phi)` with the full mass-normalised
        mode matrix Phi (n_free, m) on the NumPy side, to expand modal results to all FE DOFs. Raises
        `VbiInputError` if `model` is not a `BridgeModel`, `n_modes` not a positive integer, or no mode lies
        below `f_max`."""
    if not isinstance(model, BridgeModel):
        raise VbiInputError(f"expected a BridgeModel, got {type(model).__name__}", field="model")
    if n_modes is None and f_max is None:
        n_modes = min(30, model.n_dofs)
    if n_modes is not None and (isinstance(n_modes, bool) or int(n_modes) != n_modes or n_modes < 1):
        raise VbiInputError(f"expected a positive integer, got {n_modes!r}", field="n_modes")
    omega, phi = model.eigen(n_modes=None if n_modes is None else int(n_modes), f_max=f_max)
    if omega.size == 0:
        raise VbiInputError(f"no mode below f_max = {f_max} Hz", field="f_max")
    a0, a1 = model.rayleigh
    zeta = a0 / (2 * omega) + a1 * omega / 2
    deck = model.deck_dofs(phi.T)  # (m, nd, 6)
    part = phi.T @ model.M @ model.influence
    if torsion_radius is None:
        spec = model.spec
        torsion_radius = math.sqrt(spec.deck_torsional_mass / spec.deck_mass_per_length) if spec is not None else 3.0
    trib = np.gradient(model.deck_s) if model.deck_s.size > 1 else np.ones(1)
    e = np.stack(
        [np.einsum("k,mk->m", trib, deck[:, :, c] ** 2) for c in range(3)]
        + [torsion_radius**2 * np.einsum("k,mk->m", trib, deck[:, :, 3] ** 2)],
        -1,
    )
    frac = e / np.maximum(e.sum(-1, keepdims=True), 1e-300)
    modal = ModalBridge(
        omega=jnp.asarray(omega),
        zeta=jnp.asarray(zeta),
        deck_modes=jnp.asarray(deck),
        deck_s=jnp.asarray(model.deck_s),
        deck_psi=jnp.asarray(model.deck_psi),
        participation=jnp.asarray(part),
        effective_mass=jnp.asarray(part**2),
        total_mass=jnp.asarray(model.total_mass()),
        direction_fractions=jnp.asarray(frac),
        length=jnp.asarray(model.length),
    )
    return (modal, phi) if keep_full else modal


@jax.jit
def deck_point_modes(
    modal: ModalBridge,
    s: Float[Array, ""],
    lateral: float | Float[Array, ""] = 0.0,
    height: float | Float[Array, ""] = 0.0,
) -> Float[Array, "m 4"]:
    """Mode shapes at the point of the deck section at arc length `s` (m), `lateral` (m, along n, positive
    toward the centre of curvature; track 1 centre is at -2.5) and `height` (m above the deck axis; rail
    head at +2.0).

    Returns (m, 4): per mode (u_t, u_n, u_z, rot_t), translations along the local tangent, the horizontal
    normal (toward the centre) and up (m per unit modal coordinate), and the rotation about the tangent (rad).
    Zero outside [0, L]. Pure jnp (jitted; also under vmap over s and `jax.jacfwd` in s)."""
    s = jnp.asarray(s, dtype=float)
    return _deck_interp(modal.deck_modes, modal.deck_s, modal.deck_psi, s, lateral, height)


def describe_mode(modal: ModalBridge, i: int) -> str:
    """A one-line description of mode `i` (0-based): dominant direction and effective mass shares."""
    frac = np.asarray(modal.direction_fractions[i])
    mf = np.asarray(modal.mass_fractions[i])
    k = int(np.argmax(frac))
    return (
        f"{DIRECTIONS[k]} ({100 * frac[k]:.0f} % of deck motion); effective mass "
        f"X {100 * mf[0]:.1f} %, Y {100 * mf[1]:.1f} %, Z {100 * mf[2]:.1f} %"
    )


def mode_table(modal: ModalBridge) -> pd.DataFrame:
    """The table of the modes of `modal`: periods, frequencies, directions, effective masses.

    Arguments:
        modal: the `ModalBridge`.

    Returns:
        A DataFrame with one row per mode: `mode` (1-based), `period_s` (s), `frequency_hz` (Hz), `direction`
        (the dominant one by the deck's kinetic energy: longitudinal / radial / vertical / torsional), `zeta`
        (damping ratio), the effective modal mass per direction X, Y, Z `meff_X_kg` ... (kg), its fraction of
        the total `frac_X` ... and the cumulative fractions `cum_X` ...."""
    omega = np.asarray(modal.omega)
    meff = np.asarray(modal.effective_mass)
    frac = np.asarray(modal.mass_fractions)
    cum = np.cumsum(frac, axis=0)
    dirs = [DIRECTIONS[int(k)] for k in np.argmax(np.asarray(modal.direction_fractions), axis=1)]
    data = {
        "mode": np.arange(1, omega.size + 1),
        "period_s": 2 * np.pi / omega,
        "frequency_hz": omega / (2 * np.pi),
        "direction": dirs,
        "zeta": np.asarray(modal.zeta),
    }
    for j, ax in enumerate("XYZ"):
        data[f"meff_{ax}_kg"] = meff[:, j]
    for j, ax in enumerate("XYZ"):
        data[f"frac_{ax}"] = frac[:, j]
    for j, ax in enumerate("XYZ"):
        data[f"cum_{ax}"] = cum[:, j]
    return pd.DataFrame(data)
