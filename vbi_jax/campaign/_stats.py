"""Exceedance statistics of a scenario campaign: binomial confidence intervals, exceedance tables per vehicle
and for the train, convergence against the number of scenarios, exceedance per bin of a scenario parameter,
and lognormal fragility curves fitted by maximum likelihood.

Everything here is NumPy, SciPy, pandas and matplotlib; nothing needs JAX. A scenario "exceeds" a limit when
its value is strictly greater than the limit. NaN values (a scenario that produced no number) are never
counted as exceedances or non-exceedances: they are excluded from `n` and reported separately.

How a campaign row's `status` is treated (`counted_results`, used by every table, fit and plot here): a
loss of wheel-rail contact is the most severe outcome, not a missing value: the vehicle that lost contact
counts as exceeding every wheel-load limit (`WHEEL_LOAD_METRICS`: Q/P, offload, the EN 14363-style Y/Q,
sliding-mean offload and flange climb), and so does the train, even when the run went non-finite after the
loss. Only rows that failed numerically before any loss of contact (non-finite state, solver failure) or
were not run (input problems) leave the denominator; constraint drift is flagged and its values kept.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import optimize, stats

from .._errors import VbiInputError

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
    """The limits of `exceedance_table` for the definition `metric` (a key of `METRIC_DEFINITIONS`):
    `limits` (default `DEFAULT_LIMITS`, keyed `derailment`, `offload`, `car_acc_vertical`,
    `car_acc_lateral`) with the derailment and offload keys renamed to that definition's column prefixes, and
    for `en14363` the flange-climb flag's limit 0.5 (a 0/1 column: exceeded when 1). Other keys pass
    through."""
    if metric not in METRIC_DEFINITIONS:
        raise VbiInputError(f"expected one of {sorted(METRIC_DEFINITIONS)}, got {metric!r}", field="metric")
    names = METRIC_DEFINITIONS[metric]
    src = dict(DEFAULT_LIMITS if limits is None else limits)
    out = {names.get(k, k): float(v) for k, v in src.items()}
    if "flange_climb" in names:
        out.setdefault(names["flange_climb"], 0.5)
    return out


def _z(confidence: float) -> float:
    """Two-sided standard normal quantile for `confidence` in (0, 1)."""
    try:
        c = float(confidence)
    except (TypeError, ValueError):
        raise VbiInputError(f"expected a number in (0, 1), got {confidence!r}", field="confidence") from None
    if not 0.0 < c < 1.0:
        raise VbiInputError(f"expected a number in (0, 1), got {confidence!r}", field="confidence")
    return float(stats.norm.ppf(0.5 + 0.5 * c))


# --------------------------------------------------------------------------------------------------------------
# binomial intervals
# --------------------------------------------------------------------------------------------------------------


def wilson_interval(k, n, confidence: float = 0.95):
    """Wilson score interval for a binomial proportion k / n, from SciPy
    (`scipy.stats.binomtest(k, n).proportion_ci(confidence, method="wilson")`).

    With z the two-sided normal quantile of `confidence` (1.959964 at 95 %) and p = k / n:

        centre = (p + z^2 / (2 n)) / (1 + z^2 / n)
        half   = z sqrt(p (1 - p) / n + z^2 / (4 n^2)) / (1 + z^2 / n)

    and the interval is (centre - half, centre + half), within [0, 1]; it is exactly 0 at k = 0 and exactly
    1 at k = n. Unlike the normal-approximation interval it never collapses to a point and keeps close to its
    nominal coverage at small n or p near 0 or 1, which is where exceedance probabilities live.

    `k` (number of exceedances) and `n` (number of valid trials) are integers or arrays of integers that
    broadcast; n = 0 gives the uninformative (0, 1). Returns `(low, high)`: floats for scalar input, else
    arrays of the broadcast shape.
    """
    _z(confidence)  # validates confidence
    c = float(confidence)
    k_arr = np.asarray(k, dtype=float)
    n_arr = np.asarray(n, dtype=float)
    if np.any(~np.isfinite(k_arr)) or np.any(~np.isfinite(n_arr)):
        raise VbiInputError(f"expected finite counts, got k={k!r}, n={n!r}", field="k, n")
    if np.any(n_arr < 0) or np.any(k_arr < 0) or np.any(k_arr > n_arr):
        raise VbiInputError(f"expected 0 <= k <= n, got k={k!r}, n={n!r}", field="k, n")
    if np.any(k_arr != np.round(k_arr)) or np.any(n_arr != np.round(n_arr)):
        raise VbiInputError(f"expected integer counts, got k={k!r}, n={n!r}", field="k, n")
    k_arr, n_arr = np.broadcast_arrays(k_arr, n_arr)
    # binomtest is scalar: one call per distinct (k, n) pair (few: these are counts, not a hot path)
    pairs = np.stack([k_arr.ravel(), n_arr.ravel()], axis=1).astype(np.int64)
    unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
    lo_u, hi_u = np.zeros(len(unique)), np.ones(len(unique))  # n = 0 keeps the uninformative (0, 1)
    for i, (ki, ni) in enumerate(unique):
        if ni > 0:
            ci = stats.binomtest(int(ki), int(ni)).proportion_ci(confidence_level=c, method="wilson")
            lo_u[i], hi_u[i] = ci.low, ci.high
    inverse = np.asarray(inverse).ravel()
    # SciPy sets the end points at k = 0 and k = n exactly; the clip guards the others against rounding
    low = np.clip(lo_u[inverse].reshape(k_arr.shape), 0.0, 1.0)
    high = np.clip(hi_u[inverse].reshape(k_arr.shape), 0.0, 1.0)
    if low.ndim == 0:
        return float(low), float(high)
    return low, high


def _bootstrap(data, n_boot: int, confidence: float, batch: int, seed):
    """`scipy.stats.bootstrap` of the mean, percentile method, seeded with `numpy.random.default_rng(seed)`."""
    # the generator's keyword is `rng` from SciPy 1.15, `random_state` before
    key = "rng" if "rng" in inspect.signature(stats.bootstrap).parameters else "random_state"
    return stats.bootstrap(
        (data,),
        np.mean,
        n_resamples=n_boot,
        confidence_level=confidence,
        method="percentile",
        batch=batch,
        vectorized=True,
        **{key: np.random.default_rng(seed)},
    )


def bootstrap_interval(indicator, confidence: float = 0.95, n_boot: int = 2000, seed: int = 0):
    """Percentile bootstrap interval of the mean of `indicator`, from `scipy.stats.bootstrap`
    (`method="percentile"`).

    `indicator` is a 1-D array, typically 0/1 exceedance outcomes (then the mean is the exceedance probability),
    but any values work; NaN values are dropped. `n_boot` resamples of the same size, drawn with replacement
    with `numpy.random.default_rng(seed)` (deterministic for a given seed), give the `(1 - confidence) / 2` and
    `(1 + confidence) / 2` percentiles of the resampled means. Returns `(low, high)` as floats.

    For 0/1 data the percentile bootstrap collapses to (0, 0) when no exceedance was seen (and to (1, 1) when
    every scenario exceeded); prefer `wilson_interval` for small counts. More generally, when every value is
    the same (a single value included) every resample has that mean and the interval is (value, value),
    returned without resampling.
    """
    _z(confidence)  # validates confidence
    x = np.asarray(indicator, dtype=float).ravel()
    x = x[~np.isnan(x)]
    if x.size == 0:
        raise VbiInputError("expected at least one non-NaN value", field="indicator")
    try:
        n_boot = int(n_boot)
    except (TypeError, ValueError):
        raise VbiInputError(f"expected a positive number of resamples, got {n_boot!r}", field="n_boot") from None
    if n_boot < 1:
        raise VbiInputError(f"expected a positive number of resamples, got {n_boot!r}", field="n_boot")
    if np.all(x == x[0]):
        # degenerate sample (SciPy refuses a single value): the bootstrap distribution is the point x[0]
        return float(x[0]), float(x[0])
    # resample in batches of about 4 M values, to bound the memory at large n
    batch = max(1, 4_000_000 // x.size)
    ci = _bootstrap(x, n_boot, float(confidence), batch, seed).confidence_interval
    return float(ci.low), float(ci.high)


def exceedance_probability(values, limit: float, confidence: float = 0.95, method: str = "wilson") -> dict:
    """Probability that `values` exceed `limit`, with a confidence interval.

    `values` is a 1-D array of one scenario result each (e.g. the peak derailment factor of each scenario);
    a value exceeds when it is strictly greater than `limit` (same unit as the values). NaN values are
    excluded. `method` is `"wilson"` (`wilson_interval`, the default) or `"bootstrap"` (`bootstrap_interval`
    with its defaults).

    Returns a dict: `probability` (k / n, NaN when n = 0), `ci_low`, `ci_high`, `n` (valid values), `k`
    (exceedances) and `n_invalid` (NaN values left out).
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1:
        raise VbiInputError(f"expected a 1-D array, got shape {v.shape}", field="values")
    try:
        lim = float(limit)
    except (TypeError, ValueError):
        raise VbiInputError(f"expected a number, got {limit!r}", field="limit") from None
    if math.isnan(lim):
        raise VbiInputError(f"expected a number, got {limit!r}", field="limit")
    valid = ~np.isnan(v)
    n = int(valid.sum())
    k = int((v[valid] > lim).sum())
    if method == "wilson":
        low, high = wilson_interval(k, n, confidence)
    elif method == "bootstrap":
        if n == 0:
            low, high = 0.0, 1.0
        else:
            low, high = bootstrap_interval((v[valid] > lim).astype(float), confidence)
    else:
        raise VbiInputError(f"expected 'wilson' or 'bootstrap', got {method!r}", field="method")
    return dict(probability=k / n if n else math.nan, ci_low=low, ci_high=high, n=n, k=k, n_invalid=int(v.size - n))


# --------------------------------------------------------------------------------------------------------------
# campaign tables
# --------------------------------------------------------------------------------------------------------------


#: status bits of a results row (the same values as `vbi_jax.coupled` and `vbi_jax.campaign` use; tested)
STATUS_NONFINITE, STATUS_DRIFT, STATUS_SOLVER, STATUS_CONTACT_LOSS, STATUS_INPUT, STATUS_GRADIENT = 1, 2, 4, 8, 16, 32
#: a row with one of these bits and no loss of contact leaves the statistics
STATUS_FAILED = STATUS_NONFINITE | STATUS_SOLVER | STATUS_INPUT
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
}
_FAILURE_NAMES = {STATUS_NONFINITE: "non-finite state", STATUS_SOLVER: "solver failure", STATUS_INPUT: "input"}


def _status(df: pd.DataFrame) -> np.ndarray:
    status = pd.to_numeric(df["status"], errors="coerce").to_numpy(dtype=float)
    return np.where(np.isfinite(status), status, STATUS_INPUT).astype(np.int64)


def contact_loss_by_vehicle(df: pd.DataFrame, n_vehicles: int | None = None) -> np.ndarray:
    """(rows, vehicles) booleans: which vehicles of each row lost wheel-rail contact. From the columns
    `contact_loss_time_s_v{i}` (finite: lost) when present; else the first vehicle to lose it
    (`contact_loss_vehicle`, 1..n) of the rows whose status has the contact-loss bit, or every vehicle of
    such a row when the table says not which."""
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
    flagged = (_status(df) & STATUS_CONTACT_LOSS) != 0 if "status" in df.columns else np.zeros(len(df), bool)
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


def counted_results(df: pd.DataFrame) -> tuple[pd.DataFrame, dict]:
    """The rows of a campaign table the statistics count, and how each status was treated (the rule in the
    module docstring, `STATUS_TREATMENT`). In the returned rows the wheel-load columns
    (`WHEEL_LOAD_METRICS`) of each vehicle that lost contact are +inf, so that every table, fit and plot
    counts them as exceeding. The dict: `n_scenarios`, `n_counted`, `n_failed` (left out), `n_contact_loss`,
    `n_drift`, `failure_reasons` ({reason: rows}) and `status_treatment`. A table without `status` counts
    every row as it is."""
    if not isinstance(df, pd.DataFrame):
        raise VbiInputError(f"expected a pandas DataFrame, got {type(df).__name__}", field="df")
    info = {
        "n_scenarios": int(len(df)),
        "n_counted": int(len(df)),
        "n_failed": 0,
        "n_contact_loss": 0,
        "n_drift": 0,
        "failure_reasons": {},
        "status_treatment": dict(STATUS_TREATMENT),
    }
    if "status" not in df.columns or not len(df):
        return df, info
    status = _status(df)
    lost = contact_loss_by_vehicle(df)
    loss = lost.any(axis=1) | ((status & STATUS_CONTACT_LOSS) != 0)
    failed = ((status & STATUS_FAILED) != 0) & ~loss
    reasons: dict[str, int] = {}
    texts = df["status_text"].astype(str).to_numpy() if "status_text" in df.columns else None
    for r in np.nonzero(failed)[0]:
        why = (
            texts[r]
            if texts is not None and texts[r] not in ("", "nan", "None")
            else "; ".join(t for b, t in _FAILURE_NAMES.items() if status[r] & b)
        )
        reasons[why] = reasons.get(why, 0) + 1
    keep = ~failed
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
        n_contact_loss=int(loss.sum()),
        n_drift=int(((status & STATUS_DRIFT) != 0).sum()),
        failure_reasons=reasons,
    )
    return out, info


def vehicle_columns(df: pd.DataFrame, metric: str) -> dict[int, str]:
    """The per-vehicle columns `{metric}_v{i}` of `df`, as {i: column name} sorted by vehicle number i."""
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

    `df` is a campaign result table, one row per scenario, with per-vehicle columns `{metric}_v{i}` (i = 1..n,
    e.g. `derailment_v1`, `offload_v3`, `car_acc_vertical_v2`, `car_acc_lateral_v10`) and, optionally, an
    integer `status` column, treated as `counted_results` says: a vehicle that lost wheel-rail contact counts
    as exceeding every wheel-load limit (and the train with it); rows that failed numerically before any
    loss of contact, or were not run, are left out of every statistic (their number is
    `table.attrs["n_excluded"]`); constraint drift is kept. `table.attrs["status"]` holds the counts.

    `limits` maps metric -> limit (same unit as the metric: dimensionless for Q/P and offload, m/s^2 for the
    car-body accelerations); default `DEFAULT_LIMITS`, of which metrics without columns in `df` are skipped
    (an explicitly given metric without columns is an error). `vehicles` restricts the vehicles (numbers i);
    default all the columns found.

    Returns a tidy DataFrame with columns `metric, limit, vehicle, probability, ci_low, ci_high, n, k`
    (Wilson intervals at `confidence`): one row per metric and vehicle (`vehicle` the integer i), then one
    with `vehicle = "train"`: the train exceeds in a scenario when any of the selected vehicles exceeds, i.e.
    when the maximum over the vehicles exceeds the limit. A NaN vehicle value makes the scenario invalid for
    that vehicle, and for the train unless another vehicle already exceeds.
    """
    explicit = limits is not None
    limits = dict(DEFAULT_LIMITS if limits is None else limits)
    ok, info = counted_results(df)
    n_excluded = info["n_failed"]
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


def convergence_curve(indicator, n_points: int = 20, confidence: float = 0.95) -> pd.DataFrame:
    """Running exceedance estimate against the number of scenarios, to judge whether a campaign has enough.

    `indicator` is the 1-D sequence of 0/1 outcomes in sample order (NaN values dropped). At about `n_points`
    sample sizes, geometrically spaced from 1 to the total (which is always included), gives the estimate
    k / n of the first n outcomes and its Wilson interval. Returns a DataFrame with columns `n, probability,
    ci_low, ci_high`.
    """
    x = np.asarray(indicator, dtype=float).ravel()
    x = x[~np.isnan(x)]
    if x.size == 0:
        raise VbiInputError("expected at least one non-NaN outcome", field="indicator")
    if np.any((x != 0) & (x != 1)):
        raise VbiInputError("expected 0/1 (or boolean) outcomes", field="indicator")
    if int(n_points) < 1:
        raise VbiInputError(f"expected a positive number of points, got {n_points!r}", field="n_points")
    ns = np.unique(np.round(np.geomspace(1, x.size, int(n_points))).astype(int))
    ns = np.unique(np.append(ns, x.size))
    ks = np.cumsum(x)[ns - 1]
    low, high = wilson_interval(ks, ns, confidence)
    return pd.DataFrame(dict(n=ns, probability=ks / ns, ci_low=low, ci_high=high))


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
    """Exceedance probability, with its Wilson interval, per bin of a scenario column.

    `metric_column` is the result column compared with `limit` (a value exceeds when > limit); a metric name
    without a column of its own but with per-vehicle columns `{metric}_v{i}` gives the train's exceedance. `by`
    is the column to bin, e.g. `arrival_time_s` (s; the earthquake-arrival timing problem) or `pga_g` (g;
    intensity). `bins` is a number of equal-width bins over the range of `by`, or a sequence of increasing
    edges; bins are [low, high) except the last, [low, high]; rows outside the edges, with a NaN `by` or a NaN
    metric, and those `counted_results` leaves out, are left out (a loss of contact counts as exceeding).

    Returns a DataFrame with columns `bin_low, bin_high, bin_mid, probability, ci_low, ci_high, n, k`, one row
    per bin (probability NaN for an empty bin).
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


# --------------------------------------------------------------------------------------------------------------
# fragility
# --------------------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Fragility:
    """A lognormal fragility curve P(fail | IM) = Phi(ln(IM / theta) / beta).

    `theta` is the median capacity (the IM at 50 % failure probability, same unit as the IM, e.g. g for PGA),
    `beta` the logarithmic standard deviation (dimensionless), `log_likelihood` the maximised Bernoulli
    log-likelihood and `n` the number of outcomes fitted.
    """

    theta: float
    beta: float
    log_likelihood: float
    n: int

    def probability(self, im):
        """Failure probability at intensity `im` (array or scalar, same unit as `theta`; 0 for im <= 0)."""
        x = np.asarray(im, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.log(np.where(x > 0, x, 1.0) / self.theta) / self.beta
        p = np.where(x > 0, stats.norm.cdf(z), 0.0)
        p = np.where(np.isnan(x), np.nan, p)
        return float(p) if p.ndim == 0 else p


def _fragility_data(im, failed) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(im, dtype=float).ravel()
    y = np.asarray(failed, dtype=float).ravel()
    if x.shape != y.shape:
        raise VbiInputError(f"im and failed differ in length ({x.size} vs {y.size})", field="failed")
    if x.size == 0:
        raise VbiInputError("expected at least one outcome", field="im")
    if np.any(~np.isfinite(x)) or np.any(x <= 0):
        bad = x[~(np.isfinite(x) & (x > 0))][0]
        raise VbiInputError(f"expected finite intensities > 0, got {bad!r}", field="im")
    if np.any((y != 0) & (y != 1)):
        bad = y[(y != 0) & (y != 1)][0]
        raise VbiInputError(f"expected 0/1 (or boolean) outcomes, got {bad!r}", field="failed")
    return x, y


def _start(lx: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Probit-style starting guess (ln theta, ln beta): least squares of Phi^-1(empirical fraction) on ln IM
    over up to 10 quantile bins of ln IM; falls back to the sample median and spread of ln IM."""
    order = np.argsort(lx)
    groups = [g for g in np.array_split(order, min(10, max(2, lx.size // 5))) if g.size]
    mx = np.array([lx[g].mean() for g in groups])
    frac = np.array([(y[g].sum() + 0.5) / (g.size + 1.0) for g in groups])
    zq = stats.norm.ppf(frac)
    spread = float(np.std(lx)) or 1.0
    if np.ptp(mx) > 0:
        slope, intercept = np.polyfit(mx, zq, 1)
        if slope > 0:
            beta = 1.0 / slope
            return float(-intercept * beta), float(np.log(min(max(beta, 1e-2 * spread), 1e2 * spread)))
    # no usable trend: centre between the two outcome groups
    theta = 0.5 * (lx[y == 1].mean() + lx[y == 0].mean())
    return float(theta), float(np.log(spread))


def fit_lognormal_fragility(im, failed) -> Fragility:
    """Maximum-likelihood lognormal fragility from binary outcomes.

    `im` are the intensity measures of the scenarios (> 0, e.g. PGA in g), `failed` their 0/1 outcomes (1: the
    limit was exceeded). Maximises sum_i [y_i ln Phi(z_i) + (1 - y_i) ln Phi(-z_i)], z_i = ln(im_i / theta) /
    beta, over (ln theta, ln beta) with BFGS and the analytic gradient, from a probit-style starting guess.

    Raises `VbiInputError` when the outcomes are all 0 or all 1, or perfectly separated by IM (every failure at
    a higher IM than every non-failure): the maximum-likelihood estimate then does not exist (beta -> 0 or
    theta unbounded). Returns a `Fragility`.
    """
    x, y = _fragility_data(im, failed)
    k = int(y.sum())
    if k == 0 or k == y.size:
        which = "no" if k == 0 else "every"
        raise VbiInputError(
            f"{which} scenario of {y.size} failed: a fragility curve needs both outcomes "
            "(widen the intensity range or add scenarios)",
            field="failed",
        )
    lx = np.log(x)
    if lx[y == 1].min() > lx[y == 0].max():
        raise VbiInputError(
            "the outcomes are perfectly separated by IM (every failure above every "
            "non-failure): the maximum-likelihood beta is 0; add scenarios around the "
            f"transition between im={np.exp(lx[y == 0].max()):g} and "
            f"im={np.exp(lx[y == 1].min()):g}",
            field="failed",
        )

    def nll(params):
        ln_theta, ln_beta = params
        beta = np.exp(ln_beta)
        z = (lx - ln_theta) / beta
        s = 2.0 * y - 1.0  # +1 failed, -1 survived: P(outcome) = Phi(s z)
        value = -np.sum(stats.norm.logcdf(s * z))
        # d/dz ln Phi(s z) = s phi(z) / Phi(s z)
        dz = s * np.exp(stats.norm.logpdf(z) - stats.norm.logcdf(s * z))
        grad = np.array([np.sum(dz) / beta, np.sum(dz * z)])
        return value, grad

    x0 = np.array(_start(lx, y))
    res = optimize.minimize(nll, x0, jac=True, method="BFGS", options=dict(gtol=1e-10, maxiter=500))
    ln_theta, ln_beta = res.x
    if not np.all(np.isfinite(res.x)):
        raise VbiInputError("the likelihood maximisation did not converge", field="failed")
    return Fragility(
        theta=float(np.exp(ln_theta)), beta=float(np.exp(ln_beta)), log_likelihood=float(-res.fun), n=int(y.size)
    )


def fragility_curve(fragility: Fragility, im=None, *, n_points: int = 200) -> pd.DataFrame:
    """The curve of `fragility` as a DataFrame with columns `im, probability`, for plotting.

    `im` gives the intensities to evaluate (same unit as `theta`); default `n_points` from 0 to
    theta exp(3 beta), where the probability is 99.87 %.
    """
    if im is None:
        im = np.linspace(0.0, fragility.theta * np.exp(3.0 * fragility.beta), int(n_points))
    im = np.asarray(im, dtype=float).ravel()
    return pd.DataFrame(dict(im=im, probability=np.atleast_1d(fragility.probability(im))))


# --------------------------------------------------------------------------------------------------------------
# plots (matplotlib Figure objects, no pyplot state: safe under any backend, Agg included)
# --------------------------------------------------------------------------------------------------------------


def _figure(figsize):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def _finish(fig, path):
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def _yerr(frame: pd.DataFrame) -> np.ndarray:
    p = frame["probability"].to_numpy(dtype=float)
    return np.vstack(
        [
            np.clip(p - frame["ci_low"].to_numpy(dtype=float), 0, None),
            np.clip(frame["ci_high"].to_numpy(dtype=float) - p, 0, None),
        ]
    )


def plot_exceedance(table: pd.DataFrame, path=None, title: str | None = None):
    """Bar chart of an `exceedance_table`: one panel per metric (titled with its event, e.g.
    "derailment > 0.8"), one bar per vehicle and one for the train, with Wilson error bars; `title` above
    them. Saves a PNG to `path` when given; returns the matplotlib Figure."""
    metrics = list(dict.fromkeys(table["metric"]))
    fig = _figure((max(4.0, 0.5 * table["vehicle"].nunique() + 2.0), 2.2 * max(1, len(metrics)) + 0.5))
    axes = fig.subplots(max(1, len(metrics)), 1, squeeze=False)[:, 0]
    for ax, metric in zip(axes, metrics):
        sub = table[table["metric"] == metric]
        labels = [str(v) for v in sub["vehicle"]]
        colors = ["tab:red" if v == TRAIN else "tab:blue" for v in sub["vehicle"]]
        ax.bar(range(len(sub)), sub["probability"].fillna(0.0), yerr=_yerr(sub.fillna(0.0)), color=colors, capsize=3)
        ax.set_xticks(range(len(sub)), labels)
        ax.set_ylim(0, 1)
        ax.set_ylabel("P(exceed)")
        ax.set_title(f"{metric} > {sub['limit'].iloc[0]:g}", fontsize="medium")
    axes[-1].set_xlabel("vehicle")
    if title:
        fig.suptitle(title, fontsize="medium")
    return _finish(fig, path)


def plot_convergence(curve: pd.DataFrame, path=None, title: str | None = None):
    """Running exceedance estimate of `convergence_curve` with its confidence band, against the number of
    scenarios (log axis), under `title` (the event and the interval). Saves a PNG to `path` when given;
    returns the matplotlib Figure."""
    fig = _figure((5.0, 3.2))
    ax = fig.subplots()
    ax.fill_between(curve["n"], curve["ci_low"], curve["ci_high"], alpha=0.3, label="confidence interval")
    ax.plot(curve["n"], curve["probability"], "o-", ms=3, label="estimate")
    ax.set_xscale("log")
    ax.set_xlabel("number of scenarios")
    ax.set_ylabel("P(exceed)")
    ax.legend()
    if title:
        ax.set_title(title, fontsize="small")
    return _finish(fig, path)


def plot_by_bin(binned: pd.DataFrame, xlabel: str, path=None, title: str | None = None):
    """Exceedance probability per bin (`exceedance_by_bin`) at the bin centres with Wilson error bars, bin
    widths as horizontal bars, under `title`. Saves a PNG to `path` when given; returns the matplotlib
    Figure."""
    fig = _figure((5.0, 3.2))
    ax = fig.subplots()
    shown = binned[binned["n"] > 0]
    ax.errorbar(
        shown["bin_mid"],
        shown["probability"],
        yerr=_yerr(shown),
        xerr=0.5 * (shown["bin_high"] - shown["bin_low"]),
        fmt="o",
        capsize=3,
    )
    ax.set_ylim(0, 1)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("P(exceed)")
    if title:
        ax.set_title(title, fontsize="small")
    return _finish(fig, path)


def plot_fragility(
    im,
    failed,
    fragility: Fragility | None,
    path=None,
    title: str | None = None,
    why_not: str | None = None,
    xlabel: str = "intensity measure",
):
    """Outcomes (0/1, lightly jittered), their fraction in 10 quantile bins of IM and the fitted fragility
    curve, under `title`. With `fragility` None, the outcomes only and `why_not` (why no curve could be
    fitted, e.g. perfect separation) written on the plot. Saves a PNG to `path` when given; returns the
    matplotlib Figure."""
    x, y = _fragility_data(im, failed)
    fig = _figure((5.0, 3.2))
    ax = fig.subplots()
    jitter = np.random.default_rng(0).uniform(-0.02, 0.02, size=y.size)
    ax.plot(x, y + jitter, ".", ms=2, alpha=0.3, color="0.5", label="outcomes")
    order = np.argsort(x)
    groups = [g for g in np.array_split(order, min(10, x.size)) if g.size]
    ax.plot([x[g].mean() for g in groups], [y[g].mean() for g in groups], "s", label="binned fraction")
    if fragility is not None:
        curve = fragility_curve(
            fragility, np.linspace(0.0, max(x.max(), fragility.theta * np.exp(2 * fragility.beta)), 200)
        )
        ax.plot(
            curve["im"],
            curve["probability"],
            "-",
            label=f"lognormal: theta={fragility.theta:.3g}, beta={fragility.beta:.2f}",
        )
    else:
        import textwrap

        ax.text(
            0.5,
            0.5,
            "no fragility curve fitted:\n" + textwrap.fill(str(why_not or "unknown reason"), 48),
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize="small",
            bbox=dict(boxstyle="round", fc="white", ec="tab:red"),
        )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("P(fail | IM)")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title, fontsize="small")
    return _finish(fig, path)
