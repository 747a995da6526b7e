"""Binomial confidence intervals of an exceedance probability (Wilson score, percentile bootstrap), the
probability that a sample exceeds a limit, and the running estimate against the number of scenarios.

NumPy, SciPy and pandas; nothing needs JAX. A value "exceeds" a limit when it is strictly greater than the
limit. NaN values (a scenario that produced no number) are never counted as exceedances or
non-exceedances: they are excluded from `n` and reported separately.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pandas as pd
from scipy import stats

from .._errors import VbiInputError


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

    **Arguments:**

    - `k`: number of exceedances, an integer or an array of integers (broadcast with `n`).
    - `n`: number of valid trials, 0 <= k <= n; n = 0 gives the uninformative (0, 1).
    - `confidence`: the two-sided confidence level, in (0, 1).

    **Returns:**

    `(low, high)`: floats for scalar input, else arrays of the broadcast shape.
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

    `n_boot` resamples of the same size, drawn with replacement with `numpy.random.default_rng(seed)`
    (deterministic for a given seed), give the `(1 - confidence) / 2` and `(1 + confidence) / 2` percentiles
    of the resampled means.

    **Arguments:**

    - `indicator`: a 1-D array, typically 0/1 exceedance outcomes (then the mean is the exceedance
      probability), but any values work; NaN values are dropped.
    - `confidence`: the two-sided confidence level, in (0, 1).
    - `n_boot`: the number of resamples (>= 1).
    - `seed`: the seed of the resampling generator.

    **Returns:**

    `(low, high)` as floats.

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

    **Arguments:**

    - `values`: a 1-D array of one scenario result each (e.g. the peak derailment factor of each scenario);
      NaN values are excluded.
    - `limit`: a value exceeds when it is strictly greater than `limit` (same unit as the values).
    - `confidence`: the two-sided confidence level of the interval, in (0, 1).
    - `method`: `"wilson"` (`wilson_interval`, the default) or `"bootstrap"` (`bootstrap_interval` with its
      defaults).

    **Returns:**

    A dict: `probability` (k / n, NaN when n = 0), `ci_low`, `ci_high`, `n` (valid values), `k`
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
# convergence
# --------------------------------------------------------------------------------------------------------------


def convergence_curve(indicator, n_points: int = 20, confidence: float = 0.95) -> pd.DataFrame:
    """Running exceedance estimate against the number of scenarios, to judge whether a campaign has enough:
    at about `n_points` sample sizes, geometrically spaced from 1 to the total (which is always included),
    the estimate k / n of the first n outcomes and its Wilson interval.

    **Arguments:**

    - `indicator`: the 1-D sequence of 0/1 outcomes in sample order (NaN values dropped).
    - `n_points`: about how many sample sizes (>= 1).
    - `confidence`: the two-sided confidence level of the intervals, in (0, 1).

    **Returns:**

    A DataFrame with columns `n, probability, ci_low, ci_high`, one row per sample size.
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
