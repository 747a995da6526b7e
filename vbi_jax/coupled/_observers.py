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
import dataclasses
from typing import ClassVar

import equinox as eqx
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
    """Peaks of a run (m, N, m/s^2, -). Per wheel (n, 8), over each vehicle's window (`PeakWindow`; by
    default its passage of the deck): `derailment` max Q/P, `offload` max (P0 - P)/P0, `min_wheel_load` N;
    per vehicle (n,), over the same window: `car_acc_vertical`, `car_acc_lateral` max |a|; the bridge's,
    over the whole run t in [0, t_stop]: `midspan_vertical_max/min`, `midspan_radial_max/min` (m; radial +
    outward), `deck_vertical` max |u_z| over the deck grid; `max_gap` max |g_N| (m); `adjacent_relative` max
    distance between the car bodies of adjacent vehicles relative to their nominal spacing (m)."""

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
    """The first loss of wheel-rail contact (normal force <= 0) inside a vehicle's window: `time` (s, inf if
    never), `vehicle` and `wheel` (-1 if never), and `vehicle_time` (n,): each vehicle's first loss inside
    its window (s, inf if never)."""

    time: Float[Array, ""]
    vehicle: Int[Array, ""]
    wheel: Int[Array, ""]
    vehicle_time: Float[Array, " n"]


class PeakRecord(eqx.Module):
    """What `PeakObserver` carries and returns: the running `peaks`, the first contact loss, whether any
    state was non-finite, whether the constraint drifted above the tolerance (`drift`), and per vehicle
    (n,) the first time inside its window a wheel exceeded the derailment or the offload limit
    (`exceedance_time`, s; inf if never)."""

    peaks: Peaks
    loss: ContactLoss
    nonfinite: Bool[Array, ""]
    drift: Bool[Array, ""]
    exceedance_time: Float[Array, " n"]

    def before(self, arrival) -> Bool[Array, ""]:
        """Whether a vehicle lost contact or exceeded a limit inside its window before `arrival` (s, the
        earthquake's; `Status.BEFORE_EARTHQUAKE`)."""
        return jnp.minimum(jnp.min(self.loss.vehicle_time), jnp.min(self.exceedance_time)) < arrival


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


#: the fields of `Peaks` that are a vehicle's (counted over its window), the rest the bridge's
VEHICLE_PEAKS = ("derailment", "offload", "min_wheel_load", "car_acc_vertical", "car_acc_lateral")


def update_peaks(
    pk: Peaks, aux: CoupledAux, state: CoupledState, system: CoupledSystem, mid, grid, inside, vehicle_inside=None
) -> Peaks:
    """The peaks after a sample: the bridge's count where `inside` (a boolean) holds, a vehicle's where its
    entry of `vehicle_inside` (n,) holds (default: `inside` for every vehicle)."""
    new = _peaks_with(pk, aux, state, system, mid, grid)
    vehicle_inside = jnp.broadcast_to(inside, (system.n_vehicles,)) if vehicle_inside is None else vehicle_inside

    def keep(name):
        if name not in VEHICLE_PEAKS:
            return jnp.where(inside, getattr(new, name), getattr(pk, name))
        a, b = getattr(new, name), getattr(pk, name)
        return jnp.where(vehicle_inside.reshape(vehicle_inside.shape + (1,) * (a.ndim - 1)), a, b)

    return Peaks(**{f.name: keep(f.name) for f in dataclasses.fields(Peaks)})


def record_loss(loss: ContactLoss, aux: CoupledAux, t, inside) -> ContactLoss:
    """`loss` after the sample at time `t` (s): the first wheel whose normal force is <= 0 where `inside`
    (a boolean, or (n,) one per vehicle)."""
    inside = jnp.broadcast_to(inside, aux.P.shape[:1])
    lost = (aux.P <= 0.0) & inside[:, None]
    first = jnp.isinf(loss.time) & jnp.any(lost)
    idx = jnp.argmax(lost.reshape(-1))
    per = jnp.where(jnp.isinf(loss.vehicle_time) & jnp.any(lost, axis=1), t, loss.vehicle_time)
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


def first_exceedance(
    times: Float[Array, " n"], system: CoupledSystem, aux: CoupledAux, t, inside, derailment_limit, offload_limit
) -> Float[Array, " n"]:
    """Per vehicle (n,), the first time (s; `times` so far, inf if never) a wheel's derailment factor exceeded
    `derailment_limit` or its offload factor `offload_limit` (-) at a sample at time `t` (s) inside the
    vehicle's window (`inside`, (n,))."""
    qp, off = wheel_measures(system, aux)
    over = jnp.any((qp > derailment_limit) | (off > offload_limit), axis=1) & inside
    return jnp.where(jnp.isinf(times) & over, t, times)


class PeakObserver(AbstractObserver):
    """The running peaks (`Peaks`), the first contact loss, the non-finite and drift flags and each vehicle's
    first limit exceedance. The bridge's peaks count over t in [0, `t_stop`], a vehicle's over its window
    [`vehicle_begin`, `vehicle_end`] (`vbi_jax.coupled.PeakWindow`, `vehicle_windows`); a step time within
    a millionth of a step of an end counts.

    Fields: `mid` (m, 4) and `grid` (ng, m, 4) the deck's mode shapes at its midpoint and along its grid;
    `t_stop` (s) the bridge's window's end; `drift_tolerance` (m) the largest constraint residual |g_N|
    before the run is flagged; `vehicle_begin`, `vehicle_end` (n,) (s) each vehicle's window;
    `derailment_limit`, `offload_limit` (-) the limits whose first exceedance is recorded
    (`vbi_jax.metrics.SafetyLimits`)."""

    mid: Float[Array, "m 4"]
    grid: Float[Array, "ng m 4"]
    t_stop: Float[Array, ""]
    drift_tolerance: Float[Array, ""]
    vehicle_begin: Float[Array, " n"]
    vehicle_end: Float[Array, " n"]
    derailment_limit: Float[Array, ""]
    offload_limit: Float[Array, ""]

    def _inside(self, run, t):
        """(the bridge's window holds t, each vehicle's (n,))."""
        inside = (t >= window_begin(run.dt)) & (t <= window_end(self.t_stop, run.dt))
        vehicle = (t >= self.vehicle_begin - 1e-6 * run.dt) & (t <= window_end(self.vehicle_end, run.dt))
        return inside, vehicle

    def _record(self, run, record: PeakRecord, t, state, aux, finite) -> PeakRecord:
        inside, vehicle = self._inside(run, t)
        peaks = update_peaks(record.peaks, aux, state, run.system, self.mid, self.grid, inside, vehicle)
        return PeakRecord(
            peaks,
            record_loss(record.loss, aux, t, vehicle),
            record.nonfinite | ~finite,
            record.drift,
            first_exceedance(
                record.exceedance_time, run.system, aux, t, vehicle, self.derailment_limit, self.offload_limit
            ),
        )

    def init(self, run, t, state, aux) -> PeakRecord:
        n = run.system.n_vehicles
        empty = PeakRecord(no_peaks(n), no_loss(n), jnp.asarray(False), jnp.asarray(False), jnp.full(n, jnp.inf))
        return self._record(run, empty, t, state, aux, jnp.asarray(True))

    def update(self, run, value: PeakRecord, k, t, state, aux) -> PeakRecord:
        finite = jnp.all(jnp.isfinite(aux.P)) & jnp.all(jnp.isfinite(state.qb))
        return self._record(run, value, t, state, aux, finite)

    def finalise(self, run, value: PeakRecord) -> PeakRecord:
        return eqx.tree_at(lambda r: r.drift, value, value.peaks.max_gap > self.drift_tolerance)


class EN14363Observer(AbstractObserver):
    """EN 14363's running-safety evaluation of every wheel (`vbi_jax.metrics.EN14363Setup`): filters, sliding
    windows and the distance above Nadal's limit run from the start (steady at it); a vehicle's peaks count
    the sliding windows inside its window [`vehicle_begin`, `vehicle_end`] (n,) (s), the part of the run
    `PeakObserver` counts for it."""

    setup: EN14363Setup
    vehicle_begin: Float[Array, " n"]
    vehicle_end: Float[Array, " n"]

    def init(self, run, t, state, aux):
        return en14363_initial_state(self.setup, aux.Q, aux.P), en14363_peaks_init(self.setup, aux.P.shape)

    def update(self, run, value, k, t, state, aux):
        st, pk = value
        st, _, m_yq, m_off = en14363_step(self.setup, st, aux.Q, aux.P)
        position = wheel_arc_lengths(run.system.train, t, state.qv)
        begin, end = self.vehicle_begin[:, None], window_end(self.vehicle_end, run.dt)[:, None]
        inside = window_inside(self.setup, t, begin, end)
        return st, en14363_peaks_update(self.setup, pk, st, m_yq, m_off, t, position, inside)

    def finalise(self, run, value) -> EN14363Peaks:
        return value[1]
