"""Which part of a run each vehicle's peaks count: its passage of the deck (the default), from a settling
distance before the deck, or the whole run.

The paper's definition: a vehicle's response is of interest from its first axle entering the deck to its last
axle leaving it; on the embankment after the deck it is no longer the bridge's. Vehicle i (0-based, from the
front) has its first axle at track arc length `front_axle_arc_length - i spacing` at t = 0 and its last a
further axle span 2 (half bogie spacing + half wheelbase) behind, so at speed V its window is

    t_in_i = (i spacing - front_axle_arc_length - settling_distance) / V,
    t_out_i = (deck length + i spacing - front_axle_arc_length + axle span) / V,

the deck length along the track (`CoupledSystem.track_deck_length`). The last vehicle's t_out is the passage
time (`CoupledSystem.passage_time`). The bridge's own peaks (midspan, deck grid, constraint residual, car
bodies' relative displacement) count over the whole run whatever the window.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._errors import VbiInputError
from ._system import CoupledSystem

#: the window kinds: each vehicle's passage of the deck, or the whole run ([0, t_stop])
WINDOW_KINDS = ("deck", "run")


class PeakWindow(eqx.Module):
    """Which part of the run a vehicle's peaks count (derailment, offload, smallest wheel load, car-body
    accelerations, contact loss, the EN 14363-style measures).

    Fields:
        kind: `"deck"` (the default: from the vehicle's first axle entering the deck, less
            `settling_distance`, to its last axle leaving it) or `"run"` (every vehicle over t in [0, t_stop]:
            from the first vehicle's entry to the run's end, its run on the embankment after the deck
            included).
        settling_distance: with `"deck"`, how far before the deck (m of track) each vehicle's window opens
            (default 0: at its first axle's entry).

    Both fields are static (a campaign's one window is part of its compiled programs). Raises
    `VbiInputError` for an unknown kind or a negative or non-finite settling distance."""

    kind: str = eqx.field(static=True, default="deck")
    settling_distance: float = eqx.field(static=True, default=0.0)

    def __check_init__(self):
        if self.kind not in WINDOW_KINDS:
            raise VbiInputError(f"expected a window kind in {WINDOW_KINDS}, got {self.kind!r}", field="peak_window")
        d = self.settling_distance
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d < 0.0:
            raise VbiInputError(f"expected a settling distance >= 0 m, got {d!r}", field="settling_distance")

    @classmethod
    def deck(cls, settling_distance: float = 0.0) -> PeakWindow:
        """Each vehicle's passage of the deck, opened `settling_distance` (m) before it."""
        return cls("deck", float(settling_distance))

    @classmethod
    def whole_run(cls) -> PeakWindow:
        """Every vehicle over the whole run, t in [0, t_stop]."""
        return cls("run", 0.0)


def as_peak_window(window) -> PeakWindow:
    """`window` as a `PeakWindow`: a `PeakWindow`, None (the default, the deck passage) or a kind's name.

    Arguments:
        window: a `PeakWindow`, None, `"deck"` or `"run"`.

    Returns:
        The `PeakWindow`. Raises `VbiInputError` for anything else."""
    if window is None:
        return PeakWindow()
    if isinstance(window, PeakWindow):
        return window
    if isinstance(window, str):
        return PeakWindow(window)
    raise VbiInputError(f"expected a PeakWindow, None or one of {WINDOW_KINDS}, got {window!r}", field="peak_window")


def deck_passage(system: CoupledSystem) -> tuple[Float[Array, " n"], Float[Array, " n"]]:
    """Each vehicle's deck passage: (t_in (n,), t_out (n,)) (s), its first axle at the deck entry and its last
    axle at the deck exit (traced: the system's speed may be a tracer).

    Arguments:
        system: the coupled system (its train's speed, spacing and front axle position, the deck length).

    Returns:
        The entry and exit times (s, t = 0 the run's reference: the first axle at `front_axle_arc_length`)."""
    train = system.train
    p = train.vehicle
    axle_span = 2.0 * (p.half_bogie_spacing + p.half_wheelbase)
    lag = train.spacing * jnp.arange(system.n_vehicles) - train.front_axle_arc_length  # (n,) m behind the entry
    return lag / train.speed, (system.track_deck_length + lag + axle_span) / train.speed


def vehicle_windows(system: CoupledSystem, window: PeakWindow, t_stop) -> tuple[Float[Array, " n"], Float[Array, " n"]]:
    """The bounds (begin (n,), end (n,)) (s) over which each vehicle's peaks count.

    Arguments:
        system: the coupled system.
        window: the `PeakWindow`.
        t_stop: the end of the whole run's window (s; inf: none).

    Returns:
        `"run"`: (0, t_stop) for every vehicle; `"deck"`: (t_in - settling_distance / V, min(t_out, t_stop))
        (`deck_passage`)."""
    n = system.n_vehicles
    t_stop = jnp.asarray(t_stop, dtype=float)
    if window.kind == "run":
        return jnp.zeros(n), jnp.full(n, t_stop)
    t_in, t_out = deck_passage(system)
    return t_in - window.settling_distance / system.train.speed, jnp.minimum(t_out, t_stop)
