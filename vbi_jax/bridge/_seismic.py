"""The conventional seismic analysis: the bridge alone under uniform three-component support excitation.

Paper Section 3.2 (EC8 / EN 1998-2): `M u'' + C u' + K u = -M r a_g(t)`, with r the influence vectors of rigid
ground translation in X, Y, Z. The traffic is represented, if at all, by the quasi-permanent mass
psi_2,1 Q_k,1 = 0.3 Q_k,1 on track 1. Two formulations:

- `bridge_seismic_response`: modal superposition on a `ModalBridge`, `q'' + 2 zeta omega q' + omega^2 q =
  -Gamma a_g`, integrated with a diffrax solver (`GeneralizedAlpha` fixed step by default, or any adaptive
  diffrax solver such as `Kvaerno5` for reference);
- `direct_seismic_response`: the full FE system (M, C, K dense) with the same term and solvers: the second
  method the modal path is checked against.

Output displacements are relative to the moving ground. "Radial" is positive outward (away from the centre of
curvature: the sense of the centrifugal force), "vertical" positive up.
"""

from __future__ import annotations

import dataclasses
import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
from jaxtyping import Array, Float

from .._errors import VbiInputError, check_positive
from ..ground import GroundMotion, fourier_amplitude_spectrum, ground_acceleration
from ..integrate import GeneralizedAlpha, StructuralTerm
from ._fe import BridgeModel, assemble_bridge
from ._modal import ModalBridge, deck_point_modes, modal_reduction
from ._spec import BridgeSpec

#: EN 1998-2 combination factor for the quasi-permanent traffic mass on railway bridges.
PSI_21 = 0.3
#: Reference Q_k,1 (kg/m): the reference CRH380A-type vehicle's mass, 43 862.5 + 2 x 2 400 + 4 x 1 850
#: = 56 062.5 kg, over its 25 m length (bridge.md: vehicle mass / vehicle length).
REFERENCE_TRAFFIC_MASS_PER_LENGTH = 56_062.5 / 25.0


class _SeismicLoad(eqx.Module):
    """`f(t) = -G a_g(t)`: `G` (n, 3) is `Phi^T M r` (modal) or `M r` (full), `a_g` in global X, Y, Z."""

    G: Float[Array, "n 3"]
    motion: GroundMotion

    def __call__(self, t, u, v, args):
        return -self.G @ ground_acceleration(self.motion, t)


def _solver(solver):
    if isinstance(solver, dfx.AbstractSolver):
        return solver
    names = {
        "generalized-alpha": GeneralizedAlpha,
        "newmark": lambda: GeneralizedAlpha(rho_inf=1.0),
        "kvaerno5": dfx.Kvaerno5,
        "tsit5": dfx.Tsit5,
    }
    if solver not in names:
        raise VbiInputError(f"expected one of {sorted(names)} or a diffrax solver, got {solver!r}", field="solver")
    return names[solver]()


@eqx.filter_jit
def _integrate(term, solver, t_end, dt, ts, adaptive, rtol, atol, max_steps):
    n = term.mass.shape[0]
    y0 = (jnp.zeros(n), jnp.zeros(n))
    ctrl = dfx.PIDController(rtol=rtol, atol=atol) if adaptive else dfx.ConstantStepSize()
    sol = dfx.diffeqsolve(
        term,
        solver,
        0.0,
        t_end,
        dt,
        y0,
        saveat=dfx.SaveAt(ts=ts),
        stepsize_controller=ctrl,
        max_steps=max_steps,
        throw=False,
    )
    return sol.ys, sol.result == dfx.RESULTS.successful


def _time_grid(motion, t_end, save_dt):
    if t_end is None:
        t_end = float(motion.t_start + motion.duration)
    t_end = check_positive(t_end, "t_end")
    save_dt = check_positive(save_dt, "save_dt")
    n = int(round(t_end / save_dt)) + 1
    return t_end, np.linspace(0.0, (n - 1) * save_dt, n)


def _run(term, solver, t_end, dt, ts, rtol, atol, max_steps):
    solver = _solver(solver)
    adaptive = not isinstance(solver, GeneralizedAlpha)
    dt = check_positive(dt, "dt")
    if max_steps is None:
        max_steps = int(math.ceil(t_end / dt)) + 16 if not adaptive else 1_000_000
    (u, v), ok = _integrate(
        term, solver, jnp.asarray(t_end), jnp.asarray(dt), jnp.asarray(ts), adaptive, rtol, atol, max_steps
    )
    return np.asarray(u), np.asarray(v), bool(ok)


@dataclasses.dataclass(frozen=True)
class SeismicResponse:
    """Bridge-only seismic response.

    - `time` (s, (nt,)); `q` modal coordinates (nt, m) or `None` for the direct path; `u` full free-DOF
      displacements (nt, n) for the direct path, else `None`;
    - `midspan`: DataFrame with `time_s`, `vertical_m`, `radial_m` at the deck midpoint on the deck axis;
    - `peaks`: dict of peak absolute values and the "total amplitude" |max| + |min| per direction;
    - `successful`: the solver reached `t_end` (a failure is reported, not raised).
    """

    time: np.ndarray
    midspan: pd.DataFrame
    peaks: dict
    successful: bool
    modal: ModalBridge | None = None
    q: np.ndarray | None = None
    model: BridgeModel | None = None
    u: np.ndarray | None = None

    def deck_displacement(self, t: float, s=None, lateral: float = 0.0, height: float = 0.0) -> pd.DataFrame:
        """The deformed shape at time `t` (s, linear interpolation between saved times): columns `s_m`,
        `tangential_m`, `radial_m` (outward), `vertical_m`, `torsion_rad`, at arc lengths `s` (default: every
        0.5 m)."""
        if s is None:
            length = float(self.modal.length) if self.modal is not None else self.model.length
            s = np.linspace(0.0, length, int(round(length / 0.5)) + 1)
        s = np.asarray(s, float)
        if self.q is not None:
            qt = np.array([np.interp(t, self.time, self.q[:, k]) for k in range(self.q.shape[1])])
            phi = np.asarray(jax.vmap(lambda si: deck_point_modes(self.modal, si, lateral, height))(jnp.asarray(s)))
            d = np.einsum("smc,m->sc", phi, qt)
        else:
            ut = np.array([np.interp(t, self.time, self.u[:, k]) for k in range(self.u.shape[1])])
            d = self.model.deck_displacement(ut, s, lateral, height)
        return pd.DataFrame(
            {"s_m": s, "tangential_m": d[:, 0], "radial_m": -d[:, 1], "vertical_m": d[:, 2], "torsion_rad": d[:, 3]}
        )

    def fourier(self) -> pd.DataFrame:
        """Fourier amplitude spectra of the midpoint displacement histories (see
        `vbi_jax.ground.fourier_amplitude_spectrum` for the amplitude convention)."""
        dt = float(self.time[1] - self.time[0])
        f, av = fourier_amplitude_spectrum(jnp.asarray(self.midspan["vertical_m"].to_numpy()), dt)
        _, ar = fourier_amplitude_spectrum(jnp.asarray(self.midspan["radial_m"].to_numpy()), dt)
        return pd.DataFrame({"frequency_hz": np.asarray(f), "vertical": np.asarray(av), "radial": np.asarray(ar)})


def _peaks(mid: pd.DataFrame) -> dict:
    out = {}
    for key in ("vertical", "radial"):
        x = mid[f"{key}_m"].to_numpy()
        out[f"peak_midspan_{key}_mm"] = float(np.max(np.abs(x)) * 1e3)
        out[f"total_amplitude_midspan_{key}_mm"] = float((abs(np.max(x)) + abs(np.min(x))) * 1e3)
    return out


def bridge_seismic_response(
    modal: ModalBridge,
    motion: GroundMotion,
    *,
    t_end: float | None = None,
    dt: float = 0.005,
    save_dt: float = 0.01,
    solver="generalized-alpha",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    max_steps: int | None = None,
) -> SeismicResponse:
    """Modal seismic response of the bridge alone to the uniform support motion `motion`.

    Arguments:
        modal: the `ModalBridge` (its modes, damping and participation `Phi^T M r`).
        motion: a `GroundMotion` in global X, Y, Z (m/s^2); its `t_start` delays the shaking.
        t_end: end of the analysis (s; default the end of the record, `motion.t_start + motion.duration`).
        dt: the fixed step of `GeneralizedAlpha`, or the first step of an adaptive solver (s).
        save_dt: output interval (s).
        solver: `"generalized-alpha"` (default, fixed step, rho_inf = 1), `"newmark"`, `"kvaerno5"`,
            `"tsit5"` or a diffrax solver instance.
        rtol, atol: tolerances of adaptive solvers (`atol` in m, on the modal coordinates).
        max_steps: the solver's step limit (default: ceil(t_end / dt) + 16 for a fixed step, 1 000 000 for an
            adaptive solver).

    Returns:
        The `SeismicResponse` (midspan vertical and radial displacement histories in m, their peaks). Raises
        `VbiInputError` if `modal` is not a `ModalBridge`, `motion` not a `GroundMotion`, or `t_end`,
        `save_dt`, `dt` not finite and > 0."""
    if not isinstance(modal, ModalBridge):
        raise VbiInputError(f"expected a ModalBridge, got {type(modal).__name__}", field="modal")
    if not isinstance(motion, GroundMotion):
        raise VbiInputError(f"expected a GroundMotion, got {type(motion).__name__}", field="motion")
    t_end, ts = _time_grid(motion, t_end, save_dt)
    term = StructuralTerm(
        jnp.ones_like(modal.omega),
        2.0 * modal.zeta * modal.omega,
        modal.omega**2,
        _SeismicLoad(modal.participation, motion),
        diagonal=True,
    )
    q, _, ok = _run(term, solver, t_end, dt, ts, rtol, atol, max_steps)
    mid = np.asarray(deck_point_modes(modal, 0.5 * modal.length, 0.0, 0.0))  # (m, 4)
    d = q @ mid
    midspan = pd.DataFrame({"time_s": ts, "vertical_m": d[:, 2], "radial_m": -d[:, 1]})
    return SeismicResponse(time=ts, midspan=midspan, peaks=_peaks(midspan), successful=ok, modal=modal, q=q)


def direct_seismic_response(
    model: BridgeModel,
    motion: GroundMotion,
    *,
    t_end: float | None = None,
    dt: float = 0.005,
    save_dt: float = 0.01,
    solver="generalized-alpha",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    max_steps: int | None = None,
) -> SeismicResponse:
    """Direct integration of the full FE system `M u'' + C u' + K u = -M r a_g(t)` (dense matrices; the
    reference the modal path is checked against; use small models). Arguments as `bridge_seismic_response`."""
    if not isinstance(model, BridgeModel):
        raise VbiInputError(f"expected a BridgeModel, got {type(model).__name__}", field="model")
    t_end, ts = _time_grid(motion, t_end, save_dt)
    M = jnp.asarray(model.M)
    term = StructuralTerm(
        M,
        jnp.asarray(model.C),
        jnp.asarray(model.K),
        _SeismicLoad(M @ jnp.asarray(model.influence), motion),
        diagonal=False,
    )
    u, _, ok = _run(term, solver, t_end, dt, ts, rtol, atol, max_steps)
    d = model.deck_displacement(u, [0.5 * model.length])[:, 0, :]
    midspan = pd.DataFrame({"time_s": ts, "vertical_m": d[:, 2], "radial_m": -d[:, 1]})
    return SeismicResponse(time=ts, midspan=midspan, peaks=_peaks(midspan), successful=ok, model=model, u=u)


def traffic_mass_model(
    model: BridgeModel,
    *,
    traffic_mass_per_length: float = REFERENCE_TRAFFIC_MASS_PER_LENGTH,
    psi: float = PSI_21,
    lateral: float | None = None,
    height: float | None = None,
) -> BridgeModel:
    """`model` with EC8's quasi-permanent traffic mass psi Q_k (kg/m) on track 1 over the whole deck.

    Arguments:
        model: the `BridgeModel`.
        traffic_mass_per_length: Q_k (kg/m; default `REFERENCE_TRAFFIC_MASS_PER_LENGTH`, the reference
            CRH380A-type vehicle's mass 56 062.5 kg over its 25 m length: 2242.5 kg/m).
        psi: the combination factor (default `PSI_21` = 0.3, EN 1998-2's for railway bridges).
        lateral, height: where the mass sits relative to the deck axis (m); default the track 1 centre at rail
            head level from the model's spec (-2.5 m, +2.0 m for the reference bridge).

    Returns:
        A new `BridgeModel` with the line mass psi Q_k (kg/m) added. Raises `VbiInputError` if
        `traffic_mass_per_length` or `psi` is negative or not finite."""
    q = check_positive(traffic_mass_per_length, "traffic_mass_per_length", allow_zero=True)
    psi = check_positive(psi, "psi", allow_zero=True)
    if lateral is None or height is None:
        track = getattr(model.spec, "track", None)
        lat0 = -float(getattr(track, "outward_offset", 2.5)) if track is not None else -2.5
        h0 = float(getattr(track, "rail_height", 2.0)) if track is not None else 2.0
        lateral = lat0 if lateral is None else lateral
        height = h0 if height is None else height
    return model.with_line_mass(psi * q, lateral, height)


def conventional_seismic_analysis(
    motion: GroundMotion,
    spec: BridgeSpec | None = None,
    *,
    traffic_mass: bool = True,
    n_modes: int | None = None,
    f_max: float | None = 30.0,
    traffic_mass_per_length: float = REFERENCE_TRAFFIC_MASS_PER_LENGTH,
    **solve_kw,
) -> SeismicResponse:
    """The paper's conventional analysis (Section 3.2) in one call: assemble, add traffic mass, reduce, integrate.

    Arguments:
        motion: the `GroundMotion` (m/s^2).
        spec: the `BridgeSpec` (default the reference bridge, effective stiffness as in all the paper's seismic
            analyses unless the spec says otherwise).
        traffic_mass: add 0.3 Q_k on track 1 (`traffic_mass_model`) when True (default).
        n_modes: keep the lowest `n_modes` modes (default None: the modes up to `f_max`).
        f_max: keep the modes up to `f_max` (Hz; used when `n_modes` is None).
        traffic_mass_per_length: Q_k (kg/m; default the reference vehicle's, 2242.5 kg/m).
        **solve_kw: passed to `bridge_seismic_response` (`t_end`, `dt`, `save_dt`, `solver`, ...).

    Returns:
        The `SeismicResponse` of `bridge_seismic_response`."""
    spec = BridgeSpec() if spec is None else spec
    model = assemble_bridge(spec)
    if traffic_mass:
        model = traffic_mass_model(model, traffic_mass_per_length=traffic_mass_per_length)
    modal = modal_reduction(model, n_modes=n_modes, f_max=None if n_modes is not None else f_max)
    return bridge_seismic_response(modal, motion, **solve_kw)
