"""Moving loads on a modal bridge: a constant moving force and a single sprung mass (JAX side).

Both are integrated through `vbi_jax.integrate.StructuralTerm` with the `GeneralizedAlpha` diffrax solver
(trapezoidal rule by default, fixed steps, `diffrax.ConstantStepSize`), or any other diffrax solver for the
sprung mass. Per time step everything is pure jnp; the solve is jitted once per (number of modes, number of
steps, batch size). SI units: m, kg, s, N.
"""

from __future__ import annotations

import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._errors import check_finite, VbiInputError, check_positive
from ..bridge import ModalBridge, deck_point_modes
from ..integrate import GeneralizedAlpha, StructuralTerm

#: g of the moving-mass verification cases (m/s^2): 9.81, the value behind the reference file's 2.206 mm static
#: deflection; the package itself uses `vbi_jax.GRAVITY` (9.80665)
SPRUNG_MASS_CASE_GRAVITY = 9.81


# ----------------------------------------------------------------------------------------------- results
class MovingForceResponse(eqx.Module):
    """Response of a modal bridge to a constant vertical force crossing it at constant speed.

    - `t`: output times (s), (nt,) = the integration steps, from 0 to `t_end`.
    - `s`: output arc lengths (m), (ns,).
    - `q`: modal coordinates (kg^1/2 m), (nt, m).
    - `deflection`: downward vertical displacement of the deck at `s` (m, positive down), (nt, ns).
    - `midspan`: downward vertical displacement at s = L/2 (m), (nt,).
    - `passage_time`: L / speed (s); the force is on the deck for 0 <= t <= passage_time.

    With a batch of speeds every field has a leading batch axis."""

    t: Float[Array, "*b nt"]
    s: Float[Array, " ns"]
    q: Float[Array, "*b nt m"]
    deflection: Float[Array, "*b nt ns"]
    midspan: Float[Array, "*b nt"]
    passage_time: Float[Array, "*b"]

    @property
    def peak_midspan(self) -> Float[Array, "*b"]:
        """Largest downward midspan deflection while the force is on the deck (m)."""
        on = self.t <= self.passage_time[..., None] * (1 + 1e-12)
        return jnp.max(jnp.where(on, self.midspan, -jnp.inf), axis=-1)


class SprungMassResponse(eqx.Module):
    """Response of a modal bridge and of one sprung mass (mass, spring, dashpot on a massless contact point
    that stays on the deck) crossing it at constant speed.

    - `t`: output times (s), (nt,).
    - `q`: modal coordinates, (nt, m).
    - `midspan`: downward deck deflection at s = L/2 (m), (nt,).
    - `z`: upward displacement of the mass from its static position on a rigid support (m), (nt,).
    - `acceleration`: vertical acceleration of the mass (m/s^2, positive up), (nt,).
    - `contact_force`: force the contact point presses down on the deck (N): M g plus the suspension
      force, (nt,).
    - `passage_time`: L / speed (s)."""

    t: Float[Array, " nt"]
    q: Float[Array, "nt m"]
    midspan: Float[Array, " nt"]
    z: Float[Array, " nt"]
    acceleration: Float[Array, " nt"]
    contact_force: Float[Array, " nt"]
    passage_time: Float[Array, ""]

    def _on(self, x):
        on = self.t <= self.passage_time * (1 + 1e-12)
        return jnp.where(on, x, -jnp.inf)

    @property
    def peak_midspan(self) -> Float[Array, ""]:
        """Largest downward midspan deflection while the mass is on the deck (m)."""
        return jnp.max(self._on(self.midspan))

    @property
    def peak_acceleration(self) -> Float[Array, ""]:
        """Largest |acceleration| of the mass while it is on the deck (m/s^2)."""
        return jnp.max(self._on(jnp.abs(self.acceleration)))


# ----------------------------------------------------------------------------------------------- forces
def _uz(modal, s, lateral, height):
    return deck_point_modes(modal, s, lateral, height)[:, 2]


class _MovingForce(eqx.Module):
    """Modal load of a vertical force P (N, positive down) at s = v t: -P phi_z(v t)."""

    modal: ModalBridge
    force: Float[Array, ""]
    speed: Float[Array, ""]
    lateral: Float[Array, ""]
    height: Float[Array, ""]

    def __call__(self, t, u, v, args):
        return -self.force * _uz(self.modal, self.speed * t, self.lateral, self.height)


class _SprungMassCoupling(eqx.Module):
    """Coupling forces of the sprung mass on the state (q (m,), z) (m + 1 DOFs).

    The constant diagonal parts (1, 2 zeta omega, omega^2 for the modes; M, c, k for the mass) are in the
    term's matrices; the rest of the exact coupled equations, which changes with the contact position
    s = v t, is here:

        modes: f_q = phi(s) [ -M g - k (w - z) - c (w' - z') ],   w = phi(s) . q,  w' = phi . q' + v phi_s . q
        mass:  f_z = k w + c w'
    """

    modal: ModalBridge
    mass: Float[Array, ""]
    stiffness: Float[Array, ""]
    damping: Float[Array, ""]
    speed: Float[Array, ""]
    gravity: Float[Array, ""]
    lateral: Float[Array, ""]
    height: Float[Array, ""]

    def contact(self, t, u, v):
        m = self.modal.n_modes
        s = self.speed * t
        phi, dphi = jax.jvp(lambda x: _uz(self.modal, x, self.lateral, self.height), (s,), (jnp.ones_like(s),))
        w = phi @ u[:m]
        wdot = phi @ v[:m] + self.speed * (dphi @ u[:m])
        # suspension force pushing the mass up (N); the deck feels it downward, with the weight
        fs = self.stiffness * (w - u[m]) + self.damping * (wdot - v[m])
        return phi, w, wdot, fs

    def __call__(self, t, u, v, args):
        phi, w, wdot, fs = self.contact(t, u, v)
        fq = phi * (-self.mass * self.gravity - fs)
        fz = self.stiffness * w + self.damping * wdot
        return jnp.concatenate([fq, fz[None]])


# ----------------------------------------------------------------------------------------------- cores
def _solve_moving(modal, force, speed, t_end, n_steps, s_out, lateral, height, capacity, rho_inf):
    # n_steps is traced: one compile serves every step count up to `capacity` (steps past the end are inf)
    m = modal.n_modes
    term = StructuralTerm(
        jnp.ones(m),
        2 * modal.zeta * modal.omega,
        modal.omega**2,
        _MovingForce(modal, force, speed, lateral, height),
        diagonal=True,
    )
    y0 = (jnp.zeros(m), jnp.zeros(m))
    sol = dfx.diffeqsolve(
        term,
        GeneralizedAlpha(rho_inf=rho_inf),
        0.0,
        t_end,
        t_end / n_steps,
        y0,
        saveat=dfx.SaveAt(t0=True, steps=True),
        stepsize_controller=dfx.ConstantStepSize(),
        max_steps=capacity,
    )
    q = sol.ys[0]
    shapes = jax.vmap(lambda x: _uz(modal, x, 0.0, 0.0))(s_out)  # (ns, m) on the deck axis
    mid = _uz(modal, 0.5 * modal.length, 0.0, 0.0)
    return MovingForceResponse(
        t=sol.ts, s=s_out, q=q, deflection=-(q @ shapes.T), midspan=-(q @ mid), passage_time=modal.length / speed
    )


@eqx.filter_jit
def _moving_batch(modals, force, speeds, t_ends, n_steps, s_out, lateral, height, capacity, rho_inf):
    """vmap over a stacked `modals` (leading batch axis on every leaf), speeds, end times and step counts:
    one compile per (batch, modes, capacity)."""

    def fn(md, sp, te, n):
        return _solve_moving(md, force, sp, te, n, s_out, lateral, height, capacity, rho_inf)

    out = jax.vmap(fn)(modals, speeds, t_ends, n_steps)
    return eqx.tree_at(lambda r: r.s, out, s_out)


def stack_modal(modal: ModalBridge, n: int) -> ModalBridge:
    """`n` copies of `modal` stacked along a new leading axis (for the batched solves)."""
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), modal)


def _trim(out: MovingForceResponse) -> MovingForceResponse:
    # drop the unused tail of the step buffer (NumPy side, after the solve)
    keep = int(np.max(np.sum(np.isfinite(np.asarray(out.t)), axis=-1)))
    return eqx.tree_at(
        lambda r: (r.t, r.q, r.deflection, r.midspan),
        out,
        (out.t[..., :keep], out.q[..., :keep, :], out.deflection[..., :keep, :], out.midspan[..., :keep]),
    )


@eqx.filter_jit
def _sprung_core(
    modal, mass, stiffness, damping, speed, gravity, t_end, lateral, height, n_steps, rho_inf, solver, rtol, atol
):
    m = modal.n_modes
    coupling = _SprungMassCoupling(modal, mass, stiffness, damping, speed, gravity, lateral, height)
    term = StructuralTerm(
        jnp.concatenate([jnp.ones(m), mass[None]]),
        jnp.concatenate([2 * modal.zeta * modal.omega, damping[None]]),
        jnp.concatenate([modal.omega**2, stiffness[None]]),
        coupling,
        diagonal=True,
    )
    ts = jnp.linspace(0.0, t_end, n_steps + 1)
    y0 = (jnp.zeros(m + 1), jnp.zeros(m + 1))
    if solver is None:
        sol = dfx.diffeqsolve(
            term,
            GeneralizedAlpha(rho_inf=rho_inf, n_corrections=2),
            0.0,
            t_end,
            t_end / n_steps,
            y0,
            saveat=dfx.SaveAt(ts=ts),
            stepsize_controller=dfx.ConstantStepSize(),
            max_steps=n_steps + 4,
        )
    else:
        sol = dfx.diffeqsolve(
            term,
            solver,
            0.0,
            t_end,
            t_end / n_steps,
            y0,
            saveat=dfx.SaveAt(ts=ts),
            stepsize_controller=dfx.PIDController(rtol=rtol, atol=atol),
            max_steps=100 * n_steps + 1000,
        )
    u, v = sol.ys
    phi, w, wdot, fs = jax.vmap(coupling.contact)(ts, u, v)
    mid = _uz(modal, 0.5 * modal.length, 0.0, 0.0)
    on = jnp.any(phi != 0.0, axis=-1)
    return SprungMassResponse(
        t=ts,
        q=u[:, :m],
        midspan=-(u[:, :m] @ mid),
        z=u[:, m],
        acceleration=fs / mass,
        contact_force=jnp.where(on, mass * gravity + fs, 0.0),
        passage_time=modal.length / speed,
    )


# ----------------------------------------------------------------------------------------------- checks
def _check_modal(modal, source):
    if not isinstance(modal, ModalBridge):
        raise VbiInputError(
            f"expected a ModalBridge (vbi_jax.bridge.modal_reduction), got {type(modal).__name__}",
            source=source,
            field="modal",
        )
    if modal.omega.ndim != 1:
        raise VbiInputError("expected a single (not stacked) ModalBridge", source=source, field="modal")


def _finite(value, field, source):
    return check_finite(value, field, source=source)


def _steps(dt, n_steps, t_end, source):
    if (dt is None) == (n_steps is None):
        raise VbiInputError("give exactly one of dt (s) or n_steps", source=source, field="dt")
    if n_steps is not None:
        if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 1:
            raise VbiInputError(f"expected a positive integer, got {n_steps!r}", source=source, field="n_steps")
        return int(n_steps)
    dt = check_positive(dt, "dt", source=source)
    return max(1, math.ceil(float(np.max(t_end)) / dt - 1e-9))


# ----------------------------------------------------------------------------------------------- public
def moving_force_response(
    modal: ModalBridge,
    force_N: float,
    speed,
    *,
    dt: float | None = None,
    n_steps: int | None = None,
    lateral: float = 0.0,
    height: float = 0.0,
    t_end=None,
    s=None,
    rho_inf: float = 1.0,
) -> MovingForceResponse:
    r"""Modal response of `modal` to a constant vertical force `force_N` (N, positive down) entering the deck
    at s = 0 at t = 0 and moving at `speed` (m/s): `q'' + 2 zeta omega q' + omega^2 q = -P phi_z(v t)`, with
    `phi_z` the vertical mode shapes at (`lateral`, `height`) of the section (`deck_point_modes`); zero load
    once the force has left the deck.

    - `speed`: a scalar, or a 1-D array of speeds solved together (vmapped: one compile for the batch).
    - `dt` (s) or `n_steps`: give one. With `dt` the step is `t_end / ceil(t_end / dt)` (<= dt); with
      `n_steps` every speed takes that many steps (the same shape for the whole batch).
    - `t_end`: end time (s), scalar or one per speed; default the passage time L / speed.
    - `s`: arc lengths (m) where `deflection` is returned; default L/4, L/2, 3L/4.
    - `rho_inf`: spectral radius of the generalised-alpha solver (1: trapezoidal rule, no dissipation).

    Returns a `MovingForceResponse` (deflections positive down, on the deck axis)."""
    src = "moving_force_response"
    _check_modal(modal, src)
    P = _finite(force_N, "force_N", src)
    speeds = np.atleast_1d(np.asarray(speed, dtype=float))
    if speeds.ndim != 1 or speeds.size == 0 or not np.all(np.isfinite(speeds)) or np.any(speeds <= 0):
        raise VbiInputError(f"expected speed(s) > 0 (m/s), got {speed!r}", source=src, field="speed")
    L = float(modal.length)
    passage = L / speeds
    if t_end is None:
        t_ends = passage
    else:
        t_ends = np.broadcast_to(np.asarray(t_end, dtype=float), speeds.shape).copy()
        if not np.all(np.isfinite(t_ends)) or np.any(t_ends <= 0):
            raise VbiInputError(f"expected t_end > 0 (s), got {t_end!r}", source=src, field="t_end")
    n = _steps(dt, n_steps, t_ends, src)
    lat, h = _finite(lateral, "lateral", src), _finite(height, "height", src)
    if not 0.0 <= float(rho_inf) <= 1.0:
        raise VbiInputError(f"expected 0 <= rho_inf <= 1, got {rho_inf!r}", source=src, field="rho_inf")
    s_out = np.array([0.25, 0.5, 0.75]) * L if s is None else np.atleast_1d(np.asarray(s, dtype=float))
    if s_out.ndim != 1 or not np.all(np.isfinite(s_out)):
        raise VbiInputError(f"expected finite arc lengths (m), got {s!r}", source=src, field="s")
    b = speeds.size
    steps = np.full((b,), n, dtype=np.int64)
    out = _moving_batch(
        stack_modal(modal, b),
        jnp.asarray(P),
        jnp.asarray(speeds),
        jnp.asarray(t_ends),
        jnp.asarray(steps),
        jnp.asarray(s_out),
        jnp.asarray(lat),
        jnp.asarray(h),
        n + 1,
        float(rho_inf),
    )
    out = _trim(out)
    if np.ndim(speed) == 0:
        out = jax.tree_util.tree_map(lambda x: x[0], out)
        out = eqx.tree_at(lambda r: r.s, out, jnp.asarray(s_out))
    return out


def moving_force_batch(
    modals: ModalBridge, force_N: float, speeds, n_steps, *, capacity: int, t_end=None, rho_inf: float = 1.0
) -> MovingForceResponse:
    """A batch of moving-force solves in one vmapped, jitted call: bridges `modals` stacked along a leading
    axis (`stack_modal`, or the same bridge with some modes switched off), one speed (m/s) and one step
    count each (<= `capacity`, the static size of the step buffer: one compile serves every step count).
    Outputs at L/4, L/2, 3L/4 of the first bridge; entries past a run's last step are inf. Deflections and
    `peak_midspan` as in `moving_force_response`."""
    src = "moving_force_batch"
    if not isinstance(modals, ModalBridge) or modals.omega.ndim != 2:
        raise VbiInputError(
            "expected a stacked ModalBridge (leaves with a leading batch axis)", source=src, field="modals"
        )
    b = modals.omega.shape[0]
    speeds = np.broadcast_to(np.asarray(speeds, dtype=float), (b,)).copy()
    if not np.all(np.isfinite(speeds)) or np.any(speeds <= 0):
        raise VbiInputError(f"expected speeds > 0 (m/s), got {speeds!r}", source=src, field="speeds")
    steps = np.broadcast_to(np.asarray(n_steps), (b,))
    if isinstance(capacity, bool) or int(capacity) != capacity or capacity < 1:
        raise VbiInputError(f"expected a positive integer, got {capacity!r}", source=src, field="capacity")
    if not np.issubdtype(steps.dtype, np.integer) or np.any(steps < 1) or np.any(steps > capacity):
        raise VbiInputError(
            f"expected integers in [1, capacity = {capacity}], got {n_steps!r}", source=src, field="n_steps"
        )
    steps = steps.astype(np.int64)  # one dtype, one compile
    lengths = np.asarray(modals.length, dtype=float)
    t_ends = lengths / speeds if t_end is None else np.broadcast_to(np.asarray(t_end, float), (b,)).copy()
    if not np.all(np.isfinite(t_ends)) or np.any(t_ends <= 0):
        raise VbiInputError(f"expected t_end > 0 (s), got {t_end!r}", source=src, field="t_end")
    s_out = np.array([0.25, 0.5, 0.75]) * float(lengths[0])
    return _moving_batch(
        modals,
        jnp.asarray(_finite(force_N, "force_N", src)),
        jnp.asarray(speeds),
        jnp.asarray(t_ends),
        jnp.asarray(steps),
        jnp.asarray(s_out),
        jnp.asarray(0.0),
        jnp.asarray(0.0),
        int(capacity),
        float(rho_inf),
    )


def sprung_mass_response(
    modal: ModalBridge,
    mass: float,
    stiffness: float,
    damping: float,
    speed: float,
    *,
    dt: float | None = None,
    n_steps: int | None = None,
    t_end: float | None = None,
    lateral: float = 0.0,
    height: float = 0.0,
    gravity: float = SPRUNG_MASS_CASE_GRAVITY,
    rho_inf: float = 1.0,
    solver: dfx.AbstractSolver | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-12,
) -> SprungMassResponse:
    r"""A single sprung mass (`mass` kg on a spring `stiffness` N/m and a dashpot `damping` N s/m, above a
    massless contact point that stays on the deck) crossing `modal` at `speed` (m/s), the Biggs / Yang and
    Yau example. It enters at s = 0 at t = 0 at rest in its static position.

    One `StructuralTerm` over the m modes plus the mass's vertical DOF z (up). Its constant diagonal matrices
    hold (1, 2 zeta omega, omega^2) for the modes and (mass, damping, stiffness) for z; the coupling, which
    changes with the contact position s = v t, is the force function (exact coupled equations, no
    linearisation): the deck receives `phi(s) (-M g - f_s)` with the suspension force
    `f_s = k (w - z) + c (w' - z')`, `w = phi(s) . q`, `w' = phi . q' + v dphi/ds . q` (the convective term
    through `jax.jvp` of `deck_point_modes`), and the mass `M z'' = f_s`.

    Default integrator: `GeneralizedAlpha(rho_inf)` with two fixed-point passes on the coupling, fixed steps
    (`dt` or `n_steps`). Any diffrax `solver` (e.g. `diffrax.Tsit5()`, `Kvaerno5()`) runs the same term
    with an adaptive `PIDController(rtol, atol)`, saving at the same times.

    Returns a `SprungMassResponse`."""
    src = "sprung_mass_response"
    _check_modal(modal, src)
    Mv = check_positive(mass, "mass", source=src)
    kv = check_positive(stiffness, "stiffness", source=src)
    cv = check_positive(damping, "damping", source=src, allow_zero=True)
    v = check_positive(speed, "speed", source=src)
    g = _finite(gravity, "gravity", src)
    L = float(modal.length)
    te = L / v if t_end is None else check_positive(t_end, "t_end", source=src)
    n = _steps(dt, n_steps, te, src)
    if solver is not None and not isinstance(solver, dfx.AbstractSolver):
        raise VbiInputError(f"expected a diffrax solver, got {solver!r}", source=src, field="solver")
    lat, h = _finite(lateral, "lateral", src), _finite(height, "height", src)
    if not 0.0 <= float(rho_inf) <= 1.0:
        raise VbiInputError(f"expected 0 <= rho_inf <= 1, got {rho_inf!r}", source=src, field="rho_inf")
    a = jnp.asarray
    return _sprung_core(
        modal, a(Mv), a(kv), a(cv), a(v), a(g), a(te), a(lat), a(h), n, float(rho_inf), solver, float(rtol), float(atol)
    )
