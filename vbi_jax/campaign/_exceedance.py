"""Exceedance tables of a scenario campaign: the limits and the two running-safety definitions, how a results
row's status counts, exceedance probabilities per vehicle and for the whole train, and exceedance per bin of a
scenario parameter, each with its Wilson interval (`_intervals`).

NumPy and pandas; nothing needs JAX. A scenario "exceeds" a limit when its value is strictly greater than
the limit. NaN values (a scenario that produced no number) are never counted as exceedances or
non-exceedances: they are excluded from `n` and reported separately.

How a campaign row's `status` is treated (`counted_results`, used by every table, fit and plot of the
campaign's statistics): a loss of wheel-rail contact is the most severe outcome, not a missing value: the
vehicle that lost contact counts as exceeding every wheel-load limit (`WHEEL_LOAD_METRICS`: Q/P, offload,
the EN 14363-style Y/Q, sliding-mean offload and flange climb), and so does the train, even when the run
went non-finite after the loss. Rows that failed numerically before any loss of contact (non-finite
state, solver failure) or were not run (input problems) leave the denominator (`n_failed`); constraint drift
is flagged and its values kept. A row with `Status.BEFORE_EARTHQUAKE` (a loss of contact or a derailment or
offload exceedance on the deck before the earthquake arrived: the train's own running, not an earthquake
effect) leaves both the numerator and the denominator of every earthquake statistic, whatever its other
bits; such rows are counted apart (`n_before_earthquake`, with their speeds and vehicles).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from .._status import Status
from .._errors import VbiInputError
from ._intervals import exceedance_probability


#: Default limits of `exceedance_table`, keyed by metric (the prefix of the per-vehicle columns
#: `{metric}_v{i}`):
#:
#: - `derailment`: derailment factor Q/P 0.8 (dimensionless), the paper's running safety limit;
#: - `offload`: offload factor (P0 - P)/P0 0.6 (dimensionless), the paper's running safety limit;
#: - `car_acc_vertical`: peak vertical car-body acceleration 2.0 m/s^2 (comfort limit);
#: - `car_acc_lateral`: peak lateral car-body acceleration 1.5 m/s^2 (comfort limit).
#:
#: The same values as `vbi_jax.metrics.SafetyLimits`; pass your own `limits` to change them.
DEFAULT_LIMITS: dict[str, float] = {
    "derailment": 0.8,
    "offload": 0.6,
    "car_acc_vertical": 2.0,
    "car_acc_lateral": 1.5,
}

#: Label of the whole-train rows of `exceedance_table` (the train exceeds when any vehicle does).
TRAIN = "train"

#: The two definitions of the running-safety measures a report can use (`campaign_report(metric=...)`,
#: `vbi-jax report --metric`), each as {limit name: per-vehicle column prefix}:
#:
#: - `paper` (the default): the paper's instantaneous, unfiltered maxima, `derailment_v{i}` (Q/P) and
#:   `offload_v{i}` ((P0 - P) / P0);
#: - `en14363`: Y/Q as EN 14363 evaluates it, `yq_en14363_v{i}` (max of the 2 m sliding mean of Y/Q from the
#:   20 Hz low-passed wheel forces), against the same derailment limit (0.8); the offload factor's sliding
#:   mean `offload_sliding_mean_v{i}` (our choice; EN 14363 has no running criterion for it) against the
#:   offload limit; and the flange-climb flag `flange_climb_v{i}` (0/1: Y/Q above Nadal's limit over more
#:   than the flange-climb distance), exceeded when 1.
#:
#: The car-body accelerations are the same in both.
METRIC_DEFINITIONS: dict[str, dict[str, str]] = {
    "paper": {"derailment": "derailment", "offload": "offload"},
    "en14363": {"derailment": "yq_en14363", "offload": "offload_sliding_mean", "flange_climb": "flange_climb"},
}


def definition_limits(metric: str = "paper", limits: Mapping[str, float] | None = None) -> dict[str, float]:
    """The limits of `exceedance_table` for one definition of the running-safety measures.

    **Arguments:**

    - `metric`: the definition, a key of `METRIC_DEFINITIONS` (`"paper"` or `"en14363"`).
    - `limits`: {name: limit}, keyed `derailment`, `offload`, `car_acc_vertical`, `car_acc_lateral` (Q/P
      and offload dimensionless, accelerations m/s^2); default `DEFAULT_LIMITS`.

    **Returns:**

    `limits` with the derailment and offload keys renamed to that definition's column prefixes, and for
    `en14363` the flange-climb flag's limit 0.5 (a 0/1 column: exceeded when 1). Other keys pass through.
    """
    if metric not in METRIC_DEFINITIONS:
        raise VbiInputError(f"expected one of {sorted(METRIC_DEFINITIONS)}, got {metric!r}", field="metric")
    names = METRIC_DEFINITIONS[metric]
    src = dict(DEFAULT_LIMITS if limits is None else limits)
    out = {names.get(k, k): float(v) for k, v in src.items()}
    if "flange_climb" in names:
        out.setdefault(names["flange_climb"], 0.5)
    return out


# --------------------------------------------------------------------------------------------------------------
# campaign tables
# --------------------------------------------------------------------------------------------------------------


#: a row with one of these status bits (`vbi_jax.Status`) and no loss of contact leaves the statistics
STATUS_FAILED = Status.NONFINITE | Status.SOLVER | Status.INPUT
#: per-vehicle column prefixes judged on the wheel loads: a vehicle that lost contact exceeds all their limits
WHEEL_LOAD_METRICS = ("derailment", "offload", "yq_en14363", "offload_sliding_mean", "flange_climb")
#: how each status is treated, as the report states it
STATUS_TREATMENT = {
    "contact loss": "counted, as exceeding every wheel-load limit for each vehicle that lost contact and for the "
    "train (also when the run went non-finite after the loss)",
    "non-finite state or solver failure before any loss of contact": "left out (n_failed)",
    "input problem (not run)": "left out (n_failed)",
    "constraint drift": "counted with its values, flagged (n_drift)",
    "non-finite gradient": "counted with its values (only the gradient columns are missing)",
    "contact loss or limit exceeded before the earthquake arrived": "left out of every earthquake statistic "
    "(numerator and denominator), counted apart (n_before_earthquake)",
}
_FAILURE_NAMES = {Status.NONFINITE: "non-finite state", Status.SOLVER: "solver failure", Status.INPUT: "input"}


def _status(df: pd.DataFrame) -> np.ndarray:
    status = pd.to_numeric(df["status"], errors="coerce").to_numpy(dtype=float)
    return np.where(np.isfinite(status), status, Status.INPUT).astype(np.int64)


def contact_loss_by_vehicle(df: pd.DataFrame, n_vehicles: int | None = None) -> np.ndarray:
    """Which vehicles of each row of a campaign table lost wheel-rail contact: from the columns
    `contact_loss_time_s_v{i}` (finite: lost) when present; else the first vehicle to lose it
    (`contact_loss_vehicle`, 1..n) of the rows whose status has the contact-loss bit, or every vehicle of
    such a row when the table says not which.

    **Arguments:**

    - `df`: a campaign results table, one row per scenario.
    - `n_vehicles`: the number of vehicles; default the largest vehicle number of its per-vehicle columns.

    **Returns:**

    A (rows, vehicles) boolean array, True where the vehicle lost contact.
    """
    n = n_vehicles or max(
        [0] + [max(vehicle_columns(df, m) or [0]) for m in WHEEL_LOAD_METRICS + ("contact_loss_time_s",)]
    )
    n = max(int(n), 1)
    per = vehicle_columns(df, "contact_loss_time_s")
    lost = np.zeros((len(df), n), dtype=bool)
    if per:
        for i, c in per.items():
            if i <= n:
                lost[:, i - 1] = np.isfinite(pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float))
        return lost
    flagged = (_status(df) & Status.CONTACT_LOSS) != 0 if "status" in df.columns else np.zeros(len(df), bool)
    first = (
        pd.to_numeric(df["contact_loss_vehicle"], errors="coerce").to_numpy(dtype=float)
        if "contact_loss_vehicle" in df.columns
        else np.full(len(df), np.nan)
    )
    for r in np.nonzero(flagged)[0]:
        if np.isfinite(first[r]) and 1 <= first[r] <= n:
            lost[r, int(first[r]) - 1] = True
        else:
            lost[r, :] = True
    return lost


def counted_results(df: pd.DataFrame, limits: Mapping[str, float] | None = None) -> tuple[pd.DataFrame, dict]:
    """The rows of a campaign table the statistics count, and how each status was treated (the rule in the
    module docstring, `STATUS_TREATMENT`). A table without `status` counts every row as it is.

    **Arguments:**

    - `df`: a campaign results table, one row per scenario, with an integer `status` column (bits of
      `vbi_jax.coupled` and `vbi_jax.campaign`) and its per-vehicle columns.
    - `limits`: {metric: limit} naming the vehicles of the rows flagged `BEFORE_EARTHQUAKE` (those that lost
      contact or whose peak of a wheel-load metric exceeds its limit; the peak may come after the earthquake's
      arrival); default `DEFAULT_LIMITS`. No other effect.

    **Returns:**

    `(rows, info)`: the counted rows, in which the wheel-load columns (`WHEEL_LOAD_METRICS`) of each vehicle
    that lost contact are +inf, so that every table, fit and plot counts them as exceeding; and a dict with
    `n_scenarios`, `n_counted`, `n_failed` (left out: failed numerically or not run), `n_before_earthquake`
    (left out: flagged `BEFORE_EARTHQUAKE`), `before_earthquake` ({`speeds_kmh`: {speed: rows},
    `vehicles`: {vehicle: rows}, `scenario_ids`: [...]} of those rows; empty dicts and list when none),
    `n_contact_loss` and `n_drift` (of the counted rows), `failure_reasons` ({reason: rows}) and
    `status_treatment`. `n_counted + n_failed + n_before_earthquake = n_scenarios`.
    """
    if not isinstance(df, pd.DataFrame):
        raise VbiInputError(f"expected a pandas DataFrame, got {type(df).__name__}", field="df")
    info = {
        "n_scenarios": int(len(df)),
        "n_counted": int(len(df)),
        "n_failed": 0,
        "n_before_earthquake": 0,
        "before_earthquake": {"speeds_kmh": {}, "vehicles": {}, "scenario_ids": []},
        "n_contact_loss": 0,
        "n_drift": 0,
        "failure_reasons": {},
        "status_treatment": dict(STATUS_TREATMENT),
    }
    if "status" not in df.columns or not len(df):
        return df, info
    status = _status(df)
    lost = contact_loss_by_vehicle(df)
    loss = lost.any(axis=1) | ((status & Status.CONTACT_LOSS) != 0)
    before = (status & Status.BEFORE_EARTHQUAKE) != 0
    failed = ((status & STATUS_FAILED) != 0) & ~loss & ~before
    reasons: dict[str, int] = {}
    texts = df["status_text"].astype(str).to_numpy() if "status_text" in df.columns else None
    for r in np.nonzero(failed)[0]:
        why = (
            texts[r]
            if texts is not None and texts[r] not in ("", "nan", "None")
            else "; ".join(t for b, t in _FAILURE_NAMES.items() if status[r] & b)
        )
        reasons[why] = reasons.get(why, 0) + 1
    keep = ~failed & ~before
    out = df.loc[keep].copy()
    lost_kept = lost[keep]
    for metric in WHEEL_LOAD_METRICS:
        for i, col in vehicle_columns(out, metric).items():
            if i <= lost_kept.shape[1] and lost_kept[:, i - 1].any():
                vals = pd.to_numeric(out[col], errors="coerce").to_numpy(dtype=float)
                out[col] = np.where(lost_kept[:, i - 1], np.inf, vals)
    info.update(
        n_counted=int(keep.sum()),
        n_failed=int(failed.sum()),
        n_before_earthquake=int(before.sum()),
        before_earthquake=_before_earthquake_rows(df, before, lost, DEFAULT_LIMITS if limits is None else limits),
        n_contact_loss=int((loss & keep).sum()),
        n_drift=int(((status & Status.DRIFT) != 0)[keep].sum()),
        failure_reasons=reasons,
    )
    return out, info


def _before_earthquake_rows(df: pd.DataFrame, before: np.ndarray, lost: np.ndarray, limits) -> dict:
    """The speeds ({km/h: rows}), vehicles ({i: rows}) and scenario ids of the rows flagged `before`: a
    vehicle is named when it lost contact or a wheel-load peak of it exceeds its limit in that row."""
    rows = np.nonzero(before)[0]
    out = {"speeds_kmh": {}, "vehicles": {}, "scenario_ids": []}
    if not rows.size:
        return out
    named = lost[rows].copy()
    for metric in WHEEL_LOAD_METRICS:
        if metric not in limits:
            continue
        for i, col in vehicle_columns(df, metric).items():
            if i <= named.shape[1]:
                vals = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)[rows]
                named[:, i - 1] |= vals > float(limits[metric])
    for i in range(named.shape[1]):
        if named[:, i].any():
            out["vehicles"][i + 1] = int(named[:, i].sum())
    if "speed_kmh" in df.columns:
        speeds = pd.to_numeric(df["speed_kmh"], errors="coerce").to_numpy(dtype=float)[rows]
        for v in np.unique(speeds[np.isfinite(speeds)]):
            out["speeds_kmh"][float(v)] = int((speeds == v).sum())
    ids = df["scenario_id"].to_numpy()[rows] if "scenario_id" in df.columns else rows
    out["scenario_ids"] = [int(i) for i in ids]
    return out


def vehicle_columns(df: pd.DataFrame, metric: str) -> dict[int, str]:
    """The per-vehicle columns of one metric.

    **Arguments:**

    - `df`: a campaign results table.
    - `metric`: the column prefix, e.g. `derailment` for `derailment_v1`, `derailment_v2`, ...

    **Returns:**

    The columns `{metric}_v{i}` of `df`, as {i: column name} sorted by vehicle number i.
    """
    pattern = re.compile(re.escape(metric) + r"_v(\d+)$")
    found = {}
    for col in df.columns:
        m = pattern.fullmatch(str(col))
        if m:
            found[int(m.group(1))] = col
    return dict(sorted(found.items()))


def _train_outcome(values: np.ndarray, limit: float) -> np.ndarray:
    """Per-scenario train exceedance from a (n_scenarios, n_vehicles) array: 1.0 if any vehicle exceeds, 0.0
    if none exceeds and all are valid, NaN if none of the valid vehicles exceeds but some are NaN."""
    exceed = np.any(values > limit, axis=1)
    unknown = np.any(np.isnan(values), axis=1) & ~exceed
    out = exceed.astype(float)
    out[unknown] = np.nan
    return out


def exceedance_table(
    df: pd.DataFrame,
    limits: Mapping[str, float] | None = None,
    vehicles: Sequence[int] | None = None,
    confidence: float = 0.95,
) -> pd.DataFrame:
    """Exceedance probabilities per metric and vehicle, and for the whole train.

    The `status` column is treated as `counted_results` says: a vehicle that lost wheel-rail contact counts
    as exceeding every wheel-load limit (and the train with it); rows that failed numerically before any
    loss of contact, or were not run, and those flagged `BEFORE_EARTHQUAKE`, are left out of every statistic
    (their number is `table.attrs["n_excluded"]`); constraint drift is kept. `table.attrs["status"]` holds
    the counts.

    **Arguments:**

    - `df`: a campaign result table, one row per scenario, with per-vehicle columns `{metric}_v{i}` (i =
      1..n, e.g. `derailment_v1`, `offload_v3`, `car_acc_vertical_v2`, `car_acc_lateral_v10`) and,
      optionally, an integer `status` column.
    - `limits`: {metric: limit} (same unit as the metric: dimensionless for Q/P and offload, m/s^2 for the
      car-body accelerations); default `DEFAULT_LIMITS`, of which metrics without columns in `df` are
      skipped (an explicitly given metric without columns is an error).
    - `vehicles`: the vehicles to count (numbers i); default all the columns found.
    - `confidence`: the two-sided confidence level of the Wilson intervals, in (0, 1).

    **Returns:**

    A tidy DataFrame with columns `metric, limit, vehicle, probability, ci_low, ci_high, n, k`: one row per
    metric and vehicle (`vehicle` the integer i), then one with `vehicle = "train"`: the train exceeds in a
    scenario when any of the selected vehicles exceeds, i.e. when the maximum over the vehicles exceeds the
    limit. A NaN vehicle value makes the scenario invalid for that vehicle, and for the train unless another
    vehicle already exceeds.
    """
    explicit = limits is not None
    limits = dict(DEFAULT_LIMITS if limits is None else limits)
    ok, info = counted_results(df)
    n_excluded = info["n_failed"] + info["n_before_earthquake"]
    rows = []
    for metric, limit in limits.items():
        cols = vehicle_columns(df, metric)
        if vehicles is not None:
            wanted = [int(i) for i in vehicles]
            missing = [i for i in wanted if i not in cols]
            if missing:
                raise VbiInputError(
                    f"no column {metric}_v{missing[0]} for vehicle {missing[0]}; "
                    f"columns found for vehicles {list(cols)}",
                    field="vehicles",
                )
            cols = {i: cols[i] for i in wanted}
        if not cols:
            if explicit:
                raise VbiInputError(
                    f"no columns named {metric}_v1, {metric}_v2, ... in the table (columns: {list(df.columns)})",
                    field="limits",
                )
            continue
        values = (
            np.column_stack([pd.to_numeric(ok[c], errors="coerce").to_numpy(dtype=float) for c in cols.values()])
            if len(ok)
            else np.empty((0, len(cols)))
        )
        for j, i in enumerate(cols):
            r = exceedance_probability(values[:, j], limit, confidence)
            rows.append(dict(metric=metric, limit=float(limit), vehicle=i, **_pick(r)))
        r = exceedance_probability(_train_outcome(values, float(limit)), 0.5, confidence)
        rows.append(dict(metric=metric, limit=float(limit), vehicle=TRAIN, **_pick(r)))
    if not rows:
        raise VbiInputError(
            f"no per-vehicle columns for any of the metrics {list(limits)} (columns: {list(df.columns)})", field="df"
        )
    table = pd.DataFrame(rows, columns=["metric", "limit", "vehicle", "probability", "ci_low", "ci_high", "n", "k"])
    table["vehicle"] = table["vehicle"].astype(object)
    table.attrs["n_excluded"] = n_excluded
    table.attrs["status"] = info
    table.attrs["n_scenarios"] = int(len(df))
    table.attrs["confidence"] = float(confidence)
    return table


def _pick(r: dict) -> dict:
    return {key: r[key] for key in ("probability", "ci_low", "ci_high", "n", "k")}


def _column_values(df: pd.DataFrame, column: str, limit: float) -> np.ndarray:
    """Values of `column`, or when `df` has no such column but per-vehicle columns `{column}_v{i}`, the train
    outcome as a value that exceeds `limit` exactly when the train does (NaN when unknown)."""
    if column in df.columns:
        return pd.to_numeric(df[column], errors="coerce").to_numpy(dtype=float)
    cols = vehicle_columns(df, column)
    if not cols:
        raise VbiInputError(
            f"no column {column!r} (nor {column}_v1, {column}_v2, ...) in the table", field="metric_column"
        )
    values = np.column_stack([pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float) for c in cols.values()])
    train = _train_outcome(values, limit)
    return np.where(train == 1.0, np.inf, np.where(train == 0.0, -np.inf, np.nan))


def exceedance_by_bin(
    df: pd.DataFrame, metric_column: str, limit: float, by: str, bins, confidence: float = 0.95
) -> pd.DataFrame:
    """Exceedance probability, with its Wilson interval, per bin of a scenario column. Bins are [low, high)
    except the last, [low, high]; rows outside the edges, with a NaN `by` or a NaN metric, and those
    `counted_results` leaves out, are left out (a loss of contact counts as exceeding).

    **Arguments:**

    - `df`: a campaign results table, one row per scenario.
    - `metric_column`: the result column compared with `limit`; a metric name without a column of its own
      but with per-vehicle columns `{metric}_v{i}` gives the train's exceedance.
    - `limit`: a value exceeds when it is strictly greater (same unit as the metric).
    - `by`: the column to bin, e.g. `arrival_time_s` (s; the earthquake-arrival timing problem) or `pga_g`
      (g; intensity).
    - `bins`: a number of equal-width bins over the range of `by`, or a sequence of increasing edges (same
      unit as `by`).
    - `confidence`: the two-sided confidence level of the Wilson intervals, in (0, 1).

    **Returns:**

    A DataFrame with columns `bin_low, bin_high, bin_mid, probability, ci_low, ci_high, n, k`, one row per
    bin (probability NaN for an empty bin).
    """
    ok, _ = counted_results(df)
    if by not in df.columns:
        raise VbiInputError(f"no column {by!r} in the table (columns: {list(df.columns)})", field="by")
    x = pd.to_numeric(ok[by], errors="coerce").to_numpy(dtype=float)
    y = _column_values(ok, metric_column, float(limit))
    if np.ndim(bins) == 0:
        nb = int(bins)
        if nb < 1:
            raise VbiInputError(f"expected a positive number of bins, got {bins!r}", field="bins")
        finite = x[np.isfinite(x)]
        if finite.size == 0:
            raise VbiInputError(f"column {by!r} has no finite values to bin", field="by")
        lo, hi = float(finite.min()), float(finite.max())
        if lo == hi:
            lo, hi = lo - 0.5, hi + 0.5
        edges = np.linspace(lo, hi, nb + 1)
    else:
        edges = np.asarray(bins, dtype=float)
        if edges.ndim != 1 or edges.size < 2 or np.any(~np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
            raise VbiInputError(f"expected at least two finite, strictly increasing edges, got {bins!r}", field="bins")
    idx = np.searchsorted(edges, x, side="right") - 1
    idx = np.where(x == edges[-1], edges.size - 2, idx)
    inside = np.isfinite(x) & (idx >= 0) & (idx < edges.size - 1)
    rows = []
    for b in range(edges.size - 1):
        r = exceedance_probability(y[inside & (idx == b)], limit, confidence)
        rows.append(dict(bin_low=edges[b], bin_high=edges[b + 1], bin_mid=0.5 * (edges[b] + edges[b + 1]), **_pick(r)))
    return pd.DataFrame(rows, columns=["bin_low", "bin_high", "bin_mid", "probability", "ci_low", "ci_high", "n", "k"])


def exceedance_by_group(
    df: pd.DataFrame, metric_column: str, limit: float, by: str, confidence: float = 0.95
) -> pd.DataFrame:
    """Exceedance probability, with its Wilson interval, per distinct value of a scenario column (a record's
    name, a speed of a grid). Rows with a missing `by` or a NaN metric, and those `counted_results` leaves
    out, are left out (a loss of contact counts as exceeding).

    **Arguments:**

    - `df`: a campaign results table, one row per scenario.
    - `metric_column`: the result column compared with `limit`; a metric name without a column of its own
      but with per-vehicle columns `{metric}_v{i}` gives the train's exceedance.
    - `limit`: a value exceeds when it is strictly greater (same unit as the metric).
    - `by`: the column to group by, e.g. `record` or `speed_kmh` (km/h).
    - `confidence`: the two-sided confidence level of the Wilson intervals, in (0, 1).

    **Returns:**

    A DataFrame with columns `value, probability, ci_low, ci_high, n, k`, one row per distinct value of `by`
    in increasing order (numbers numerically, text alphabetically).
    """
    ok, _ = counted_results(df)
    if by not in df.columns:
        raise VbiInputError(f"no column {by!r} in the table (columns: {list(df.columns)})", field="by")
    y = _column_values(ok, metric_column, float(limit))
    key = ok[by]
    present = key.notna().to_numpy()
    rows = []
    for value in sorted(pd.unique(key[present])):
        r = exceedance_probability(y[present & (key == value).to_numpy()], limit, confidence)
        rows.append(dict(value=value.item() if hasattr(value, "item") else value, **_pick(r)))
    return pd.DataFrame(rows, columns=["value", "probability", "ci_low", "ci_high", "n", "k"])
