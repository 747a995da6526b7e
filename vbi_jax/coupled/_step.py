"""One step of the production path, and the observers that watch it.

Every fixed-step driver (`simulate`, the campaign's batches and its shared pre-earthquake runs,
`vbi_jax.sensitivity.smooth_response`) is a short loop over `run_step`:

    run = Run.make(system, motion, linear, t0, dt, solver)
    carry = run_start(run, observers, y0)               # RunCarry at t0, steady observers
    carry, _ = jax.lax.scan(lambda c, _: run_step(run, observers, c), carry, None, length=n)
    result = [o.finalise(run, x) for o, x in zip(observers, carry.observed)]

`observers` is a tuple of objects with `init(run, t, state, aux)`, `update(run, value, k, t, state, aux)` and
`finalise(run, value)`: the running peaks and failure flags (`PeakObserver`), the EN 14363-style sliding
means (`EN14363Observer`), the KS aggregates of the sensitivity path. Each sees the state and the
`CoupledAux` of the field evaluated at every step's end, which is also the next step's first RK stage
(`ScanRungeKutta` takes it from the carry), so observing costs no field evaluation.
"""

from __future__ import annotations

import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int, PyTree

from ..ground import GroundMotion
from ..integrate import ScanRungeKutta
from ..metrics import (
    EN14363Peaks,
    EN14363Setup,
    en14363_initial_state,
    en14363_peaks_init,
    en14363_peaks_update,
    en14363_step,
    window_inside,
)
from ..vehicle import LinearVehicle, dofs, wheel_arc_lengths
from ._system import CoupledAux, CoupledState, CoupledSystem, coupled_accelerations


def vector_field(t, y: CoupledState, args) -> CoupledState:
    """diffrax vector field on the `CoupledState` pytree; `args` = (system, motion, linear)."""
    system, motion, linear = args
    qvdd, qbdd, _ = coupled_accelerations(system, t, y, motion, linear)
    return CoupledState(y.qv_dot, qvdd, y.qb_dot, qbdd)


class Run(eqx.Module):
    """What a fixed-step run holds fixed: the system, the ground motion (None: no earthquake), the vehicle
    model (`LinearVehicle`, or None for the exact kinematics), the start time `t0` (s, step 0), the step
    `dt` (s) and the explicit solver (a `ScanRungeKutta` reuses the field at each step's end as the next
    step's first stage)."""

    system: CoupledSystem
    motion: GroundMotion | None
    linear: LinearVehicle | None
    t0: Float[Array, ""]
    dt: Float[Array, ""]
    solver: dfx.AbstractSolver

    @property
    def reuses_field(self) -> bool:
        return isinstance(self.solver, ScanRungeKutta)

    def time(self, k):
        """Time (s) after `k` steps."""
        return self.t0 + k * self.dt

    def evaluate(self, t, state: CoupledState):
        """(the state's derivative as a `CoupledState`, `CoupledAux`) at time `t` (s)."""
        qvdd, qbdd, aux = coupled_accelerations(self.system, t, state, self.motion, self.linear)
        return CoupledState(state.qv_dot, qvdd, state.qb_dot, qbdd), aux

    def args(self):
        return self.system, self.motion, self.linear


class RunCarry(eqx.Module):
    """The loop's carry: `k` steps taken, the `state` at t0 + k dt, the solver's state (for `ScanRungeKutta`
    the field at that time, the next step's first stage) and one value per observer."""

    k: Int[Array, ""]
    state: CoupledState
    solver_state: PyTree
    observed: tuple


def run_start(run: Run, observers: tuple, y0: CoupledState, k0=0) -> RunCarry:
    """The carry at step `k0` (default 0, time t0 + k0 dt) from the state `y0`; the observers start there."""
    t = run.time(k0)
    f0, aux0 = run.evaluate(t, y0)
    term = dfx.ODETerm(vector_field)
    sstate = f0 if run.reuses_field else run.solver.init(term, t, t + run.dt, y0, run.args())
    observed = tuple(o.init(run, t, y0, aux0) for o in observers)
    return RunCarry(jnp.asarray(k0), y0, sstate, observed)


def run_step(run: Run, observers: tuple, carry: RunCarry):
    """One step: (the carry after it, (its end time, state, aux))."""
    ta = run.time(carry.k)
    tb = ta + run.dt
    term = dfx.ODETerm(vector_field)
    y1, _, _, ss1, _ = run.solver.step(term, ta, tb, carry.state, run.args(), carry.solver_state, False)
    f1, aux = run.evaluate(tb, y1)
    ss1 = f1 if run.reuses_field else ss1
    k1 = carry.k + 1
    observed = tuple(o.update(run, v, k1, tb, y1, aux) for o, v in zip(observers, carry.observed))
    return RunCarry(k1, y1, ss1, observed), (tb, y1, aux)


def run_until(run: Run, observers: tuple, carry: RunCarry, k_end) -> RunCarry:
    """The carry after stepping until `k_end` steps are taken (a traced count: a `while_loop`, so one
    compiled program serves runs of any length; nothing is done when carry.k >= k_end)."""
    return jax.lax.while_loop(lambda c: c.k < k_end, lambda c: run_step(run, observers, c)[0], carry)


def quiet_steps(t0: float, dt: float, arrival: float, n_steps: int) -> int:
    """The number of steps k (0..n_steps) of a run starting at `t0` (s) with step `dt` (s) over which a ground
    motion arriving at `arrival` (s) is still exactly zero: every RK stage of the first k steps and the
    field at their end (the next step's first stage) lie before the arrival, to a millionth of a step. The
    run's first k steps are then the earthquake-free run's."""
    x = (float(arrival) - float(t0)) / float(dt)
    if not math.isfinite(x):
        return int(n_steps) if x > 0 else 0
    return int(min(max(math.ceil(x - 1e-6) - 1, 0), int(n_steps)))


# ------------------------------------------------------------------------------------------ observers


class Peaks(eqx.Module):
    """Peaks over the run (m, N, m/s^2, -). Per wheel (n, 8): `derailment` max Q/P, `offload` max
    (P0 - P)/P0, `min_wheel_load` N; per vehicle (n,): `car_acc_vertical`, `car_acc_lateral` max |a|;
    bridge: `midspan_vertical_max/min`, `midspan_radial_max/min` (m; radial + outward), `deck_vertical`
    max |u_z| over the deck grid; `max_gap` max |g_N| (m); `adjacent_relative` max distance between the
    car bodies of adjacent vehicles relative to their nominal spacing (m)."""

    derailment: Float[Array, "n 8"]
    offload: Float[Array, "n 8"]
    min_wheel_load: Float[Array, "n 8"]
    car_acc_vertical: Float[Array, " n"]
    car_acc_lateral: Float[Array, " n"]
    midspan_vertical_max: Float[Array, ""]
    midspan_vertical_min: Float[Array, ""]
    midspan_radial_max: Float[Array, ""]
    midspan_radial_min: Float[Array, ""]
    deck_vertical: Float[Array, ""]
    max_gap: Float[Array, ""]
    adjacent_relative: Float[Array, ""]


class ContactLoss(eqx.Module):
    """The first loss of wheel-rail contact (normal force <= 0): `time` (s, inf if never), `vehicle` and
    `wheel` (-1 if never), and `vehicle_time` (n,): each vehicle's first loss (s, inf if never)."""

    time: Float[Array, ""]
    vehicle: Int[Array, ""]
    wheel: Int[Array, ""]
    vehicle_time: Float[Array, " n"]


class Watch(eqx.Module):
    """What `PeakObserver` carries: the running `peaks`, the first contact loss and whether any state was
    non-finite."""

    peaks: Peaks
    loss: ContactLoss
    nonfinite: Bool[Array, ""]


def _init_peaks(n):
    z, zn = jnp.zeros((n, 8)), jnp.zeros(n)
    inf = jnp.asarray(jnp.inf)
    return Peaks(
        z - inf, z - inf, z + inf, zn, zn, -inf, inf, -inf, inf, jnp.asarray(0.0), jnp.asarray(0.0), jnp.asarray(0.0)
    )


def _peaks_now(pk: Peaks, aux: CoupledAux, state: CoupledState, system: CoupledSystem, mid, grid) -> Peaks:
    P0 = system.train.vehicle.nominal_wheel_load
    P = aux.P
    qp = jnp.abs(aux.Q) / jnp.maximum(P, 1.0)
    off = (P0 - P) / P0
    dm = mid.T @ state.qb  # (4,)
    dg = jnp.einsum("gmc,m->gc", grid, state.qb)
    car = state.qv[:, dofs.car_body_dof("x") : dofs.car_body_dof("z") + 1]  # the car bodies' positions
    rel = jnp.max(jnp.linalg.norm(car[1:] - car[:-1], axis=-1)) if system.n_vehicles > 1 else jnp.asarray(0.0)
    return Peaks(
        derailment=jnp.maximum(pk.derailment, qp),
        offload=jnp.maximum(pk.offload, off),
        min_wheel_load=jnp.minimum(pk.min_wheel_load, P),
        car_acc_vertical=jnp.maximum(pk.car_acc_vertical, jnp.abs(aux.car_acc_vertical)),
        car_acc_lateral=jnp.maximum(pk.car_acc_lateral, jnp.abs(aux.car_acc_lateral)),
        midspan_vertical_max=jnp.maximum(pk.midspan_vertical_max, dm[2]),
        midspan_vertical_min=jnp.minimum(pk.midspan_vertical_min, dm[2]),
        midspan_radial_max=jnp.maximum(pk.midspan_radial_max, -dm[1]),
        midspan_radial_min=jnp.minimum(pk.midspan_radial_min, -dm[1]),
        deck_vertical=jnp.maximum(pk.deck_vertical, jnp.max(jnp.abs(dg[:, 2]))),
        max_gap=jnp.maximum(pk.max_gap, jnp.max(jnp.abs(aux.gap))),
        adjacent_relative=jnp.maximum(pk.adjacent_relative, rel),
    )


def update_peaks(
    pk: Peaks, aux: CoupledAux, state: CoupledState, system: CoupledSystem, mid, grid, t, t_stop=jnp.inf, t_start=0.0
) -> Peaks:
    """The peaks after the sample at time `t` (s); the settling run on the approach (t < `t_start`, 0) does
    not count, nor anything after `t_stop`."""
    new = _peaks_now(pk, aux, state, system, mid, grid)
    return jax.tree_util.tree_map(lambda a, b: jnp.where((t >= t_start) & (t <= t_stop), a, b), new, pk)


def record_loss(loss: ContactLoss, aux: CoupledAux, t, t_stop=jnp.inf, t_start=0.0) -> ContactLoss:
    """`loss` after the sample at time `t` (s): the first wheel whose normal force is <= 0 in
    [`t_start` (0), `t_stop`]."""
    lost = aux.P <= 0.0
    inside = (t >= t_start) & (t <= t_stop)
    first = jnp.isinf(loss.time) & jnp.any(lost) & inside
    idx = jnp.argmax(lost.reshape(-1))
    per = jnp.where(jnp.isinf(loss.vehicle_time) & jnp.any(lost, axis=1) & inside, t, loss.vehicle_time)
    return ContactLoss(
        jnp.where(first, t, loss.time),
        jnp.where(first, idx // 8, loss.vehicle),
        jnp.where(first, idx % 8, loss.wheel),
        per,
    )


def no_loss(n_vehicles: int) -> ContactLoss:
    return ContactLoss(jnp.asarray(jnp.inf), jnp.asarray(-1), jnp.asarray(-1), jnp.full(n_vehicles, jnp.inf))


def _stop(t_stop, dt):
    # a step time on t_stop (or on 0) counts whatever its rounding (t = t0 + k dt, computed in the loop,
    # rounds differently in a vmapped and a single program)
    return t_stop + 1e-6 * dt


def _from(dt):
    return -1e-6 * dt


class PeakObserver(eqx.Module):
    """Running peaks (`Peaks`), first contact loss and the non-finite flag over t in [0, `t_stop`] (s; a
    step time within a millionth of a step of 0 or `t_stop` counts);
    `mid` (m, 4) and `grid` (ng, m, 4) the deck's mode shapes at its midpoint and along its grid."""

    mid: Float[Array, "m 4"]
    grid: Float[Array, "ng m 4"]
    t_stop: Float[Array, ""]

    def init(self, run: Run, t, state, aux) -> Watch:
        t0 = _from(run.dt)
        pk = update_peaks(
            _init_peaks(run.system.n_vehicles), aux, state, run.system, self.mid, self.grid, t, t_start=t0
        )
        return Watch(pk, record_loss(no_loss(run.system.n_vehicles), aux, t, t_start=t0), jnp.asarray(False))

    def update(self, run: Run, w: Watch, k, t, state, aux) -> Watch:
        finite = jnp.all(jnp.isfinite(aux.P)) & jnp.all(jnp.isfinite(state.qb))
        stop, start = _stop(self.t_stop, run.dt), _from(run.dt)
        return Watch(
            update_peaks(w.peaks, aux, state, run.system, self.mid, self.grid, t, stop, start),
            record_loss(w.loss, aux, t, stop, start),
            w.nonfinite | ~finite,
        )

    def finalise(self, run: Run, w: Watch) -> Watch:
        return w


class EN14363Observer(eqx.Module):
    """The EN 14363-style evaluation of every wheel (`vbi_jax.metrics.EN14363Setup`): filters, sliding
    windows and the distance above Nadal's limit run from the start (steady at it); the peaks count the
    windows inside [0, `t_stop`], the part of the run `PeakObserver` counts."""

    setup: EN14363Setup
    t_stop: Float[Array, ""]

    def init(self, run: Run, t, state, aux):
        return en14363_initial_state(self.setup, aux.Q, aux.P), en14363_peaks_init(self.setup, aux.P.shape)

    def update(self, run: Run, value, k, t, state, aux):
        st, pk = value
        st, _, m_yq, m_off = en14363_step(self.setup, st, aux.Q, aux.P)
        position = wheel_arc_lengths(run.system.train, t, state.qv)
        return st, en14363_peaks_update(
            self.setup, pk, st, m_yq, m_off, t, position, window_inside(self.setup, t, 0.0, _stop(self.t_stop, run.dt))
        )

    def finalise(self, run: Run, value) -> EN14363Peaks:
        return value[1]
