"""The train's steady curving at each speed of a run, checked before any compute: a speed at which the vehicle
already exceeds a running-safety limit, or lifts a wheel, on the smooth curve (no irregularity, no
earthquake) gives a run whose every outcome is that steady state's, not the earthquake's.

`steady_curving(system, speeds_kmh)` solves `vbi_jax.vehicle.steady_state` for all speeds in one jitted,
vmapped program and returns one row per speed; `unsafe_speeds` keeps the rows over a limit and
`steady_curving_text` says each in words (the verbs' refusal and warning).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .._constants import GRAVITY
from .._errors import VbiInputError
from ..metrics import SafetyLimits, derailment_factor, offload_factor
from ..vehicle import steady_state

#: the columns of `steady_curving`'s table
STEADY_COLUMNS = (
    "speed_kmh",
    "cant_deficiency_mm",
    "derailment_factor",
    "offload_factor",
    "min_wheel_load_N",
    "contact_loss",
    "exceeds_limits",
)


@eqx.filter_jit
def _steady_wheel_forces(vehicle, track, speeds):
    """(Q, P) (n, 8): the lateral and vertical wheel forces (N) of steady curving at each of `speeds` (m/s)."""

    def at(speed):
        cf = steady_state(vehicle, track, speed)[1]
        return cf.lateral, cf.wheel_load

    return jax.vmap(at)(speeds)


def cant_deficiency(track, speeds) -> np.ndarray:
    """Cant deficiency (m) of `track` at `speeds` (m/s): the equilibrium cant minus the track's cant over the
    contact distance 2 b, 2 b (sin(atan(V^2 |curvature| / g)) - sin(cant)); 0 at the balance speed
    (`vbi_jax.track.balance_speed`), negative below it (cant excess).

    Arguments:
        track: the `vbi_jax.track.Track` (its `curvature`, 1/m, `cant`, rad, and `half_gauge` b, m).
        speeds: the speeds V (m/s), any shape.

    Returns:
        The cant deficiency (m), a NumPy array of the shape of `speeds`."""
    v = np.asarray(speeds, dtype=float)
    k = abs(float(track.curvature))
    equilibrium = np.arctan(v * v * k / GRAVITY)
    return 2.0 * float(track.half_gauge) * (np.sin(equilibrium) - np.sin(float(track.cant)))


def steady_curving(system, speeds_kmh, *, track=None, limits: SafetyLimits | None = None) -> pd.DataFrame:
    """The steady curving state of the train's vehicle at each speed on the case's curve and cant (smooth
    rails, no earthquake): what every run at that speed starts from.

    Arguments:
        system: a `vbi_jax.coupled.CoupledSystem` (its `train.vehicle` on its `track`, line 1 with the
            curvature 1 / (R + e) and the cant), or a `vbi_jax.vehicle.Train` or `VehicleParameters` with
            `track`.
        speeds_kmh: the speeds (km/h), a number or a sequence; each must be > 0.
        track: the `vbi_jax.track.Track` (only with a train or vehicle parameters; default the system's).
        limits: the `vbi_jax.metrics.SafetyLimits` checked (default: the paper's, derailment factor 0.8,
            offload factor 0.6).

    Returns:
        A `pandas.DataFrame`, one row per speed in the order given, columns `STEADY_COLUMNS`:
        `speed_kmh`; `cant_deficiency_mm` (`cant_deficiency`, mm); `derailment_factor`, the steady Q/P of
        the worst wheel; `offload_factor`, the steady (P0 - P) / P0 of the worst wheel (P0 the nominal
        static wheel load); `min_wheel_load_N`, the smallest vertical wheel force (N); `contact_loss`, True
        where a wheel's load is <= 0 (the tread would lift); `exceeds_limits`, True where the derailment or
        the offload factor is over its limit or contact is lost. Raises `VbiInputError` for a speed that is
        not a number > 0.
    """
    limits = SafetyLimits() if limits is None else limits
    if hasattr(system, "train") and hasattr(system, "track"):
        vehicle, track = system.train.vehicle, system.track if track is None else track
    else:
        vehicle = getattr(system, "vehicle", system)
        if track is None:
            raise VbiInputError("a train or vehicle parameters need the track they run on", field="track")
    kmh = np.atleast_1d(np.asarray(speeds_kmh, dtype=float)).reshape(-1)
    bad = kmh[~(np.isfinite(kmh) & (kmh > 0))]
    if bad.size:
        raise VbiInputError(f"expected speeds > 0 km/h, got {bad[0]:g} km/h", field="speed_kmh")
    if not kmh.size:
        return pd.DataFrame({c: [] for c in STEADY_COLUMNS})
    speeds = kmh / 3.6
    Q, P = _steady_wheel_forces(vehicle, track, jnp.asarray(speeds))
    P0 = float(vehicle.nominal_wheel_load)
    qp = np.asarray(derailment_factor(Q, P)).max(axis=1)
    off = np.asarray(offload_factor(P, P0)).max(axis=1)
    p_min = np.asarray(P).min(axis=1)
    lost = ~(p_min > 0.0)
    return pd.DataFrame(
        {
            "speed_kmh": kmh,
            "cant_deficiency_mm": cant_deficiency(track, speeds) * 1e3,
            "derailment_factor": qp,
            "offload_factor": off,
            "min_wheel_load_N": p_min,
            "contact_loss": lost,
            "exceeds_limits": lost | ~(qp <= limits.derailment_factor) | ~(off <= limits.offload_factor),
        }
    )


def unsafe_speeds(table: pd.DataFrame) -> pd.DataFrame:
    """The rows of a `steady_curving` table over a limit or with a wheel off its rail (`exceeds_limits`).

    Arguments:
        table: `steady_curving`'s table.

    Returns:
        Those rows (a copy), in the table's order."""
    return table[table["exceeds_limits"].astype(bool)].copy()


def steady_curving_text(row, limits: SafetyLimits | None = None) -> str:
    """One row of `steady_curving` in words, e.g. "250 km/h: cant deficiency 382 mm, steady Q/P 3.47 (limit
    0.8), offload 1.05 (limit 0.6), smallest wheel load -2.9 kN: a wheel loses contact".

    Arguments:
        row: a row of `steady_curving`'s table (a mapping or a `pandas.Series`).
        limits: the `vbi_jax.metrics.SafetyLimits` named (default the paper's).

    Returns:
        The sentence (str)."""
    limits = SafetyLimits() if limits is None else limits
    text = (
        f"{float(row['speed_kmh']):g} km/h: cant deficiency {float(row['cant_deficiency_mm']):.0f} mm, steady Q/P "
        f"{float(row['derailment_factor']):.3g} (limit {limits.derailment_factor:g}), offload "
        f"{float(row['offload_factor']):.3g} (limit {limits.offload_factor:g}), smallest wheel load "
        f"{float(row['min_wheel_load_N']) / 1e3:.1f} kN"
    )
    return text + (": a wheel loses contact" if bool(row["contact_loss"]) else "")
