"""The running-safety evaluation as EN 14363 does it, beside the paper's instantaneous one.

The paper (and `derailment_factor`) takes the derailment factor Q/P (Q the lateral, P the vertical wheel-rail
force; EN 14363 writes Y and Q) as the instantaneous, unfiltered maximum over the run. EN 14363 evaluates
the wheel forces low-passed at 20 Hz and the ratio's sliding mean over 2 m of track, (Y/Q)_2m. The pieces,
each a pure function of arrays that runs inside `jax.lax.scan` (one call per time step, the state in the
carry) and vmaps over scenarios:

- `butterworth_lowpass` (set-up, NumPy/SciPy) designs the digital Butterworth low-pass as second-order
  sections; `lowpass_step` advances it by one sample, `lowpass_steady_state` is its state under a constant
  input (so a run starts without a filter transient);
- `sliding_mean_step` updates a ring buffer of the last samples and returns the mean of the last `count`
  of them (`count` may be traced, up to the buffer's static size), `window_steps` is the number of samples
  in a window of track length at a speed and step;
- `nadal_limit` is Nadal's flange-climb limit from the flange angle and the friction coefficient;
  `distance_over_limit_step` is the running distance a signal has stayed above a limit;
- `EN14363Evaluation` holds the inputs (window, cut-off, filter order, flange-climb distance, flange angle,
  friction coefficient) with documented defaults, `en14363_setup` turns it into the arrays the loop needs
  (`EN14363Setup`), `en14363_initial_state` / `en14363_step` / `en14363_peaks_update` are the per-step
  update of every wheel at once, and `evaluate_en14363_history` runs the same update over saved histories.

Units: forces N, lengths m, times s, frequencies Hz, angles rad.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from .._errors import VbiInputError, check_finite, check_positive

#: Default flange angle (rad): 70 degrees, the usual value of new S1002-type wheel profiles.
DEFAULT_FLANGE_ANGLE = float(np.deg2rad(70.0))


# ------------------------------------------------------------------------------------------------ Nadal


def nadal_limit(flange_angle: Float[ArrayLike, "*b"], mu: Float[ArrayLike, "*b"]) -> Float[Array, "*b"]:
    """Nadal's limit of the derailment factor Y/Q (lateral over vertical wheel force) for flange climb:
    (tan gamma - mu) / (1 + mu tan gamma), `flange_angle` gamma (rad) the flange's inclination to the
    horizontal, `mu` the wheel-rail friction coefficient (-). 70 degrees with mu 0.36 gives 1.20, with
    mu 0.3 1.34."""
    tg = jnp.tan(jnp.asarray(flange_angle, dtype=float))
    mu = jnp.asarray(mu, dtype=float)
    return (tg - mu) / (1.0 + mu * tg)


def distance_over_limit_step(
    distance: Float[ArrayLike, "*w"],
    value: Float[ArrayLike, "*w"],
    limit: Float[ArrayLike, "*#w"],
    step_length: Float[ArrayLike, ""],
) -> Float[Array, "*w"]:
    """The running distance (m) over which `value` has stayed strictly above `limit`, after one more
    sample: `distance + step_length` (m, the track covered in one step) where `value > limit`, else 0."""
    d = jnp.asarray(distance, dtype=float)
    return jnp.where(jnp.asarray(value) > limit, d + step_length, 0.0)


# ------------------------------------------------------------------------------------------------ low-pass


class LowPassFilter(eqx.Module):
    """A digital filter as second-order sections: `sos` (k, 6) rows (b0, b1, b2, 1, a1, a2) of
    H_i(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2), applied in cascade (direct form II
    transposed, the state two numbers per section and signal)."""

    sos: Float[Array, "k 6"]


def butterworth_lowpass(cutoff_hz: float, dt: float, order: int = 4) -> LowPassFilter:
    """The digital Butterworth low-pass of `order` with its -3 dB point at `cutoff_hz` (Hz), for samples
    every `dt` (s): the analog prototype mapped by the bilinear transform with the cut-off pre-warped, so
    the gain at frequency f is exactly 1 / sqrt(1 + (tan(pi f dt) / tan(pi f_c dt))^(2 order)) (unity at 0,
    1/sqrt(2) at f_c, 0 at the Nyquist frequency). Set-up code (NumPy, SciPy): call it outside jit.
    Raises `VbiInputError` for a cut-off at or above the Nyquist frequency 1 / (2 dt)."""
    dt = check_positive(dt, "dt")
    fc = check_positive(cutoff_hz, "cutoff_hz")
    if not fc < 0.5 / dt:
        raise VbiInputError(
            f"expected a cut-off below the Nyquist frequency 1 / (2 dt) = {0.5 / dt:g} Hz, got {fc!r} Hz",
            field="cutoff_hz",
        )
    if not (isinstance(order, (int, np.integer)) and not isinstance(order, bool) and 1 <= int(order) <= 12):
        raise VbiInputError(f"expected an integer filter order in 1..12, got {order!r}", field="filter_order")
    from scipy import signal  # here: scipy.signal's import (0.5 s) is the start of every campaign worker

    sos = signal.butter(int(order), fc, btype="low", fs=1.0 / dt, output="sos")
    return LowPassFilter(jnp.asarray(sos, dtype=float))


def lowpass_steady_state(filt: LowPassFilter, x0: Float[ArrayLike, "*s"]) -> Float[Array, "k 2 *s"]:
    """The filter's state after a constant input `x0` (any shape) forever: the output is x0 times the DC
    gain (1 for a low-pass) from the first sample on, no start-up transient."""
    x = jnp.asarray(x0, dtype=float)
    states = []
    for i in range(filt.sos.shape[0]):  # the sections (a few), not time steps
        b0, b1, b2, _, a1, a2 = (filt.sos[i, j] for j in range(6))
        y = x * (b0 + b1 + b2) / (1.0 + a1 + a2)
        states.append(jnp.stack([y - b0 * x, b2 * x - a2 * y]))
        x = y
    return jnp.stack(states)


def lowpass_step(
    filt: LowPassFilter, state: Float[Array, "k 2 *s"], x: Float[ArrayLike, "*s"]
) -> tuple[Float[Array, "k 2 *s"], Float[Array, "*s"]]:
    """One sample `x` (any shape, every entry an independent signal) through the filter: returns (the new
    state, the output sample). Pure jnp: the step of a `lax.scan`."""
    x = jnp.asarray(x, dtype=float)
    new = []
    for i in range(filt.sos.shape[0]):
        b0, b1, b2, _, a1, a2 = (filt.sos[i, j] for j in range(6))
        s1, s2 = state[i, 0], state[i, 1]
        y = b0 * x + s1
        new.append(jnp.stack([b1 * x - a1 * y + s2, b2 * x - a2 * y]))
        x = y
    return jnp.stack(new), x


def lowpass_gain(filt: LowPassFilter, frequency_hz: Float[ArrayLike, "*f"], dt: float) -> Float[Array, "*f"]:
    """|H(exp(i 2 pi f dt))|: the filter's gain at `frequency_hz` (Hz) for samples every `dt` (s)."""
    z = jnp.exp(-1j * 2.0 * jnp.pi * jnp.asarray(frequency_hz, dtype=float) * dt)  # z^-1
    h = jnp.ones_like(z)
    for i in range(filt.sos.shape[0]):
        b0, b1, b2, a0, a1, a2 = (filt.sos[i, j] for j in range(6))
        h = h * (b0 + b1 * z + b2 * z * z) / (a0 + a1 * z + a2 * z * z)
    return jnp.abs(h)


def butterworth_gain(frequency_hz, cutoff_hz, dt, order):
    """The analytic gain of `butterworth_lowpass(cutoff_hz, dt, order)` at `frequency_hz` (Hz):
    1 / sqrt(1 + (tan(pi f dt) / tan(pi f_c dt))^(2 order))."""
    r = np.tan(np.pi * np.asarray(frequency_hz, dtype=float) * dt) / np.tan(np.pi * cutoff_hz * dt)
    return 1.0 / np.sqrt(1.0 + r ** (2 * order))


# ------------------------------------------------------------------------------------------------ sliding mean


def window_steps(window_m: float, speed: float, dt: float) -> int:
    """Samples in a sliding window of `window_m` (m) of track at `speed` (m/s) and step `dt` (s):
    round(window_m / (speed dt)), at least 1."""
    window_m = check_positive(window_m, "window_m")
    speed = check_positive(speed, "speed")
    dt = check_positive(dt, "dt")
    return max(int(round(window_m / (speed * dt))), 1)


class SlidingMean(eqx.Module):
    """State of a sliding mean: `buffer` (size, *s) the last `size` samples in a ring, `index` the ring
    position of the newest one. The buffer's size is static (the shape); the window's length in samples
    (`count` of `sliding_mean_step`) may be smaller and traced."""

    buffer: Float[Array, " size *s"]
    index: Int[Array, ""]


def sliding_mean_init(x0: Float[ArrayLike, "*s"], size: int) -> SlidingMean:
    """A sliding mean over up to `size` samples (static), as if `x0` had been sampled forever before."""
    x0 = jnp.asarray(x0, dtype=float)
    return SlidingMean(jnp.broadcast_to(x0, (int(size),) + x0.shape), jnp.asarray(0))


def sliding_mean_step(
    state: SlidingMean, x: Float[ArrayLike, "*s"], count: Int[ArrayLike, ""]
) -> tuple[SlidingMean, Float[Array, "*s"]]:
    """Push the sample `x` and return (the new state, the mean of the last `count` samples, `x` included).
    `count` (1 <= count <= the buffer's size) may be traced (e.g. per scenario of a vmapped batch). The mean
    is summed afresh over the window each step (no running sum, so no drift over long runs)."""
    size = state.buffer.shape[0]
    k = (state.index + 1) % size
    buf = state.buffer.at[k].set(jnp.asarray(x, dtype=float))
    age = (k - jnp.arange(size)) % size  # 0 for the newest sample
    w = (age < count).astype(float) / count
    mean = jnp.tensordot(w, buf, axes=(0, 0))
    return SlidingMean(buf, k), mean


# ------------------------------------------------------------------------------------------------ the evaluation


@dataclasses.dataclass(frozen=True)
class EN14363Evaluation:
    """Inputs of the EN 14363-style running-safety evaluation (SI units; defaults in brackets).

    - `window_m`: length of track of the sliding mean, m [2.0, EN 14363's (Y/Q)_2m];
    - `cutoff_hz`: cut-off (-3 dB) of the low-pass applied to the lateral and vertical wheel forces before
      the ratio is formed, Hz [20.0, EN 14363];
    - `filter_order`: order of the digital Butterworth low-pass [4; our choice: the standard fixes the
      cut-off, a 4th-order Butterworth is the usual realisation];
    - `flange_climb_distance_m`: a wheel whose low-passed Y/Q stays above Nadal's limit over more than this
      distance of track is flagged as climbing its flange, m [2.0; our choice, a wheel's flange-climb length
      is of the order of 1-2 m];
    - `flange_angle`: flange angle of Nadal's limit, rad [None: the contact parameters' `flange_angle` where
      they have one, else 70 degrees = 1.2217 rad];
    - `mu`: friction coefficient of Nadal's limit, - [None: the contact parameters' `mu`, 0.3 by default].

    The offload factor's sliding mean over the same window (of the low-passed vertical force) is our
    addition: EN 14363 has no running criterion for the offload."""

    window_m: float = 2.0
    cutoff_hz: float = 20.0
    filter_order: int = 4
    flange_climb_distance_m: float = 2.0
    flange_angle: float | None = None
    mu: float | None = None

    def validate(self, source: str = "EN14363Evaluation", prefix: str = "") -> "EN14363Evaluation":
        """Raise `VbiInputError` naming the field (`prefix` + name) for a bad value; return `self` (call it
        before any compute)."""
        f = lambda name: prefix + name  # noqa: E731
        check_positive(self.window_m, f("window_m"), source=source)
        check_positive(self.cutoff_hz, f("cutoff_hz"), source=source)
        o = self.filter_order
        if not (isinstance(o, (int, np.integer)) and not isinstance(o, bool) and 1 <= int(o) <= 12):
            raise VbiInputError(
                f"expected an integer filter order in 1..12, got {o!r}", source=source, field=f("filter_order")
            )
        check_positive(self.flange_climb_distance_m, f("flange_climb_distance_m"), source=source, allow_zero=True)
        if self.flange_angle is not None:
            g = check_finite(self.flange_angle, f("flange_angle"), source=source)
            if not 0.0 < g < 0.5 * math.pi:
                raise VbiInputError(
                    f"expected a flange angle in (0, pi/2) rad, got {g!r}", source=source, field=f("flange_angle")
                )
        if self.mu is not None:
            m = check_positive(self.mu, f("mu"), source=source, allow_zero=True)
            if m > 2.0:
                raise VbiInputError(f"expected a friction coefficient <= 2, got {m!r}", source=source, field=f("mu"))
        return self

    @classmethod
    def from_dict(cls, d: dict, source: str = "config") -> "EN14363Evaluation":
        """From a dict (a campaign's TOML `[safety]` section, keys the field names); unknown keys and bad
        values raise `VbiInputError` naming `safety.<field>`."""
        if not isinstance(d, dict):
            raise VbiInputError(f"expected a table, got {d!r}", source=source, field="safety")
        names = [f.name for f in dataclasses.fields(cls)]
        for k in d:
            if k not in names:
                raise VbiInputError(f"unknown key {k!r}; expected one of {names}", source=source, field=f"safety.{k}")
        return cls(**d).validate(source=source, prefix="safety.")

    def resolved(self, contact=None) -> "EN14363Evaluation":
        """The evaluation with `flange_angle` and `mu` filled in from `contact` (a `ContactParameters`, or
        None) where they are None: its `flange_angle` (70 degrees without one) and its `mu`."""
        ga = self.flange_angle
        if ga is None:
            ga = (
                float(getattr(contact, "flange_angle", DEFAULT_FLANGE_ANGLE))
                if contact is not None
                else DEFAULT_FLANGE_ANGLE
            )
        mu = self.mu
        if mu is None:
            if contact is None:
                raise VbiInputError("no friction coefficient: give mu or the contact parameters", field="mu")
            mu = float(contact.mu)
        return dataclasses.replace(self, flange_angle=float(ga), mu=float(mu)).validate()

    @property
    def nadal_limit(self) -> float:
        """Nadal's limit of the resolved flange angle and friction coefficient (see `resolved`)."""
        if self.flange_angle is None or self.mu is None:
            raise VbiInputError(
                "flange_angle and mu are not resolved; call .resolved(contact) first", field="flange_angle"
            )
        return float(nadal_limit(self.flange_angle, self.mu))


class EN14363Setup(eqx.Module):
    """What the in-loop evaluation needs (arrays, so scenarios of a batch may differ and vmap): the
    low-pass `filter` (designed for the run's step), the window `count` (samples, traced, at most the ring
    buffer's static `size`), `nadal` (the limit), `climb_distance` (m), `step_length` (m of track per
    step, speed x dt), `static_load` P0 (N, of the offload factor), `sample_interval` dt (s), `cutoff_hz`
    and `window_m` (for the record)."""

    filter: LowPassFilter
    count: Int[Array, ""]
    nadal: Float[Array, ""]
    climb_distance: Float[Array, ""]
    step_length: Float[Array, ""]
    static_load: Float[Array, ""]
    sample_interval: Float[Array, ""]
    cutoff_hz: Float[Array, ""]
    window_m: Float[Array, ""]
    size: int = eqx.field(static=True, default=1)


def en14363_setup(
    evaluation: EN14363Evaluation,
    dt: float,
    speed: float,
    static_load: float,
    *,
    size: int | None = None,
    contact=None,
) -> EN14363Setup:
    """Set-up (NumPy, outside jit) of the evaluation for a run with step `dt` (s) at `speed` (m/s), the
    offload against `static_load` P0 (N); `contact` fills the flange angle and mu (`EN14363Evaluation.
    resolved`). `size`: the ring buffer's length in samples (default the window's own; in a batch, the
    largest window of the batch, so that every scenario shares one shape). A cut-off at or above the
    Nyquist frequency 1 / (2 dt) leaves the forces unfiltered (a coarse step holds nothing above it).
    Raises `VbiInputError` for bad inputs (negative window, ...)."""
    ev = evaluation.resolved(contact)
    if float(ev.cutoff_hz) < 0.5 / check_positive(dt, "dt"):
        filt = butterworth_lowpass(ev.cutoff_hz, dt, ev.filter_order)
    else:  # sampled every dt the forces hold nothing above 1 / (2 dt) < the cut-off: nothing to filter
        filt = LowPassFilter(jnp.asarray([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]))
    count = window_steps(ev.window_m, speed, dt)
    size = count if size is None else int(size)
    if size < count:
        raise VbiInputError(f"ring buffer of {size} samples shorter than the window's {count}", field="size")
    return EN14363Setup(
        filter=filt,
        count=jnp.asarray(count),
        nadal=jnp.asarray(ev.nadal_limit),
        climb_distance=jnp.asarray(float(ev.flange_climb_distance_m)),
        step_length=jnp.asarray(float(speed) * float(dt)),
        static_load=jnp.asarray(float(static_load)),
        sample_interval=jnp.asarray(float(dt)),
        cutoff_hz=jnp.asarray(float(ev.cutoff_hz)),
        window_m=jnp.asarray(float(ev.window_m)),
        size=size,
    )


class EN14363State(eqx.Module):
    """The loop's state of the evaluation for every wheel: `filter` (k, 2, 2, *w) the low-pass states of
    the lateral and the vertical force, `window` the sliding means' ring buffer of the low-passed Y/Q and
    offload factor (size, 2, *w), `distance` (*w) the running distance above Nadal's limit (m)."""

    filter: Float[Array, "k 2 2 *w"]
    window: SlidingMean
    distance: Float[Array, "*w"]


class EN14363Peaks(eqx.Module):
    """Peaks of the EN 14363-style evaluation per wheel (shape *w, e.g. (n_vehicles, 8)):

    - `yq`: max of the `window_m` sliding mean of Y/Q = |Y| / Q formed from the low-passed lateral Y and
      vertical Q wheel forces (the paper's Q/P evaluated as EN 14363 does, (Y/Q)_2m), -;
    - `yq_time` (s), `yq_position` (m, track arc length of the wheel's contact point; the window covers
      the `window_m` behind it): when and where it occurred;
    - `offload`: max of the sliding mean of (P0 - Q) / P0 of the low-passed vertical force (our addition),
      -;
    - `nadal_distance`: the longest distance (m) over which the low-passed Y/Q stayed above Nadal's limit;
    - `flange_climb`: `nadal_distance` > the flange-climb distance (bool);
    - `nadal_limit`, `window_steps`: the limit and the window in samples used.

    Which samples count is the caller's (`active` of `en14363_peaks_update`); the coupled runs count, per
    vehicle, the sliding windows inside the vehicle's peak window (`window_inside` with per-vehicle bounds;
    `vbi_jax.coupled.PeakWindow`: by default its passage of the deck)."""

    yq: Float[Array, "*w"]
    yq_time: Float[Array, "*w"]
    yq_position: Float[Array, "*w"]
    offload: Float[Array, "*w"]
    nadal_distance: Float[Array, "*w"]
    flange_climb: Bool[Array, "*w"]
    nadal_limit: Float[Array, ""]
    window_steps: Int[Array, ""]


def _ratios(setup: EN14363Setup, y, q, p_floor=1.0):
    yq = jnp.abs(y) / jnp.where(q > p_floor, q, p_floor)
    off = (setup.static_load - q) / setup.static_load
    return yq, off


def en14363_initial_state(
    setup: EN14363Setup, lateral_force: Float[ArrayLike, "*w"], vertical_force: Float[ArrayLike, "*w"]
) -> EN14363State:
    """The evaluation's state before the first step, as if the wheel forces (N) had been constant at their
    initial values forever (steady filters, window full of the initial ratios)."""
    x = jnp.stack([jnp.asarray(lateral_force, dtype=float), jnp.asarray(vertical_force, dtype=float)])
    yq, off = _ratios(setup, x[0], x[1])
    return EN14363State(
        filter=lowpass_steady_state(setup.filter, x),
        window=sliding_mean_init(jnp.stack([yq, off]), setup.size),
        distance=jnp.zeros_like(x[0]),
    )


def en14363_step(
    setup: EN14363Setup,
    state: EN14363State,
    lateral_force: Float[ArrayLike, "*w"],
    vertical_force: Float[ArrayLike, "*w"],
):
    """One time step of every wheel: low-pass the lateral and vertical wheel forces (N), form Y/Q and the
    offload factor, push them into the sliding window, advance the distance above Nadal's limit. Returns
    (the new state, the low-passed Y/Q, its sliding mean, the offload factor's sliding mean)."""
    x = jnp.stack([jnp.asarray(lateral_force, dtype=float), jnp.asarray(vertical_force, dtype=float)])
    fs, xf = lowpass_step(setup.filter, state.filter, x)
    yq, off = _ratios(setup, xf[0], xf[1])
    win, mean = sliding_mean_step(state.window, jnp.stack([yq, off]), setup.count)
    dist = distance_over_limit_step(state.distance, yq, setup.nadal, setup.step_length)
    return EN14363State(fs, win, dist), yq, mean[0], mean[1]


def en14363_peaks_init(setup: EN14363Setup, shape) -> EN14363Peaks:
    """Peaks before any sample counts (-inf maxima, NaN time and position, no flange climb)."""
    z = jnp.zeros(shape)
    return EN14363Peaks(
        yq=z - jnp.inf,
        yq_time=z + jnp.nan,
        yq_position=z + jnp.nan,
        offload=z - jnp.inf,
        nadal_distance=z,
        flange_climb=jnp.zeros(shape, dtype=bool),
        nadal_limit=jnp.asarray(setup.nadal, dtype=float),
        window_steps=jnp.asarray(setup.count),
    )


def window_inside(setup: EN14363Setup, t, t_start=0.0, t_stop=jnp.inf):
    """Whether the sliding window that ends with the sample at `t` (s) lies inside [t_start, t_stop]: its
    oldest sample, `count - 1` samples back, at or after `t_start` (to a millionth of a step) and `t` at or
    before `t_stop`. The peaks of a run count only such windows, so they see no sample outside the counted
    part of the run (e.g. the settling run before the deck). `t`, `t_start` and `t_stop` broadcast: bounds
    of shape (n, 1) give each vehicle's own window over its 8 wheels."""
    first = t - (setup.count - 1) * setup.sample_interval
    return (first >= t_start - 1e-6 * setup.sample_interval) & (t <= t_stop)


def en14363_peaks_update(
    setup: EN14363Setup, peaks: EN14363Peaks, state: EN14363State, yq_mean, offload_mean, t, position, active=True
) -> EN14363Peaks:
    """The peaks after one sample at time `t` (s) with the wheels at `position` (m, *w); nothing changes
    where `active` is False (e.g. outside the counted window of the run). Ties keep the first time."""
    new = yq_mean > peaks.yq
    on = jnp.asarray(active)
    take = new & on
    dist = jnp.where(on, jnp.maximum(peaks.nadal_distance, state.distance), peaks.nadal_distance)
    return EN14363Peaks(
        yq=jnp.where(take, yq_mean, peaks.yq),
        yq_time=jnp.where(take, t, peaks.yq_time),
        yq_position=jnp.where(take, position, peaks.yq_position),
        offload=jnp.where(on, jnp.maximum(peaks.offload, offload_mean), peaks.offload),
        nadal_distance=dist,
        flange_climb=dist > setup.climb_distance,
        nadal_limit=peaks.nadal_limit,
        window_steps=peaks.window_steps,
    )


def evaluate_en14363_history(
    setup: EN14363Setup,
    t: Float[ArrayLike, " n_t"],
    lateral_force: Float[ArrayLike, " n_t *w"],
    vertical_force: Float[ArrayLike, " n_t *w"],
    position: Float[ArrayLike, " n_t *w"],
    active: Bool[ArrayLike, " n_t"] | None = None,
    initial: tuple | None = None,
) -> EN14363Peaks:
    """The same evaluation over saved histories (leading axis time, samples every setup's dt): a `lax.scan`
    of `en14363_step`. The state starts steady at the first sample (or at `initial` = (lateral, vertical)
    forces before the first sample, which then is the first step); `active` (n_t,) which samples count
    (default all), or (n_t, *w') broadcast against the wheels (e.g. (n_t, n, 1), each vehicle's own)."""
    t = jnp.asarray(t, dtype=float)
    Y = jnp.asarray(lateral_force, dtype=float)
    Q = jnp.asarray(vertical_force, dtype=float)
    s = jnp.asarray(position, dtype=float)
    act = jnp.ones(t.shape, dtype=bool) if active is None else jnp.asarray(active, dtype=bool)
    y0, q0 = (Y[0], Q[0]) if initial is None else initial
    st0 = en14363_initial_state(setup, y0, q0)
    pk0 = en14363_peaks_init(setup, Y.shape[1:])

    def body(carry, xs):
        st, pk = carry
        ti, yi, qi, si, ai = xs
        st, _, m_yq, m_off = en14363_step(setup, st, yi, qi)
        return (st, en14363_peaks_update(setup, pk, st, m_yq, m_off, ti, si, ai)), None

    (_, pk), _ = jax.lax.scan(body, (st0, pk0), (t, Y, Q, s, act))
    return pk


def worst_wheel(peaks: EN14363Peaks) -> dict:
    """The largest `yq` of (n_vehicles, 8) peaks with its place (NumPy, outside jit): `value`, `vehicle`
    and `wheel` (0-based indices; wheel k = 2 x wheelset + side, side 0 the left wheel), `time_s`,
    `position_m` (track arc length, m)."""
    yq = np.asarray(peaks.yq)
    if not np.any(np.isfinite(yq)):
        return dict(value=float("nan"), vehicle=-1, wheel=-1, time_s=float("nan"), position_m=float("nan"))
    i = np.unravel_index(int(np.nanargmax(np.where(np.isfinite(yq), yq, -np.inf))), yq.shape)
    return dict(
        value=float(yq[i]),
        vehicle=int(i[0]),
        wheel=int(i[-1]),
        time_s=float(np.asarray(peaks.yq_time)[i]),
        position_m=float(np.asarray(peaks.yq_position)[i]),
    )
