"""The train's steady curving at each speed of a run, checked before any compute: a speed at which the vehicle
already exceeds a running-safety limit, or lifts a wheel, on the smooth curve (no irregularity, no
earthquake) gives a run whose every outcome is that steady state's, not the earthquake's.

`steady_curving(system, speeds_kmh)` finds the steady state at each speed as the runs' vehicle linearisation
does (`vbi_jax.coupled.jitted_linearisation_of`: the exact steady state, `vbi_jax.vehicle.steady_state`, to
round-off, by the program the runs compile anyway) and returns one row per speed; `unsafe_speeds` keeps the
rows over a limit and `steady_curving_text` says each in words; `check_steady_curving` is the verbs' check: it
refuses the unsafe speeds with those figures, or, where the user asked to run anyway, warns with them.
"""

from __future__ import annotations

import math
import sys

import jax.numpy as jnp
import numpy as np
import pandas as pd

from .._constants import GRAVITY
from .._errors import VbiInputError
from ..bridge import BridgeSpec
from ..metrics import SafetyLimits, derailment_factor, offload_factor
from ..coupled import jitted_linearisation_of
from ..track import Track
from ..vehicle import VehicleParameters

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


def bridge_track(spec: BridgeSpec) -> Track:
    """The smooth track of a bridge's line 1 as `vbi_jax.coupled.build_coupled_system` lays it: radius R + e
    (e the track's outward offset; straight for an infinite R), the track's cant and half the contact
    distance as the half gauge.

    Arguments:
        spec: the `vbi_jax.bridge.BridgeSpec`.

    Returns:
        The `vbi_jax.track.Track`, without irregularity."""
    tr = spec.track
    b = 0.5 * float(tr.contact_distance)
    R = float(spec.radius)
    if math.isinf(R):
        return Track.straight(half_gauge=b, cant=tr.cant)
    return Track.curve(radius=R + float(tr.outward_offset), cant=tr.cant, half_gauge=b)


def steady_curving(case, speeds_kmh, *, track=None, vehicle=None, limits: SafetyLimits | None = None) -> pd.DataFrame:
    """The steady curving state of the train's vehicle at each speed on the case's curve and cant (smooth
    rails, no earthquake): what every run at that speed starts from.

    Arguments:
        case: a `vbi_jax.coupled.CoupledSystem` (its `train.vehicle` on its `track`, line 1 with the
            curvature 1 / (R + e) and the cant); a `vbi_jax.bridge.BridgeSpec` (its line 1, `bridge_track`,
            with `vehicle`); or a `vbi_jax.vehicle.Train` or `VehicleParameters` with `track`.
        speeds_kmh: the speeds (km/h), a number or a sequence; each must be > 0.
        track: the `vbi_jax.track.Track` (with a train or vehicle parameters; default the system's or the
            bridge's).
        vehicle: the `vbi_jax.vehicle.VehicleParameters` on a `BridgeSpec` (default: the CRH380A-type
            vehicle of `VehicleParameters()`).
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
    if isinstance(case, BridgeSpec):
        vehicle = VehicleParameters() if vehicle is None else vehicle
        track = bridge_track(case) if track is None else track
    elif hasattr(case, "train") and hasattr(case, "track"):
        vehicle, track = case.train.vehicle, case.track if track is None else track
    else:
        vehicle = getattr(case, "vehicle", case)
        if track is None:
            raise VbiInputError("a train or vehicle parameters need the track they run on", field="track")
    kmh = np.atleast_1d(np.asarray(speeds_kmh, dtype=float)).reshape(-1)
    bad = kmh[~(np.isfinite(kmh) & (kmh > 0))]
    if bad.size:
        raise VbiInputError(f"expected speeds > 0 km/h, got {bad[0]:g} km/h", field="speed_kmh")
    if not kmh.size:
        return pd.DataFrame({c: [] for c in STEADY_COLUMNS})
    speeds = kmh / 3.6
    # the steady state and its wheel forces at each distinct speed by the runs' linearisation program (its
    # outer iteration is Newton's method on the exact forces: `vbi_jax.vehicle.steady_state`'s to round-off),
    # compiled once for the check and the runs
    smooth = track.smooth()
    distinct, where = np.unique(speeds, return_inverse=True)
    lins = [jitted_linearisation_of(vehicle, smooth, jnp.asarray(float(v))) for v in distinct]
    Q = np.stack([np.asarray(lins[i].lateral_ref) for i in where])
    P = np.stack([np.asarray(lins[i].vertical_ref) for i in where])
    P0 = float(vehicle.nominal_wheel_load)
    qp = np.asarray(derailment_factor(Q, P)).max(axis=1)
    off = np.asarray(offload_factor(P, P0)).max(axis=1)
    p_min = P.min(axis=1)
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
    """One row of `steady_curving` in words, e.g. "250 km/h: cant deficiency 663 mm, steady Q/P undefined
    (limit 0.8), offload 1.68 (limit 0.6), smallest wheel load -46.9 kN: a wheel loses contact" (Q/P is
    undefined where a wheel is off its rail).

    Arguments:
        row: a row of `steady_curving`'s table (a mapping or a `pandas.Series`).
        limits: the `vbi_jax.metrics.SafetyLimits` named (default the paper's).

    Returns:
        The sentence (str)."""
    limits = SafetyLimits() if limits is None else limits
    lifted = bool(row["contact_loss"])
    # with a wheel off its rail (P <= 0) its Q/P divides by the 1 N floor: a number without meaning
    qp = "undefined" if lifted else f"{float(row['derailment_factor']):.3g}"
    text = (
        f"{float(row['speed_kmh']):g} km/h: cant deficiency {float(row['cant_deficiency_mm']):.0f} mm, steady Q/P "
        f"{qp} (limit {limits.derailment_factor:g}), offload "
        f"{float(row['offload_factor']):.3g} (limit {limits.offload_factor:g}), smallest wheel load "
        f"{float(row['min_wheel_load_N']) / 1e3:.1f} kN"
    )
    return text + (": a wheel loses contact" if lifted else "")


def check_steady_curving(
    case,
    speeds_kmh,
    *,
    vehicle=None,
    allow_unsafe: bool = False,
    override: str = "pass --allow-unsafe",
    source: str | None = None,
    field: str | None = "speed_kmh",
    stream=None,
    table: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Before compute: the train's steady curving at each speed (`steady_curving`, the paper's limits); a
    speed over a limit or with a wheel off its rail is refused, or, with `allow_unsafe`, run with a warning.

    Arguments:
        case: the `vbi_jax.coupled.CoupledSystem` of the run (its vehicle, curve and cant), or its
            `vbi_jax.bridge.BridgeSpec` with `vehicle` (as `steady_curving`).
        speeds_kmh: the speeds the run or campaign uses (km/h), each > 0.
        vehicle: the `VehicleParameters` on a `BridgeSpec` (default `VehicleParameters()`).
        allow_unsafe: run the unsafe speeds anyway (a warning on `stream` names them).
        override: how the user asks to run anyway, named in the refusal (e.g. "pass --allow-unsafe").
        source, field: where the speeds come from, for the error (a file and a key).
        stream: where the warning goes (default `sys.stderr`).
        table: `steady_curving(case, speeds_kmh, vehicle=vehicle)` where already computed (e.g. by a
            campaign's worker process while the others compile); None: computed here.

    Returns:
        `steady_curving`'s table. Raises `VbiInputError` naming each unsafe speed with its cant deficiency,
        steady derailment and offload factors and smallest wheel load, and `override`, unless
        `allow_unsafe`."""
    table = steady_curving(case, speeds_kmh, vehicle=vehicle) if table is None else table
    unsafe = unsafe_speeds(table)
    if not len(unsafe):
        return table
    lines = "\n".join(f"  {steady_curving_text(row)}" for _, row in unsafe.iterrows())
    where = "at this speed" if len(table) == 1 else f"at {len(unsafe)} of {len(table)} speeds"
    head = (
        f"{where} the train's steady curving on the smooth curve already exceeds a running-safety limit, "
        "before any earthquake (a run starts beyond it)"
    )
    if allow_unsafe:
        print(f"vbi-jax: warning: {head}; run anyway as asked:\n{lines}", file=stream or sys.stderr)
        return table
    raise VbiInputError(f"{head}:\n{lines}\nto run anyway: {override}", source=source, field=field)
