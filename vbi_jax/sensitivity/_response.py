"""Smooth response measures of one coupled run, on a step grid fixed in position along the line.

The run is the production path's (RK4 through `ScanRungeKutta`, the vehicle linearised about steady
curving, computed inside so that it is differentiated too), with two differences that make it a smooth
function of the model inputs:

- **a fixed number of steps** `n_steps` from the start of the settling run to the passage time, so
  dt = (t_end - t_start) / n_steps. Both ends scale as 1 / V, so the wheels sit at the same track
  positions at every step whatever the speed: a change of speed moves no step across a deck element, an
  irregularity sample or the window's edge, and the step count never jumps.
- **Kreisselmeier-Steinhauser aggregates** instead of peaks, accumulated in the loop as running
  log-sum-exps over the steps of the window and over wheels or vehicles:
  KS = (s / rho) ln sum_k w_k exp(rho x_k / s), with `s` the measure's scale (`MEASURE_SCALES`). The
  bridge's measures count the steps of t in [0, t_passage] (w = 1). A vehicle's measures count the
  steps of its `PeakWindow` (by default its passage of the deck) with w = 1 and the steps outside it
  with the smooth weight w = exp(-(d / width)^2), d the time outside the window and `width`
  `WINDOW_WIDTH_STEPS` steps, so that the window's ends (which move with the speed) leave the measure
  continuously differentiable; with `PeakWindow.whole_run()` every vehicle counts [0, t_passage] with
  w = 1. Bound: peak <= KS <= peak + s ln(n) / rho, n the samples' summed weight
  (`SmoothResponse.bound`; with the smooth weights it holds as long as no sample outside a window, at
  most a few steps from it, exceeds the peak inside by more than its weight's share).

The scan is checkpointed at two levels (chunks of about sqrt(n_steps) steps, and each step), so reverse
mode stores O(sqrt(n_steps)) states, not every stage of every step; forward mode is unaffected.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Int

from .._status import run_status
from ..coupled import CoupledSystem, PeakWindow, default_time_step, step_count, vehicle_linearisation, vehicle_windows
from ..integrate import ScanRungeKutta
from ..internal import AbstractObserver, CoupledField, Run, deck_watch, drive, start, start_state, wheel_measures

#: the smooth measures, in this order in every array of `SmoothResponse`
MEASURES: tuple[str, ...] = (
    "derailment",
    "offload",
    "car_acc_vertical",
    "car_acc_lateral",
    "midspan_radial",
    "midspan_vertical",
)
#: what each aggregates (over the window's steps and ...) and its scale s (its unit)
MEASURE_DOCS = {
    "derailment": ("Q/P of every wheel", 1.0, "-"),
    "offload": ("(P0 - P) / P0 of every wheel", 1.0, "-"),
    "car_acc_vertical": ("+/- vertical car-body acceleration of every vehicle", 1.0, "m/s^2"),
    "car_acc_lateral": ("+/- lateral car-body acceleration of every vehicle", 1.0, "m/s^2"),
    "midspan_radial": ("+/- radial displacement of the deck's midpoint", 1e-3, "m"),
    "midspan_vertical": ("+/- vertical displacement of the deck's midpoint", 1e-3, "m"),
}
MEASURE_SCALES = tuple(MEASURE_DOCS[m][1] for m in MEASURES)
#: the vehicles' measures (the first of `MEASURES`), counted over each vehicle's window
VEHICLE_MEASURES = 4
#: the width of the smooth weight of a vehicle's window outside it (steps)
WINDOW_WIDTH_STEPS = 3.0


class SmoothResponse(eqx.Module):
    """Smooth measures of a run (arrays over `MEASURES`, in their units): `ks` the KS aggregates, `peak`
    the true peaks over the same samples, `bound` = s ln(n) / rho (so peak <= ks <= peak + bound); `status`
    the production path's bits; `dt` (s) the grid's step."""

    ks: Float[Array, " 6"]
    peak: Float[Array, " 6"]
    bound: Float[Array, " 6"]
    status: Int[Array, ""]
    dt: Float[Array, ""]


def default_n_steps(system: CoupledSystem) -> int:
    """Steps of the production default dt (`default_time_step`) over the run, rounded up to a product of two
    near-equal factors (the checkpointed scan's chunks)."""
    n = step_count(float(system.start_time()), float(system.passage_time()), default_time_step(system))
    inner = max(int(math.ceil(math.sqrt(n))), 1)
    return inner * int(math.ceil(n / inner))


def end_position(system: CoupledSystem, t_end: float | None = None) -> float:
    """Where the run ends, as the first axle's track position past the deck entry (m): the passage (last
    axle off the deck) by default, or the position reached at time `t_end` (s) at the system's speed."""
    v = float(system.train.speed)
    return v * (float(system.passage_time()) if t_end is None else float(t_end))


def window_start(system: CoupledSystem, n_steps: int, end: float | None = None) -> int:
    """First step index with t >= 0 (the first axle on the deck) on the grid of `n_steps` from the start of
    the settling run to `end` (m, `end_position`): speed-independent, as both ends scale as 1 / V.
    Computed once in NumPy."""
    end = end_position(system) if end is None else float(end)
    a = float(system.approach_length)
    return int(math.ceil(a / (a + end) * n_steps - 1e-9))


def _samples(system, aux, state, mid):
    """The samples of each measure at one time, scaled by the measure's scale (a tuple of 1-D arrays)."""
    qp, off = wheel_measures(system, aux)
    dm = mid.T @ state.qb
    av, al = aux.car_acc_vertical, aux.car_acc_lateral
    rad, ver = -dm[1], dm[2]
    raw = (
        qp.reshape(-1),
        off.reshape(-1),
        jnp.concatenate([av, -av]),
        jnp.concatenate([al, -al]),
        jnp.stack([rad, -rad]),
        jnp.stack([ver, -ver]),
    )
    return tuple(x / s for x, s in zip(raw, MEASURE_SCALES))


def _vehicle_log_weights(t, begin, end, width, hard):
    """Per sample of the vehicles' measures (a tuple of 1-D arrays as `_samples`'), the log of the smooth
    weight (0 inside a vehicle's window [begin, end] (n,) (s), -(d / width)^2 at d outside) and whether the
    sample lies inside it (`hard`, (n,))."""
    d = jnp.maximum(begin - t, 0.0) + jnp.maximum(t - end, 0.0)
    lw = -((d / width) ** 2)
    per_wheel, per_sign = jnp.repeat(lw, 8), jnp.concatenate([lw, lw])
    inside_wheel, inside_sign = jnp.repeat(hard, 8), jnp.concatenate([hard, hard])
    return (per_wheel, per_wheel, per_sign, per_sign), (inside_wheel, inside_wheel, inside_sign, inside_sign)


class KSObserver(AbstractObserver):
    """Running KS aggregates of `MEASURES`: (log-sum-exps of rho x / s + ln w, true peaks of x / s, the
    largest |g_N| (m), non-finite flag, contact-loss flag, log of the summed weights); the bridge's
    measures over the steps k >= `k_start`, the vehicles' the same or, with `vehicle_begin` and
    `vehicle_end` (n,) (s), each over its window, smoothly weighted outside it (see the module's
    docstring; `width` (s) the weight's width); `mid` (m, 4) the deck midpoint's mode shapes."""

    mid: Float[Array, "m 4"]
    rho: Float[Array, ""]
    k_start: Int[Array, ""]
    vehicle_begin: Float[Array, " n"] | None = None
    vehicle_end: Float[Array, " n"] | None = None
    width: Float[Array, ""] | None = None

    def init(self, run: Run, t, state, aux):
        m = len(MEASURES)
        acc0 = (jnp.full(m, -jnp.inf), jnp.full(m, -jnp.inf), jnp.asarray(0.0), jnp.asarray(False), jnp.asarray(False))
        if self.vehicle_begin is not None:
            acc0 = acc0 + (jnp.full(m, -jnp.inf),)
        return self.update(run, acc0, 0, t, state, aux)

    def update(self, run: Run, acc, k, t, st, aux):
        if self.vehicle_begin is not None:
            return self._update_windows(run, acc, k, t, st, aux)
        lse, pk, gap, bad, lost = acc
        xs = _samples(run.system, aux, st, self.mid)
        now_lse = jnp.stack([jax.nn.logsumexp(self.rho * x) for x in xs])
        now_pk = jnp.stack([jnp.max(x) for x in xs])
        inside = k >= self.k_start
        finite = jnp.all(jnp.isfinite(aux.P)) & jnp.all(jnp.isfinite(st.qb))
        return (
            jnp.where(inside, jnp.logaddexp(lse, now_lse), lse),
            jnp.where(inside, jnp.maximum(pk, now_pk), pk),
            jnp.maximum(gap, jnp.max(jnp.abs(aux.gap))),
            bad | ~finite,
            lost | (inside & jnp.any(aux.P <= 0.0)),
        )

    def _update_windows(self, run: Run, acc, k, t, st, aux):
        lse, pk, gap, bad, lost, lw_sum = acc
        xs = _samples(run.system, aux, st, self.mid)
        hard = (t >= self.vehicle_begin - 1e-6 * run.dt) & (t <= self.vehicle_end + 1e-6 * run.dt)
        lws, ins = _vehicle_log_weights(t, self.vehicle_begin, self.vehicle_end, self.width, hard)
        nv = VEHICLE_MEASURES
        now_lse = jnp.stack(
            [jax.nn.logsumexp(self.rho * x + lw) for x, lw in zip(xs[:nv], lws)]
            + [jax.nn.logsumexp(self.rho * x) for x in xs[nv:]]
        )
        now_pk = jnp.stack(
            [jnp.max(jnp.where(i, x, -jnp.inf)) for x, i in zip(xs[:nv], ins)] + [jnp.max(x) for x in xs[nv:]]
        )
        now_lw = jnp.stack([jax.nn.logsumexp(lw) for lw in lws] + [jnp.log(float(x.size)) for x in xs[nv:]])
        # the vehicles' samples always count (by their weights), the bridge's from step k_start on; selected
        # after the sum, as the whole-run path, so that no log-sum-exp of two -inf enters the derivative
        count = jnp.arange(len(MEASURES)) < nv
        count = count | (k >= self.k_start)
        finite = jnp.all(jnp.isfinite(aux.P)) & jnp.all(jnp.isfinite(st.qb))
        return (
            jnp.where(count, jnp.logaddexp(lse, now_lse), lse),
            jnp.where(count, jnp.maximum(pk, now_pk), pk),
            jnp.maximum(gap, jnp.max(jnp.abs(aux.gap))),
            bad | ~finite,
            lost | jnp.any((aux.P <= 0.0) & hard[:, None]),
            jnp.where(count, jnp.logaddexp(lw_sum, now_lw), lw_sum),
        )

    def finalise(self, run: Run, acc):
        return acc


@eqx.filter_jit
def smooth_response(
    system: CoupledSystem,
    motion=None,
    *,
    n_steps: int,
    k_start,
    rho: float = 100.0,
    end=None,
    drift_tolerance: float = 1e-5,
    linear=None,
    cubic_ground: bool = True,
    window: PeakWindow = PeakWindow(),
) -> SmoothResponse:
    """Smooth measures of the coupled run of `system` under `motion` (None: no earthquake), on `n_steps`
    RK4 steps from `system.start_time()` to `system.passage_time()` (`default_n_steps`), or to the time the
    first axle reaches `end` (m past the deck entry, `end_position`; a fixed position, so the end time
    scales as 1 / V too), the window starting at step `k_start` (`window_start`; an int or an integer
    array). `rho` (dimensionless): the KS sharpness in units of each
    measure's scale (gap to the peak at most s ln(n) / rho). `linear`: the vehicle linearisation (default:
    computed here, so it is differentiated with the rest). `cubic_ground`: interpolate the record by
    Catmull-Rom cubics (`GroundMotion.smooth`), so that the response is C1 in the speed (the step times
    move with it; the production path's linear interpolant gives a kink at every sample a step crosses,
    and central differences then disagree with the derivative by up to a few percent). `window`: the
    vehicles' measures' `PeakWindow` (default each vehicle's passage of the deck, smoothly weighted
    outside it; `PeakWindow.whole_run()`: every vehicle from step `k_start` on, as the bridge's measures).
    Differentiable with respect to every array leaf of `system` and `motion`; vmappable. Static:
    `n_steps`, `k_start`, `window`."""
    linear = vehicle_linearisation(system) if linear is None else linear
    if motion is not None and cubic_ground:
        motion = motion.smooth()
    t0 = system.start_time()
    t1 = system.passage_time() if end is None else end / system.train.speed
    dt = (t1 - t0) / n_steps
    run = Run(CoupledField(system, motion, linear), t0, dt, ScanRungeKutta.rk4())
    mid, _ = deck_watch(system)
    ks = KSObserver(mid, jnp.asarray(rho, dtype=float), jnp.asarray(k_start))
    if window.kind != "run":
        begin, end = vehicle_windows(system, window, t1)
        ks = KSObserver(ks.mid, ks.rho, ks.k_start, begin, end, WINDOW_WIDTH_STEPS * dt)
    observers = (ks,)
    carry = start(run, observers, start_state(system, linear, None))
    carry, _ = drive(run, observers, carry, steps=n_steps, checkpoint=True)
    lse, pk, gap, bad, lost = carry.observed[0][:5]
    scales = jnp.asarray(MEASURE_SCALES)
    rho = observers[0].rho
    if window.kind != "run":
        log_n = carry.observed[0][5]
    else:
        n_per_step = jnp.asarray(
            [8 * system.n_vehicles, 8 * system.n_vehicles, 2 * system.n_vehicles, 2 * system.n_vehicles, 2, 2],
            dtype=float,
        )
        log_n = jnp.log(n_per_step * (n_steps + 1 - jnp.asarray(k_start)))
    status = run_status(nonfinite=bad, drift=gap > drift_tolerance, contact_loss=lost)
    return SmoothResponse(ks=scales * lse / rho, peak=scales * pk, bound=scales * log_n / rho, status=status, dt=dt)
