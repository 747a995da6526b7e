"""The results table's columns: their schema (`RESULT_COLUMNS`, `result_columns`) and the columns of a chunk's
batched results: the paper's peaks (`peaks_columns`), the EN 14363-style evaluation (`en14363_columns`), each
vehicle's peak window (`window_columns`) and the KS aggregates with their gradients (`gradient_columns`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp
import numpy as np

from ..coupled import vehicle_windows
from ..sensitivity import MEASURES, batch_jacobian, end_position, parameter_value, window_start
from ._programs import _stack

if TYPE_CHECKING:  # annotations only (`_chunks` builds the columns with these functions)
    from ._chunks import CampaignInputs

#: The results columns of a campaign (one row per scenario; `{i}` the vehicle number 1..n from the front):
#: the paper's instantaneous measures, then the EN 14363-style ones (see docs/safety_evaluation.md). A
#: vehicle's measures count over its peak window (`[run] peak_window`, recorded in `peak_window_*_s_v{i}`),
#: the bridge's over the whole run.
RESULT_COLUMNS = {
    "derailment_v{i}": "the paper's derailment factor: max over the vehicle's peak window and its 8 wheels of "
    "the instantaneous, unfiltered |Q| / P (-)",
    "offload_v{i}": "the paper's offload factor: max of (P0 - P) / P0, instantaneous (-)",
    "car_acc_vertical_v{i}": "peak vertical car-body acceleration (m/s^2)",
    "car_acc_lateral_v{i}": "peak lateral car-body acceleration (m/s^2)",
    "min_wheel_load_kN": "smallest wheel load of the train, each vehicle over its peak window (kN)",
    "midspan_vertical_amplitude_mm": "max - min of the midspan vertical displacement (mm)",
    "midspan_radial_amplitude_mm": "max - min of the midspan radial displacement (mm, + outward)",
    "midspan_vertical_peak_mm": "max |midspan vertical displacement| (mm)",
    "midspan_radial_peak_mm": "max |midspan radial displacement| (mm)",
    "deck_vertical_peak_mm": "max |vertical displacement| over the deck (mm)",
    "max_constraint_residual_m": "largest wheel-rail constraint residual |g_N| (m)",
    "adjacent_relative_m": "largest relative displacement of adjacent car bodies (m)",
    "contact_loss_time_s": "first time a wheel load reached 0 inside its vehicle's peak window (s; NaN if never)",
    "contact_loss_vehicle": "the vehicle of that first loss of contact (1..n; NaN if never)",
    "contact_loss_time_s_v{i}": "first time a wheel load of vehicle i reached 0 (s; NaN if never): the vehicle "
    "counts as exceeding every wheel-load limit (see exceedance_table)",
    "schedule_offset_m": "shared-schedule batches: the largest distance between the scenario's wheelsets and "
    "the positions its rail was evaluated at (m; above SCHEDULE_TOLERANCE_M the row was "
    "run again on the exact path; NaN for rows only run on the exact path)",
    "schedule_run_again": "shared-schedule batches: 1 if the row was run again on the exact path (its offset above "
    "SCHEDULE_TOLERANCE_M, or its constraint drift above the tolerance in the shared batch), "
    "0 if its shared result stands, NaN for rows only run on the exact path",
    "yq_en14363_v{i}": "Y/Q as EN 14363 evaluates it: max over the vehicle's peak window and its 8 wheels of "
    "the [safety] window_m (2 m) sliding mean of |Y| / Q formed from the cutoff_hz (20 Hz) "
    "low-passed wheel forces (-)",
    "yq_en14363_max": "the train's largest yq_en14363 (-)",
    "yq_en14363_vehicle": "its vehicle (1..n)",
    "yq_en14363_wheel": "its wheel (1..8: 2 (wheelset - 1) + side, wheelsets 1-4 from the front, side 1 the "
    "left, 2 the right wheel: wheel 6 is wheelset 3's right wheel)",
    "yq_en14363_time_s": "when it occurred (s; 0 = first axle on the deck)",
    "yq_en14363_position_m": "where: the wheel's track arc length at that time (m from the deck entry; the "
    "window covers the window_m behind it)",
    "offload_sliding_mean_v{i}": "max of the window_m sliding mean of the offload factor of the low-passed "
    "wheel load (our choice: EN 14363 has no running criterion for it) (-)",
    "nadal_limit": "Nadal's limit (tan g - mu) / (1 + mu tan g) of the flange angle g and mu used (-)",
    "nadal_distance_max_m": "the longest distance over which a wheel's low-passed Y/Q stayed above Nadal's limit (m)",
    "flange_climb_v{i}": "1 if a wheel of the vehicle stayed above Nadal's limit over more than "
    "flange_climb_distance_m (2 m), else 0",
    "flange_climb": "1 if any vehicle's flange_climb_v{i} is 1, else 0",
    "peak_window_start_s_v{i}": "start of vehicle i's peak window (s; 0 = first axle on the deck): with "
    "[run] peak_window = deck its first axle at settling_distance before the deck entry, with run 0",
    "peak_window_end_s_v{i}": "end of vehicle i's peak window (s): with deck its last axle at the deck exit "
    "(at most the run's end), with run the run's end",
}


def result_columns(n: int) -> list[str]:
    """The results columns of a campaign's train, in the table's order.

    Arguments:
        n: the number of vehicles.

    Returns:
        The names of `RESULT_COLUMNS` with `{i}` spelled out for each vehicle 1..n (without the gradient
        columns, which only a `[sensitivity]` section adds).
    """
    cols = []
    for m in ("derailment", "offload", "car_acc_vertical", "car_acc_lateral"):
        cols += [f"{m}_v{i + 1}" for i in range(n)]
    cols += [
        "min_wheel_load_kN",
        "midspan_vertical_amplitude_mm",
        "midspan_radial_amplitude_mm",
        "midspan_vertical_peak_mm",
        "midspan_radial_peak_mm",
        "deck_vertical_peak_mm",
        "max_constraint_residual_m",
        "adjacent_relative_m",
        "contact_loss_time_s",
        "contact_loss_vehicle",
        "schedule_offset_m",
        "schedule_run_again",
    ]
    cols += [f"contact_loss_time_s_v{i + 1}" for i in range(n)]
    cols += [f"yq_en14363_v{i + 1}" for i in range(n)]
    cols += ["yq_en14363_max", "yq_en14363_vehicle", "yq_en14363_wheel", "yq_en14363_time_s", "yq_en14363_position_m"]
    cols += [f"offload_sliding_mean_v{i + 1}" for i in range(n)]
    cols += ["nadal_limit", "nadal_distance_max_m"] + [f"flange_climb_v{i + 1}" for i in range(n)] + ["flange_climb"]
    cols += [f"peak_window_start_s_v{i + 1}" for i in range(n)] + [f"peak_window_end_s_v{i + 1}" for i in range(n)]
    return cols


def window_columns(systems, window, t_end_fixed: float | None) -> dict:
    """Each vehicle's peak window of a batch's scenarios (`vbi_jax.coupled.vehicle_windows`).

    Arguments:
        systems: the scenarios' coupled systems (a list).
        window: the campaign's `vbi_jax.coupled.PeakWindow`.
        t_end_fixed: the campaign's fixed end time (s), or None: each scenario's passage.

    Returns:
        Column name -> its values over the scenarios: `peak_window_start_s_v{i}`, `peak_window_end_s_v{i}`
        (s; the run's end where the window has none).
    """
    bounds = []
    for s in systems:
        t_stop = t_end_fixed if t_end_fixed else float(s.passage_time())
        begin, end = vehicle_windows(s, window, t_stop)
        bounds.append((np.asarray(begin, dtype=float), np.asarray(end, dtype=float)))
    out = {}
    for i in range(systems[0].n_vehicles):
        out[f"peak_window_start_s_v{i + 1}"] = np.array([b[0][i] for b in bounds])
        out[f"peak_window_end_s_v{i + 1}"] = np.array([b[1][i] for b in bounds])
    return out


def en14363_columns(sd, n: int) -> dict:
    """The EN 14363-style columns of a batch of runs.

    Arguments:
        sd: batched `vbi_jax.metrics.EN14363Peaks` (arrays (b, n, 8)).
        n: the number of vehicles.

    Returns:
        Column name -> its values over the batch (b,): `yq_en14363_*`, `offload_sliding_mean_v{i}`,
        `nadal_limit`, `nadal_distance_max_m`, `flange_climb*` (see `RESULT_COLUMNS`).
    """
    out = {}
    yq = np.asarray(sd.yq)
    b = yq.shape[0]
    per = yq.max(axis=-1)
    for i in range(n):
        out[f"yq_en14363_v{i + 1}"] = per[:, i]
    flat = np.where(np.isfinite(yq), yq, -np.inf).reshape(b, -1)
    j = np.argmax(flat, axis=1)
    veh, wheel = np.unravel_index(j, yq.shape[1:])
    rows = np.arange(b)
    found = np.isfinite(flat[rows, j])
    out["yq_en14363_max"] = np.where(found, flat[rows, j], np.nan)
    out["yq_en14363_vehicle"] = np.where(found, veh + 1, np.nan)
    out["yq_en14363_wheel"] = np.where(found, wheel + 1, np.nan)
    out["yq_en14363_time_s"] = np.where(found, np.asarray(sd.yq_time)[rows, veh, wheel], np.nan)
    out["yq_en14363_position_m"] = np.where(found, np.asarray(sd.yq_position)[rows, veh, wheel], np.nan)
    off = np.asarray(sd.offload).max(axis=-1)
    climb = np.asarray(sd.flange_climb).any(axis=-1)
    for i in range(n):
        out[f"offload_sliding_mean_v{i + 1}"] = off[:, i]
    out["nadal_limit"] = np.asarray(sd.nadal_limit, dtype=float)
    out["nadal_distance_max_m"] = np.asarray(sd.nadal_distance).max(axis=(-1, -2))
    for i in range(n):
        out[f"flange_climb_v{i + 1}"] = climb[:, i].astype(float)
    out["flange_climb"] = climb.any(axis=-1).astype(float)
    return out


def peaks_columns(pk, n: int) -> dict:
    """The paper's columns of a batch of runs.

    Arguments:
        pk: batched `vbi_jax.coupled.Peaks` (arrays with a leading batch axis b).
        n: the number of vehicles.

    Returns:
        Column name -> its values over the batch (b,): the per-vehicle derailment and offload factors and
        car-body accelerations, the smallest wheel load (kN), the bridge's displacements (mm), the
        constraint residual and the relative displacement of adjacent car bodies (m).
    """
    out = {}
    for m, v in (
        ("derailment", pk.derailment.max(axis=-1)),
        ("offload", pk.offload.max(axis=-1)),
        ("car_acc_vertical", pk.car_acc_vertical),
        ("car_acc_lateral", pk.car_acc_lateral),
    ):
        for i in range(n):
            out[f"{m}_v{i + 1}"] = v[:, i]
    out["min_wheel_load_kN"] = pk.min_wheel_load.min(axis=(-1, -2)) / 1e3
    out["midspan_vertical_amplitude_mm"] = 1e3 * (pk.midspan_vertical_max - pk.midspan_vertical_min)
    out["midspan_radial_amplitude_mm"] = 1e3 * (pk.midspan_radial_max - pk.midspan_radial_min)
    out["midspan_vertical_peak_mm"] = 1e3 * np.maximum(np.abs(pk.midspan_vertical_max), np.abs(pk.midspan_vertical_min))
    out["midspan_radial_peak_mm"] = 1e3 * np.maximum(np.abs(pk.midspan_radial_max), np.abs(pk.midspan_radial_min))
    out["deck_vertical_peak_mm"] = 1e3 * pk.deck_vertical
    out["max_constraint_residual_m"] = pk.max_gap
    out["adjacent_relative_m"] = pk.adjacent_relative
    return out


def gradient_columns(systems, M, inputs: CampaignInputs, n_good: int) -> dict:
    """The KS aggregates of a batch's measures and their gradients (forward mode,
    `vbi_jax.sensitivity.batch_jacobian`).

    Arguments:
        systems: the batch's coupled systems (a list, padding included).
        M: their ground motions, stacked.
        inputs: the campaign's `CampaignInputs` (its `sensitivity` options, step count and end time).
        n_good: the batch's scenarios before the padding.

    Returns:
        Column name -> its values over the first `n_good` scenarios: `ks_<measure>` and
        `d_<measure>__d_<parameter>` (per unit of the parameter; scale factors relative to the scenario's
        own values).
    """
    sens = inputs.sensitivity
    names = tuple(sens.parameters)
    thetas = np.array([[parameter_value(nm, s) for nm in names] for s in systems])
    ends = np.array([end_position(s, inputs.t_end_fixed) for s in systems])
    k0 = np.array([window_start(s, inputs.n_steps, e) for s, e in zip(systems, ends)])
    resp, jac = batch_jacobian(
        _stack(systems),
        M,
        names,
        jnp.asarray(thetas),
        inputs.n_steps,
        jnp.asarray(k0),
        jnp.asarray(ends),
        float(sens.rho),
        inputs.peak_window,
    )
    ks, jac = np.asarray(resp.ks)[:n_good], np.asarray(jac)[:n_good]
    out = {}
    for i, m in enumerate(MEASURES):
        out[f"ks_{m}"] = ks[:, i]
        for j, nm in enumerate(names):
            out[f"d_{m}__d_{nm}"] = jac[:, i, j]
    return out
