"""What a fixed-step run watches: observers of the state and wheel forces at every step's end.

An observer is an `eqx.Module` with `init(run, t, state, aux)` (its value at the start), `update(run, value,
k, t, state, aux)` (after step k, at time t) and `finalise(run, value)` (its output). The loop
(`vbi_jax.coupled._loop`) carries one value per observer; in a shared-schedule batch each member has its
own value (the loop vmaps `init` and `update` over the members) unless the observer looks at the whole
batch (`batch_level`, e.g. the schedule offset). Each sees the state and the `CoupledAux` of the field
evaluated at every step's end, which is also the next step's first Runge-Kutta stage, so observing costs no
field evaluation.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..metrics import (
    EN14363Peaks,
    EN14363Setup,
    en14363_initial_state,
    en14363_peaks_init,
    en14363_peaks_update,
    en14363_step,
    window_inside,
)
from ..vehicle import dofs, wheel_arc_lengths
from ._field import CoupledAux
from ._system import CoupledState, CoupledSystem


class AbstractObserver(eqx.Module):
    """The interface of an observer of a fixed-step run (see the module's docstring)."""

    #: whether `init` and `update` see the whole batch of a shared-schedule run (else each member's own)
    batch_level: ClassVar[bool] = False

    @abc.abstractmethod
    def init(self, run, t, state: CoupledState, aux: CoupledAux):
        """The observer's value at the run's start (time `t`, s)."""

    @abc.abstractmethod
    def update(self, run, value, k, t, state: CoupledState, aux: CoupledAux):
        """The value after step `k` (at time `t`, s), from the previous `value`."""

    @abc.abstractmethod
    def finalise(self, run, value):
        """The observer's output from its last value."""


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


class PeakRecord(eqx.Module):
    """What `PeakObserver` carries and returns: the running `peaks`, the first contact loss, whether any
    state was non-finite, and whether the constraint drifted above the tolerance (`drift`)."""

    peaks: Peaks
    loss: ContactLoss
    nonfinite: Bool[Array, ""]
    drift: Bool[Array, ""]


def no_peaks(n_vehicles: int) -> Peaks:
    """The peaks before any sample: maxima at -inf, minima at +inf, the non-negative ones at 0."""
    z, zn = jnp.zeros((n_vehicles, 8)), jnp.zeros(n_vehicles)
    inf = jnp.asarray(jnp.inf)
    return Peaks(
        z - inf, z - inf, z + inf, zn, zn, -inf, inf, -inf, inf, jnp.asarray(0.0), jnp.asarray(0.0), jnp.asarray(0.0)
    )


def no_loss(n_vehicles: int) -> ContactLoss:
    """No contact loss yet."""
    return ContactLoss(jnp.asarray(jnp.inf), jnp.asarray(-1), jnp.asarray(-1), jnp.full(n_vehicles, jnp.inf))


def wheel_measures(system: CoupledSystem, aux: CoupledAux):
    """Per wheel (n, 8): the derailment factor |Q| / P (P floored at 1 N) and the offload factor (P0 - P) / P0
    against the vehicle's nominal static wheel load P0."""
    P0 = system.train.vehicle.nominal_wheel_load
    P = aux.P
    return jnp.abs(aux.Q) / jnp.maximum(P, 1.0), (P0 - P) / P0


def _peaks_with(pk: Peaks, aux: CoupledAux, state: CoupledState, system: CoupledSystem, mid, grid) -> Peaks:
    qp, off = wheel_measures(system, aux)
    P = aux.P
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


def update_peaks(pk: Peaks, aux: CoupledAux, state: CoupledState, system: CoupledSystem, mid, grid, inside) -> Peaks:
    """The peaks after a sample, which counts where `inside` (a boolean) holds."""
    new = _peaks_with(pk, aux, state, system, mid, grid)
    return jax.tree_util.tree_map(lambda a, b: jnp.where(inside, a, b), new, pk)


def record_loss(loss: ContactLoss, aux: CoupledAux, t, inside) -> ContactLoss:
    """`loss` after the sample at time `t` (s): the first wheel whose normal force is <= 0 where `inside`."""
    lost = aux.P <= 0.0
    first = jnp.isinf(loss.time) & jnp.any(lost) & inside
    idx = jnp.argmax(lost.reshape(-1))
    per = jnp.where(jnp.isinf(loss.vehicle_time) & jnp.any(lost, axis=1) & inside, t, loss.vehicle_time)
    return ContactLoss(
        jnp.where(first, t, loss.time),
        jnp.where(first, idx // 8, loss.vehicle),
        jnp.where(first, idx % 8, loss.wheel),
        per,
    )


def window_end(t_stop, dt):
    """The last time (s) a sample counts in a window ending at `t_stop` on a grid of step `dt`: a step time on
    `t_stop` counts whatever its rounding (t0 + k dt rounds differently in a vmapped and a single program)."""
    return t_stop + 1e-6 * dt


def window_begin(dt):
    """The first time (s) a sample counts in a window starting at t = 0 (the first axle on the deck) on a grid
    of step `dt` (a step time on 0 counts whatever its rounding)."""
    return -1e-6 * dt


class PeakObserver(AbstractObserver):
    """The running peaks (`Peaks`), the first contact loss and the non-finite and drift flags over t in
    [0, `t_stop`] (s; a step time within a millionth of a step of either end counts).

    Fields: `mid` (m, 4) and `grid` (ng, m, 4) the deck's mode shapes at its midpoint and along its grid;
    `t_stop` (s) the window's end; `drift_tolerance` (m) the largest constraint residual |g_N| before the
    run is flagged."""

    mid: Float[Array, "m 4"]
    grid: Float[Array, "ng m 4"]
    t_stop: Float[Array, ""]
    drift_tolerance: Float[Array, ""]

    def _record(self, run, record: PeakRecord, t, state, aux, finite) -> PeakRecord:
        inside = (t >= window_begin(run.dt)) & (t <= window_end(self.t_stop, run.dt))
        peaks = update_peaks(record.peaks, aux, state, run.system, self.mid, self.grid, inside)
        return PeakRecord(peaks, record_loss(record.loss, aux, t, inside), record.nonfinite | ~finite, record.drift)

    def init(self, run, t, state, aux) -> PeakRecord:
        n = run.system.n_vehicles
        inside = t >= window_begin(run.dt)
        peaks = update_peaks(no_peaks(n), aux, state, run.system, self.mid, self.grid, inside)
        return PeakRecord(peaks, record_loss(no_loss(n), aux, t, inside), jnp.asarray(False), jnp.asarray(False))

    def update(self, run, value: PeakRecord, k, t, state, aux) -> PeakRecord:
        finite = jnp.all(jnp.isfinite(aux.P)) & jnp.all(jnp.isfinite(state.qb))
        return self._record(run, value, t, state, aux, finite)

    def finalise(self, run, value: PeakRecord) -> PeakRecord:
        return eqx.tree_at(lambda r: r.drift, value, value.peaks.max_gap > self.drift_tolerance)


class EN14363Observer(AbstractObserver):
    """EN 14363's running-safety evaluation of every wheel (`vbi_jax.metrics.EN14363Setup`): filters, sliding
    windows and the distance above Nadal's limit run from the start (steady at it); the peaks count the
    windows inside [0, `t_stop`] (s), the part of the run `PeakObserver` counts."""

    setup: EN14363Setup
    t_stop: Float[Array, ""]

    def init(self, run, t, state, aux):
        return en14363_initial_state(self.setup, aux.Q, aux.P), en14363_peaks_init(self.setup, aux.P.shape)

    def update(self, run, value, k, t, state, aux):
        st, pk = value
        st, _, m_yq, m_off = en14363_step(self.setup, st, aux.Q, aux.P)
        position = wheel_arc_lengths(run.system.train, t, state.qv)
        inside = window_inside(self.setup, t, 0.0, window_end(self.t_stop, run.dt))
        return st, en14363_peaks_update(self.setup, pk, st, m_yq, m_off, t, position, inside)

    def finalise(self, run, value) -> EN14363Peaks:
        return value[1]
